"""Shared pieces of the dpm_ros nodes: topic names, QoS, message conversion, parameters, ``run_node``.

Everything here follows the topic contract in ``msg_docs/`` (REP 103 frames, SI units, stamps in
integer nanoseconds of sim time).  Conversion helpers are plain functions over message objects so
they can be unit-tested without a running ROS graph.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Quaternion, TwistStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from dpm_ros import frames
from dpm_ros.interface import DEFAULT_TOPICS
from dpm_ros.stamps import StampGate, Verdict

# ---- topic names: the defaults of the one topic table, dpm_ros.interface.DEFAULT_TOPICS ----------
# (relative: they resolve under the node's namespace and can be remapped; a node's own names come
# from its ``interface`` file through NodeInterface — these are for tests and monitors)
TOPIC_CLOCK = "/clock"  # absolute: rclpy's TimeSource subscribes to exactly this name
TOPIC_ODOM = DEFAULT_TOPICS["odom"].name
TOPIC_STEERING = DEFAULT_TOPICS["steering_cmd"].name
TOPIC_V_DES = DEFAULT_TOPICS["v_des"].name
TOPIC_PEDALS = DEFAULT_TOPICS["pedal_cmd"].name
TOPIC_ACTUATORS = DEFAULT_TOPICS["actuators"].name
TOPIC_GT_FRONT_WRENCH = DEFAULT_TOPICS["front_axle_wrench"].name
TOPIC_GT_REAR_WRENCH = DEFAULT_TOPICS["rear_axle_wrench"].name
TOPIC_GT_SLIP = DEFAULT_TOPICS["slip_angles"].name
TOPIC_GT_WHEELS = DEFAULT_TOPICS["wheels"].name
TOPIC_GT_STATUS = DEFAULT_TOPICS["vehicle_status"].name
SERVICE_RESET = "~/reset"
TOPIC_EST_FRONT = DEFAULT_TOPICS["front_axle_force"].name
TOPIC_EST_REAR = DEFAULT_TOPICS["rear_axle_force"].name
TOPIC_EST_SLIP = DEFAULT_TOPICS["estimator_slip_angles"].name
TOPIC_EST_STIFFNESS = DEFAULT_TOPICS["cornering_stiffness"].name
TOPIC_CTRL_PATH = DEFAULT_TOPICS["predicted_path"].name
TOPIC_CTRL_ROLLOUTS = DEFAULT_TOPICS["rollouts"].name
TOPIC_CTRL_TRACK = DEFAULT_TOPICS["track"].name
TOPIC_CTRL_DIAG = DEFAULT_TOPICS["diagnostics"].name

FRAME_MAP = "map"
FRAME_BASE = "base_link"
FRAME_FRONT_AXLE = "front_axle"
FRAME_REAR_AXLE = "rear_axle"
STATUS_NAME = "vehicle_simulator/ground_truth"
STATUS_HARDWARE_ID = "dpm_ros/vehicle_simulator"

JOINT_STEERING = "steering"
JOINT_THROTTLE = "throttle"
JOINT_BRAKE = "brake"
JOINT_GEAR = "gear"
WHEEL_JOINTS = ("wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr")

# Pedal positions within this distance outside [0, 1] are clipped; farther out they are refused.
PEDAL_CLIP_TOLERANCE = 0.01

# ---- QoS ----------------------------------------------------------------------------------------
def qos_profile(spec: Any) -> QoSProfile:
    """An rclpy QoSProfile from a :class:`dpm_ros.interface.TopicSpec` (keep last ``depth``)."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=int(spec.depth),
        reliability=ReliabilityPolicy.RELIABLE if spec.reliability == "reliable" else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if spec.durability == "transient_local"
                    else DurabilityPolicy.VOLATILE),
    )


#: Odometry, commands, actuators and ground truth (the topic table's default for them): reliable,
#: keep last 100, volatile.  The depth lets a recorder that falls behind for a few seconds of a fast
#: lockstep run catch up losslessly.
STATE_QOS = qos_profile(DEFAULT_TOPICS["odom"])
COMMAND_QOS = STATE_QOS
GROUND_TRUTH_QOS = STATE_QOS
#: /clock publisher.  rclpy's TimeSource subscribes best-effort, depth 1 (rclcpp's ClockQoS too);
#: a reliable writer matches both best-effort and reliable readers, a best-effort one only the former.
CLOCK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


class NodeInterface:
    """A node's view of the topic contract (``interface`` parameter): names, QoS and frames by key.

    ``pub``/``sub`` create endpoints on the configured name with the configured QoS, so the node
    code names topics by role ("odom") and a user's interface YAML renames them all at once.
    """

    def __init__(self, node: Any, path: str) -> None:
        from dpm_ros.interface import load_interface

        try:
            self.config = load_interface(path or None)
        except ValueError as err:
            raise NodeConfigError(str(err)) from None
        self.node = node

    def name(self, key: str) -> str:
        return self.config.name(key)

    def qos(self, key: str) -> QoSProfile:
        return qos_profile(self.config.topics[key])

    def frame(self, key: str) -> str:
        return self.config.frame(key)

    def pub(self, msg_type: type, key: str) -> Any:
        return self.node.create_publisher(msg_type, self.name(key), self.qos(key))

    def sub(self, msg_type: type, key: str, callback: Callable[[Any], None]) -> Any:
        return self.node.create_subscription(msg_type, self.name(key), callback, self.qos(key))

    def odom_state(self, msg: Any) -> OdomState | None:
        """The state of an odometry message, or None (throttled warning) when its frames are not the contract's."""
        reason = self.odom_frames_error(msg)
        if reason:
            self.node.get_logger().warning(f"rejected odometry: {reason}", throttle_duration_sec=5.0)
            return None
        return state_from_odometry(msg)

    def odom_frames_error(self, msg: Any) -> str | None:
        """Why an odometry message's frames contradict the contract (None: they match or are left empty)."""
        want = (self.frame("map"), self.frame("base_link"))
        got = (msg.header.frame_id, msg.child_frame_id)
        if any(g and g != w for g, w in zip(got, want)):   # an empty frame id says nothing: accepted
            return (f"odometry in frames {got[0]!r} -> {got[1]!r}, expected {want[0]!r} -> {want[1]!r} "
                    "(set frames in the interface file)")
        return None


def interface_spec() -> Any:
    """The ``interface`` parameter every node declares (read-only)."""
    return ParamSpec("interface", "", "topic contract YAML: topic names, QoS, frames ('' = the built-in defaults, "
                     "as in config/interface.yaml)", dynamic=False)


class CommandError(ValueError):
    """A command message that violates the contract (missing joint, NaN, out of range)."""


class ParameterError(ValueError):
    """A parameter value (or combination) the node refuses; the message is the reason."""


class NodeConfigError(ValueError):
    """A node cannot start with its configuration (unknown track, unreadable file...)."""


# ---- time stamps --------------------------------------------------------------------------------
def sec_to_ns(t: float) -> int:
    """Seconds -> integer nanoseconds (rounded), the unit all stamp comparisons use."""
    return int(round(t * 1e9))


def ns_to_stamp(ns: int) -> TimeMsg:
    """Integer nanoseconds (>= 0) -> ``builtin_interfaces/Time``."""
    if ns < 0:
        raise ValueError(f"stamps must be >= 0, got {ns} ns")
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return TimeMsg(sec=sec, nanosec=nanosec)


def stamp_to_ns(stamp: TimeMsg) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def clock_msg(ns: int) -> Clock:
    return Clock(clock=ns_to_stamp(ns))


# ---- orientation --------------------------------------------------------------------------------
def yaw_to_quaternion(yaw: float) -> Quaternion:
    """Rotation about +z by ``yaw`` [rad] as a unit quaternion."""
    z, w = frames.yaw_to_quaternion_zw(yaw)
    return Quaternion(x=0.0, y=0.0, z=z, w=w)


def quaternion_to_yaw(q: Quaternion) -> float:
    """Yaw [rad, (-pi, pi]] of a quaternion (full formula, so tilted inputs give their heading)."""
    return frames.quaternion_to_yaw(q.x, q.y, q.z, q.w)


# ---- received commands ----------------------------------------------------------------------------
def parse_or_warn(node: Any, parse: Callable[[Any], Any], msg: Any, what: str) -> Any:
    """``parse(msg)``, or None after a throttled warning when the message is refused (CommandError)."""
    try:
        return parse(msg)
    except CommandError as err:
        node.get_logger().warning(f"rejected {what}: {err}", throttle_duration_sec=2.0)
        return None


# ---- the stamp protocol on a node (rules: dpm_ros.stamps, msg_docs/stamps.md) -------------------
def stamp_window_spec() -> Any:
    """The ``stamp_window`` parameter of every node that answers stamps."""
    return ParamSpec("stamp_window", 1.0, "stamps more than this ahead of the node's clock are refused; one more than "
                     "this behind the newest is a time jump back (histories restart)", lo=0.0, hi=3600.0,
                     unit="s (sim)", dynamic=False)


def node_clock_ns(node: Any) -> int | None:
    """The node's sim time [ns] when it runs on ``/clock`` and has one, else None (bound by the stamps)."""
    try:
        if not node.get_parameter("use_sim_time").value:
            return None
        clock = node.get_clock()
    except Exception:  # noqa: BLE001 - a node without the parameter has no sim clock
        return None
    if not getattr(clock, "ros_time_is_active", False):
        return None
    ns = clock.now().nanoseconds
    return ns if ns > 0 else None


class StampedInput:
    """One input topic of a node under the stamp protocol: a :class:`StampGate`, the node's clock, the log lines."""

    def __init__(self, node: Any, what: str, window_s: float) -> None:
        self.node, self.what = node, what
        self.gate = StampGate(sec_to_ns(window_s))

    def check(self, ns: int, clock_ns: Any = "node", future_ns: int | None = None) -> Verdict:
        """The gate's verdict on ``ns`` against the node's clock (or ``clock_ns``); refusals and jumps logged."""
        clock = node_clock_ns(self.node) if clock_ns == "node" else clock_ns
        prev = self.gate.newest
        verdict = self.gate.check(ns, clock, future_ns=future_ns)
        log = self.node.get_logger()
        if verdict is Verdict.FUTURE:
            ref, what = (clock, "the clock") if clock is not None else (prev, "the newest stamp")
            bound = self.gate.window_ns if future_ns is None else future_ns
            log.warning(f"refused {self.what} stamped {ns * 1e-9:.3f} s: {(ns - ref) * 1e-9:.3f} s ahead of {what} "
                        f"({ref * 1e-9:.3f} s, bound {bound * 1e-9:g} s); {self.gate.refused} refused so far",
                        throttle_duration_sec=2.0)
        elif verdict is Verdict.JUMP:
            how = "went back" if prev is not None and ns < prev else "jumped ahead"
            log.warning(f"time {how}: {self.what} stamped {ns * 1e-9:.3f} s after {(prev or 0) * 1e-9:.3f} s; "
                        f"histories restarted ({self.gate.jumps} so far)", throttle_duration_sec=2.0)
        return verdict


def take_queued(sub: Any, limit: int = 1000) -> list[Any]:
    """The messages already waiting in ``sub``'s reader, taken now (oldest first, at most ``limit``).

    A node answering only its newest state drains its backlog this way; the executor then finds
    nothing more to deliver for them.
    """
    out: list[Any] = []
    for _ in range(limit):
        with sub.handle:
            taken = sub.handle.take_message(sub.msg_type, sub.raw)
        if taken is None:
            break
        out.append(taken[0])
    return out


# ---- odometry -----------------------------------------------------------------------------------
class OdomState(NamedTuple):
    """The floats of one ``/vehicle/odom`` message."""

    t_ns: int
    x: float
    y: float
    yaw: float
    vx: float
    vy: float
    r: float

    @property
    def t(self) -> float:
        return self.t_ns * 1e-9


def odometry_msg(obs: Any, ns: int, frame_id: str = FRAME_MAP, child_frame_id: str = FRAME_BASE) -> Odometry:
    """Odometry of an observation: pose in ``map``, body twist (vx, vy, r) in ``base_link``."""
    msg = Odometry()
    msg.header.stamp = ns_to_stamp(ns)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.pose.pose.position.x = float(obs.x)
    msg.pose.pose.position.y = float(obs.y)
    msg.pose.pose.position.z = 0.0
    msg.pose.pose.orientation = yaw_to_quaternion(float(obs.yaw))
    msg.twist.twist.linear.x = float(obs.vx)
    msg.twist.twist.linear.y = float(obs.vy)
    msg.twist.twist.angular.z = float(obs.r)
    return msg


def state_from_odometry(msg: Odometry) -> OdomState:
    """The floats the controllers use from an odometry message."""
    p = msg.pose.pose
    tw = msg.twist.twist
    return OdomState(
        t_ns=stamp_to_ns(msg.header.stamp),
        x=float(p.position.x),
        y=float(p.position.y),
        yaw=quaternion_to_yaw(p.orientation),
        vx=float(tw.linear.x),
        vy=float(tw.linear.y),
        r=float(tw.angular.z),
    )


# ---- commands -----------------------------------------------------------------------------------
def _joint_state(ns: int, names: Sequence[str], positions: Sequence[float], frame_id: str = "") -> JointState:
    msg = JointState()
    msg.header.stamp = ns_to_stamp(ns)
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = [float(v) for v in positions]
    return msg


def _joint_positions(msg: JointState, names: Sequence[str]) -> list[float]:
    """Positions of ``names`` looked up by name (order free); raises CommandError with a reason."""
    got = list(msg.name)
    pos = list(msg.position)
    if len(pos) != len(got):
        raise CommandError(f"{len(got)} joint names but {len(pos)} positions")
    out = []
    for n in names:
        if n not in got:
            raise CommandError(f"joint {n!r} missing (got {got})")
        v = float(pos[got.index(n)])
        if not math.isfinite(v):
            raise CommandError(f"joint {n!r} position is {v}")
        out.append(v)
    return out


def steering_cmd_msg(ns: int, steer: float, frame_id: str = FRAME_BASE) -> JointState:
    """``/vehicle/steering_cmd``: road-wheel angle δ [rad, + left]."""
    return _joint_state(ns, [JOINT_STEERING], [steer], frame_id)


def steering_from_msg(msg: JointState) -> float:
    """δ [rad] from a steering command; raises CommandError (missing joint, non-finite)."""
    return _joint_positions(msg, [JOINT_STEERING])[0]


def pedal_cmd_msg(ns: int, throttle: float, brake: float, frame_id: str = FRAME_BASE) -> JointState:
    """``/vehicle/pedal_cmd``: throttle and brake pedal positions in [0, 1].

    Every command topic (steering_cmd, pedal_cmd, v_des) carries the same frame id: the contract's
    ``base_link`` (the car the command is for), so a recorder or RViz sees one frame policy.
    """
    return _joint_state(ns, [JOINT_THROTTLE, JOINT_BRAKE], [throttle, brake], frame_id)


def pedals_from_msg(msg: JointState, tolerance: float = PEDAL_CLIP_TOLERANCE) -> tuple[float, float]:
    """(throttle, brake) in [0, 1] from a pedal command.

    Values up to ``tolerance`` outside [0, 1] are clipped (rounding in a controller); anything
    farther out, NaN or a missing joint raises CommandError with the reason.
    """
    out = []
    for name, v in zip((JOINT_THROTTLE, JOINT_BRAKE), _joint_positions(msg, [JOINT_THROTTLE, JOINT_BRAKE])):
        if not -tolerance <= v <= 1.0 + tolerance:
            raise CommandError(f"{name} {v} outside [0, 1]")
        out.append(min(1.0, max(0.0, v)))
    return out[0], out[1]


def v_des_msg(ns: int, v_des: float, frame_id: str = FRAME_BASE) -> TwistStamped:
    """``/vehicle/v_des``: desired speed [m/s] in twist.linear.x, frame base_link."""
    msg = TwistStamped()
    msg.header.stamp = ns_to_stamp(ns)
    msg.header.frame_id = frame_id
    msg.twist.linear.x = float(v_des)
    return msg


def v_des_from_msg(msg: TwistStamped) -> float:
    """Desired speed [m/s]; raises CommandError when non-finite (negative is kept: the PI clamps it)."""
    v = float(msg.twist.linear.x)
    if not math.isfinite(v):
        raise CommandError(f"v_des is {v}")
    return v


# ---- simulator outputs --------------------------------------------------------------------------
def actuators_msg(obs: Any, ns: int, frame_id: str = FRAME_BASE) -> JointState:
    """``/vehicle/actuators``: APPLIED steering [rad], throttle, brake [0, 1] and gear (number)."""
    return _joint_state(
        ns,
        [JOINT_STEERING, JOINT_THROTTLE, JOINT_BRAKE, JOINT_GEAR],
        [obs.steer, obs.throttle, obs.brake, float(obs.gear)],
        frame_id,
    )


class Actuators(NamedTuple):
    t_ns: int
    steer: float
    throttle: float
    brake: float
    gear: int


def actuators_from_msg(msg: JointState) -> Actuators:
    s, th, b, g = _joint_positions(msg, [JOINT_STEERING, JOINT_THROTTLE, JOINT_BRAKE, JOINT_GEAR])
    return Actuators(stamp_to_ns(msg.header.stamp), s, th, b, int(round(g)))


def _wrench(ns: int, frame: str, fx: float, fy: float, fz: float) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.stamp = ns_to_stamp(ns)
    msg.header.frame_id = frame
    msg.wrench.force.x = float(fx)
    msg.wrench.force.y = float(fy)
    msg.wrench.force.z = float(fz)
    return msg


def _fmt(v: Any) -> str:
    return repr(float(v))


def status_values(obs: Any, track_name: str) -> list[tuple[str, str]]:
    """Key/value pairs of ``/ground_truth/vehicle_status`` (numbers as ``repr(float)``)."""
    vals: list[tuple[str, str]] = [
        ("gear", _fmt(obs.gear)),
        ("shifting", _fmt(bool(obs.shifting))),
        ("engine_rpm", _fmt(obs.engine_rpm)),
    ]
    for key, arr in (("mu", obs.mu), ("slip_ratio", obs.slip_ratio), ("slip_angle", obs.slip_angle),
                     ("fx", obs.fx), ("fy", obs.fy), ("fz", obs.fz)):
        for wheel, v in zip(("fl", "fr", "rl", "rr"), arr):
            vals.append((f"{key}_{wheel}", _fmt(v)))
    vals += [("track", str(track_name)), ("ax", _fmt(obs.ax)), ("ay", _fmt(obs.ay))]
    return vals


def ground_truth_msgs(obs: Any, ns: int, track_name: str) -> dict[str, Any]:
    """Topic -> message for every ground-truth topic (evaluation only; controllers never subscribe)."""
    slip = Vector3Stamped()
    slip.header.stamp = ns_to_stamp(ns)
    slip.header.frame_id = FRAME_BASE
    slip.vector.x = float(obs.alpha_front)
    slip.vector.y = float(obs.alpha_rear)
    slip.vector.z = float(obs.beta)

    wheels = JointState()
    wheels.header.stamp = ns_to_stamp(ns)
    wheels.header.frame_id = FRAME_BASE
    wheels.name = list(WHEEL_JOINTS)
    wheels.velocity = [float(v) for v in obs.wheel_speed]
    wheels.effort = [float(v) for v in obs.wheel_torque]

    status = DiagnosticStatus(
        level=DiagnosticStatus.OK,
        name=STATUS_NAME,
        message="ground truth",
        hardware_id=STATUS_HARDWARE_ID,
        values=[KeyValue(key=k, value=v) for k, v in status_values(obs, track_name)],
    )
    arr = DiagnosticArray(status=[status])
    arr.header.stamp = ns_to_stamp(ns)
    return {
        TOPIC_GT_FRONT_WRENCH: _wrench(ns, FRAME_FRONT_AXLE, obs.fx_front, obs.fy_front, obs.fz_front),
        TOPIC_GT_REAR_WRENCH: _wrench(ns, FRAME_REAR_AXLE, obs.fx_rear, obs.fy_rear, obs.fz_rear),
        TOPIC_GT_SLIP: slip,
        TOPIC_GT_WHEELS: wheels,
        TOPIC_GT_STATUS: arr,
    }


GROUND_TRUTH_TYPES: dict[str, type] = {
    TOPIC_GT_FRONT_WRENCH: WrenchStamped,
    TOPIC_GT_REAR_WRENCH: WrenchStamped,
    TOPIC_GT_SLIP: Vector3Stamped,
    TOPIC_GT_WHEELS: JointState,
    TOPIC_GT_STATUS: DiagnosticArray,
}


def status_dict(msg: DiagnosticArray) -> dict[str, str]:
    """Key -> value of the ground-truth DiagnosticStatus in a vehicle_status message."""
    for st in msg.status:
        if st.name == STATUS_NAME:
            return {kv.key: kv.value for kv in st.values}
    return {}


# ---- parameters ---------------------------------------------------------------------------------
FLOAT, INT, BOOL, STR, FLOAT_ARRAY, STR_ARRAY = "float", "int", "bool", "str", "float[]", "str[]"
_KINDS = (FLOAT, INT, BOOL, STR, FLOAT_ARRAY, STR_ARRAY)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter: type, default, range and whether it may change at run time.

    ``lo``/``hi`` bound numbers (and each element of a float array); ``lo_open``/``hi_open`` make a
    bound exclusive.  ``allow_nan`` admits NaN as a "not set" value.  ``choices`` restricts strings
    (and each element of a string array).  ``dynamic=False`` declares the parameter read-only, so a
    change after start-up is refused with rclpy's reason.  Float parameters accept integers
    (``rate_hz:=10``, ``ros2 param set ... kp 1``) and store them as doubles (ROS has no implicit
    int -> double conversion; without it ``ros2 param get`` would show an integer).
    """

    name: str
    default: Any
    description: str
    kind: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    allow_nan: bool = False
    choices: tuple[str, ...] | None = None
    allow_empty: bool = True
    dynamic: bool = True
    unit: str = ""

    def __post_init__(self) -> None:
        if not self.kind:
            object.__setattr__(self, "kind", _infer_kind(self.default))
        if self.kind not in _KINDS:
            raise ValueError(f"parameter {self.name}: unknown kind {self.kind!r}")
        _, reason = self.check(self.default)
        if reason:
            raise ValueError(f"parameter {self.name}: default {self.default!r} invalid: {reason}")

    # -- validation ----------------------------------------------------------------------------
    def _check_number(self, v: float) -> str | None:
        if math.isnan(v):
            return None if self.allow_nan else "must be a number, got NaN"
        if math.isinf(v):
            return f"must be finite, got {v}"
        if self.lo is not None and (v < self.lo or (self.lo_open and v == self.lo)):
            return f"must be {'>' if self.lo_open else '>='} {self.lo}, got {v}"
        if self.hi is not None and (v > self.hi or (self.hi_open and v == self.hi)):
            return f"must be {'<' if self.hi_open else '<='} {self.hi}, got {v}"
        return None

    def check(self, value: Any) -> tuple[Any, str | None]:
        """(normalized value, None) or (None, reason)."""
        k = self.kind
        if k in (FLOAT, INT):
            if not _is_number(value):
                return None, f"expected a {'number' if k == FLOAT else 'integer'}, got {value!r}"
            if k == INT and isinstance(value, float):
                if not value.is_integer():
                    return None, f"expected an integer, got {value!r}"
            v = float(value) if k == FLOAT else int(value)
            reason = self._check_number(float(v))
            return (None, reason) if reason else (v, None)
        if k == BOOL:
            if not isinstance(value, bool):
                return None, f"expected true or false, got {value!r}"
            return value, None
        if k == STR:
            if not isinstance(value, str):
                return None, f"expected a string, got {value!r}"
            if self.choices is not None and value not in self.choices:
                return None, f"must be one of {', '.join(self.choices)}; got {value!r}"
            return value, None
        # arrays
        items = [] if value is None or isinstance(value, (bytes, bytearray)) and not value else value
        if isinstance(items, (str, bytes, bytearray)) or not isinstance(items, Iterable):
            return None, f"expected a list, got {value!r}"
        items = list(items)
        if not items and not self.allow_empty:
            return None, "must not be empty"
        out: list[Any] = []
        for i, item in enumerate(items):
            if k == FLOAT_ARRAY:
                if not _is_number(item):
                    return None, f"element {i}: expected a number, got {item!r}"
                reason = self._check_number(float(item))
                if reason:
                    return None, f"element {i} {reason}"
                out.append(float(item))
            else:
                if not isinstance(item, str):
                    return None, f"element {i}: expected a string, got {item!r}"
                if self.choices is not None and item not in self.choices:
                    return None, f"element {i} must be one of {', '.join(self.choices)}; got {item!r}"
                out.append(item)
        return out, None

    # -- declaration ---------------------------------------------------------------------------
    def range_text(self) -> str:
        parts = []
        if self.lo is not None or self.hi is not None:
            lo = "-inf" if self.lo is None else repr(self.lo)
            hi = "inf" if self.hi is None else repr(self.hi)
            parts.append(f"{'(' if self.lo_open else '['}{lo}, {hi}{')' if self.hi_open else ']'}")
        if self.allow_nan:
            parts.append("or NaN")
        if self.choices is not None:
            parts.append("one of: " + ", ".join(self.choices))
        if not self.dynamic:
            parts.append("read-only after start")
        return "; ".join(parts)

    def descriptor(self) -> ParameterDescriptor:
        text = self.description + (f" [{self.unit}]" if self.unit else "")
        d = ParameterDescriptor(
            name=self.name,
            description=text,
            additional_constraints=self.range_text(),
            read_only=not self.dynamic,
            dynamic_typing=self.kind in (FLOAT, INT, FLOAT_ARRAY, STR_ARRAY),
        )
        if self.kind == FLOAT and not self.allow_nan and self.lo is not None and self.hi is not None:
            d.floating_point_range = [FloatingPointRange(from_value=float(self.lo), to_value=float(self.hi), step=0.0)]
        if self.kind == INT and self.lo is not None and self.hi is not None:
            d.integer_range = [IntegerRange(from_value=int(self.lo), to_value=int(self.hi), step=1)]
        return d


def _infer_kind(default: Any) -> str:
    if isinstance(default, bool):
        return BOOL
    if isinstance(default, int):
        return INT
    if isinstance(default, float):
        return FLOAT
    if isinstance(default, str):
        return STR
    if isinstance(default, (list, tuple)):
        if default and all(isinstance(v, str) for v in default):
            return STR_ARRAY
        return FLOAT_ARRAY
    raise ValueError(f"cannot infer a parameter kind from {default!r}")


def _overrides(node: Any) -> dict[str, Any]:
    """Name -> rclpy Parameter of the values given at start (-p, params files, constructor overrides).

    rclpy keeps them in ``Node._parameter_overrides`` and has no public getter.
    """
    return dict(getattr(node, "_parameter_overrides", None) or {})


def _as_double(spec: ParamSpec, param: Any) -> Any:
    """``param`` in the declared type: integers of a float (array) as DOUBLE (DOUBLE_ARRAY), a whole
    double of an integer parameter (``samples:=1024.0``) as INTEGER; anything else is returned as is
    (and judged by :meth:`ParamSpec.check`)."""
    from rclpy.parameter import Parameter

    if spec.kind == FLOAT and param.type_ == Parameter.Type.INTEGER:
        return Parameter(param.name, Parameter.Type.DOUBLE, float(param.value))
    if spec.kind == FLOAT_ARRAY and param.type_ == Parameter.Type.INTEGER_ARRAY:
        return Parameter(param.name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in param.value])
    if (spec.kind == INT and param.type_ == Parameter.Type.DOUBLE and math.isfinite(param.value)
            and float(param.value).is_integer()):
        return Parameter(param.name, Parameter.Type.INTEGER, int(param.value))
    return param


#: The command line the running node was started with (set by :func:`run_node`; None: ``sys.argv``).
_ARGV: list[str] | None = None


def _ros_argv() -> list[str]:
    return list(sys.argv if _ARGV is None else _ARGV)


@dataclass
class NodeParams:
    """Declares ``specs`` on ``node`` with descriptors and guards every change with a reason.

    The validation callback is registered before the parameters are declared, so values from
    ``--params-file`` and ``-p`` are validated exactly like run-time changes: a bad value makes the
    declaration raise (the node refuses to start) and a bad ``set_parameters`` is refused with the
    reason.  ``check_all(values) -> reason | None`` validates combinations (e.g. PI gains);
    ``on_change(names)`` runs after a successful change.
    """

    node: Any
    specs: Sequence[ParamSpec]
    check_all: Callable[[dict[str, Any]], str | None] | None = None
    on_change: Callable[[set[str]], None] | None = None
    extra_check: Callable[[str, Any], str | None] | None = None
    _by_name: dict[str, ParamSpec] = field(default_factory=dict, init=False)
    _declared: bool = field(default=False, init=False)

    def __post_init__(self) -> None:
        self._by_name = {s.name: s for s in self.specs}
        self.node.add_pre_set_parameters_callback(self._as_declared_type)
        self.node.add_on_set_parameters_callback(self._on_set)
        overrides = _overrides(self.node)
        for spec in self.specs:
            # empty arrays declare as BYTE_ARRAY; dynamic typing lets a later value be a double array
            override = overrides.get(spec.name)
            if override is not None and _as_double(spec, override) is not override:
                # `-p kp:=1` arrives as an integer: declare it as the double it means
                self.node.declare_parameter(spec.name, _as_double(spec, override).value, spec.descriptor(),
                                            ignore_override=True)
            else:
                self.node.declare_parameter(spec.name, spec.default, spec.descriptor())
        self._declared = True
        self._refuse_unknown(overrides)
        if self.check_all is not None:
            reason = self.check_all(self.values())
            if reason:
                raise ParameterError(reason)
        if self.on_change is not None:
            self.node.add_post_set_parameters_callback(self._post_set)

    def get(self, name: str) -> Any:
        spec = self._by_name[name]
        value, reason = spec.check(self.node.get_parameter(name).value)
        if reason:  # cannot happen: every accepted value passed the same check
            raise ParameterError(f"{name}: {reason}")
        return value

    def __getitem__(self, name: str) -> Any:
        return self.get(name)

    def values(self) -> dict[str, Any]:
        return {name: self.get(name) for name in self._by_name}

    def _refuse_unknown(self, overrides: dict[str, Any]) -> None:
        """Unknown names set for this node are refused with the known ones; shared-section ones warned about.

        ``-p`` and the params-file section naming the node are meant for it: an undeclared name
        there is a typo and the node does not start.  A wildcard section (``/**:``) is shared by
        every node started with the file, so a name this node lacks is only reported (one line).
        """
        unknown = sorted(n for n in overrides if not self.node.has_parameter(n))
        if not unknown:
            return
        from dpm_ros.param_sources import shared_only

        shared = shared_only(unknown, _ros_argv(), self.node.get_fully_qualified_name())
        refused = [n for n in unknown if n not in shared]
        if refused:
            known = sorted(self.node.get_parameters_by_prefix("").keys())
            raise ParameterError(f"unknown parameter{'s' if len(refused) > 1 else ''} {', '.join(refused)}; "
                                 f"{self.node.get_name()} knows: {', '.join(known)}")
        self.node.get_logger().warning(f"ignoring {', '.join(sorted(shared))} from a shared (wildcard) "
                                       "params-file section: not parameters of this node")

    def _as_declared_type(self, params: list[Any]) -> list[Any]:
        """Run-time sets (``ros2 param set kp 1``): an integer for a float parameter becomes a double."""
        return [_as_double(self._by_name[p.name], p) if p.name in self._by_name else p for p in params]

    def _on_set(self, params: list[Any]) -> SetParametersResult:
        candidate: dict[str, Any] = {}
        for p in params:
            if self.extra_check is not None:
                reason = self.extra_check(p.name, p.value)
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
            spec = self._by_name.get(p.name)
            if spec is None:
                continue
            value, reason = spec.check(p.value)
            if reason:
                return SetParametersResult(successful=False, reason=f"{p.name}: {reason}")
            candidate[p.name] = value
        if self._declared and self.check_all is not None and candidate:
            reason = self.check_all({**self.values(), **candidate})
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _post_set(self, params: list[Any]) -> None:
        names = {p.name for p in params if p.name in self._by_name}
        if names and self.on_change is not None:
            self.on_change(names)


# ---- process entry point ------------------------------------------------------------------------
def wants_help(argv: Sequence[str]) -> bool:
    """True when ``-h``/``--help`` appears before ``--ros-args`` (ROS arguments never use them)."""
    for a in argv[1:]:
        if a == "--ros-args":
            return False
        if a in ("-h", "--help"):
            return True
    return False


SPIN_POLL_S = 0.2  # [s wall] longest time a node waits before it notices a stop request
HARD_STOP_S = 8.0  # [s wall] a node still running this long after SIGINT/SIGTERM leaves (NodeGraph waits 10)


class _StopRequest:
    """Python-level SIGINT/SIGTERM handler: records the signal, the spin loop then ends cleanly.

    rclpy's own handlers shut the context down from a separate thread, which races with the executor
    (seen here: a wait that never wakes, and a ``take_message`` failing mid-shutdown with a
    traceback).  Handling the signal on the main thread and shutting down in order avoids both.

    ``hard_stop_s``: a watchdog for a stop that hangs.  The signal also wakes a helper thread
    (``signal.set_wakeup_fd``; it works while the main thread is blocked in C++, where the Python
    handler cannot run); if the process still runs that long after the signal, it leaves with
    ``os._exit(0)`` and a line on stderr.  Seen in CI once: a PI node that had stopped driving never
    returned from its stop after SIGINT and was killed (-9), failing the run.  None: no watchdog
    (the bag recorder, whose stop finalizes a bag and must not be cut short).
    """

    def __init__(self, hard_stop_s: float | None = None) -> None:
        self.signum: int | None = None
        self.hard_stop_s = hard_stop_s
        self._previous: dict[int, Any] = {}
        self._wakeup: tuple[int, int] | None = None

    def __call__(self, signum: int, frame: Any) -> None:
        self.signum = signum

    def install(self) -> None:
        import signal

        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._previous[sig] = signal.signal(sig, self)
            except ValueError:  # not the main thread: leave signals to rclpy
                return
        if self.hard_stop_s is not None:
            self._arm_watchdog()

    def _arm_watchdog(self) -> None:
        import signal
        import threading

        r, w = os.pipe()
        os.set_blocking(w, False)
        try:
            signal.set_wakeup_fd(w, warn_on_full_buffer=False)
        except ValueError:
            os.close(r)
            os.close(w)
            return
        self._wakeup = (r, w)
        threading.Thread(target=self._watch, args=(r,), daemon=True, name="stop_watchdog").start()

    def _watch(self, fd: int) -> None:
        try:
            os.read(fd, 1)                  # blocks until a handled signal arrives, or restore() writes
        except OSError:
            return
        if self._wakeup is not None:
            time.sleep(self.hard_stop_s)
        if self._wakeup is None:            # restored: run_node got through its stop in time
            os.close(fd)
            return
        sys.stderr.write(f"dpm_ros: the node did not stop within {self.hard_stop_s:g} s of the signal; "
                         "leaving without cleanup\n")
        sys.stderr.flush()
        os._exit(0)

    def restore(self) -> None:
        import signal

        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()
        if self._wakeup is not None:        # disarm: a later signal (in-process callers) must not exit
            _, w = self._wakeup
            self._wakeup = None
            try:
                signal.set_wakeup_fd(-1)
            except ValueError:
                pass
            try:
                os.write(w, b"\0")          # wakes a watchdog still waiting for a signal
            except OSError:
                pass
            os.close(w)

    @property
    def installed(self) -> bool:
        return bool(self._previous)


def make_executor(context: Any = None) -> Any:
    """rclpy's EventsExecutor where available (several times less overhead per callback, which is
    what bounds a lockstep graph's speed), else the SingleThreadedExecutor.

    ``DPM_ROS_EXECUTOR=single`` forces the classic executor.
    """
    from rclpy.executors import SingleThreadedExecutor

    if os.environ.get("DPM_ROS_EXECUTOR", "events") != "single":
        try:
            from rclpy.experimental import EventsExecutor

            return EventsExecutor(context=context)
        except ImportError:
            pass
    return SingleThreadedExecutor(context=context)


#: Parameters rclpy declares on every node itself.
RCLPY_PARAMETERS = ("use_sim_time", "start_type_description_service")


def _early_unknown(node_cls: Any, argv: Sequence[str], name: str) -> str | None:
    """Unknown names set for the node, found before ``prepare`` (the simulator compiles for a minute
    on a fresh install) from the node module's ``SPECS``; :meth:`NodeParams._refuse_unknown` stays
    the authority once the node exists."""
    from dpm_ros.param_sources import names_set_for, node_fqn

    specs = getattr(sys.modules.get(getattr(node_cls, "__module__", ""), None), "SPECS", None)
    if not specs:
        return None
    known = {s.name for s in specs} | set(RCLPY_PARAMETERS)
    unknown = sorted(names_set_for(argv, node_fqn(argv, name)) - known)
    if not unknown:
        return None
    return (f"unknown parameter{'s' if len(unknown) > 1 else ''} {', '.join(unknown)}; "
            f"{name} knows: {', '.join(sorted(known))}")


def _rcl_error_text(err: BaseException) -> str:
    """rcl's message without its C source locations (``..., at /project/src/parser.c:271``)."""
    import re

    text = " ".join(str(err).split())
    return re.sub(r",? at [^,]*\.c:\d+", "", text).strip()


def _param_error_text(err: BaseException) -> str:
    """The reason of a refused start value, without rclpy's 'Invalid parameter value (...)' wrapper."""
    import re

    text = " ".join(str(err).split())
    m = re.fullmatch(r"Invalid parameter value \((.*)\) for parameter\. Reason: (.*): (\S+)", text)
    if m:
        value, reason, name = m.groups()
        return reason if reason.startswith(f"{name}:") else f"{name}: {reason}"
    m = re.fullmatch(r"Trying to set parameter '(.*)' to '(.*)' of type '(\w+)', expecting type '(?:Type\.)?(\w+)': .*",
                     text)
    if m:
        name, value, got, want = m.groups()
        return f"{name}: expected a {want.lower()} value, got {value!r} ({got.lower()})"
    return text


def _start_error_text(err: BaseException) -> str:
    """One line for an unexpected start failure: its type and first line (``DPM_ROS_TRACEBACK=1`` prints all)."""
    if os.environ.get("DPM_ROS_TRACEBACK"):
        import traceback

        traceback.print_exception(err)
    lines = str(err).strip().splitlines()
    return f"{type(err).__name__}: {lines[0] if lines else '(no message)'}"


def run_node(node_cls: Callable[[], Any], args: Sequence[str] | None = None, *, usage: str = "",
             prepare: Callable[[], None] | None = None, hard_stop_s: float | None = HARD_STOP_S,
             skip_finalization: Callable[[], bool] | None = None) -> int:
    """init -> construct -> spin -> destroy -> shutdown; returns the process exit status.

    ``skip_finalization``: asked once the node is destroyed and rclpy shut down; True leaves the
    process at once with that status (``os._exit``), without interpreter finalization — for a node
    whose background threads cannot survive teardown (the controller's torch.compile worker).

    ``prepare`` runs before the node joins the graph (e.g. compiling numba kernels, which can take
    seconds on a fresh install), so a node that is visible is also responsive to SIGINT.

    SIGINT/SIGTERM end the spin loop (within ``SPIN_POLL_S``), then the node is destroyed and
    rclpy shut down: exit status 0, no traceback; a stop that hangs ends ``hard_stop_s`` after the
    signal (see :class:`_StopRequest`).  A node that sets ``self.finished`` (an rclpy
    Future) stops when it completes and exits with ``self.exit_code`` (default 0).  Every start
    failure — bad ROS arguments or params file, an unknown parameter name, a refused value, a
    configuration or model file the node cannot use, an exception in ``prepare`` or the constructor
    — is one ERROR line with the reason and exit status 2, never a traceback (msg_docs/README.md).
    """
    global _ARGV
    try:
        rc = _run_node(node_cls, args, usage, prepare, hard_stop_s)
    finally:
        _ARGV = None                       # an in-process caller's next node reads its own argv
    if skip_finalization is not None and skip_finalization():
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(rc)
    return rc


def _run_node(node_cls: Callable[[], Any], args: Sequence[str] | None, usage: str,
              prepare: Callable[[], None] | None, hard_stop_s: float | None) -> int:
    import rclpy
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    from rclpy.executors import ExternalShutdownException
    from rclpy.impl.implementation_singleton import rclpy_implementation
    from rclpy.logging import get_logger
    from rclpy.signals import SignalHandlerOptions

    from dpm_ros.param_sources import ros_args_error

    global _ARGV
    RCLError = rclpy_implementation.RCLError
    argv = list(sys.argv if args is None else args)
    if wants_help(argv):
        print(usage.strip() or f"usage: {argv[0] if argv else 'node'} [--ros-args ...]")
        return 0
    name = getattr(node_cls, "NODE_NAME", getattr(node_cls, "__name__", "node"))
    reason = ros_args_error(argv) or _early_unknown(node_cls, argv, name)
    if reason:                             # a missing params file, a bad -p rule, a typo: one line, at once
        get_logger(name).error(f"cannot start: {reason}")
        return 2
    _ARGV = argv
    stop = _StopRequest(hard_stop_s)
    stop.install()
    rc = 0
    node = None
    if prepare is not None:
        try:
            prepare()
        except Exception as err:  # noqa: BLE001 - a start failure is one line, not a traceback
            stop.restore()
            get_logger(name).error(f"cannot start: {_start_error_text(err)}")
            return 2
        if stop.signum is not None:
            stop.restore()
            return 0
    try:
        try:
            rclpy.init(args=argv, signal_handler_options=(SignalHandlerOptions.NO if stop.installed
                                                          else SignalHandlerOptions.ALL))
        except RCLError as err:              # bad --ros-args (remap syntax, a -p value rcl cannot parse)
            get_logger(name).error(f"cannot start: {_rcl_error_text(err)}")
            return 2
        try:
            node = node_cls()
        except (ParameterError, NodeConfigError, InvalidParameterValueException,
                InvalidParameterTypeException) as err:
            if stop.signum is None:
                get_logger(name).error(f"cannot start: {_param_error_text(err)}")
                rc = 2
            return rc
        except Exception as err:  # noqa: BLE001 - e.g. an unreadable model file: one line, exit 2
            if stop.signum is None:
                get_logger(name).error(f"cannot start: {_start_error_text(err)}")
                rc = 2
            return rc
        executor = make_executor()
        executor.add_node(node)
        finished = getattr(node, "finished", None)
        while stop.signum is None and rclpy.ok() and not (finished is not None and finished.done()):
            executor.spin_once(timeout_sec=SPIN_POLL_S)
        if stop.signum is None and finished is not None and finished.done():
            rc = int(getattr(node, "exit_code", 0))
    except (KeyboardInterrupt, ExternalShutdownException):
        rc = 0
    finally:
        if node is not None:
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001 - best effort during shutdown
                pass
        rclpy.try_shutdown()
        stop.restore()
    return rc
