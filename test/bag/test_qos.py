"""offered_qos_profiles in rosbag2's version-9 form, both ways, and the QoS a recorder/player picks."""

from __future__ import annotations

import pytest
import yaml

from dpm_ros.bag import BagError
from dpm_ros.bag.qos import (
    INFINITE_NS,
    QosProfile,
    dump_profiles,
    parse_profiles,
    playback_offer,
    profiles_to_list,
    recording_request,
)

OFFERED = QosProfile(history="unknown", depth=0, reliability="reliable", durability="volatile")


def test_version_9_shape():
    (d,) = profiles_to_list([OFFERED])
    assert list(d) == ["history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
                       "liveliness_lease_duration", "avoid_ros_namespace_conventions"]
    assert d["history"] == "unknown" and d["reliability"] == "reliable" and d["liveliness"] == "automatic"
    assert d["deadline"] == {"sec": 9223372036, "nsec": 854775807}  # rmw's infinite
    assert d["avoid_ros_namespace_conventions"] is False


def test_yaml_string_round_trip_without_anchors():
    profiles = [OFFERED, OFFERED, QosProfile(reliability="best_effort", deadline_ns=1_500_000_000)]
    text = dump_profiles(profiles)
    assert "&id" not in text and "*id" not in text
    assert isinstance(yaml.safe_load(text), list)
    assert parse_profiles(text) == profiles
    assert parse_profiles(profiles_to_list(profiles)) == profiles
    assert dump_profiles([]) == "" and parse_profiles("") == []


def test_reads_version_8_integer_enums_and_legacy_infinity():
    v8 = ("- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n"
          "  deadline: {sec: 2147483647, nsec: 4294967295}\n  lifespan: {sec: 0, nsec: 0}\n"
          "  liveliness: 1\n  liveliness_lease_duration: {sec: 0, nsec: 0}\n"
          "  avoid_ros_namespace_conventions: false\n")
    (p,) = parse_profiles(v8)
    assert (p.history, p.reliability, p.durability, p.liveliness) == ("unknown", "reliable", "volatile", "automatic")
    assert p.deadline_ns == INFINITE_NS and p.lifespan_ns == 0


@pytest.mark.parametrize("text,match", [
    ("- history: sometimes\n", "QoS history 'sometimes' is not one of"),
    ("- reliability: 9\n", "QoS reliability value 9 is unknown"),
    ("- deadline: 5\n", "QoS deadline must be a map with sec and nsec"),
    ("{a: 1}", "offered_qos_profiles must be a list"),
    ("- [unclosed", "offered_qos_profiles is not valid YAML"),
])
def test_bad_profiles_give_one_line_errors(text, match):
    with pytest.raises(BagError, match=match) as err:
        parse_profiles(text)
    assert "\n" not in str(err.value)


def test_recording_request_follows_the_offers():
    be = QosProfile(reliability="best_effort")
    latched = QosProfile(durability="transient_local")
    assert recording_request([OFFERED], 1000) == QosProfile(depth=1000)
    assert recording_request([OFFERED, be], 10).reliability == "best_effort"  # reliable would miss `be`
    assert recording_request([latched], 10).durability == "transient_local"
    assert recording_request([latched, OFFERED], 10).durability == "volatile"


def test_playback_offer_repeats_the_recorded_offer():
    be = QosProfile(reliability="best_effort", history="unknown", depth=0)
    assert playback_offer([be, be], 100) == QosProfile(reliability="best_effort", depth=100)
    assert playback_offer([be, OFFERED], 100) == QosProfile(depth=100)  # mixed: default
    assert playback_offer([], 7) == QosProfile(depth=7)
    odd = QosProfile(reliability="unknown", durability="unknown")
    assert playback_offer([odd], 5) == QosProfile(depth=5)
