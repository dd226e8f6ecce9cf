"""QoS profiles as rosbag2 stores them (``offered_qos_profiles``), both ways, without ROS.

Bag metadata version 9 writes each profile as a map with string enums (the ``rmw_qos_*_to_str``
names) and durations as ``{sec, nsec}``; the infinite duration is ``{sec: 9223372036, nsec:
854775807}``.  In ``metadata.yaml`` the list is a YAML sequence; in the MCAP channel metadata it is
the same sequence dumped to a YAML string.  Versions before 9 wrote integer enums; both are read.

:func:`recording_request` and :func:`playback_offer` choose what a recorder requests and a player
offers from the recorded offers, the way rosbag2 does (``adapt_request_to_offers`` /
``adapt_offer_to_recorded_offers``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import yaml

from dpm_ros.bag.errors import BagError

_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml when available: much faster
_Dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


class AliasRefused(yaml.YAMLError):
    """Bag YAML with an alias (``*name``): nothing rosbag2 or dpm_ros writes, and the way a few
    bytes expand to gigabytes ("billion laughs")."""


def _yaml_load(text: str | bytes) -> Any:
    """Safe-load bag YAML, refusing aliases before anything is built (an event pass, in libyaml;
    skipped when the text has no ``*``, as every alias does)."""
    has_star = "*" in text if isinstance(text, str) else b"*" in text
    for event in yaml.parse(text, Loader=_Loader) if has_star else ():
        if isinstance(event, yaml.AliasEvent):
            mark = event.start_mark
            where = f" (line {mark.line + 1})" if mark is not None else ""
            raise AliasRefused(f"YAML alias *{event.anchor}{where}: aliases are not allowed in bag metadata")
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - a safe loader


def _yaml_dump(data: Any, **kw: Any) -> str:
    return yaml.dump(data, Dumper=_Dumper, **kw)


#: rmw's "infinite" duration, 2**63 - 1 ns ({sec: 9223372036, nsec: 854775807}).
INFINITE_NS = 2**63 - 1

HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
LIVELINESS = ("system_default", "automatic", "manual_by_node", "manual_by_topic", "unknown",
              "best_available")
# rmw enum values (rmw/types.h) for bags before version 9
_HISTORY_INT = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
_RELIABILITY_INT = {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown", 4: "best_available"}
_DURABILITY_INT = {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown", 4: "best_available"}
_LIVELINESS_INT = {0: "system_default", 1: "automatic", 2: "manual_by_node", 3: "manual_by_topic",
                   4: "unknown", 5: "best_available"}
# "infinite" as older rmw implementations reported it (rosbag2 maps these to infinite too)
_LEGACY_INFINITE = {(0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF),
                    divmod(0x7FFFFFFFFFFFFFFF, 1_000_000_000)}


@dataclass(frozen=True)
class QosProfile:
    """One offered (or requested) QoS profile; durations in integer nanoseconds."""

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        for name, allowed in (("history", HISTORY), ("reliability", RELIABILITY),
                              ("durability", DURABILITY), ("liveliness", LIVELINESS)):
            if getattr(self, name) not in allowed:
                raise BagError(f"QoS {name} {getattr(self, name)!r} is not one of {', '.join(allowed)}")
        if self.depth < 0:
            raise BagError(f"QoS depth must be >= 0, got {self.depth}")

    def to_dict(self) -> dict[str, Any]:
        """A fresh dict in rosbag2's key order (fresh, so PyYAML writes no anchors)."""
        return {
            "history": self.history,
            "depth": int(self.depth),
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": duration_dict(self.deadline_ns),
            "lifespan": duration_dict(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": duration_dict(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": bool(self.avoid_ros_namespace_conventions),
        }


def duration_dict(ns: int) -> dict[str, int]:
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def _duration_ns(value: Any, key: str) -> int:
    if not isinstance(value, Mapping) or "sec" not in value or "nsec" not in value:
        raise BagError(f"QoS {key} must be a map with sec and nsec, got {value!r}")
    try:
        sec, nsec = int(value["sec"]), int(value["nsec"])
    except (TypeError, ValueError):
        raise BagError(f"QoS {key} sec/nsec must be integers, got {value!r}") from None
    if (sec, nsec) in _LEGACY_INFINITE:
        return INFINITE_NS
    return min(INFINITE_NS, sec * 1_000_000_000 + nsec)


def _enum(value: Any, key: str, names: Sequence[str], ints: Mapping[int, str]) -> str:
    if isinstance(value, bool):
        raise BagError(f"QoS {key} {value!r} is not a policy name")
    if isinstance(value, int):
        if value not in ints:
            raise BagError(f"QoS {key} value {value} is unknown")
        return ints[value]
    text = str(value).strip().lower()
    if text not in names:
        raise BagError(f"QoS {key} {value!r} is not one of {', '.join(names)}")
    return text


def profile_from_dict(d: Mapping[str, Any]) -> QosProfile:
    """One profile from its YAML map (string or, before version 9, integer enums)."""
    if not isinstance(d, Mapping):
        raise BagError(f"a QoS profile must be a map, got {d!r}")
    default = QosProfile()
    try:
        depth = int(d.get("depth", default.depth))
    except (TypeError, ValueError):
        raise BagError(f"QoS depth must be an integer, got {d.get('depth')!r}") from None
    return QosProfile(
        history=_enum(d.get("history", default.history), "history", HISTORY, _HISTORY_INT),
        depth=depth,
        reliability=_enum(d.get("reliability", default.reliability), "reliability", RELIABILITY,
                          _RELIABILITY_INT),
        durability=_enum(d.get("durability", default.durability), "durability", DURABILITY,
                         _DURABILITY_INT),
        deadline_ns=_duration_ns(d["deadline"], "deadline") if "deadline" in d else INFINITE_NS,
        lifespan_ns=_duration_ns(d["lifespan"], "lifespan") if "lifespan" in d else INFINITE_NS,
        liveliness=_enum(d.get("liveliness", default.liveliness), "liveliness", LIVELINESS,
                         _LIVELINESS_INT),
        liveliness_lease_duration_ns=(_duration_ns(d["liveliness_lease_duration"], "liveliness_lease_duration")
                                      if "liveliness_lease_duration" in d else INFINITE_NS),
        avoid_ros_namespace_conventions=bool(d.get("avoid_ros_namespace_conventions", False)),
    )


def profiles_to_list(profiles: Iterable[QosProfile]) -> list[dict[str, Any]]:
    """The YAML sequence of ``metadata.yaml`` version 9 (fresh dicts)."""
    return [p.to_dict() for p in profiles]


def dump_profiles(profiles: Iterable[QosProfile]) -> str:
    """The YAML string of the MCAP channel metadata key ``offered_qos_profiles`` ("" when none)."""
    items = profiles_to_list(profiles)
    if not items:
        return ""
    return _yaml_dump(items, default_flow_style=False, sort_keys=False)


def parse_profiles(value: Any) -> list[QosProfile]:
    """Profiles from a YAML string (channel metadata, metadata.yaml before v9) or a parsed list."""
    if value is None or value == "":
        return []
    if isinstance(value, (str, bytes)):
        try:
            value = _yaml_load(value)
        except yaml.YAMLError as err:
            first = str(err).splitlines()[0] if str(err) else type(err).__name__
            raise BagError(f"offered_qos_profiles is not valid YAML: {first}") from None
        if value is None:
            return []
    if not isinstance(value, list):
        raise BagError(f"offered_qos_profiles must be a list, got {type(value).__name__}")
    return [profile_from_dict(d) for d in value]


def recording_request(offers: Sequence[QosProfile], depth: int) -> QosProfile:
    """What a recorder subscribes with: reliable only if every publisher offers reliable (a
    reliable reader never matches a best-effort writer), transient-local only if every publisher
    offers it; keep last ``depth``; deadline and liveliness left at their compatible defaults."""
    reliable = bool(offers) and all(p.reliability == "reliable" for p in offers)
    latched = bool(offers) and all(p.durability == "transient_local" for p in offers)
    return QosProfile(history="keep_last", depth=depth,
                      reliability="reliable" if reliable else "best_effort",
                      durability="transient_local" if latched else "volatile")


def playback_offer(recorded: Sequence[QosProfile], depth: int) -> QosProfile:
    """What a player publishes with: the recorded offer (history -> keep last ``depth``) when all
    recorded publishers agree on the policies that decide compatibility, else the default
    (reliable, volatile), which matches reliable and best-effort subscribers alike."""
    if not recorded:
        return QosProfile(depth=depth)
    first = recorded[0]

    def key(p: QosProfile) -> tuple[Any, ...]:
        return (p.reliability, p.durability, p.deadline_ns, p.liveliness, p.liveliness_lease_duration_ns)

    if not all(key(p) == key(first) for p in recorded):
        return QosProfile(depth=depth)
    default = QosProfile()
    return replace(
        first, history="keep_last", depth=depth,
        # "unknown" (what some middlewares report) cannot be offered: use the default instead
        reliability=default.reliability if first.reliability == "unknown" else first.reliability,
        durability=default.durability if first.durability == "unknown" else first.durability,
        liveliness=default.liveliness if first.liveliness == "unknown" else first.liveliness,
    )
