"""The topic contract of one deployment — topic names, frame ids and QoS — from one YAML file.

Every dpm_ros node takes the parameter ``interface`` (the path of such a file; ``''`` = the
built-in defaults below, which are what ``config/interface.yaml`` ships).  A user whose simulator
publishes ``/sim/odom`` in frame ``odom`` best-effort edits that one file, and the simulator, PI,
estimator, controller, recorder and the ``dpm-ros`` commands all follow it.  ROS remapping
(``-r from:=to``) still applies on top, since names stay relative unless the file makes them
absolute.  No ROS import here: the nodes turn a :class:`TopicSpec` into an rclpy QoSProfile.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

RELIABILITY = ("reliable", "best_effort")
DURABILITY = ("volatile", "transient_local")


@dataclass(frozen=True)
class TopicSpec:
    """One topic: its name (relative or absolute) and the QoS our endpoints use on it."""

    name: str
    reliability: str = "reliable"
    durability: str = "volatile"
    depth: int = 100

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip("/") or any(ch.isspace() for ch in self.name):
            raise ValueError(f"topic name must be a non-empty name without spaces, got {self.name!r}")
        if self.reliability not in RELIABILITY:
            raise ValueError(f"{self.name}: reliability must be one of {RELIABILITY}, got {self.reliability!r}")
        if self.durability not in DURABILITY:
            raise ValueError(f"{self.name}: durability must be one of {DURABILITY}, got {self.durability!r}")
        if isinstance(self.depth, bool) or not isinstance(self.depth, int) or not 1 <= self.depth <= 10000:
            raise ValueError(f"{self.name}: depth must be an integer in [1, 10000], got {self.depth!r}")

    @property
    def absolute(self) -> str:
        """The name as seen from the root namespace (what bags and ``ros2 topic`` show)."""
        return self.name if self.name.startswith("/") else "/" + self.name


#: key -> default spec.  The keys are what code and the YAML use; the names are the contract's.
DEFAULT_TOPICS: dict[str, TopicSpec] = {
    "odom": TopicSpec("vehicle/odom"),
    "steering_cmd": TopicSpec("vehicle/steering_cmd"),
    "v_des": TopicSpec("vehicle/v_des"),
    "pedal_cmd": TopicSpec("vehicle/pedal_cmd"),
    "actuators": TopicSpec("vehicle/actuators"),
    "front_axle_force": TopicSpec("estimator/front_axle_force"),
    "rear_axle_force": TopicSpec("estimator/rear_axle_force"),
    "estimator_slip_angles": TopicSpec("estimator/slip_angles"),
    "cornering_stiffness": TopicSpec("estimator/cornering_stiffness"),
    "predicted_path": TopicSpec("controller/predicted_path"),
    "diagnostics": TopicSpec("controller/diagnostics"),
    "rollouts": TopicSpec("controller/rollouts"),
    "track": TopicSpec("controller/track", durability="transient_local", depth=1),
    "controller_status": TopicSpec("controller/status", durability="transient_local", depth=1),
    "front_axle_wrench": TopicSpec("ground_truth/front_axle_wrench"),
    "rear_axle_wrench": TopicSpec("ground_truth/rear_axle_wrench"),
    "slip_angles": TopicSpec("ground_truth/slip_angles"),
    "wheels": TopicSpec("ground_truth/wheels"),
    "vehicle_status": TopicSpec("ground_truth/vehicle_status"),
}
DEFAULT_FRAMES: dict[str, str] = {"map": "map", "base_link": "base_link", "front_axle": "front_axle",
                                  "rear_axle": "rear_axle"}


@dataclass(frozen=True)
class ExternalSettings:
    """How ``dpm-ros up --external`` / ``collect --external`` run against a simulator that is not ours."""

    speed_command: str = "pedals"      # pedals: run pi_controller; v_des: the simulator has its own speed loop
    use_sim_time: bool = True          # the simulator publishes /clock; false: wall time only
    controller_trigger: str = "timer"  # timer: own 10 Hz clock, overrun-safe; odom: answer each odometry (lockstep)
    reset_service: str = ""            # std_srvs/Trigger called between collected episodes ('' = none)
    vehicle: str = ""                  # vehicle YAML for the DPM and the controller ('' = config/vehicle.yaml)

    def __post_init__(self) -> None:
        if self.speed_command not in ("pedals", "v_des"):
            raise ValueError(f"external.speed_command must be pedals or v_des, got {self.speed_command!r}")
        if self.controller_trigger not in ("timer", "odom"):
            raise ValueError(f"external.controller_trigger must be timer or odom, got {self.controller_trigger!r}")
        if not isinstance(self.use_sim_time, bool):
            raise ValueError(f"external.use_sim_time must be true or false, got {self.use_sim_time!r}")
        for key in ("reset_service", "vehicle"):
            if not isinstance(getattr(self, key), str):
                raise ValueError(f"external.{key} must be a string")


@dataclass(frozen=True)
class Interface:
    topics: dict[str, TopicSpec] = field(default_factory=lambda: dict(DEFAULT_TOPICS))
    frames: dict[str, str] = field(default_factory=lambda: dict(DEFAULT_FRAMES))
    external: ExternalSettings = field(default_factory=ExternalSettings)
    source: str = "(built-in defaults)"

    def name(self, key: str) -> str:
        return self.topics[key].name

    def frame(self, key: str) -> str:
        return self.frames[key]


def parse_interface(doc: Any, source: str = "(document)") -> Interface:
    """An :class:`Interface` from a parsed YAML mapping; unknown keys and bad values raise ValueError."""
    if doc is None:
        doc = {}
    if not isinstance(doc, dict):
        raise ValueError(f"{source}: expected a mapping with topics / frames / external")
    unknown = set(doc) - {"topics", "frames", "external"}
    if unknown:
        raise ValueError(f"{source}: unknown keys {sorted(unknown)} (known: topics, frames, external)")
    topics = dict(DEFAULT_TOPICS)
    for key, val in (doc.get("topics") or {}).items():
        if key not in DEFAULT_TOPICS:
            raise ValueError(f"{source}: unknown topic key {key!r} (known: {', '.join(DEFAULT_TOPICS)})")
        if isinstance(val, str):
            val = {"name": val}
        if not isinstance(val, dict) or set(val) - {"name", "reliability", "durability", "depth"}:
            raise ValueError(f"{source}: topics.{key} must be a name or {{name, reliability, durability, depth}}")
        try:
            topics[key] = replace(DEFAULT_TOPICS[key], **val)
        except (TypeError, ValueError) as err:
            raise ValueError(f"{source}: topics.{key}: {err}") from None
    frames = dict(DEFAULT_FRAMES)
    for key, val in (doc.get("frames") or {}).items():
        if key not in DEFAULT_FRAMES:
            raise ValueError(f"{source}: unknown frame key {key!r} (known: {', '.join(DEFAULT_FRAMES)})")
        if not isinstance(val, str) or not val or any(ch.isspace() for ch in val):
            raise ValueError(f"{source}: frames.{key} must be a non-empty frame id, got {val!r}")
        frames[key] = val
    ext = doc.get("external") or {}
    if not isinstance(ext, dict):
        raise ValueError(f"{source}: external must be a mapping")
    try:
        external = ExternalSettings(**ext)
    except TypeError as err:
        raise ValueError(f"{source}: external: {err}") from None
    except ValueError as err:
        raise ValueError(f"{source}: {err}") from None
    names = [t.absolute for k, t in topics.items()]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ValueError(f"{source}: several topics share the name(s) {sorted(dup)}")
    return Interface(topics=topics, frames=frames, external=external, source=source)


def load_interface(path: str | Path | None = None) -> Interface:
    """The interface in ``path`` ('' / None: the built-in defaults); a clear ValueError when it is bad."""
    if not path:
        return Interface()
    import yaml

    path = Path(path).expanduser()
    if not path.is_file():
        raise ValueError(f"interface file {path} does not exist")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ValueError(f"interface file {path}: not valid YAML ({err})") from None
    return parse_interface(doc, str(path))
