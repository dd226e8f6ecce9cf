"""Fault cases over the real graph: nodes as processes, this process as monitor / injector /
stand-in simulator, lockstep wherever the result would otherwise depend on load.

stamps      a future-stamped odometry into a recorded lockstep loop; a 10x odometry burst and a
            backward time jump against the SMPPI controller and PI
supervisor  SIGTERM / SIGHUP / SIGINT-in-the-background to ``dpm-ros up --record``; SIGKILL of the
            estimator, controller and PI under ``up``; a foreign publisher on the command topics
controller  an iteration with no finite cost (the core); non-finite odometry into the controller node;
            the commander killed mid-corner (the safe stop)
"""

from __future__ import annotations

import math
import os
import re
import signal
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path

from dpm_ros.faults.measure import RssWatch, group_pids
from dpm_ros.faults.report import FaultResult
from dpm_ros.faults.up_process import STOP_TIMEOUT, UpProcess, left_running, write_up_config

DT_NS = 100_000_000
SPEED = 8.0
RECORDED = ("/vehicle/odom", "/vehicle/steering_cmd", "/vehicle/v_des", "/vehicle/pedal_cmd")
Case = Callable[[Path, Mapping[str, str]], FaultResult]


def _named(name: str, fn: Callable[[Path, Mapping[str, str]], FaultResult]) -> Case:
    fn.__name__ = name
    return fn


def _config(name: str) -> Path:
    from dpm_ros.paths import config_file

    return config_file(name)


def _profile(folder: Path, points: Sequence[tuple[float, float, float]], name: str = "cruise") -> Path:
    path = folder / f"{name}.yaml"
    path.write_text(f"name: {name}\npoints:\n" + "\n".join(f"  - [{t}, {s}, {v}]" for t, s, v in points) + "\n")
    return path


def odom_msg(ns: int, x: float = 0.0, vx: float = SPEED, vy: float = 0.0, r: float = 0.0):
    from nav_msgs.msg import Odometry

    from dpm_ros.nodes.messages import ns_to_stamp

    msg = Odometry()
    msg.header.stamp = ns_to_stamp(ns)
    msg.header.frame_id, msg.child_frame_id = "map", "base_link"
    msg.pose.pose.position.x = x
    msg.pose.pose.orientation.w = 1.0
    msg.twist.twist.linear.x = vx
    msg.twist.twist.linear.y = vy
    msg.twist.twist.angular.z = r
    return msg


def _bag_stamps(bag: Path, topic: str) -> list[int]:
    """Header stamps [ns] of ``topic`` in the bag, in file order."""
    from dpm_ros.bag import BagReader

    out = []
    with BagReader(bag) as reader:
        for msg in reader.messages(topics=[topic]):
            s = reader.decode(msg).header.stamp
            out.append(s.sec * 1_000_000_000 + s.nanosec)
    return out


def _tracebacks(logs: Mapping[str, str]) -> list[str]:
    return [k for k, v in logs.items() if "Traceback (most recent call last)" in v]


class _Watch(RssWatch):
    """Peak RSS over the process groups of a NodeGraph's nodes."""

    def __init__(self, graph) -> None:
        super().__init__(lambda: [pid for p in list(graph.processes) for pid in group_pids(p.pgid)], period_s=0.25)


# ---- stamps ---------------------------------------------------------------------------------------
def future_stamp(work: Path, env: Mapping[str, str]) -> FaultResult:
    from nav_msgs.msg import Odometry

    from dpm_ros.graph.env import environment
    from dpm_ros.graph.monitor import GraphMonitor, unique_by_stamp
    from dpm_ros.graph.processes import NodeGraph
    from dpm_ros.nodes.topics import STATE_QOS, TOPIC_ODOM

    duration = 30.0
    profile = _profile(work, [(0.0, 0.0, SPEED), (duration, 0.0, SPEED)])
    bag = work / "bag"
    t0 = time.monotonic()
    with environment(env), GraphMonitor(topics=("odom",)) as mon, \
            NodeGraph(env=env, log_dir=work / "logs") as graph, _Watch(graph) as watch:
        inject = mon.create_publisher(Odometry, TOPIC_ODOM, STATE_QOS)
        rec = graph.start("bag_recorder", params_files=[_config("bag_recorder.yaml")],
                          params={"output": str(bag), "topics": list(RECORDED), "discovery_period": 0.1})
        pi = graph.start("pi_controller", params_files=[_config("pi_controller.yaml")])
        drv = graph.start("profile_driver", params_files=[_config("profile_driver.yaml")],
                          params={"profile": str(profile)})
        if not mon.wait_for_matched(inject, ("pi_controller", "profile_driver", "bag_recorder"), 120.0):
            raise RuntimeError(f"the graph did not come up; logs in {graph.log_dir}")
        sim = graph.start("vehicle_simulator", params_files=[_config("vehicle_simulator.yaml")],
                          params={"mode": "lockstep", "track": "flat_ground", "max_duration": duration,
                                  "wait_for_subscribers": 4, "lockstep_timeout": 30.0})
        mon.spin_until(lambda: bool(mon.odom) and mon.odom[-1].t_ns >= 5 * 10**9, 120.0)
        t_inject = mon.odom[-1].t_ns if mon.odom else 0
        bogus = t_inject + 10**6 * 10**9
        inject.publish(odom_msg(bogus, x=40.0))
        mon.spin_until(lambda: not sim.running(), 180.0)
        mon.spin_for(0.5)
        odom = [r for r in unique_by_stamp(mon.odom) if r.t_ns != bogus]
        rcs = graph.stop_all(timeout=30.0)
        logs = graph.logs()
    written = set(_bag_stamps(bag, "/vehicle/odom")) - {bogus}
    expected = set(range(0, round(duration * 1e9) + 1, DT_NS))
    received = {r.t_ns for r in odom}
    after = [r.vx for r in odom if r.t_ns >= t_inject + 3 * 10**9]
    v_min = min(after) if after else math.nan
    sim_log = logs.get("vehicle_simulator", "")
    frozen = "out-of-order" in sim_log or "stepping with the held command" in sim_log
    ok = (received == expected and written >= received and not frozen and v_min > SPEED - 0.5
          and all(rc == 0 for rc in rcs.values()) and not _tracebacks(logs)
          and "refused odometry stamped" in logs.get("pi_controller", ""))
    observed = (f"{len(received)}/{len(expected)} steps, min speed after {v_min:.2f} m/s, "
                f"{'simulator froze' if frozen else 'no failsafe'}, refusals logged by PI and driver: "
                f"{'refused odometry stamped' in pi.log()}/{'refused odometry stamped' in drv.log()}, exits {rcs}")
    return FaultResult("odometry stamped 10^6 s ahead into a recorded lockstep loop", "stamps",
                       "refused and counted; the loop steps every period to the end at speed; the bag holds every "
                       "published state", observed, ok, time.monotonic() - t0, watch.peak_mb,
                       {"published": len(expected), "received": len(received), "written": len(written),
                        "recorder_exit": rcs.get(rec.label)})


class StandInSimulator:
    """This process as a lockstep simulator: /clock + odometry, waits for both answers, re-sends."""

    def __init__(self, mon) -> None:
        from nav_msgs.msg import Odometry
        from rosgraph_msgs.msg import Clock

        from dpm_ros.nodes.topics import CLOCK_QOS, STATE_QOS, TOPIC_CLOCK, TOPIC_ODOM

        self.mon = mon
        self.pub_odom = mon.create_publisher(Odometry, TOPIC_ODOM, STATE_QOS)
        self.pub_clock = mon.create_publisher(Clock, TOPIC_CLOCK, CLOCK_QOS)

    def send(self, ns: int, **state) -> None:
        from dpm_ros.nodes.messages import clock_msg

        self.pub_clock.publish(clock_msg(ns))
        self.pub_odom.publish(odom_msg(ns, x=ns * 1e-9 * SPEED, **state))

    def answered(self, ns: int, after: float) -> bool:
        return any(r.t_ns == ns and r.wall >= after for r in self.mon.steering_cmd) and \
            any(r.t_ns == ns and r.wall >= after for r in self.mon.pedal_cmd)

    def step(self, ns: int, timeout: float, **state) -> float | None:
        """Publish ``ns`` (re-sent every 0.1 s) until both answers for it are in; the wall latency."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            self.send(ns, **state)
            if self.mon.spin_until(lambda: self.answered(ns, t0), timeout=0.1):
                return time.monotonic() - t0
        return None


def _controller_and_pi(graph, **ctrl):
    params = {"compile": False, "samples": 512, "track": "flat_ground", "publish_track": False, **ctrl}
    return (graph.start("smppi_controller", params_files=[_config("smppi_controller.yaml")], params=params),
            graph.start("pi_controller", params_files=[_config("pi_controller.yaml")]))


def burst_and_jump(work: Path, env: Mapping[str, str]) -> FaultResult:
    from dpm_ros.graph.env import environment
    from dpm_ros.graph.monitor import GraphMonitor
    from dpm_ros.graph.processes import NodeGraph

    t0 = time.monotonic()
    with environment(env), GraphMonitor(topics=("steering_cmd", "pedal_cmd")) as mon, \
            NodeGraph(env=env, log_dir=work / "logs") as graph, _Watch(graph) as watch:
        sim = StandInSimulator(mon)
        ctrl, pi = _controller_and_pi(graph)
        if not (mon.wait_for_publishers(("steering_cmd", "pedal_cmd"), timeout=180.0)
                and mon.spin_until(lambda: sim.pub_odom.get_subscription_count() >= 2, 60.0)):
            raise RuntimeError(f"controller and PI did not come up; logs in {graph.log_dir}")
        ns, normal, after, jumped = 0, [], [], []
        for _ in range(10):
            normal.append(sim.step(ns, 30.0))
            ns += DT_NS
        t_burst = time.monotonic()
        for k in range(300):                               # 3 s of odometry at 100 Hz
            sim.send(ns + k * DT_NS // 10)
            mon.spin_until(lambda: False, timeout=max(0.0, t_burst + (k + 1) * 0.01 - time.monotonic()))
        ns += 300 * DT_NS // 10
        for _ in range(5):
            after.append(sim.step(ns, 3.0))
            ns += DT_NS
        for k in range(10):                                # time goes back to 0
            jumped.append(sim.step(k * DT_NS, 5.0))
        rcs = graph.stop_all()
        logs = graph.logs()
        burst = set(range(10 * DT_NS, 10 * DT_NS + 300 * DT_NS // 10, DT_NS // 10))
        answered_burst = len({r.t_ns for r in mon.steering_cmd if r.t_ns in burst})
    lat_ok = all(v is not None for v in normal) and all(v is not None for v in after + jumped)
    # the plan in flight when the burst ended + the newest state's own plan + a period
    budget = 2 * (max(normal) if lat_ok else 0.0) + 0.2
    ok = (lat_ok and after[0] <= budget and answered_burst < 30
          and all(rc == 0 for rc in rcs.values()) and not _tracebacks(logs)
          and "time went back" in ctrl.log() and "time went back" in pi.log())
    fmt = lambda xs: "/".join("—" if v is None else f"{v:.2f}" for v in xs)  # noqa: E731
    observed = (f"answer latency [s]: normal max {fmt([max([v for v in normal if v is not None] or [math.nan])])}, "
                f"first after the burst {fmt(after[:1])} (budget {budget:.2f}), {answered_burst}/300 burst states "
                f"answered, after the jump back "
                f"{sum(v is not None for v in jumped)}/10 answered; 'time went back' logged by controller/PI: "
                f"{'time went back' in ctrl.log()}/{'time went back' in pi.log()}")
    return FaultResult("10x odometry burst for 3 s, then time back to 0", "stamps",
                       "after the burst the next state is answered within one period + one plan; the jump back "
                       "resets histories and every new stamp is answered", observed, ok, time.monotonic() - t0,
                       watch.peak_mb, {"burst_states": 300, "burst_answered": answered_burst,
                                       "answered_after_jump": sum(v is not None for v in jumped)})


# ---- supervisor -----------------------------------------------------------------------------------
def _up_env(env: Mapping[str, str]) -> dict[str, str]:
    """The case's environment as a user's shell: exported domain and range, no test-session marker."""
    return {k: v for k, v in env.items() if k != "DPM_ROS_ISOLATED_DOMAIN"}


def up_stop_signal(sig: int, background: bool) -> Case:
    name = signal.Signals(sig).name
    where = " started in the background (SIGINT ignored)" if background else ""

    def run(work: Path, env: Mapping[str, str]) -> FaultResult:
        from dpm_ros.graph.env import environment
        from dpm_ros.graph.monitor import GraphMonitor, unique_by_stamp

        t0 = time.monotonic()
        bag = work / "bag"
        up = UpProcess(work, write_up_config(work, record=str(bag)), env=_up_env(env), ignore_sigint=background)
        try:
            with environment(env), GraphMonitor(topics=("odom",)) as mon, \
                    RssWatch(lambda: [p for g in up.all_pids() for p in group_pids(g)], period_s=0.25) as watch:
                started = up.wait_for(r"started vehicle_simulator \(pid \d+\)") is not None
                mon.spin_until(lambda: len(unique_by_stamp(mon.odom)) >= 30, 240.0)
                before = {r.t_ns for r in unique_by_stamp(mon.odom)}
                os.kill(up.proc.pid, sig)
                try:
                    rc = up.proc.wait(STOP_TIMEOUT)
                except Exception:  # noqa: BLE001 - reported below
                    rc = None
            pids = up.all_pids()
            left = left_running(pids, 5.0)
            written = set(_bag_stamps(bag, "/vehicle/odom")) if (bag / "metadata.yaml").exists() else set()
        finally:
            up.cleanup()
        lost = before - written
        ok = started and rc == 0 and len(pids) >= 4 and not left and not lost and f"{name} received" in up.text()
        observed = (f"up exit {rc} after {name}; {len(pids)} node processes, {len(left)} left running; "
                    f"{len(before)} states seen before the signal, {len(lost)} of them missing from the bag")
        return FaultResult(f"{name} to dpm-ros up --record{where}", "supervisor",
                           "every node stopped, no process left, exit 0; the bag holds every state published before "
                           "the signal", observed, ok, time.monotonic() - t0, watch.peak_mb,
                           {"published_before": len(before), "written": len(written), "lost": len(lost)})

    return _named(f"up_{name}{'_background' if background else ''}", run)


def node_killed(label: str) -> Case:
    def run(work: Path, env: Mapping[str, str]) -> FaultResult:
        from dpm_ros.graph.env import environment
        from dpm_ros.graph.monitor import GraphMonitor, unique_by_stamp

        t0 = time.monotonic()
        up = UpProcess(work, write_up_config(work, respawn={"max_restarts": 2, "delay": 0.5}), env=_up_env(env))
        steps_after, said, rc = 0, [], None
        try:
            with environment(env), GraphMonitor(topics=("odom", "steering_cmd")) as mon, \
                    RssWatch(lambda: [p for g in up.all_pids() for p in group_pids(g)], period_s=0.25) as watch:
                up.wait_for(r"started vehicle_simulator \(pid \d+\)")
                mon.spin_until(lambda: len(unique_by_stamp(mon.odom)) >= 10, 240.0)
                pid = up.pids().get(label)
                if pid is None:
                    raise RuntimeError(f"up did not start {label}:\n{up.text()[-2000:]}")
                os.kill(pid, signal.SIGKILL)
                died = up.wait_for(rf"node {label} \(pid {pid}\) died: killed by SIGKILL", 60.0)
                resp = up.wait_for(rf"{label} respawned \(pid (\d+)\)", 60.0, died.end() if died else 0)
                resumed = up.wait_for(rf"loop resumed[^\n]*{label}", 240.0, resp.end() if resp else 0)
                n0 = len(unique_by_stamp(mon.odom))
                mon.spin_until(lambda: len(unique_by_stamp(mon.odom)) >= n0 + 10, 120.0)
                steps_after = len(unique_by_stamp(mon.odom)) - n0
                said = [m.group(0) for m in (died, resp, resumed) if m]
                os.kill(up.proc.pid, signal.SIGINT)
                rc = up.proc.wait(STOP_TIMEOUT)
            left = left_running(up.all_pids(), 5.0)
        finally:
            up.cleanup()
        ok = len(said) == 3 and steps_after >= 10 and rc == 0 and not left
        observed = "; ".join(said) + f"; {steps_after} steps after the resume; up exit {rc}, {len(left)} left running"
        return FaultResult(f"SIGKILL of {label} under dpm-ros up", "supervisor",
                           "the death is reported by name and signal, the node respawned, the loop resumes",
                           observed, ok, time.monotonic() - t0, watch.peak_mb, {"steps_after_resume": steps_after})

    return _named(f"killed_{label}", run)


def foreign_publisher(work: Path, env: Mapping[str, str]) -> FaultResult:
    """Another process publishing on the command topics while the controller never gets ready."""
    from geometry_msgs.msg import TwistStamped
    from sensor_msgs.msg import JointState

    from dpm_ros.graph.env import environment
    from dpm_ros.graph.monitor import GraphMonitor
    from dpm_ros.nodes.topics import STATE_QOS, TOPIC_STEERING, TOPIC_V_DES

    t0 = time.monotonic()
    cfg = write_up_config(work, controller_params={"samples": 0, "compile": False})
    with environment(env), GraphMonitor(topics=()) as mon:
        pubs = [mon.create_publisher(JointState, TOPIC_STEERING, STATE_QOS),
                mon.create_publisher(TwistStamped, TOPIC_V_DES, STATE_QOS)]
        up = UpProcess(work, cfg, env=_up_env(env))
        try:
            deadline = time.monotonic() + 240.0
            while up.proc.poll() is None and time.monotonic() < deadline:
                mon.spin_once(0.1)
            rc = up.proc.poll()
            left = left_running(up.all_pids(), 5.0)
        finally:
            up.cleanup()
    text = up.text()
    named = re.search(r"node smppi_controller \(pid \d+\) died during start-up[^\n]*", text)
    sim_started = "started vehicle_simulator" in text
    ok = bool(pubs) and rc not in (0, None) and named is not None and not sim_started and not left
    observed = (f"up exit {rc}; {named.group(0) if named else 'controller failure not named'}; simulator "
                f"{'started' if sim_started else 'never started'}; {len(left)} left running")
    return FaultResult("foreign publisher on the command topics, controller never ready", "supervisor",
                       "up waits for the controller's own ready report: no simulator, the failure named, exit ≠ 0",
                       observed, ok, time.monotonic() - t0, 0.0)


# ---- controller -----------------------------------------------------------------------------------
def infeasible_iteration(work: Path, env: Mapping[str, str]) -> FaultResult:
    """The core (no graph: there is no way to make every cost infinite from outside the controller)."""
    import torch

    from dpm_ros.mppi.settings import build_controller, load_controller_settings
    from dpm_ros.track import load_track

    t0 = time.monotonic()
    v = load_controller_settings(overrides={"model": "dpm", "samples": 64, "horizon": 10, "compile": False})
    ctl = build_controller(v, load_track("circle"))
    state, pose = (8.0, 0.0, 0.4), (20.0, 0.0, 1.57)
    for k in range(3):
        ctl.step(k * DT_NS, state, pose)
    real = ctl.smppi.costs
    ctl.smppi.costs = lambda traj, ctx: torch.full((traj.px.shape[0],), math.inf, dtype=traj.px.dtype)
    outs = [ctl.step((3 + k) * DT_NS, state, pose) for k in range(3)]
    ctl.smppi.costs = real
    nxt = ctl.step(6 * DT_NS, state, pose)
    finite = all(math.isfinite(o.steer) and math.isfinite(o.v_des) for o in (*outs, nxt))
    finite_plan = bool(torch.isfinite(ctl.smppi.V).all())
    ok = finite and finite_plan and all(o.fallback == "infeasible" for o in outs) and nxt.fallback is None
    observed = (f"fallbacks {[o.fallback for o in outs]}, commands finite {finite}, warm start finite {finite_plan}, "
                f"counted {dict(ctl.fallbacks)}, next finite iteration: fallback {nxt.fallback}")
    return FaultResult("SMPPI iteration with every cost infinite (core)", "controller",
                       "previous plan kept shifted, counted, finite commands; planning resumes", observed, ok,
                       time.monotonic() - t0, 0.0)


def non_finite_odometry(work: Path, env: Mapping[str, str]) -> FaultResult:
    from diagnostic_msgs.msg import DiagnosticArray

    from dpm_ros.graph.env import environment
    from dpm_ros.graph.monitor import GraphMonitor
    from dpm_ros.graph.processes import NodeGraph
    from dpm_ros.nodes.topics import TOPIC_CTRL_DIAG

    t0 = time.monotonic()
    diags: list[tuple[str, int, str]] = []
    with environment(env), GraphMonitor(topics=("steering_cmd", "pedal_cmd", "v_des")) as mon, \
            NodeGraph(env=env, log_dir=work / "logs") as graph, _Watch(graph) as watch:
        for topic in (TOPIC_CTRL_DIAG, "/diagnostics"):
            mon.create_subscription(DiagnosticArray, topic, lambda m, t=topic: diags.extend(
                (t, int.from_bytes(s.level, "little") if isinstance(s.level, bytes) else int(s.level), s.message)
                for s in m.status), 10)
        sim = StandInSimulator(mon)
        ctrl, _ = _controller_and_pi(graph)
        if not (mon.wait_for_publishers(("steering_cmd", "pedal_cmd"), timeout=180.0)
                and mon.spin_until(lambda: sim.pub_odom.get_subscription_count() >= 2, 60.0)):
            raise RuntimeError(f"controller and PI did not come up; logs in {graph.log_dir}")
        for k in range(5):
            sim.step(k * DT_NS, 30.0)
        bad = [sim.step((5 + k) * DT_NS, 5.0, vx=math.nan if k % 2 else math.inf) for k in range(4)]
        good = [sim.step((9 + k) * DT_NS, 5.0) for k in range(3)]
        mon.spin_for(0.5)
        answers = [r for r in mon.records["v_des"] if 5 * DT_NS <= r.t_ns < 9 * DT_NS]
        steer = [r for r in mon.steering_cmd if 5 * DT_NS <= r.t_ns < 9 * DT_NS]
        rcs = graph.stop_all()
        logs = graph.logs()
    finite = bool(answers) and all(math.isfinite(r.v_des) for r in answers) and \
        all(math.isfinite(r.steer) for r in steer)
    error_on = {t for t, level, _ in diags if level >= 2}
    ok = (all(b is not None for b in bad) and all(g is not None for g in good) and finite
          and {TOPIC_CTRL_DIAG, "/diagnostics"} <= error_on
          and all(rc == 0 for rc in rcs.values()) and not _tracebacks(logs))
    msgs = sorted({m for _, level, m in diags if level >= 2})[:2]
    observed = (f"{sum(b is not None for b in bad)}/4 non-finite states answered, commands finite {finite}; "
                f"ERROR status on {sorted(error_on)}: {msgs}; {sum(g is not None for g in good)}/3 good states "
                f"answered after; controller log: {ctrl.log().count('non-finite')} mentions")
    return FaultResult("non-finite odometry into the SMPPI controller node", "controller",
                       "each answered with the documented fallback (finite commands), ERROR with the reason on the "
                       "controller's diagnostics and /diagnostics, normal answers afterwards", observed, ok,
                       time.monotonic() - t0, watch.peak_mb, {"diagnostics": len(diags)})


def commander_killed_mid_corner(work: Path, env: Mapping[str, str]) -> FaultResult:
    from dpm_ros.graph.env import environment
    from dpm_ros.graph.monitor import GraphMonitor
    from dpm_ros.graph.processes import NodeGraph

    t0 = time.monotonic()
    profile = _profile(work, [(0.0, 0.08, 10.0), (60.0, 0.08, 10.0)], "corner")
    with environment(env), GraphMonitor(topics=("odom", "pedal_cmd")) as mon, \
            NodeGraph(env=env, log_dir=work / "logs") as graph, _Watch(graph) as watch:
        graph.start("vehicle_simulator", params_files=[_config("vehicle_simulator.yaml")],
                    params={"mode": "realtime", "speed_factor": 4.0, "track": "flat_ground"})
        graph.start("pi_controller", params_files=[_config("pi_controller.yaml")])
        driver = graph.start("profile_driver", params_files=[_config("profile_driver.yaml")],
                             params={"profile": str(profile)})
        mon.wait_for_publishers(("odom", "pedal_cmd"), timeout=120.0)
        mon.spin_until(lambda: bool(mon.odom) and mon.odom[-1].vx > 9.0, 120.0)
        mon.spin_until(lambda: mon.odom[-1].t_ns > mon.odom[0].t_ns + 60 * DT_NS, 120.0)
        driver.kill()
        t_kill = mon.odom[-1].t_ns
        stopped = mon.spin_until(lambda: mon.odom[-1].vx < 0.1, 120.0)
        rcs = graph.stop_all()
        logs = graph.logs()
    moving = [o for o in mon.odom if o.t_ns >= t_kill and math.hypot(o.vx, o.vy) > 0.1]
    beta = max((abs(math.degrees(math.atan2(o.vy, o.vx))) for o in moving), default=math.nan)
    x0 = next(o for o in mon.odom if o.t_ns >= t_kill)
    drift = max(math.hypot(o.x - x0.x, o.y - x0.y) for o in mon.odom if o.t_ns >= t_kill)
    ok = stopped and beta < 10.0 and rcs.get("vehicle_simulator") == 0 and not _tracebacks(logs)
    observed = f"stopped {stopped}, max |β| {beta:.1f}° while stopping, {drift:.1f} m travelled from the cut"
    return FaultResult("commander SIGKILLed mid-corner at 10 m/s (PI + simulator failsafe)", "controller",
                       "the safe stop: decelerates, |β| < 10°, stops", observed, ok, time.monotonic() - t0,
                       watch.peak_mb)


def graph_cases(groups: Sequence[str]) -> Iterator[Case]:
    if "stamps" in groups:
        yield _named("future_stamp", future_stamp)
        yield _named("burst_and_jump", burst_and_jump)
    if "supervisor" in groups:
        yield up_stop_signal(signal.SIGTERM, background=False)
        yield up_stop_signal(signal.SIGHUP, background=False)
        yield up_stop_signal(signal.SIGINT, background=True)
        for label in ("dpm_estimator", "smppi_controller", "pi_controller"):
            yield node_killed(label)
        yield _named("foreign_publisher", foreign_publisher)
    if "controller" in groups:
        yield _named("infeasible_iteration", infeasible_iteration)
        yield _named("non_finite_odometry", non_finite_odometry)
        yield _named("commander_killed_mid_corner", commander_killed_mid_corner)
