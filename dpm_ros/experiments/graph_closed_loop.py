"""A closed-loop drive over the real ROS graph: simulator (lockstep), PI, DPM estimator, SMPPI
controller and optionally the bag recorder, as separate processes.

The same sequence as :func:`dpm_ros.experiments.closed_loop.run_closed_loop`, message for message,
so the results are equal.  The run ends like the in-process one (laps done, or off the track —
checked on the odometry this process records) and then every node is stopped with SIGINT (the
recorder finalizes its bag).
"""

from __future__ import annotations

import math
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from dpm_ros.experiments.closed_loop import ClosedLoopResult, StopRule, summarize
from dpm_ros.paths import config_file

RECORDED = ("/vehicle/odom", "/vehicle/steering_cmd", "/vehicle/v_des", "/vehicle/pedal_cmd", "/vehicle/actuators",
            "/ground_truth/front_axle_wrench", "/ground_truth/rear_axle_wrench", "/ground_truth/slip_angles",
            "/ground_truth/wheels", "/ground_truth/vehicle_status", "/estimator/front_axle_force",
            "/estimator/rear_axle_force", "/estimator/slip_angles", "/estimator/cornering_stiffness",
            "/controller/predicted_path", "/controller/diagnostics", "/clock")


class GraphLoopError(RuntimeError):
    """The graph did not start or did not finish; the message names the node logs."""


@dataclass(frozen=True)
class GraphLoopConfig:
    track: str
    laps: int
    max_time: float                           # [s sim]
    mu: float | None = None
    corner_mu: tuple[float, ...] | None = None
    controller: dict = field(default_factory=dict)     # smppi_controller parameters over its YAML
    estimator: dict | None = None                      # dpm_estimator parameters; None: no estimator
    bag: Path | None = None                            # record everything here
    log_dir: Path | None = None
    startup_timeout: float = 180.0                     # model load (+ torch.compile) included
    # [s] until the controller answers: a first start compiles its model step (minutes; ~15 on a loaded
    # 2-core machine); a node that dies meanwhile ends the wait at once (graph.guard), so it may be long
    ready_timeout: float = 1800.0
    env: dict | None = None                            # the nodes' environment; None: an isolated local domain
                                                       # (parallel experiment runs must not share one)
    mode: str = "lockstep"                             # realtime: the simulator's wall timer, controller trigger
                                                       # timer, PI on odometry (as `dpm-ros up`); rows hold the
                                                       # command in effect at each odometry
    #: per node label: argv prefix (e.g. ``ip netns exec <ns>``: the node on another host) and env overrides
    node_prefix: dict = field(default_factory=dict)
    node_env: dict = field(default_factory=dict)
    sim_params: dict = field(default_factory=dict)     # vehicle_simulator parameters over the runner's
    #: (sim time [s], action(monitor)): run once when the first odometry at or past that time arrives
    events: tuple = ()
    on_monitor: Callable | None = None                 # called with the monitor once it exists (extra readers)


def run_graph_closed_loop(cfg: GraphLoopConfig, progress: bool = False) -> ClosedLoopResult:
    from dpm_ros.experiments.graph_drive import join_records
    from dpm_ros.graph.env import environment, isolated_ros_env
    from dpm_ros.graph.monitor import DEFAULT_TOPICS, GraphMonitor, unique_by_stamp
    from dpm_ros.graph.processes import NodeGraph
    from dpm_ros.track import load_track

    track = load_track(cfg.track, mu=cfg.mu, corner_mu=cfg.corner_mu)
    if cfg.mode not in ("lockstep", "realtime"):
        raise ValueError(f"mode must be lockstep or realtime, got {cfg.mode!r}")
    realtime = cfg.mode == "realtime"
    if cfg.controller.get("risk_aware") and cfg.estimator is None:
        raise ValueError("risk_aware control needs the estimator (give estimator parameters)")
    log_dir = Path(cfg.log_dir or tempfile.mkdtemp(prefix="dpm_ros_loop_"))
    log_dir.mkdir(parents=True, exist_ok=True)
    env = dict(cfg.env) if cfg.env is not None else isolated_ros_env()
    topics = (*DEFAULT_TOPICS, "cornering_stiffness") if cfg.estimator is not None else DEFAULT_TOPICS
    n_sub = 3 + (cfg.estimator is not None) + (cfg.bag is not None)   # PI, controller, monitor (+ …)
    sim_params = {"mode": cfg.mode, "track": cfg.track, "max_duration": cfg.max_time + 0.1,
                  **({} if realtime else {"wait_for_subscribers": n_sub, "wait_for_all_outputs": True,
                                          "lockstep_timeout": 60.0}),
                  **({"mu": float(cfg.mu)} if cfg.mu is not None and math.isfinite(cfg.mu) else {}),
                  **({"corner_mu": [float(v) for v in cfg.corner_mu]} if cfg.corner_mu else {}),
                  **cfg.sim_params}
    ctrl = {"track": cfg.track, **({"trigger": "timer"} if realtime else {}), **cfg.controller}
    pi = {"trigger": "odom"} if realtime else {}          # realtime: pedals on every odometry (stack.py)
    if realtime:
        topics = (*topics, "controller_status")

    def place(label: str) -> dict:
        return {"prefix": tuple(cfg.node_prefix.get(label, ())), "env": dict(cfg.node_env.get(label, {}))}

    with environment(env):
        with GraphMonitor(topics=topics) as mon, NodeGraph(env=env, log_dir=log_dir) as graph:
            graph.guard(mon)        # a node that dies (at start or mid-run) ends the run at once, by name
            if cfg.on_monitor is not None:
                cfg.on_monitor(mon)
            rec = None
            if cfg.bag is not None:
                rec = graph.start("bag_recorder", params_files=[config_file("bag_recorder.yaml")],
                                  params={"output": str(cfg.bag), "topics": list(RECORDED), "discovery_period": 0.1,
                                          "compression": "zstd"}, **place("bag_recorder"))
            graph.start("pi_controller", params_files=[config_file("pi_controller.yaml")], params=pi,
                        **place("pi_controller"))
            if cfg.estimator is not None:
                graph.start("dpm_estimator", params_files=[config_file("dpm_estimator.yaml")], params=cfg.estimator,
                            **place("dpm_estimator"))
            ctrl_proc = graph.start("smppi_controller", params_files=[config_file("smppi_controller.yaml")],
                                    params=ctrl, **place("smppi_controller"))
            wanted = ["steering_cmd", "v_des", "pedal_cmd"] + (["cornering_stiffness"] if cfg.estimator is not None else [])
            if not mon.wait_for_publishers(wanted, timeout=max(cfg.startup_timeout, cfg.ready_timeout)):
                raise GraphLoopError(f"the controller graph did not come up; node logs in {log_dir}")
            if rec is not None and not mon.spin_until(
                    lambda: all(mon.count_subscribers(t) >= 1 for t in ("/vehicle/steering_cmd", "/vehicle/v_des")),
                    cfg.startup_timeout):
                raise GraphLoopError(f"the recorder did not subscribe; node logs in {log_dir}")
            if realtime:   # the simulator does not wait in realtime: start it once the controller is ready
                def ready() -> bool:       # its latched controller/status names its pid once ready
                    return any(r.values.get("smppi_controller/ready/pid") == str(ctrl_proc.pid)
                               and r.values.get("smppi_controller/ready/ready") == "true"
                               for r in mon.records["controller_status"])

                if not mon.spin_until(ready, max(cfg.startup_timeout, cfg.ready_timeout)):
                    raise GraphLoopError(f"the controller did not report ready; node logs in {log_dir}")
            sim = graph.start("vehicle_simulator", params_files=[config_file("vehicle_simulator.yaml")],
                              params=sim_params, **place("vehicle_simulator"))
            if not mon.spin_until(lambda: len(mon.odom) > 0, cfg.startup_timeout):
                raise GraphLoopError(f"no odometry within {cfg.startup_timeout:.0f} s; node logs in {log_dir}")
            first = mon.odom[0]
            rule = StopRule(track, cfg.laps, first.x, first.y)
            seen: set[int] = {first.t_ns}
            state = {"i": 1, "stop_row": None}
            pending = sorted(cfg.events, key=lambda e: e[0])
            n_max = int(round(cfg.max_time / 0.1))
            bar = None
            if progress:
                from tqdm import tqdm

                bar = tqdm(total=n_max, desc=f"graph {cfg.track}", unit="step", leave=False)

            def done() -> bool:
                odom = mon.odom
                while state["i"] < len(odom):
                    rec_ = odom[state["i"]]
                    state["i"] += 1
                    if rec_.t_ns in seen:
                        continue
                    seen.add(rec_.t_ns)
                    while pending and rec_.t_ns >= pending[0][0] * 1e9 - 1e3:
                        pending.pop(0)[1](mon)
                    if bar is not None:
                        bar.update(1)
                    if rule.update(rec_.x, rec_.y) or len(seen) > n_max:
                        state["stop_row"] = len(seen) - 1
                        return True
                return not sim.running()

            t0 = time.monotonic()
            budget = cfg.startup_timeout + 20.0 * cfg.max_time
            finished = mon.spin_until(done, budget)
            wall = time.monotonic() - t0
            if bar is not None:
                bar.close()
            mon.spin_for(0.3)
            rcs = graph.stop_all(timeout=30.0)
            if not finished:
                raise GraphLoopError(f"the drive did not finish within {budget:.0f} s; node logs in {log_dir}")
            n_rows = state["stop_row"] if state["stop_row"] is not None else len(unique_by_stamp(mon.odom)) - 1
            log = join_held(mon, limit=n_rows) if realtime else join_records(mon, limit=n_rows)
            odom_wall = {r.t_ns: r.wall for r in unique_by_stamp(mon.odom)}
            latency = [r.wall - odom_wall[r.t_ns] for r in unique_by_stamp(mon.records["steering_cmd"])
                       if r.t_ns in odom_wall]
            dca = {r.t_ns: r.delta_c_alpha for r in unique_by_stamp(mon.records["cornering_stiffness"])} if cfg.estimator is not None else {}
    bad = {k: v for k, v in rcs.items() if v not in (0, None) and k != "vehicle_simulator"}
    if bad:
        raise GraphLoopError(f"nodes exited with errors {bad}; logs in {log_dir}")
    import numpy as np

    t_ns = [round(t * 1e9) for t in log.column("t")]
    extra = {"delta_c_alpha": np.array([dca.get(t, math.nan) for t in t_ns]), "wall_s": wall, "log_dir": str(log_dir),
             # odometry received -> steering command received, both seen by this process's monitor [s]
             "state_to_command_s": np.asarray(latency)}
    return summarize(log, track, rule, extra=extra)


def join_held(mon, limit: int | None = None):
    """Realtime rows: one per odometry stamp with the commands in effect then (the newest that had
    arrived, by wall time, at this process); the simulator's own outputs share the odometry's stamp."""
    from dpm_ros.experiments.drive_log import DriveLog
    from dpm_ros.experiments.graph_drive import SIM_OUTPUTS, append_row, records_by_stamp
    from dpm_ros.graph.monitor import unique_by_stamp

    sim = {k: records_by_stamp(mon, k) for k in SIM_OUTPUTS}
    cmds = {k: list(mon.records[k]) for k in ("steering_cmd", "v_des", "pedal_cmd")}
    idx = dict.fromkeys(cmds, 0)
    held = {"steering_cmd": 0.0, "v_des": 0.0, "pedal_cmd": (0.0, 0.0)}
    log = DriveLog()
    for o in unique_by_stamp(mon.records["odom"]):
        for key, recs in cmds.items():
            while idx[key] < len(recs) and recs[idx[key]].wall <= o.wall:
                r = recs[idx[key]]
                held[key] = r.steer if key == "steering_cmd" else r.v_des if key == "v_des" else (r.throttle, r.brake)
                idx[key] += 1
        if not all(o.t_ns in d for d in sim.values()):
            continue
        append_row(log, o, sim, held["steering_cmd"], held["v_des"], held["pedal_cmd"])
        if limit is not None and len(log) >= limit:
            break
    return log
