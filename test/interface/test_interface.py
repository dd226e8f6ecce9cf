"""The interface file: defaults equal the shipped config/interface.yaml; bad files refused with the reason."""

from __future__ import annotations

import pytest
import yaml
from rclpy.qos import ReliabilityPolicy

from dpm_ros.interface import DEFAULT_FRAMES, DEFAULT_TOPICS, load_interface, parse_interface
from dpm_ros.nodes.topics import (
    FRAME_BASE,
    FRAME_MAP,
    STATE_QOS,
    TOPIC_EST_STIFFNESS,
    TOPIC_ODOM,
    TOPIC_PEDALS,
    qos_profile,
)
from dpm_ros.paths import config_file


def test_shipped_file_is_the_built_in_default():
    shipped = load_interface(config_file("interface.yaml"))
    default = load_interface(None)
    assert shipped.topics == default.topics and shipped.frames == default.frames
    assert shipped.external == default.external


def test_defaults_are_the_contract_constants():
    assert DEFAULT_TOPICS["odom"].name == TOPIC_ODOM and DEFAULT_TOPICS["pedal_cmd"].name == TOPIC_PEDALS
    assert DEFAULT_TOPICS["cornering_stiffness"].name == TOPIC_EST_STIFFNESS
    assert DEFAULT_FRAMES["map"] == FRAME_MAP and DEFAULT_FRAMES["base_link"] == FRAME_BASE
    q = qos_profile(DEFAULT_TOPICS["odom"])
    assert q.depth == STATE_QOS.depth and q.reliability == STATE_QOS.reliability


def test_a_user_file_renames_and_changes_qos(tmp_path):
    f = tmp_path / "sim.yaml"
    f.write_text(yaml.safe_dump({"topics": {"odom": {"name": "/sim/odom", "reliability": "best_effort", "depth": 5},
                                            "v_des": "sim/speed"},
                                 "frames": {"map": "odom"}, "external": {"speed_command": "v_des"}}))
    i = load_interface(f)
    assert i.name("odom") == "/sim/odom" and i.topics["v_des"].absolute == "/sim/speed"
    assert i.topics["steering_cmd"] == DEFAULT_TOPICS["steering_cmd"]
    assert i.frame("map") == "odom" and i.frame("base_link") == "base_link"
    assert i.external.speed_command == "v_des" and i.external.controller_trigger == "timer"
    q = qos_profile(i.topics["odom"])
    assert q.depth == 5 and q.reliability == ReliabilityPolicy.BEST_EFFORT


@pytest.mark.parametrize("doc, words", [
    ({"topic": {}}, "unknown keys"),
    ({"topics": {"odometry": "x"}}, "unknown topic key"),
    ({"topics": {"odom": {"name": "a b"}}}, "without spaces"),
    ({"topics": {"odom": {"name": "x", "reliability": "sometimes"}}}, "reliability"),
    ({"topics": {"odom": {"name": "x", "depth": 0}}}, "depth"),
    ({"topics": {"odom": "/a", "v_des": "a"}}, "share the name"),
    ({"frames": {"map": ""}}, "frame id"),
    ({"external": {"speed_command": "torque"}}, "speed_command"),
    ({"external": {"use_sim_time": "yes"}}, "use_sim_time"),
    ({"external": {"bogus": 1}}, "external"),
    ([1, 2], "mapping"),
])
def test_bad_files_are_refused_with_the_reason(doc, words):
    with pytest.raises(ValueError, match=words):
        parse_interface(doc, "test.yaml")


def test_missing_or_broken_file(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_interface(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("topics: [unclosed")
    with pytest.raises(ValueError, match="not valid YAML"):
        load_interface(bad)
