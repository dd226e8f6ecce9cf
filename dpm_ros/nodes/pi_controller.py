"""pi_controller: the ROS shell of :class:`dpm_ros.control.pi.PISpeedController`.

Consumes ``vehicle/v_des`` and ``vehicle/odom``, publishes ``vehicle/pedal_cmd`` stamped with the
odometry it answers.  With ``trigger: v_des`` (default) it computes once per v_des message, paired
with the odometry of the same stamp (whichever arrives first is buffered), so lockstep runs are
deterministic; with ``trigger: odom`` it computes on every odometry with the latest fresh v_des
(external simulators whose odometry comes faster than v_des).  dt is the difference of the stamps
of consecutive computations (first one: 1/rate_hz).  Stamps follow :mod:`dpm_ros.stamps`: a
repeated stamp is answered again with the cached command (the integrator never runs twice for a
stamp), a late one is ignored, one more than ``stamp_window`` ahead of the clock is refused, and a
jump back in time restarts the integrator and the pairing buffers (a restarted simulator, a bag loop).

When no v_des arrives within ``v_des_timeout`` (sim seconds, measured on odometry stamps) it stops the
car safely on each odometry — v_des falls from the measured speed at ``stale_decel`` m/s²,
jerk-limited and inside the friction circle of the corner (:class:`dpm_ros.control.safe_stop.SafeStop`,
msg_docs/failsafe.md), tracked by this PI — until v_des comes back and has stayed fresh for
``v_des_timeout`` (:class:`dpm_ros.control.staleness.StaleLatch`: a controller lagging by about the
timeout does not flap between stale and back); the stale / back lines are at most one per 5 s
(sim), each with its episode number and the changes not logged since the last one.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import JointState

from dpm_ros.control.pi import PIGains, PISpeedController
from dpm_ros.control.safe_stop import SafeStop, SafeStopConfig, pi_stop_pedals
from dpm_ros.control.staleness import STALE, StaleLatch
from dpm_ros.nodes import diagnostics
from dpm_ros.nodes.lifecycle import run_node
from dpm_ros.nodes.messages import OdomState, parse_or_warn, pedal_cmd_msg, sec_to_ns, stamp_to_ns, v_des_from_msg
from dpm_ros.nodes.node_interface import NodeInterface, interface_spec
from dpm_ros.nodes.params import NodeParams, ParamSpec
from dpm_ros.nodes.stamp_shell import StampedInput, node_clock_ns, stamp_window_spec
from dpm_ros.stamps import StampBuffer, Verdict

NODE_NAME = "pi_controller"
BUFFER = 64  # stamps kept while waiting for the other half of a (v_des, odom) pair

USAGE = """\
usage: pi_controller [--ros-args --params-file config/pi_controller.yaml -p name:=value ...]

PI speed loop: vehicle/v_des + vehicle/odom -> vehicle/pedal_cmd (throttle, brake).
Parameters: the PIGains fields (kp, ki, kff, integral_limit, brake_ratio, throttle_max, brake_max,
hold_speed, hold_vdes, hold_brake), rate_hz, v_des_timeout, stale_decel, stale_jerk, trigger (v_des|odom).
"""

_GAIN_DOC = {
    "kp": ("effort per m/s of speed error", "1/(m/s)"),
    "ki": ("effort per m of integrated speed error", "1/m"),
    "kff": ("feed-forward effort per m/s of v_des", "1/(m/s)"),
    "integral_limit": ("bound on the integrated error", "m"),
    "brake_ratio": ("brake pedal per unit of negative effort", ""),
    "throttle_max": ("throttle limit", ""),
    "brake_max": ("brake limit", ""),
    "hold_speed": ("below this speed with v_des < hold_vdes the car is held with hold_brake", "m/s"),
    "hold_vdes": ("v_des below this counts as 'stop'", "m/s"),
    "hold_brake": ("brake pedal that holds the car at standstill", ""),
}
_DEFAULTS = PIGains()
GAIN_NAMES = tuple(f.name for f in fields(PIGains))
GAIN_SPECS = tuple(
    ParamSpec(name, float(getattr(_DEFAULTS, name)), _GAIN_DOC.get(name, (name, ""))[0], lo=0.0,
              hi=1.0 if name in ("throttle_max", "brake_max", "hold_brake") else None,
              unit=_GAIN_DOC.get(name, ("", ""))[1])
    for name in GAIN_NAMES
)
SPECS = (
    *GAIN_SPECS,
    ParamSpec("rate_hz", 10.0, "nominal control rate; dt of the first step is 1/rate_hz", lo=0.0, hi=1000.0,
              lo_open=True, unit="Hz"),
    ParamSpec("v_des_timeout", 0.5, "brake when no v_des arrived for this long (odometry stamps)", lo=0.0,
              hi=3600.0, lo_open=True, unit="s (sim)"),
    ParamSpec("stale_decel", 3.0, "v_des stale: the speed falls this fast (μ unknown: conservative)", lo=0.0,
              hi=15.0, lo_open=True, unit="m/s²"),
    ParamSpec("stale_jerk", 6.0, "v_des stale: ramp-in of the deceleration", lo=0.0, hi=1000.0, lo_open=True,
              unit="m/s³"),
    ParamSpec("trigger", "v_des", "v_des: compute per v_des paired with the same-stamp odometry; "
              "odom: compute per odometry with the latest fresh v_des", choices=("v_des", "odom"),
              dynamic=False),
    stamp_window_spec(),
    interface_spec(),
)


def gains_from_values(values: dict[str, Any]) -> PIGains:
    """PIGains from parameter values; raises ValueError with the reason."""
    return PIGains(**{name: float(values[name]) for name in GAIN_NAMES})


def check_values(values: dict[str, Any]) -> str | None:
    """Cross-parameter check of the PI parameters: the gains must build a PIGains."""
    try:
        gains_from_values(values)
    except ValueError as err:
        return str(err)
    if values["v_des_timeout"] <= 1.0 / values["rate_hz"]:
        return (f"v_des_timeout {values['v_des_timeout']} s must exceed one control period "
                f"(1/rate_hz = {1.0 / values['rate_hz']} s)")
    return None


class PIControllerNode(Node):
    """See the module docstring."""

    NODE_NAME = NODE_NAME

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = NodeParams(self, SPECS, check_all=check_values, on_change=self._on_change)
        self.controller = PISpeedController(gains_from_values(self.params.values()))
        self.trigger: str = self.params["trigger"]
        self._refresh()
        self._odom: StampBuffer[OdomState] = StampBuffer(BUFFER)
        self._pending_vdes: StampBuffer[float] = StampBuffer(BUFFER)
        self.odom_in = StampedInput(self, "odometry", self.params["stamp_window"])
        self.vdes_in = StampedInput(self, "v_des", self.params["stamp_window"])
        self._last: tuple[int, JointState] | None = None     # the last answer (replayed for its stamp)
        self._prev_ns: int | None = None
        self._first_odom_ns: int | None = None
        self._latest_odom_ns: int | None = None
        self._latest_vdes_ns: int | None = None
        self._latest_vdes = 0.0
        self.stale = False
        self.io = NodeInterface(self, self.params["interface"])
        self.pub = self.io.pub(JointState, "pedal_cmd")
        self.health = diagnostics.Reporter(self, f"{NODE_NAME}/speed")   # /diagnostics: the safe stop shows as WARN
        self.io.sub(Odometry, "odom", self._on_odom)
        self.io.sub(TwistStamped, "v_des", self._on_v_des)
        g = self.controller.gains
        self.get_logger().info(f"PI kp={g.kp:g} ki={g.ki:g} kff={g.kff:g}; trigger {self.trigger}")

    def _refresh(self) -> None:
        p = self.params
        self.rate_hz = p["rate_hz"]
        self.timeout_ns = sec_to_ns(p["v_des_timeout"])
        if getattr(self, "latch", None) is None:
            self.latch = StaleLatch(self.timeout_ns)
        self.latch.timeout_ns = self.latch.hold_ns = self.timeout_ns    # a new v_des_timeout applies at once
        cfg = SafeStopConfig(decel=p["stale_decel"], jerk=p["stale_jerk"])
        if getattr(self, "safe_stop", None) is None:
            self.safe_stop = SafeStop(cfg)
        self.safe_stop.config = cfg                  # a stop in progress goes on with the new values

    def _on_change(self, names: set[str]) -> None:
        self._refresh()
        if names & set(GAIN_NAMES):
            self.controller.gains = gains_from_values(self.params.values())  # integrator kept

    # ---- answers ------------------------------------------------------------------------------
    def _answer(self, ns: int, throttle: float, brake: float) -> None:
        msg = pedal_cmd_msg(ns, throttle, brake, self.io.frame("base_link"))
        self.pub.publish(msg)
        self._last = (ns, msg)
        self._odom.discard_through(ns)
        self._pending_vdes.discard_through(ns)

    def _replay(self, ns: int) -> None:
        """A stamp answered already: the cached command again, nothing recomputed."""
        if self._last is not None and self._last[0] == ns:
            self.pub.publish(self._last[1])

    def _restart(self) -> None:
        """Time went back (a new timeline): integrator, pairing buffers and v_des history start over."""
        self.controller.reset()
        self._odom.clear()
        self._pending_vdes.clear()
        self._last = None
        self._prev_ns = None
        self._first_odom_ns = self._latest_odom_ns = self._latest_vdes_ns = None
        self._latest_vdes = 0.0
        self.vdes_in.gate.reset()

    def _stale_pedals(self, ns: int, state: OdomState) -> tuple[float, float]:
        """The safe stop through the PI: the speed target of :class:`SafeStop` from the measured state."""
        if not self.safe_stop.active:
            self.safe_stop.start(state.vx, state.vy, state.r, 0.0)
            self.controller.reset()
            self._prev_ns = None
        dt = 1.0 / self.rate_hz if self._prev_ns is None else (ns - self._prev_ns) * 1e-9
        self._prev_ns = ns
        return pi_stop_pedals(self.safe_stop, self.controller, state.vx, state.vy, state.r, dt)

    def _compute(self, ns: int, v_des: float) -> None:
        if self.safe_stop.active:                    # v_des is back: speed control from a clean integrator
            self.safe_stop.stop()
            self.controller.reset()
            self._prev_ns = None
        state = self._odom[ns]
        dt = 1.0 / self.rate_hz if self._prev_ns is None else (ns - self._prev_ns) * 1e-9
        throttle, brake = self.controller.update(v_des, state.vx, dt)
        self._prev_ns = ns
        self._answer(ns, throttle, brake)

    def _update_stale(self, now_ns: int, ref_ns: int) -> None:
        """The latch's state for odometry ``now_ns`` and v_des ``ref_ns``; transitions logged, throttled and counted."""
        transition = self.latch.update(now_ns, ref_ns)
        self.stale = self.latch.stale
        counts = self.latch.report(transition, now_ns)
        if counts is None:
            return
        if transition == STALE:
            self.get_logger().warning(f"v_des stale for {(now_ns - ref_ns) * 1e-9:.2f} s: braking to a stop ({counts})")
        else:
            self.get_logger().info(f"v_des back: resuming speed control ({counts})")

    # ---- callbacks ----------------------------------------------------------------------------
    def _on_odom(self, msg: Odometry) -> None:
        state = self.io.odom_state(msg)
        if state is None:
            return
        ns = state.t_ns
        verdict = self.odom_in.check(ns)
        if verdict is Verdict.REPEAT:
            self._replay(ns)
        if not verdict.admitted:
            return
        if verdict is Verdict.JUMP:
            self._restart()
        self._odom.put(ns, state)
        if self._first_odom_ns is None:
            self._first_odom_ns = ns
        self._latest_odom_ns = max(ns, self._latest_odom_ns or ns)
        ref = self._latest_vdes_ns if self._latest_vdes_ns is not None else self._first_odom_ns
        self._update_stale(ns, ref)
        if self.stale:
            self._answer(ns, *self._stale_pedals(ns, state))
            self.health.report(ns, diagnostics.DiagnosticStatus.WARN, "v_des stale: safe stop at "
                               f"{self.safe_stop.config.decel:g} m/s²", (("v_target", self.safe_stop.v_target),
                                                                 ("stale_episodes", self.latch.episodes)))
            return
        self.health.report(ns, diagnostics.DiagnosticStatus.OK, "ok", (("stale_episodes", self.latch.episodes),))
        if self.trigger == "v_des":
            if ns in self._pending_vdes:
                self._compute(ns, self._pending_vdes.pop(ns))
        elif self._latest_vdes_ns is not None:
            self._compute(ns, self._latest_vdes)

    def _on_v_des(self, msg: TwistStamped) -> None:
        v_des = parse_or_warn(self, v_des_from_msg, msg, "v_des")
        if v_des is None:
            return
        ns = stamp_to_ns(msg.header.stamp)
        clock = node_clock_ns(self)      # no clock: v_des answers odometry, so bound it by the newest
        verdict = self.vdes_in.check(ns, clock if clock is not None else self.odom_in.gate.newest)
        if verdict in (Verdict.FUTURE, Verdict.LATE):
            return
        if verdict.admitted:
            self._latest_vdes_ns, self._latest_vdes = ns, v_des
        if self.stale and self._latest_odom_ns is not None and self._latest_vdes_ns is not None:
            self._update_stale(self._latest_odom_ns, self._latest_vdes_ns)
        if self.trigger != "v_des":
            return
        if self._last is not None and ns <= self._last[0]:     # answered already (a resend) or older
            self._replay(ns)
            return
        if ns in self._odom:
            self._compute(ns, v_des)
        else:
            self._pending_vdes.put(ns, v_des)


def main(args: list[str] | None = None) -> int:
    return run_node(PIControllerNode, args, usage=USAGE)


if __name__ == "__main__":
    raise SystemExit(main())
