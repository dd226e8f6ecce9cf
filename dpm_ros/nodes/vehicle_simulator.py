"""vehicle_simulator: the ROS shell of :class:`dpm_ros.vehicle.VehicleSimulator` and the clock source.

Publishes ``/clock`` then ``vehicle/odom``, ``vehicle/actuators`` and the ground truth once per
control step (stamp = sim time t_k) and consumes ``vehicle/steering_cmd`` and ``vehicle/pedal_cmd``.

Modes (``mode`` parameter):

* ``realtime`` – a steady wall timer at ``rate_hz × speed_factor`` steps with the latest commands.
* ``lockstep`` – after publishing odom(t_k) the simulator waits until every input in
  ``lockstep_inputs`` has a message stamped t_k, then steps; results do not depend on CPU speed.
  While waiting it republishes odom(t_k) every ``lockstep_resend`` wall seconds; after
  ``lockstep_timeout`` wall seconds it steps with the held command (never at t_0: the first step
  waits for the first commands).  See ``msg_docs/lockstep.md``.

In both modes a command older than ``command_timeout`` sim seconds is replaced by the car's own
failsafe (:class:`dpm_ros.control.safe_stop.CarFailsafe`, msg_docs/failsafe.md): stale pedals
brake at ``failsafe_decel`` m/s² (jerk-limited, brake pedal from feedback on the measured
deceleration, ``failsafe_hold_brake`` at standstill); stale steering holds the path curvature of
the moment the commands stopped and damps yaw rate beyond it.  The node never uses sim time itself.
Command stamps follow :mod:`dpm_ros.stamps` against the simulator's own time: a command stamped
after the current state is refused (it answers nothing published and would otherwise be held,
making every later command look old); one older than the held command is ignored.
"""

from __future__ import annotations

import math
import time
from typing import Any

from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from dpm_ros.nodes import diagnostics
from dpm_ros.nodes.errors import CommandError, NodeConfigError
from dpm_ros.nodes.lifecycle import run_node
from dpm_ros.nodes.messages import (
    GROUND_TRUTH_TYPES,
    actuators_msg,
    clock_msg,
    ground_truth_msgs,
    odometry_msg,
    pedals_from_msg,
    sec_to_ns,
    stamp_to_ns,
    steering_from_msg,
)
from dpm_ros.nodes.node_interface import NodeInterface, interface_spec
from dpm_ros.nodes.params import BOOL, FLOAT_ARRAY, INT, STR_ARRAY, NodeParams, ParamSpec
from dpm_ros.nodes.stamp_shell import StampedInput
from dpm_ros.nodes.topics import (
    CLOCK_QOS,
    SERVICE_RESET,
    TOPIC_CLOCK,
    TOPIC_GT_FRONT_WRENCH,
    TOPIC_GT_REAR_WRENCH,
    TOPIC_GT_SLIP,
    TOPIC_GT_STATUS,
    TOPIC_GT_WHEELS,
)
from dpm_ros.stamps import DEFAULT_WINDOW_NS, Verdict

#: a ~/reset is refused within this much sim time of the episode's start: the nodes' default
#: stamp_window (dpm_ros.stamps), below which time going back to 0 is a late message, not a new timeline
RESET_MIN_EPISODE_NS = DEFAULT_WINDOW_NS

NODE_NAME = "vehicle_simulator"
LOCKSTEP_INPUTS = ("steering", "pedals")

USAGE = """\
usage: vehicle_simulator [--ros-args --params-file config/vehicle_simulator.yaml -p name:=value ...]

Simulates the vehicle and publishes /clock, vehicle/odom, vehicle/actuators and ground_truth/*;
subscribes vehicle/steering_cmd and vehicle/pedal_cmd; service ~/reset (std_srvs/Trigger: a new episode at t = 0).
Parameters: mode (realtime|lockstep), rate_hz, speed_factor, substep, track, mu, corner_mu,
start_x/start_y/start_yaw/start_v, vehicle_config, command_timeout, failsafe_decel, failsafe_jerk,
failsafe_yaw_gain, failsafe_steer_rate, failsafe_hold_brake,
lockstep_timeout, lockstep_resend, lockstep_inputs, publish_ground_truth, publish_clock,
max_duration, sensing, sensing_seed.  See msg_docs/ for the topic contract (sensing: msg_docs/sensing.md).
"""

SPECS = (
    ParamSpec("mode", "realtime", "realtime: wall-timer pacing; lockstep: step when the commands for "
              "the current stamp have arrived", choices=("realtime", "lockstep"), dynamic=False),
    ParamSpec("rate_hz", 10.0, "control / odometry rate", lo=0.0, hi=1000.0, lo_open=True, dynamic=False,
              unit="Hz"),
    ParamSpec("speed_factor", 1.0, "realtime mode: sim seconds per wall second", lo=0.0, hi=1000.0,
              lo_open=True),
    ParamSpec("substep", 0.001, "physics integration step", lo=0.0, hi=0.01, lo_open=True, dynamic=False,
              unit="s"),
    ParamSpec("track", "flat_ground", "track name (config/tracks) or YAML path; applied at start and ~/reset"),
    ParamSpec("mu", math.nan, "road friction everywhere; NaN = the track's own", lo=0.0, hi=2.0,
              lo_open=True, allow_nan=True),
    ParamSpec("corner_mu", [], "one friction value per corner patch; empty (or all NaN) = the track's own",
              kind=FLOAT_ARRAY, lo=0.0, hi=2.0, lo_open=True, allow_nan=True),
    ParamSpec("start_x", math.nan, "start x in map; NaN = track start", allow_nan=True, unit="m"),
    ParamSpec("start_y", math.nan, "start y in map; NaN = track start", allow_nan=True, unit="m"),
    ParamSpec("start_yaw", math.nan, "start heading; NaN = track start", allow_nan=True, unit="rad"),
    ParamSpec("start_v", 0.0, "start longitudinal speed", lo=0.0, hi=100.0, unit="m/s"),
    ParamSpec("vehicle_config", "", "vehicle parameter YAML; '' = config/vehicle.yaml", dynamic=False),
    ParamSpec("command_timeout", 0.5, "a command older than this is replaced by the failsafe",
              lo=0.0, hi=3600.0, lo_open=True, unit="s (sim)"),
    ParamSpec("failsafe_decel", 3.0, "failsafe: deceleration target when pedal commands time out (μ unknown: "
              "conservative)", lo=0.0, hi=15.0, lo_open=True, unit="m/s²"),
    ParamSpec("failsafe_jerk", 6.0, "failsafe: ramp-in of the deceleration", lo=0.0, hi=1000.0, lo_open=True,
              unit="m/s³"),
    ParamSpec("failsafe_yaw_gain", 0.3, "failsafe steering: countersteer per rad/s of yaw rate beyond the path "
              "curvature held", lo=0.0, hi=10.0, unit="rad/(rad/s)"),
    ParamSpec("failsafe_steer_rate", 0.5, "failsafe steering: most change of the angle", lo=0.0, hi=10.0,
              lo_open=True, unit="rad/s"),
    ParamSpec("failsafe_hold_brake", 0.5, "brake pedal before the first command and once the failsafe stopped "
              "the car (< 0.3 m/s)", lo=0.0, hi=1.0),
    ParamSpec("lockstep_timeout", 1.0, "lockstep: wall time to wait for the current step's commands "
              "before stepping with the held command", lo=0.0, hi=3600.0, lo_open=True, unit="s (wall)"),
    ParamSpec("lockstep_resend", 0.1, "lockstep: republish the current odometry this often while waiting",
              lo=0.0, hi=60.0, lo_open=True, unit="s (wall)"),
    ParamSpec("lockstep_inputs", list(LOCKSTEP_INPUTS), "lockstep: inputs that must answer each stamp",
              kind=STR_ARRAY, choices=LOCKSTEP_INPUTS),
    ParamSpec("publish_ground_truth", True, "publish ground_truth/* (evaluation only)", kind=BOOL,
              dynamic=False),
    ParamSpec("publish_clock", True, "publish /clock (this node is the clock source)", kind=BOOL,
              dynamic=False),
    ParamSpec("wait_for_subscribers", 0, "before publishing t_0 wait until vehicle/odom has this many "
              "subscribers (so recorders and monitors miss nothing); realtime: the clock starts then",
              kind=INT, lo=0, hi=1000, dynamic=False),
    ParamSpec("wait_for_all_outputs", False, "with wait_for_subscribers, also wait until every "
              "other output (actuators, ground truth) has a subscriber", kind=BOOL, dynamic=False),
    ParamSpec("max_duration", 0.0, "stop and exit 0 after this much sim time; 0 = unlimited", lo=0.0,
              unit="s (sim)"),
    ParamSpec("sensing", "ideal", "odometry sensing preset (config/sensing.yaml: ideal, rtk_ins, consumer_ins, "
              "wheel_imu_ekf) or file.yaml[:name]: noise, bias, latency, drops (msg_docs/sensing.md)", dynamic=False),
    ParamSpec("sensing_seed", 0, "seed of the sensing model's noise, jitter and drops", kind=INT, lo=0,
              hi=2 ** 31 - 1, dynamic=False),
    interface_spec(),
)

#: ground-truth topic (topics.TOPIC_GT_*) -> its key in the interface file
_GT_KEYS = {TOPIC_GT_FRONT_WRENCH: "front_axle_wrench", TOPIC_GT_REAR_WRENCH: "rear_axle_wrench",
            TOPIC_GT_SLIP: "slip_angles", TOPIC_GT_WHEELS: "wheels", TOPIC_GT_STATUS: "vehicle_status"}


def _refuse_sim_time(name: str, value: Any) -> str | None:
    if name == "use_sim_time" and value is True:
        return "use_sim_time: the vehicle simulator is the clock source and cannot run on sim time"
    return None


class VehicleSimulatorNode(Node):
    """See the module docstring."""

    NODE_NAME = NODE_NAME

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        if self.get_parameter("use_sim_time").value:
            self.get_logger().warning("use_sim_time ignored: the simulator is the clock source")
            self.set_parameters([self._param_false("use_sim_time")])
        self.params = NodeParams(self, SPECS, check_all=self._check_all, on_change=self._on_change,
                                 extra_check=_refuse_sim_time)
        p = self.params
        self.mode: str = p["mode"]
        self.rate_hz: float = p["rate_hz"]
        self.dt_ns = sec_to_ns(1.0 / self.rate_hz)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.finished = Future()
        self.exit_code = 0

        from dpm_ros.vehicle import VehicleSimulator, load_vehicle_params

        cfg = p["vehicle_config"] or None
        try:
            self.vehicle_params = load_vehicle_params(cfg)
        except (ValueError, OSError) as err:
            raise NodeConfigError(f"vehicle_config {cfg or '(default)'}: {err}") from None
        try:
            self.max_steer = float(self.vehicle_params["steering.max_angle"])
        except (KeyError, TypeError, ValueError):
            self.max_steer = math.inf
        track = self._load_track()
        try:
            self.sim = VehicleSimulator(self.vehicle_params, track, control_dt=1.0 / self.rate_hz,
                                        substep=p["substep"])
            self.sim.reset(pose=self._start_pose(track), vx=p["start_v"])
        except ValueError as err:
            raise NodeConfigError(f"simulator: {err}") from None
        self.track = track
        self._offset_ns = 0
        from dpm_ros.vehicle.sensing import SensingConfigError, SensingModel, load_sensing

        try:   # odometry as a state estimator reports it; ground truth stays exact (msg_docs/sensing.md)
            self.sensing = SensingModel(load_sensing(p["sensing"]), seed=p["sensing_seed"], dt=1.0 / self.rate_hz)
        except SensingConfigError as err:
            raise NodeConfigError(str(err)) from None
        self._odom_msg: Odometry | None = None      # the odometry message published last (resent while waiting)
        self._awaited_ns: int | None = None         # lockstep: the stamp this step's commands must answer
        self._sensed_ns: int | None = None          # the sim time the sensing model last measured

        # publishers / subscriptions / service
        self.pub_clock = self.create_publisher(ClockMsg, TOPIC_CLOCK, CLOCK_QOS) if p["publish_clock"] else None
        self.io = io = NodeInterface(self, p["interface"])
        self.pub_odom = io.pub(Odometry, "odom")
        self.pub_act = io.pub(JointState, "actuators")
        self.pub_gt: dict[str, Any] = {}
        if p["publish_ground_truth"]:
            self.pub_gt = {topic: io.pub(t, _GT_KEYS[topic]) for topic, t in GROUND_TRUTH_TYPES.items()}
        self.subs = {
            "steering": io.sub(JointState, "steering_cmd", self._on_steering),
            "pedals": io.sub(JointState, "pedal_cmd", self._on_pedals),
        }
        self.create_service(Trigger, SERVICE_RESET, self._on_reset)
        self.health = diagnostics.Reporter(self, f"{NODE_NAME}/failsafe")  # /diagnostics: the car's failsafe

        # held commands: value, stamp of the message, sim time it arrived
        now = self.now_ns
        self.steer = 0.0
        self.throttle = 0.0
        self.brake = p["failsafe_hold_brake"]
        self.cmd_stamp = {"steering": -1, "pedals": -1}
        self.cmd_rx = {"steering": now, "pedals": now}
        self.have_cmd = {"steering": False, "pedals": False}
        self.stale = {"steering": False, "pedals": False}
        # the stamp protocol on commands: against the sim's own time, nothing ahead of it (dpm_ros.stamps)
        self.cmd_inputs = {"steering": StampedInput(self, "steering command", 1.0),
                           "pedals": StampedInput(self, "pedal command", 1.0)}
        self._refresh_settings()

        # lockstep bookkeeping
        self._started = self.mode == "realtime"
        self._stepped = False  # lockstep: no timeout before the very first step
        self._logged_wait = False
        self._wait_since = time.monotonic()
        self._last_send = time.monotonic()
        self._timer = None
        if not self.wait_for_subscribers:
            # gated (wait_for_subscribers > 0): t_0 goes out once every reader is matched (the gate publishes
            # it), not before: published before a recorder matched, it (and its resends) could never be in the bag
            self._publish()
        if self.mode == "realtime":
            if self.wait_for_subscribers:
                self._timer = self.create_timer(0.01, self._realtime_gate, clock=self._steady)
            else:
                self._make_realtime_timer()
            self.get_logger().info(
                f"realtime at {self.rate_hz:g} Hz x {self.speed_factor:g}, track {self.track.name}")
        else:
            period = max(0.002, min(0.02, self.lockstep_resend / 2.0, self.lockstep_timeout / 4.0))
            self._timer = self.create_timer(period, self._lockstep_poll, clock=self._steady)
            self.get_logger().info(
                f"lockstep at {self.rate_hz:g} Hz on {', '.join(self.lockstep_inputs) or '(no inputs)'}, "
                f"track {self.track.name}")

    # ---- parameters ---------------------------------------------------------------------------
    @staticmethod
    def _param_false(name: str) -> Any:
        from rclpy.parameter import Parameter

        return Parameter(name, Parameter.Type.BOOL, False)

    @staticmethod
    def _check_all(v: dict[str, Any]) -> str | None:
        if v["substep"] > 1.0 / v["rate_hz"] + 1e-12:
            return f"substep {v['substep']} s must not exceed the control period 1/rate_hz = {1.0 / v['rate_hz']} s"
        return None

    def _refresh_settings(self) -> None:
        p = self.params
        self.speed_factor = p["speed_factor"]
        self.command_timeout_ns = sec_to_ns(p["command_timeout"])
        from dpm_ros.control.safe_stop import CarFailsafe, SafeStopConfig, pedal_per_decel

        cfg = SafeStopConfig(decel=p["failsafe_decel"], jerk=p["failsafe_jerk"], yaw_gain=p["failsafe_yaw_gain"],
                             steer_rate=p["failsafe_steer_rate"],
                             max_steer=self.max_steer if math.isfinite(self.max_steer) else 1.0)
        if getattr(self, "failsafe", None) is None:
            vp = self.vehicle_params
            self.failsafe = CarFailsafe(cfg, pedal_per_decel(vp["chassis.mass"], vp["wheels.radius"],
                                                             vp["brakes.max_torque"]))
        self.failsafe.stop.config = cfg              # a stop in progress goes on with the new values
        self.failsafe.hold_brake = p["failsafe_hold_brake"]
        self.lockstep_timeout = p["lockstep_timeout"]
        self.lockstep_resend = p["lockstep_resend"]
        self.lockstep_inputs = tuple(dict.fromkeys(p["lockstep_inputs"]))
        self.wait_for_subscribers = int(p["wait_for_subscribers"])
        self.wait_for_all_outputs = bool(p["wait_for_all_outputs"])
        self.max_duration_ns = sec_to_ns(p["max_duration"])

    def _on_change(self, names: set[str]) -> None:
        old_factor = self.speed_factor
        self._refresh_settings()
        if self.mode == "realtime" and self.speed_factor != old_factor:
            self._make_realtime_timer()

    def _make_realtime_timer(self) -> None:
        if self._timer is not None:
            self.destroy_timer(self._timer)
        self._timer = self.create_timer(1.0 / (self.rate_hz * self.speed_factor), self._realtime_tick,
                                        clock=self._steady)

    def _load_track(self) -> Any:
        from dpm_ros.track import load_track

        p = self.params
        mu = p["mu"]
        corner = p["corner_mu"]
        corner_mu = None if not corner or all(math.isnan(v) for v in corner) else corner
        try:
            return load_track(p["track"], mu=None if math.isnan(mu) else mu, corner_mu=corner_mu)
        except ValueError as err:
            raise NodeConfigError(str(err)) from None

    def _start_pose(self, track: Any) -> tuple[float, float, float]:
        p = self.params
        given = (p["start_x"], p["start_y"], p["start_yaw"])
        return tuple(float(d) if math.isnan(g) else float(g) for g, d in zip(given, track.start_pose))

    # ---- time ---------------------------------------------------------------------------------
    @property
    def now_ns(self) -> int:
        """Published sim time of the current state (back to 0 at a ``~/reset``: a new episode)."""
        return self._offset_ns + sec_to_ns(self.sim.time)

    # ---- commands -----------------------------------------------------------------------------
    def _command_back(self, which: str) -> None:
        self.cmd_rx[which] = self.now_ns
        self.have_cmd[which] = True
        if self.stale[which]:
            self.stale[which] = False
            self.get_logger().info(f"{'pedal' if which == 'pedals' else which} commands back")

    def _admitted(self, which: str, msg: JointState) -> bool:
        """The stamp protocol on a command (dpm_ros.stamps): one stamped after the current sim time
        answers no published state and is refused (it would be held and make every later command look
        old); one older than the command held is late and ignored (never step backwards)."""
        ns = stamp_to_ns(msg.header.stamp)
        verdict = self.cmd_inputs[which].check(ns, clock_ns=self.now_ns, future_ns=0)
        if verdict is Verdict.LATE:
            self.get_logger().warning(f"ignored out-of-order {which} command stamped {ns * 1e-9:.3f} s "
                                      f"(holding {self.cmd_stamp[which] * 1e-9:.3f} s)", throttle_duration_sec=2.0)
        return verdict not in (Verdict.LATE, Verdict.FUTURE)

    def _on_steering(self, msg: JointState) -> None:
        try:
            steer = steering_from_msg(msg)
        except CommandError as err:
            self.get_logger().warning(f"rejected steering_cmd: {err}", throttle_duration_sec=2.0)
            return
        if not self._admitted("steering", msg):
            return
        self.steer = max(-self.max_steer, min(self.max_steer, steer))
        self.cmd_stamp["steering"] = stamp_to_ns(msg.header.stamp)
        self._command_back("steering")
        self._lockstep_try()

    def _on_pedals(self, msg: JointState) -> None:
        try:
            pedals = pedals_from_msg(msg)
        except CommandError as err:
            self.get_logger().warning(f"rejected pedal_cmd: {err}", throttle_duration_sec=2.0)
            return
        if not self._admitted("pedals", msg):
            return
        self.throttle, self.brake = pedals
        self.cmd_stamp["pedals"] = stamp_to_ns(msg.header.stamp)
        self._command_back("pedals")
        self._lockstep_try()

    def _applied_command(self) -> tuple[float, float, float]:
        """(steer, throttle, brake) for the next step: the held commands, the failsafe for stale ones."""
        now = self.now_ns
        for which in ("steering", "pedals"):
            age = now - self.cmd_rx[which]
            if age > self.command_timeout_ns and not self.stale[which]:
                self.stale[which] = True
                what = "no" if not self.have_cmd[which] else "stale"
                label = "pedal" if which == "pedals" else which
                cfg = self.failsafe.stop.config
                action = (f"failsafe stop at {cfg.decel:g} m/s² (throttle 0, brake on measured deceleration)"
                          if which == "pedals" else "failsafe steering (path curvature held, yaw rate damped)")
                self.get_logger().warning(
                    f"{what} {label} commands for {age * 1e-9:.2f} s (sim, command_timeout "
                    f"{self.command_timeout_ns * 1e-9:g} s): {action}")
        o = self.sim.observation
        stale = [w for w in ("pedals", "steering") if self.stale[w]]
        self.health.report(now, diagnostics.DiagnosticStatus.WARN if stale else diagnostics.DiagnosticStatus.OK,
                           f"failsafe: stale {' and '.join(stale)}" if stale else "ok",
                           (("stale_pedals", int(self.stale["pedals"])), ("stale_steering", int(self.stale["steering"]))))
        return self.failsafe.command((self.steer, self.throttle, self.brake), self.stale["steering"],
                                     self.stale["pedals"], o.vx, o.vy, o.r, o.ax, o.steer, 1.0 / self.rate_hz)

    # ---- stepping -----------------------------------------------------------------------------
    def _odometry(self, obs: Any, ns: int) -> Odometry:
        return odometry_msg(obs, ns, self.io.frame("map"), self.io.frame("base_link"))

    def _publish(self) -> None:
        ns = self.now_ns
        obs = self.sim.observation
        if self.pub_clock is not None:
            self.pub_clock.publish(clock_msg(ns))
        if ns != self._sensed_ns:  # (t_0 published again once subscribers matched: the same message, no new draw)
            self._sensed_ns = ns
            m = self.sensing.observe(ns, obs)
            self._awaited_ns = None if m is None else m.stamp_ns
            if m is not None:      # ideal: the exact state at once; else the newest measurement due now, if any
                self._odom_msg = self._odometry(m.apply_to(obs), m.stamp_ns)
        if self._awaited_ns is not None and self._odom_msg is not None:
            self.pub_odom.publish(self._odom_msg)
        self.pub_act.publish(actuators_msg(obs, ns, self.io.frame("base_link")))
        if self.pub_gt:
            for topic, msg in ground_truth_msgs(obs, ns, self.track.name).items():
                self.pub_gt[topic].publish(msg)
        self._last_send = time.monotonic()

    def _step(self) -> None:
        if self.finished.done():
            return
        steer, throttle, brake = self._applied_command()
        if not self._stepped:
            self._first_step_wall, self._first_step_sim = time.monotonic(), self.now_ns * 1e-9
        try:
            self.sim.step(steer, throttle, brake)
        except Exception as err:  # noqa: BLE001 - report and stop instead of a traceback loop
            self.get_logger().error(f"simulator step failed at t={self.now_ns * 1e-9:.3f} s: {err}")
            self.exit_code = 1
            self.finished.set_result(True)
            return
        self._stepped = True
        self._publish()
        self._wait_since = time.monotonic()
        if self.max_duration_ns > 0 and self.now_ns >= self.max_duration_ns:
            ran = self.now_ns * 1e-9 - self._first_step_sim
            wall = time.monotonic() - self._first_step_wall
            self.get_logger().info(f"max_duration {self.max_duration_ns * 1e-9:g} s reached: {ran:.1f} s simulated "
                                   f"in {wall:.2f} s wall ({ran / max(wall, 1e-9):.1f} x real time); stopping")
            self.pub_odom.wait_for_all_acked(Duration(seconds=1.0))  # let the last odometry arrive
            self.finished.set_result(True)

    def _realtime_tick(self) -> None:
        self._step()

    def _realtime_gate(self) -> None:
        """Realtime with ``wait_for_subscribers``: the clock starts once the readers are matched."""
        missing = self._missing_subscribers()
        if missing:
            if not self._logged_wait:
                self._logged_wait = True
                self.get_logger().info(f"realtime: waiting for {', '.join(missing)}")
            return
        self.get_logger().info("realtime: every reader matched; running")
        self._publish()
        self._make_realtime_timer()

    def _lockstep_ready(self) -> bool:
        """Commands answer the odometry published at this step (its stamp: the state's time, older than
        now under sensing latency); a step that published none (dropped, still in flight) goes on at once."""
        if self._awaited_ns is None:
            return self._started
        return all(self.cmd_stamp[i] >= self._awaited_ns for i in self.lockstep_inputs)

    def _lockstep_try(self) -> None:
        if self.mode == "lockstep" and self._started and self._lockstep_ready():
            self._step()

    def _missing_subscribers(self) -> list[str]:
        """Outputs still short of subscribers for ``wait_for_subscribers`` (lockstep start gate)."""
        n = self.wait_for_subscribers
        if n <= 0:
            return []
        out = [] if self.pub_odom.get_subscription_count() >= n else [f"{n} subscribers of odometry"]
        others = [self.pub_act, *self.pub_gt.values()]
        if self.wait_for_all_outputs and any(pub.get_subscription_count() < 1 for pub in others):
            out.append("subscribers of every output")
        return out

    def _lockstep_poll(self) -> None:
        if self.finished.done():
            return
        wall = time.monotonic()
        if not self._started:
            missing = [i for i in self.lockstep_inputs if self.subs[i].get_publisher_count() == 0]
            missing += self._missing_subscribers()
            if missing:
                if not self._logged_wait:
                    self._logged_wait = True
                    self.get_logger().info(f"lockstep: waiting for publishers on {', '.join(missing)}")
            else:
                self._started = True
                self._wait_since = wall
                self.get_logger().info("lockstep: all inputs matched; running")
                if self.wait_for_subscribers:
                    self._publish()  # t_0 again, now that every subscriber is matched
                self._lockstep_try()
                if self.finished.done():
                    return
        elif self._lockstep_ready():
            self._step()
            return
        elif self._stepped and wall - self._wait_since > self.lockstep_timeout:
            late = [i for i in self.lockstep_inputs if self.cmd_stamp[i] < (self._awaited_ns or 0)]
            self.get_logger().warning(
                f"lockstep: no {', '.join(late)} command for t={self.now_ns * 1e-9:.3f} s after "
                f"{self.lockstep_timeout:g} s (wall); stepping with the held command",
                throttle_duration_sec=5.0)
            self._step()
            return
        elif not self._stepped and wall - self._wait_since > 5.0:
            self.get_logger().warning("lockstep: waiting for the first commands",
                                      throttle_duration_sec=5.0)
        if wall - self._last_send >= self.lockstep_resend and self._awaited_ns is not None \
                and self._odom_msg is not None:
            self.pub_odom.publish(self._odom_msg)
            self._last_send = wall

    # ---- reset --------------------------------------------------------------------------------
    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """A new episode: the car at the start pose and sim time back at 0 (msg_docs/reset_service.md).

        Time going back is the stamp protocol's signal for "new timeline" (dpm_ros.stamps): every
        node restarts its histories (PI integrator, estimator and controller histories, SMPPI warm
        start, the drivers' profiles) — what a user resetting the episode expects.  It is only
        recognisable when the episode ran longer than the nodes' ``stamp_window``: a reset sooner is
        refused (nothing changes), except at t = 0 itself (a re-sent request: the start again)."""
        ran = self.now_ns
        if 0 < ran <= RESET_MIN_EPISODE_NS:
            response.success = False
            response.message = (f"reset refused: the episode is {ran * 1e-9:.3f} s old, not more than the nodes' "
                                f"stamp_window ({RESET_MIN_EPISODE_NS * 1e-9:g} s): its restart at t = 0 would look "
                                "like a late message, not a new timeline; reset again later")
            self.get_logger().warning(response.message)
            return response
        try:
            track = self._load_track()
            pose = self._start_pose(track)
            self.sim.set_track(track)
            self.sim.reset(pose=pose, vx=self.params["start_v"])
        except (NodeConfigError, ValueError) as err:
            response.success = False
            response.message = f"reset refused: {err}"
            self.get_logger().warning(response.message)
            return response
        self.track = track
        self.failsafe.reset()
        self._offset_ns = 0                         # the episode restarts at t = 0 (now_ns = the physics' time)
        self.sensing.reset()                        # a new drive: the same sensing stream, nothing in flight
        self._sensed_ns = None
        # the old timeline's commands are gone: gates, held commands and their timers as at start-up
        for which in ("steering", "pedals"):
            self.cmd_inputs[which].gate.reset()
            self.cmd_stamp[which] = -1
            self.cmd_rx[which] = 0
            self.have_cmd[which] = False
            self.stale[which] = False
        self.steer, self.throttle, self.brake = 0.0, 0.0, self.params["failsafe_hold_brake"]
        self._stepped = False                       # lockstep: wait for the first commands (no timeout)
        self._publish()
        self._wait_since = time.monotonic()
        response.success = True
        response.message = (f"reset on {track.name} at pose ({pose[0]:.3f}, {pose[1]:.3f}, {pose[2]:.3f}); "
                            f"the episode restarts at t = 0 (was {ran * 1e-9:.3f} s): the nodes restart their "
                            "histories")
        self.get_logger().info(response.message)
        return response


def _compile_kernels() -> None:
    """Build (or load from numba's cache) the physics kernels before the node joins the graph."""
    from dpm_ros.vehicle import VehicleSimulator

    VehicleSimulator().step(0.0, 0.0, 0.0)


def main(args: list[str] | None = None) -> int:
    return run_node(VehicleSimulatorNode, args, usage=USAGE, prepare=_compile_kernels)


if __name__ == "__main__":
    raise SystemExit(main())
