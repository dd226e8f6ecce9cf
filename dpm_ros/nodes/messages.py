"""Message builders and parsers of the topic contract: plain functions over message objects.

Every function follows ``msg_docs/`` (REP 103 frames, SI units, stamps in integer nanoseconds of sim
time) and can be unit-tested without a running ROS graph.  Parsers of received commands raise
:class:`dpm_ros.nodes.errors.CommandError` with the reason.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Quaternion, TwistStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from dpm_ros import frames
from dpm_ros.nodes.errors import CommandError
from dpm_ros.nodes.topics import (
    FRAME_BASE,
    FRAME_FRONT_AXLE,
    FRAME_MAP,
    FRAME_REAR_AXLE,
    TOPIC_GT_FRONT_WRENCH,
    TOPIC_GT_REAR_WRENCH,
    TOPIC_GT_SLIP,
    TOPIC_GT_STATUS,
    TOPIC_GT_WHEELS,
)
from dpm_ros.planar import planar_tuple

STATUS_NAME = "vehicle_simulator/ground_truth"
STATUS_HARDWARE_ID = "dpm_ros/vehicle_simulator"

JOINT_STEERING = "steering"
JOINT_THROTTLE = "throttle"
JOINT_BRAKE = "brake"
JOINT_GEAR = "gear"
WHEEL_JOINTS = ("wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr")

# Pedal positions within this distance outside [0, 1] are clipped; farther out they are refused.
PEDAL_CLIP_TOLERANCE = 0.01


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


# ---- odometry -----------------------------------------------------------------------------------
class OdomState(planar_tuple("OdomState", __name__, before=[("t_ns", int)])):  # type: ignore[misc]
    """The floats of one ``/vehicle/odom`` message: its stamp and the planar state."""

    __slots__ = ()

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
