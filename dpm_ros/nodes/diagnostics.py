"""Diagnostics shared by the nodes: status levels for the core's fallback reasons, and ``/diagnostics``.

Every node that reports its health publishes a ``diagnostic_msgs/DiagnosticArray`` on
``/diagnostics``, the topic ``diagnostic_aggregator`` and ``rqt_robot_monitor`` read (the controller
also on its own ``controller/diagnostics``); a fallback in effect is WARN or ERROR.  The simulator's ``ground_truth/vehicle_status`` is ground truth,
not health, and is not mirrored there (``msg_docs/diagnostics.md``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import QoSProfile

from dpm_ros.nodes.messages import ns_to_stamp

TOPIC = "/diagnostics"
QOS = QoSProfile(depth=10)          # what diagnostic_updater offers: reliable, volatile, keep last 10
HARDWARE_ID = "dpm_ros"

#: the controller core's fallback reasons (dpm_ros.mppi.controller.FALLBACKS) -> (level, message)
CONTROLLER_FALLBACKS: dict[str | None, tuple[int, str]] = {
    None: (DiagnosticStatus.OK, "ok"),
    "infeasible": (DiagnosticStatus.WARN, "infeasible: no sample had a finite cost; previous plan shifted"),
    "non_finite_input": (DiagnosticStatus.ERROR, "non-finite odometry: steering held, v_des ramping down"),
}


def controller_status(fallback: str | None, counts: Mapping[str, int]) -> tuple[int, str]:
    """(level, message) for one controller answer; the message carries the reason's count."""
    level, message = CONTROLLER_FALLBACKS.get(fallback, (DiagnosticStatus.ERROR, f"unknown fallback {fallback}"))
    if fallback is not None:
        message = f"{message} ({counts.get(fallback, 0)} so far)"
    return level, message


def fallback_values(counts: Mapping[str, int]) -> tuple[tuple[str, int], ...]:
    """The per-reason counters as diagnostic key/values (``fallback_<reason>``)."""
    return tuple((f"fallback_{name}", int(n)) for name, n in sorted(counts.items()))


def anytime_values(policy) -> tuple[tuple[str, object], ...]:
    """The deadline keeping's counters (``samples_steps_down``, ...) or none without it (lockstep)."""
    return () if policy is None else policy.counters()


def status_array(ns: int, name: str, level: int, message: str, values: Iterable[tuple[str, object]]) -> DiagnosticArray:
    """One DiagnosticArray stamped ``ns`` with a single status; floats as %.6g."""
    diag = DiagnosticArray()
    diag.header.stamp = ns_to_stamp(ns)
    st = DiagnosticStatus(level=level, name=name, hardware_id=HARDWARE_ID, message=message)
    st.values = [KeyValue(key=k, value=f"{v:.6g}" if isinstance(v, float) else str(v)) for k, v in values]
    diag.status = [st]
    return diag


def aggregate_publisher(node: Node):
    """The node's publisher on ``/diagnostics`` (absolute: not remapped by the interface file).

    ``/diagnostics`` stays global under a namespace (ROS convention: one aggregator for the robot
    fleet), so a namespaced node's status names get the namespace in front (``car1/pi_controller/speed``):
    two cars' statuses stay apart there."""
    pub = node.create_publisher(DiagnosticArray, TOPIC, QOS)
    ns = node.get_namespace().strip("/")
    return NamespacedStatuses(pub, ns) if ns else pub


class NamespacedStatuses:
    """A /diagnostics publisher that prefixes every status name with ``<ns>/`` (on a copy: the same
    array may also go to the node's own, namespaced, diagnostics topic)."""

    def __init__(self, pub, ns: str) -> None:
        self.pub, self.ns = pub, ns

    def publish(self, msg: DiagnosticArray) -> None:
        out = DiagnosticArray(header=msg.header)
        out.status = [DiagnosticStatus(level=st.level, name=f"{self.ns}/{st.name}", message=st.message,
                                       hardware_id=st.hardware_id, values=list(st.values)) for st in msg.status]
        self.pub.publish(out)

    def __getattr__(self, name: str):
        return getattr(self.pub, name)


class Reporter:
    """One node's status on ``/diagnostics``: sent when the level or message changes (a fallback
    starts or ends: at once) and otherwise at most every ``period_s`` wall seconds."""

    def __init__(self, node: Node, name: str, period_s: float = 1.0) -> None:
        import time

        self._clock = time.monotonic
        self.pub = aggregate_publisher(node)
        self.name = name
        self.period_s = float(period_s)
        self._last: tuple[int, str] | None = None
        self._sent_at = -float("inf")

    def report(self, ns: int, level: int, message: str, values: Iterable[tuple[str, object]] = ()) -> bool:
        """Publish if due; True when sent."""
        now = self._clock()
        if self._last == (level, message) and now - self._sent_at < self.period_s:
            return False
        self._last, self._sent_at = (level, message), now
        self.pub.publish(status_array(ns, self.name, level, message, values))
        return True
