"""smppi_controller: the ROS shell of :class:`dpm_ros.mppi.controller.DrivingController`.

Answers each ``vehicle/odom`` (stamp t_k) with ``vehicle/steering_cmd`` and ``vehicle/v_des``
stamped t_k — one SMPPI iteration with the FF-NN or DPM as dynamics (``model``).  With
``risk_aware`` (DPM-R) the reference speed comes from ΔCα on ``estimator/cornering_stiffness``;
with ``wait_for_risk`` it answers only once the estimate of the same stamp is in (lockstep:
deterministic), else it uses the latest estimate younger than ``risk_timeout`` (older: v_ref drops
to the law's v_min, the cautious fallback), held up to ``risk_hold`` across a gap in the odometry
itself (a lost link: :mod:`dpm_ros.mppi.risk_hold`); the first realtime plan waits up to
``risk_first_wait`` for the first estimate.  Friction is unknown to it: it never subscribes to
``ground_truth/*``.

Also publishes the predicted trajectory (``controller/predicted_path``, nav_msgs/Path in ``map``),
optionally a subsample of rollouts and the track edges (visualization_msgs/MarkerArray), and
``controller/diagnostics``, also on ``/diagnostics`` (cycle time, min cost, effective sample size, v_ref;
level WARN/ERROR with the reason and per-reason counters while a fallback is active: msg_docs/diagnostics.md), and once it is
ready (model compiled and warm, subscribed) one latched ``controller/status`` report with
``ready: true`` and its pid, which ``dpm-ros up`` waits for.  Parameters are
validated on change; the sampling and cost parameters apply from the next iteration.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

from dpm_ros.control.safe_stop import SafeStop, SafeStopConfig
from dpm_ros.mppi.risk_hold import RiskHold
from dpm_ros.mppi.settings import DEFAULTS
from dpm_ros.nodes import diagnostics
from dpm_ros.nodes.errors import NodeConfigError
from dpm_ros.nodes.lifecycle import run_node
from dpm_ros.nodes.messages import (
    OdomState,
    ns_to_stamp,
    sec_to_ns,
    stamp_to_ns,
    steering_cmd_msg,
    v_des_msg,
    yaw_to_quaternion,
)
from dpm_ros.nodes.node_interface import NodeInterface, interface_spec
from dpm_ros.nodes.params import BOOL, FLOAT, INT, NodeParams, ParamSpec
from dpm_ros.nodes.stamp_shell import StampedInput, node_clock_ns, stamp_window_spec, take_queued
from dpm_ros.nodes.topics import FRAME_MAP
from dpm_ros.stamps import StampBuffer, Verdict, newest_admitted

NODE_NAME = "smppi_controller"
BUFFER = 64
COMPILE_THREAD = "smppi_compile"      # the worker that runs torch.compile at start-up
#: trigger timer: a plan not ready this fraction of the period after its tick gives way to the fallback
DEADLINE_FRACTION = 0.8

USAGE = """\
usage: smppi_controller [--ros-args --params-file config/smppi_controller.yaml -p name:=value ...]

SMPPI over the FF-NN or DPM: vehicle/odom (+ estimator/cornering_stiffness when risk_aware) ->
vehicle/steering_cmd, vehicle/v_des, controller/predicted_path, controller/diagnostics.
Parameters: see config/smppi_controller.yaml and msg_docs/smppi_controller.md.
"""

_RANGES: dict[str, dict[str, Any]] = {
    "v_ref": {"lo": 0.0, "hi": 40.0, "lo_open": True}, "risk_v_min": {"lo": 0.0, "hi": 40.0},
    "risk_w1": {"lo": 0.0, "lo_open": True, "hi": 100.0}, "risk_w2": {"lo": 0.0, "lo_open": True, "hi": 1.0},
    "risk_w3": {"lo": 0.0, "lo_open": True, "hi": 1e6}, "risk_v_ref_rise": {"lo": 0.0, "lo_open": True, "hi": 100.0},
    "fallback_decel": {"lo": 0.0, "lo_open": True, "hi": 15.0},
    "samples": {"lo": 1, "hi": 65536}, "horizon": {"lo": 1, "hi": 200},
    "samples_min": {"lo": 1, "hi": 65536}, "cycle_budget": {"lo": 0.0, "hi": 10.0},
    "temperature": {"lo": 0.0, "lo_open": True, "hi": 1e9},
    "noise_steer_rate": {"lo": 0.0, "lo_open": True, "hi": 10.0}, "noise_accel": {"lo": 0.0, "lo_open": True, "hi": 50.0},
    "smooth_steer_rate": {"lo": 0.0, "hi": 1e6}, "smooth_accel": {"lo": 0.0, "hi": 1e6},
    "steer_limit": {"lo": 0.0, "lo_open": True, "hi": 1.5, "allow_nan": True},
    "steer_rate_limit": {"lo": 0.0, "lo_open": True, "hi": 20.0, "allow_nan": True},
    "steer_lock_share": {"lo": 0.0, "lo_open": True, "hi": 1.0},
    "accel_limit": {"lo": 0.0, "lo_open": True, "hi": 50.0}, "speed_max": {"lo": 0.0, "lo_open": True, "hi": 40.0},
    "weight_track": {"lo": 0.0, "hi": 1e9}, "track_margin": {"lo": 0.0, "hi": 10.0}, "weight_circle": {"lo": 0.0, "hi": 1e9},
    "weight_slip": {"lo": 0.0, "hi": 1e9}, "slip_threshold": {"lo": 0.0, "lo_open": True, "hi": 1.5},
    "weight_speed": {"lo": 0.0, "hi": 1e9}, "seed": {"lo": 0, "hi": 2**31 - 1}, "threads": {"lo": 0, "hi": 256},
}
_STATIC = {"model", "vehicle", "track", "track_margin", "samples", "horizon", "seed", "threads", "compile", "risk_aware",
           "samples_min", "cycle_budget"}   # the K ladder is compiled at start
SPECS = (
    *(ParamSpec(name, default, desc, unit=unit, dynamic=name not in _STATIC,
                kind=BOOL if isinstance(default, bool) else INT if isinstance(default, int) else
                FLOAT if isinstance(default, float) else "", **_RANGES.get(name, {}))
      for name, (default, desc, unit) in DEFAULTS.items()),
    ParamSpec("wait_for_risk", True, "risk_aware: answer odometry only with the estimate of the same stamp",
              dynamic=False),
    ParamSpec("risk_timeout", 0.5, "risk_aware without waiting: an estimate older than this counts as missing",
              lo=0.0, lo_open=True, hi=3600.0, unit="s (sim)"),
    ParamSpec("risk_hold", 5.0, "risk_aware without waiting: across a gap in the odometry (a lost link) the last "
              "estimate is held this long from its stamp, then v_min (dpm_ros.mppi.risk_hold); 0: never held",
              lo=0.0, hi=3600.0, unit="s (sim)"),
    ParamSpec("risk_first_wait", 2.0, "risk_aware, trigger timer: the first plan waits this long from the first "
              "odometry for the estimator's first ΔCα (none by then: v_min)", lo=0.0, hi=60.0, unit="s (sim)"),
    ParamSpec("publish_rollouts", 0, "publish this many sampled rollouts as markers (0: none)", kind=INT, lo=0, hi=4096),
    ParamSpec("publish_track", True, "publish the track edges once as markers (transient local)", dynamic=False),
    ParamSpec("trigger", "odom", "odom: answer each odometry (lockstep, deterministic); timer: own clock every dt "
              "on the newest odometry, publishing the previous plan shifted when a plan overruns (realtime)",
              choices=("odom", "timer"), dynamic=False),
    ParamSpec("odom_timeout", 0.5, "trigger timer: no new odometry for this long -> v_des ramps down at "
              "3 m/s², steering held",
              lo=0.0, lo_open=True, hi=60.0, unit="s"),
    stamp_window_spec(),
    interface_spec(),
)


def check_values(v: dict[str, Any]) -> str | None:
    from dpm_ros.mppi.settings import anytime_policy, risk_law, smppi_config

    try:
        smppi_config(v)
        risk_law(v)
        anytime_policy(v, DEADLINE_FRACTION * 0.1)
    except ValueError as err:
        return str(err)
    return None


def risk_hold_limits(p) -> tuple[int, int, int]:
    """RiskHold's limits in ns from the parameters risk_timeout, risk_hold and risk_first_wait [s]."""
    return sec_to_ns(p["risk_timeout"]), sec_to_ns(p["risk_hold"]), sec_to_ns(p["risk_first_wait"])

class SmppiControllerNode(Node):
    """See the module docstring."""

    NODE_NAME = NODE_NAME

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = NodeParams(self, SPECS, check_all=check_values, on_change=self._on_change)
        p = self.params
        from dpm_ros.models.defaults import resolve_model
        from dpm_ros.models.io import ModelFileError
        from dpm_ros.mppi.settings import build_controller
        from dpm_ros.track import TrackError, load_track

        try:
            self.track = load_track(p["track"])
        except TrackError as err:
            raise NodeConfigError(str(err)) from None
        try:
            model, _, where = resolve_model(str(p["model"]))
        except (ModelFileError, ValueError) as err:
            raise NodeConfigError(f"model {p['model']!r}: {err}") from None
        self.io = NodeInterface(self, p["interface"])
        self.values = p.values()
        self.core = build_controller(self.values, self.track, model=model, compile_now=False)
        self.risk_aware = bool(p["risk_aware"])
        self.wait_for_risk = bool(p["wait_for_risk"])
        self._odom: StampBuffer[OdomState] = StampBuffer(BUFFER)
        self._risk: StampBuffer[float] = StampBuffer(BUFFER)
        self.risk_hold = RiskHold(*risk_hold_limits(p))
        self._first_state: tuple[Verdict, OdomState] | None = None   # held until the first ΔCα (timer mode)
        self.odom_in = StampedInput(self, "odometry", p["stamp_window"])
        self.risk_in = StampedInput(self, "ΔCα estimate", p["stamp_window"])
        self.skipped_odometry = 0            # states of a backlog never answered (a newer one was waiting)
        self._odom_sub = None
        self._last: tuple[int, JointState, TwistStamped] | None = None
        self.cycle_s = 0.0
        self.where = where
        self.trigger = p["trigger"]
        self.loop = None                     # RealtimeLoop with trigger timer
        self._core_lock = threading.Lock()   # the plan (worker thread) vs parameter changes
        self._pub_lock = threading.Lock()    # worker and timer both publish commands
        if self.trigger == "timer" and self.wait_for_risk and self.risk_aware:
            self.wait_for_risk = False       # a realtime loop cannot wait: newest estimate within risk_timeout
        if self.trigger == "timer":          # deadline keeping: fewer samples when a plan would overrun (before
            from dpm_ros.mppi.settings import anytime_policy  # the warm-up, which compiles every rung)

            self.core.enable_anytime(anytime_policy(self.values, DEADLINE_FRACTION * self.core.smppi.config.dt))
        if p["compile"]:
            # Compile in a worker thread: the node stays responsive (SIGINT) meanwhile, and its topics
            # appear only when it is ready, so a lockstep run never sees the eager warm-up floats.
            self._ready = threading.Event()
            threading.Thread(target=self._compile, daemon=True, name=COMPILE_THREAD).start()
            from rclpy.clock import Clock, ClockType

            # steady clock: with use_sim_time there is no /clock until the simulator runs
            self._ready_timer = self.create_timer(0.05, self._check_ready, clock=Clock(clock_type=ClockType.STEADY_TIME))
            from dpm_ros.compile_cache import describe

            self._compile_started = time.monotonic()
            self._compile_note = 0.0             # elapsed s of the last progress line
            self.get_logger().info(describe(self.core.compile_cache()))
        else:
            # one plan before joining: torch's first calls are slow and hold the GIL (seen: 0.7 s with no
            # tick served); warm_up restores the initial state and seed, so results do not change
            self.core.warm_up()
            self._start()

    def _compile(self) -> None:
        ok = self.core.enable_compile()
        self.compiled = ok
        self._ready.set()

    def _check_ready(self) -> None:
        elapsed = time.monotonic() - self._compile_started
        if self._ready.is_set():
            self._ready_timer.cancel()
            self.destroy_timer(self._ready_timer)
            if not self.compiled:
                self.get_logger().warning("torch.compile failed: running eager (slower)")
            else:
                self.get_logger().info(f"model step compiled: ready after {elapsed:.1f} s")
            self._start()
        elif elapsed >= self._compile_note + 15.0:   # progress while a first start compiles
            self._compile_note = elapsed
            self.get_logger().info(f"still compiling the model step ({elapsed:.0f} s) ...")

    def _start(self) -> None:
        """Publishers and subscriptions: the node joins the control loop."""
        p, io = self.params, self.io
        self.pub_steer = io.pub(JointState, "steering_cmd")
        self.pub_vdes = io.pub(TwistStamped, "v_des")
        self.pub_path = io.pub(Path, "predicted_path")
        self.pub_diag = io.pub(DiagnosticArray, "diagnostics")
        self.pub_diag_all = diagnostics.aggregate_publisher(self)
        self.pub_rollouts = io.pub(MarkerArray, "rollouts")
        self.pub_track = io.pub(MarkerArray, "track")
        self._odom_sub = io.sub(Odometry, "odom", self._on_odom)
        if self.risk_aware:
            io.sub(Vector3Stamped, "cornering_stiffness", self._on_risk)
        if p["publish_track"]:
            self.pub_track.publish(track_markers(self.track, io.frame("map")))
        if self.trigger == "timer":
            import sys

            from dpm_ros.mppi.realtime import RealtimeLoop

            # the worker's Python-heavy plan would otherwise hold the GIL for the default 5 ms per
            # hand-over, many times per executor pass: ticks were seen 0.2 s late with an eager plan
            sys.setswitchinterval(0.0005)

            dt = self.core.smppi.config.dt
            self.loop = RealtimeLoop(self._plan_job, self._publish_job,
                                     stale_ticks=max(1, math.ceil(p["odom_timeout"] / dt - 1e-9)),
                                     stop_step=self.core.fallback_decel * dt,   # the safe stop's ramp
                                     # and its steering law (one law with the core's fallback, failsafe.md)
                                     safe_stop=SafeStop(SafeStopConfig(max_steer=float(self.core.smppi.config.steer_limit))),
                                     dt=dt)
            # The period is kept on the node's clock (sim time with use_sim_time, else wall time), polled
            # from a steady 100 Hz timer: rclpy's timers on ROS time were seen here to skip periods
            # when /clock arrives while the worker thread plans.
            from rclpy.clock import Clock, ClockType

            self._dt_ns = sec_to_ns(dt)
            self._next_tick: int | None = None
            self._deadline: int | None = None         # steady-clock ns
            self._last_tick_wall: int | None = None
            self._period_wall = self._dt_ns
            self._timer = self.create_timer(0.01, self._on_poll, clock=Clock(clock_type=ClockType.STEADY_TIME))
        mode = "DPM-R (risk-aware v_ref)" if self.risk_aware else f"fixed v_ref {p['v_ref']:g} m/s"
        self.get_logger().info(f"SMPPI K={p['samples']} T={p['horizon']} on {self.track.name}; model {self.where}; "
                               f"{mode}; trigger {self.trigger}")
        # ---- readiness report: dpm-ros up waits for this (its pid) before it starts the simulator ----
        self.pub_status = io.pub(DiagnosticArray, "controller_status")   # transient local: latched
        self.pub_status.publish(self._ready_status())

    def _ready_status(self) -> DiagnosticArray:
        """``controller/status``: one latched report once the model step is compiled (or eager) and
        warm and the subscriptions exist — the controller itself saying it can answer odometry."""
        import os

        p = self.params
        diag = DiagnosticArray()
        diag.header.stamp = self.get_clock().now().to_msg()
        compiled = "eager" if not p["compile"] else ("true" if getattr(self, "compiled", False) else "failed, eager")
        st = DiagnosticStatus(level=DiagnosticStatus.OK, name=f"{NODE_NAME}/ready", hardware_id="dpm_ros",
                              message="ready")
        st.values = [KeyValue(key=k, value=str(v)) for k, v in (
            ("ready", "true"), ("pid", os.getpid()), ("compiled", compiled), ("model", self.where),
            ("samples", p["samples"]), ("horizon", p["horizon"]), ("trigger", self.trigger),
            ("k_ladder", ",".join(str(k) for k in self.core.k_ladder())))]
        diag.status = [st]
        return diag

    def _on_change(self, names: set[str]) -> None:
        from dpm_ros.mppi.settings import build_costs, risk_law, smppi_config

        self.values = self.params.values()
        with self._core_lock:
            # track and track_margin are read-only: the cost map stays, the weights and switches are new
            cost_map = self.core.smppi.costs.by_name("track").cost_map
            self.core.smppi.reconfigure(build_costs(self.values, self.track, cost_map=cost_map),
                                        smppi_config(self.values))
            if self.core.risk is not None:
                self.core.risk = risk_law(self.values)
            self.core.v_ref_fixed = float(self.values["v_ref"])
            self.core.v_ref_rise = float(self.values["risk_v_ref_rise"])
            self.core.fallback_decel = float(self.values["fallback_decel"])
            if self.loop is not None:
                self.loop.stop_step = self.core.fallback_decel * self.core.smppi.config.dt
        self.risk_hold.set_limits(*risk_hold_limits(self.params))
        self.get_logger().info(f"parameters changed: {sorted(names)}")

    def _on_risk(self, msg: Vector3Stamped) -> None:
        ns = stamp_to_ns(msg.header.stamp)
        d = float(msg.vector.y)
        if not math.isfinite(d):
            return
        clock = node_clock_ns(self)      # no clock: an estimate answers odometry, bound it by the newest
        verdict = self.risk_in.check(ns, clock if clock is not None else self.odom_in.gate.newest)
        if verdict in (Verdict.FUTURE, Verdict.LATE):
            return
        if verdict.admitted:
            self.risk_hold.on_estimate(ns, d)
            first = self._first_state
            if first is not None and self.risk_hold.may_plan(first[1].t_ns):   # the first plan waited for it
                self._first_state = None
                self.loop.on_state(first[1].t_ns, first[1])
        if self.wait_for_risk:
            self._risk.put(ns, d)
            if ns in self._odom:
                self._compute(ns, self._odom.pop(ns), self._risk.pop(ns))

    def _restart(self) -> None:
        """Time went back (a new timeline): plan warm start, model history and risk pairing start over."""
        with self._core_lock:
            self.core.reset()
        self._odom.clear()
        self._risk.clear()
        self.risk_hold.reset()
        self._first_state = None
        self._last = None
        self.risk_in.gate.reset()
        if self.loop is not None:
            self.loop.restart()

    def _on_odom(self, msg: Odometry) -> None:
        """Odometry and any backlog queued behind it: only the newest admitted state is answered
        (dpm_ros.stamps), so a burst costs one answer, not one per queued message."""
        batch = [msg] + (take_queued(self._odom_sub) if self._odom_sub is not None else [])
        checked = []
        for m in batch:
            state = self.io.odom_state(m)
            if state is None:
                continue
            verdict = self.odom_in.check(state.t_ns)
            if verdict is Verdict.JUMP:
                self._restart()
            checked.append((verdict, state))
        skipped, pick = newest_admitted(checked)
        self.skipped_odometry += len(skipped)
        if skipped:
            self.get_logger().warning(f"odometry backlog: answered the newest of {len(skipped) + 1} queued states "
                                      f"({self.skipped_odometry} skipped so far)", throttle_duration_sec=5.0)
        if pick is not None:
            self._on_state(*pick)

    def _on_state(self, verdict: Verdict, state: OdomState) -> None:
        ns = state.t_ns
        if self.loop is not None:
            if verdict is not Verdict.REPEAT and all(math.isfinite(v) for v in state[1:]):
                if self.risk_aware:
                    self.risk_hold.on_odometry(ns)
                    if not self.risk_hold.may_plan(ns):     # no ΔCα yet: the first plan waits for it
                        self._first_state = (verdict, state)
                        return
                    if self._first_state is not None:
                        self._first_state = None
                        if self.risk_hold.classify(ns) == "missing":
                            self.get_logger().warning("no ΔCα within risk_first_wait of the first odometry: "
                                                      "first plan at v_min")
                self.loop.on_state(ns, state)
            elif verdict is not Verdict.REPEAT:
                self.core.fallbacks["non_finite_input"] += 1     # the loop keeps its plan shifted, then stops
                n = self.core.fallbacks["non_finite_input"]
                self.get_logger().warning("non-finite odometry ignored", throttle_duration_sec=5.0)
                self._publish_diag(ns, f"non-finite odometry ignored: previous plan shifted, v_des ramping down "
                                   f"after odom_timeout ({n} so far)", DiagnosticStatus.ERROR,
                                   diagnostics.fallback_values(self.core.fallbacks))
            return
        if verdict is Verdict.REPEAT:                # a lockstep resend: the same answer, nothing recomputed
            if self._last is not None and ns == self._last[0]:
                self.pub_steer.publish(self._last[1])
                self.pub_vdes.publish(self._last[2])
            return
        if not all(math.isfinite(v) for v in state[1:]):
            with self._core_lock:                    # the core's documented fallback: no plan, no NaN
                out = self.core.fallback(state=(state.vx, state.vy, state.r))
            self.get_logger().warning(f"non-finite odometry: safe-stop steering {out.steer:.3f} rad, v_des ramping "
                                      f"down ({out.v_des:.2f} m/s)", throttle_duration_sec=5.0)
            self._publish(ns, out.steer, out.v_des)
            self._publish_plan(ns, out, None)
            return
        if not self.risk_aware:
            self._compute(ns, state, None)
        elif self.wait_for_risk:
            if ns in self._risk:
                self._compute(ns, state, self._risk.pop(ns))
            else:
                self._odom.put(ns, state)
        else:
            self.risk_hold.on_odometry(ns)
            self._compute(ns, state, self.risk_hold.value(ns))

    def _publish(self, ns: int, steer: float, v_des: float) -> None:
        base = self.io.frame("base_link")
        ms, mv = steering_cmd_msg(ns, steer, base), v_des_msg(ns, v_des, base)
        with self._pub_lock:
            self.pub_steer.publish(ms)
            self.pub_vdes.publish(mv)
        self._last = (ns, ms, mv)

    def _plan(self, ns: int, state: OdomState, delta_c_alpha: float | None):
        """One SMPPI iteration on ``state`` -> (ControlOutput, ΔCα used)."""
        if delta_c_alpha is not None and math.isinf(delta_c_alpha):    # estimate missing: cautious v_ref
            self.get_logger().warning("no fresh ΔCα estimate: v_ref = v_min", throttle_duration_sec=5.0)
            delta_c_alpha = 1e12
        with self._core_lock:
            out = self.core.step(ns, (state.vx, state.vy, state.r), (state.x, state.y, state.yaw), delta_c_alpha,
                                 n_rollouts=int(self.params["publish_rollouts"]))
        return out, delta_c_alpha

    def _compute(self, ns: int, state: OdomState, delta_c_alpha: float | None) -> None:
        t0 = time.perf_counter()
        out, used = self._plan(ns, state, delta_c_alpha)
        self._publish(ns, out.steer, out.v_des)
        self.cycle_s = time.perf_counter() - t0
        self._publish_plan(ns, out, used, self._stamp_counters())

    def _stamp_counters(self) -> tuple:
        """The stamp protocol's counts for controller/diagnostics (msg_docs/stamps.md)."""
        gate = self.odom_in.gate
        return (("refused_stamps", gate.refused), ("time_jumps", gate.jumps),
                ("skipped_odometry", self.skipped_odometry))

    def _publish_plan(self, ns: int, out, delta_c_alpha: float | None, extra: tuple = ()) -> None:
        stamp = ns_to_stamp(ns)
        level, message = diagnostics.controller_status(out.fallback, self.core.fallbacks)
        counters = (*diagnostics.fallback_values(self.core.fallbacks), *extra)
        if out.plan is None:                          # a fallback without a plan: commands only
            self._publish_diag(ns, message, level, (("v_des", out.v_des), ("steer", out.steer), *counters))
            return
        # the path is a one-sample rollout of the optimal sequence (≈ 9 ms at K = 2048, T = 30 on this
        # CPU, per-step dispatch): made only for a subscriber, as in lockstep it delays the next answer
        if self.pub_path.get_subscription_count() > 0:
            self.pub_path.publish(path_msg(stamp, out.plan.trajectory, self.io.frame("map")))
        if out.plan.rollouts is not None and int(self.params["publish_rollouts"]):
            self.pub_rollouts.publish(rollout_markers(stamp, out.plan.rollouts, self.io.frame("map")))
        self._publish_diag(ns, message, level, (
            ("cycle_ms", 1000 * self.cycle_s), ("plan_ms", 1000 * out.plan.seconds), ("min_cost", out.plan.min_cost),
            ("mean_cost", out.plan.mean_cost), ("effective_samples", out.plan.effective_samples),
            ("v_ref", out.v_ref), ("delta_c_alpha", -1.0 if delta_c_alpha is None else delta_c_alpha),
            ("samples", out.plan.samples), *counters))

    def _publish_diag(self, ns: int, message: str, level: int, values) -> None:
        """The same status on ``controller/diagnostics`` and ``/diagnostics``."""
        diag = diagnostics.status_array(ns, f"{NODE_NAME}/smppi", level, message, values)
        self.pub_diag.publish(diag)
        self.pub_diag_all.publish(diag)

    # ---- trigger timer: the realtime loop ---------------------------------------------------------
    def _on_poll(self) -> None:
        """Ticks on the node's clock; the deadline on the steady clock, as a fraction of the period's
        wall duration (sim time advances in /clock steps, so a deadline inside a period is not visible on it)."""
        now = self.get_clock().now().nanoseconds
        wall = time.monotonic_ns()
        if now <= 0:                                  # sim time: no /clock yet
            return
        if self._next_tick is None or now < self._next_tick - self._dt_ns:   # first tick, or time went back
            self._next_tick = now
        if now >= self._next_tick:
            self.loop.tick()
            if self._last_tick_wall is not None:      # wall duration of one period (sim time may run faster)
                self._period_wall = min(wall - self._last_tick_wall, self._dt_ns)
            self._last_tick_wall = wall
            self._deadline = wall + int(DEADLINE_FRACTION * self._period_wall)
            self._next_tick += self._dt_ns
            if now >= self._next_tick:                # fell behind by more than a period: no burst
                self._next_tick = now + self._dt_ns
        elif self._deadline is not None and wall >= self._deadline:
            self._deadline = None
            self.loop.deadline()

    def _plan_job(self, ns: int, state: OdomState):
        """Worker thread: the risk estimate to use now, then one plan (see RealtimeLoop)."""
        from dpm_ros.mppi.realtime import PlanOutput

        t0 = time.perf_counter()
        risk = self.risk_hold.value(ns) if self.risk_aware else None
        out, used = self._plan(ns, state, risk)
        self.cycle_s = time.perf_counter() - t0
        return PlanOutput(out.steer, out.v_des, out.plan.actions.detach().cpu().numpy(), (out, used))

    def _loop_counters(self) -> tuple:
        st = self.loop.stats
        return (("ticks", st.ticks), ("overruns", st.overruns), ("deadline_misses", st.deadline_misses),
                ("late_plans", st.late),
                ("repeated_odometry", st.repeats), ("stale_odometry", st.stale), ("risk_held", self.risk_hold.held),
                *diagnostics.anytime_values(self.core.anytime), *self._stamp_counters())

    def _publish_job(self, ns: int, steer: float, v_des: float, kind: str, out) -> None:
        self._publish(ns, steer, v_des)
        if out is not None:
            ctrl, used = out.extra
            self._publish_plan(ns, ctrl, used, self._loop_counters())
            return
        if kind == "stop":
            self.get_logger().warning("no fresh odometry: v_des ramping down, safe-stop steering",
                                      throttle_duration_sec=5.0)
        elif self.loop.stats.overruns or self.loop.stats.deadline_misses:
            st = self.loop.stats
            self.get_logger().warning(f"plan not ready within the {self.core.smppi.config.dt:g} s period: sent the "
                                      f"previous plan shifted ({st.deadline_misses} deadline misses, {st.overruns} "
                                      "overruns so far)", throttle_duration_sec=5.0)
        self._publish_diag(ns, kind, DiagnosticStatus.WARN, (("cycle_ms", 1000 * self.cycle_s),
                                                             *self._loop_counters()))

    def destroy_node(self) -> None:
        if self.loop is not None:
            self.loop.close(wait=True)
        super().destroy_node()


def path_msg(stamp, traj, frame: str = FRAME_MAP) -> Path:
    """nav_msgs/Path of a predicted trajectory (T, 6: px, py, yaw, …) in ``map``."""
    msg = Path()
    msg.header.stamp, msg.header.frame_id = stamp, frame
    for px, py, yaw in traj[:, :3].tolist():
        ps = PoseStamped()
        ps.header = msg.header
        ps.pose.position.x, ps.pose.position.y = float(px), float(py)
        ps.pose.orientation = yaw_to_quaternion(float(yaw))
        msg.poses.append(ps)
    return msg


def rollout_markers(stamp, rollouts, frame: str = FRAME_MAP) -> MarkerArray:
    """Sampled rollouts (n, T, 2) as LINE_STRIP markers in ``map``."""
    from geometry_msgs.msg import Point

    out = MarkerArray()
    for i, line in enumerate(rollouts.tolist()):
        m = Marker()
        m.header.stamp, m.header.frame_id = stamp, frame
        m.ns, m.id, m.type, m.action = "rollouts", i, Marker.LINE_STRIP, Marker.ADD
        m.scale.x = 0.05
        m.color.r, m.color.g, m.color.b, m.color.a = 0.2, 0.4, 1.0, 0.3
        m.points = [Point(x=float(x), y=float(y)) for x, y in line]
        out.markers.append(m)
    return out


def track_markers(track, frame: str = FRAME_MAP) -> MarkerArray:
    """Centre line and edges of ``track`` as LINE_STRIP markers in ``map``."""
    import numpy as np
    from geometry_msgs.msg import Point

    out = MarkerArray()
    if track.width is None:
        return out
    pts = np.asarray(track.centerline)
    d = np.gradient(pts, axis=0)
    n = np.stack([-d[:, 1], d[:, 0]], axis=1) / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
    for i, off in enumerate((0.0, 0.5 * track.width, -0.5 * track.width)):
        m = Marker()
        m.header.frame_id = frame
        m.ns, m.id, m.type, m.action = "track", i, Marker.LINE_STRIP, Marker.ADD
        m.scale.x = 0.1 if off == 0 else 0.2
        m.color.r = m.color.g = m.color.b = 0.5 if off == 0 else 0.9
        m.color.a = 1.0
        line = pts + off * n
        if track.closed:
            line = np.vstack([line, line[:1]])
        m.points = [Point(x=float(x), y=float(y)) for x, y in line[:: max(1, len(line) // 2000)]]
        out.markers.append(m)
    return out


def _still_compiling() -> bool:
    """Stopped while torch.compile still runs in its worker thread: tearing the interpreter down
    under inductor's compile threads aborts in C++ ("terminate called without an active
    exception", exit -6; seen in CI), and nothing is left to clean up by then."""
    return any(t.name == COMPILE_THREAD and t.is_alive() for t in threading.enumerate())


def main(args: list[str] | None = None) -> int:
    return run_node(SmppiControllerNode, args, usage=USAGE, skip_finalization=_still_compiling)


if __name__ == "__main__":
    raise SystemExit(main())
