"""GraphMonitor: an rclpy node that records the dpm_ros topics into lists (tests, demo summaries).

It runs in its own rclpy context and executor, so it can live inside a pytest process next to
other contexts; use it as a context manager::

    with GraphMonitor(topics=("odom", "actuators")) as mon:
        assert mon.wait_for_publishers(["odom"], timeout=10)
        mon.spin_until(lambda: len(mon.odom) >= 50, timeout=20)

Records are NamedTuples with the stamp ``t_ns`` (sim time) and ``wall`` (``time.monotonic()`` at
reception).  Lockstep resends show up as repeated stamps; :func:`unique_by_stamp` drops them.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Sequence
from typing import Any, NamedTuple, TypeVar

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from dpm_ros.nodes.lifecycle import make_executor
from dpm_ros.nodes.messages import (
    JOINT_BRAKE,
    JOINT_STEERING,
    JOINT_THROTTLE,
    actuators_from_msg,
    stamp_to_ns,
    state_from_odometry,
    status_dict,
)
from dpm_ros.nodes.topics import (
    CLOCK_QOS,
    STATE_QOS,
    TOPIC_ACTUATORS,
    TOPIC_CLOCK,
    TOPIC_EST_STIFFNESS,
    TOPIC_GT_FRONT_WRENCH,
    TOPIC_GT_REAR_WRENCH,
    TOPIC_GT_SLIP,
    TOPIC_GT_STATUS,
    TOPIC_GT_WHEELS,
    TOPIC_ODOM,
    TOPIC_PEDALS,
    TOPIC_STEERING,
    TOPIC_V_DES,
    qos_profile,
)
from dpm_ros.planar import planar_tuple

#: one odometry message as the monitor records it: stamp, planar state, the raw quaternion's z/w, wall time
OdomRecord = planar_tuple("OdomRecord", __name__, before=[("t_ns", int)], after=[("qz", float), ("qw", float), ("wall", float)])


class PedalRecord(NamedTuple):
    t_ns: int
    throttle: float
    brake: float
    wall: float


class SteeringRecord(NamedTuple):
    t_ns: int
    steer: float
    wall: float


class VdesRecord(NamedTuple):
    t_ns: int
    v_des: float
    wall: float


class ActuatorRecord(NamedTuple):
    t_ns: int
    steer: float
    throttle: float
    brake: float
    gear: int
    wall: float


class WrenchRecord(NamedTuple):
    t_ns: int
    fx: float
    fy: float
    fz: float
    wall: float


class SlipRecord(NamedTuple):
    t_ns: int
    alpha_front: float
    alpha_rear: float
    beta: float
    wall: float


class WheelsRecord(NamedTuple):
    t_ns: int
    speed: tuple[float, ...]
    torque: tuple[float, ...]
    wall: float


class StatusRecord(NamedTuple):
    t_ns: int
    values: dict[str, str]
    wall: float


class StiffnessRecord(NamedTuple):
    t_ns: int
    c_alpha_rear: float
    delta_c_alpha: float
    wall: float


class ClockRecord(NamedTuple):
    t_ns: int
    wall: float


#: Topic keys accepted by ``GraphMonitor(topics=...)``.
TOPICS: dict[str, tuple[str, type]] = {
    "odom": (TOPIC_ODOM, Odometry),
    "pedal_cmd": (TOPIC_PEDALS, JointState),
    "steering_cmd": (TOPIC_STEERING, JointState),
    "v_des": (TOPIC_V_DES, TwistStamped),
    "actuators": (TOPIC_ACTUATORS, JointState),
    "clock": (TOPIC_CLOCK, Clock),
    "front_axle_wrench": (TOPIC_GT_FRONT_WRENCH, WrenchStamped),
    "rear_axle_wrench": (TOPIC_GT_REAR_WRENCH, WrenchStamped),
    "slip_angles": (TOPIC_GT_SLIP, Vector3Stamped),
    "wheels": (TOPIC_GT_WHEELS, JointState),
    "vehicle_status": (TOPIC_GT_STATUS, DiagnosticArray),
    "cornering_stiffness": (TOPIC_EST_STIFFNESS, Vector3Stamped),
    "controller_status": ("controller/status", DiagnosticArray),     # latched: transient-local reader
}
GROUND_TRUTH = ("front_axle_wrench", "rear_axle_wrench", "slip_angles", "wheels", "vehicle_status")
DEFAULT_TOPICS = ("odom", "pedal_cmd", "steering_cmd", "v_des", "actuators", *GROUND_TRUTH)

R = TypeVar("R", bound=tuple)


def unique_by_stamp(records: Iterable[R]) -> list[R]:
    """First record of each stamp, in arrival order (drops lockstep resends)."""
    seen: set[int] = set()
    out = []
    for rec in records:
        if rec.t_ns not in seen:
            seen.add(rec.t_ns)
            out.append(rec)
    return out


def _joint(msg: JointState, name: str) -> float:
    return float(msg.position[list(msg.name).index(name)])


class GraphMonitor(Node):
    """Records ``topics`` (keys of :data:`TOPICS`) into ``self.records[key]`` (also attributes)."""

    def __init__(self, topics: Sequence[str] = DEFAULT_TOPICS, *, name: str = "dpm_ros_monitor",
                 namespace: str = "", qos: Any = None, args: list[str] | None = None,
                 interface: Any = None) -> None:
        """``interface`` (a :class:`dpm_ros.interface.Interface`): topic names and QoS from the user's contract."""
        unknown = [t for t in topics if t not in TOPICS]
        if unknown:
            raise ValueError(f"unknown monitor topics {unknown}; known: {', '.join(TOPICS)}")
        self._context = Context()
        rclpy.init(args=args or [], context=self._context,
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        super().__init__(name, namespace=namespace, context=self._context)
        self._executor = make_executor(context=self._context)
        self._executor.add_node(self)
        self.records: dict[str, list[Any]] = {key: [] for key in TOPICS}
        self.subscriptions_by_key: dict[str, Any] = {}
        for key in topics:
            topic, msg_type = TOPICS[key]
            q = CLOCK_QOS if key == "clock" else (qos or STATE_QOS)
            if key == "controller_status":
                from dpm_ros.interface import DEFAULT_TOPICS

                q = qos_profile(DEFAULT_TOPICS[key])
            if interface is not None and key in interface.topics:
                topic = interface.name(key)
                q = qos or qos_profile(interface.topics[key])
            self.subscriptions_by_key[key] = self.create_subscription(
                msg_type, topic, self._recorder(key), q)
        self._closed = False
        #: called on every spin of spin_for/spin_until (e.g. :meth:`DeathWatch.check`: a dead node
        #: raises at once instead of the wait running out its timeout)
        self.guard: Callable[[], None] | None = None

    # ---- recording ----------------------------------------------------------------------------
    def _recorder(self, key: str) -> Callable[[Any], None]:
        out = self.records[key]
        convert = getattr(self, f"_rec_{key}")

        def cb(msg: Any) -> None:
            out.append(convert(msg, time.monotonic()))

        return cb

    @staticmethod
    def _rec_odom(msg: Odometry, wall: float) -> OdomRecord:
        s = state_from_odometry(msg)
        q = msg.pose.pose.orientation
        return OdomRecord(*s, float(q.z), float(q.w), wall)

    @staticmethod
    def _rec_pedal_cmd(msg: JointState, wall: float) -> PedalRecord:
        return PedalRecord(stamp_to_ns(msg.header.stamp), _joint(msg, JOINT_THROTTLE),
                           _joint(msg, JOINT_BRAKE), wall)

    @staticmethod
    def _rec_steering_cmd(msg: JointState, wall: float) -> SteeringRecord:
        return SteeringRecord(stamp_to_ns(msg.header.stamp), _joint(msg, JOINT_STEERING), wall)

    @staticmethod
    def _rec_v_des(msg: TwistStamped, wall: float) -> VdesRecord:
        return VdesRecord(stamp_to_ns(msg.header.stamp), float(msg.twist.linear.x), wall)

    @staticmethod
    def _rec_actuators(msg: JointState, wall: float) -> ActuatorRecord:
        a = actuators_from_msg(msg)
        return ActuatorRecord(a.t_ns, a.steer, a.throttle, a.brake, a.gear, wall)

    @staticmethod
    def _rec_clock(msg: Clock, wall: float) -> ClockRecord:
        return ClockRecord(stamp_to_ns(msg.clock), wall)

    @staticmethod
    def _wrench(msg: WrenchStamped, wall: float) -> WrenchRecord:
        f = msg.wrench.force
        return WrenchRecord(stamp_to_ns(msg.header.stamp), float(f.x), float(f.y), float(f.z), wall)

    _rec_front_axle_wrench = _wrench
    _rec_rear_axle_wrench = _wrench

    @staticmethod
    def _rec_cornering_stiffness(msg: Vector3Stamped, wall: float) -> StiffnessRecord:
        return StiffnessRecord(stamp_to_ns(msg.header.stamp), msg.vector.x, msg.vector.y, wall)

    @staticmethod
    def _rec_slip_angles(msg: Vector3Stamped, wall: float) -> SlipRecord:
        v = msg.vector
        return SlipRecord(stamp_to_ns(msg.header.stamp), float(v.x), float(v.y), float(v.z), wall)

    @staticmethod
    def _rec_wheels(msg: JointState, wall: float) -> WheelsRecord:
        return WheelsRecord(stamp_to_ns(msg.header.stamp), tuple(msg.velocity), tuple(msg.effort), wall)

    @staticmethod
    def _rec_vehicle_status(msg: DiagnosticArray, wall: float) -> StatusRecord:
        return StatusRecord(stamp_to_ns(msg.header.stamp), status_dict(msg), wall)

    @staticmethod
    def _rec_controller_status(msg: DiagnosticArray, wall: float) -> StatusRecord:
        """Values of every status by ``name/key`` (e.g. ``smppi_controller/ready/pid``)."""
        values = {f"{st.name}/{kv.key}": kv.value for st in msg.status for kv in st.values}
        return StatusRecord(stamp_to_ns(msg.header.stamp), values, wall)

    def __getattr__(self, key: str) -> Any:
        records = self.__dict__.get("records")
        if records is not None and key in records:
            return records[key]
        raise AttributeError(key)

    def clear(self) -> None:
        for lst in self.records.values():
            lst.clear()

    # ---- spinning and waiting -----------------------------------------------------------------
    def spin_once(self, timeout: float = 0.05) -> None:
        self._executor.spin_once(timeout_sec=timeout)
        if self.guard is not None:
            self.guard()

    def spin_for(self, seconds: float) -> None:
        """Process callbacks for ``seconds`` of wall time (for draining, not for synchronising)."""
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            self.spin_once(min(0.05, left))

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Spin until ``predicate()`` is true (True) or ``timeout`` wall seconds pass (False)."""
        end = time.monotonic() + timeout
        while not predicate():
            left = end - time.monotonic()
            if left <= 0:
                return False
            self.spin_once(min(0.05, left))
        return True

    def wait_for_publishers(self, keys: Iterable[str] | None = None, count: int = 1, timeout: float = 10.0) -> bool:
        """Wait until each recorded topic in ``keys`` (default: all) has ``count`` matched publishers."""
        subs = [self.subscriptions_by_key[k] for k in (keys or self.subscriptions_by_key)]
        return self.spin_until(lambda: all(s.get_publisher_count() >= count for s in subs), timeout)

    def wait_for_subscribers(self, publisher: Any, count: int = 1, timeout: float = 10.0) -> bool:
        """Wait until ``publisher`` (made with ``self.create_publisher``) has ``count`` matched readers.

        The count includes this monitor's own subscription on the topic, when it records it."""
        return self.spin_until(lambda: publisher.get_subscription_count() >= count, timeout)

    def wait_for_matched(self, publisher: Any, nodes: Iterable[str], timeout: float = 10.0) -> bool:
        """Wait until every node named in ``nodes`` subscribes ``publisher``'s topic and ``publisher`` is
        matched by every reader on it (this monitor's own included): what it publishes next reaches them all.

        A bare count is not enough: the monitor's own reader counts too, so ``count = len(nodes)``
        passes with one of the targets still unmatched (the message then never reaches it)."""
        topic, want = publisher.topic_name, set(nodes)

        def matched() -> bool:
            readers = self.get_subscriptions_info_by_topic(topic)
            return want <= {i.node_name for i in readers} and publisher.get_subscription_count() >= len(readers)

        return self.spin_until(matched, timeout)

    # ---- lifetime -----------------------------------------------------------------------------
    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._executor.remove_node(self)
        self._executor.shutdown()
        self.destroy_node()
        rclpy.try_shutdown(context=self._context)

    def __enter__(self) -> GraphMonitor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
