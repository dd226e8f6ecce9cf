"""Scripted drive over the real ROS graph: simulator, PI and profile driver as separate processes.

The simulator runs in lockstep, so the result is the same floats as the in-process run of
:mod:`dpm_ros.experiments.scripted_drive` regardless of CPU speed.  A :class:`GraphMonitor` in this
process records every topic; the simulator waits for it (``wait_for_subscribers``) before the first
step so nothing is missed, and stops itself after ``max_duration``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from dpm_ros.control.profile import ScriptedProfile
from dpm_ros.experiments.drive_log import DriveLog
from dpm_ros.paths import config_file


@dataclass(frozen=True)
class GraphDriveConfig:
    track: str
    profile: ScriptedProfile
    duration: float
    mu: float | None = None
    corner_mu: Sequence[float] | None = None
    log_dir: Path | None = None
    sim_params: dict = field(default_factory=dict)
    startup_timeout: float = 30.0


@dataclass
class GraphDriveResult:
    log: DriveLog
    wall_s: float
    returncodes: dict[str, int]

    @property
    def rt_factor(self) -> float:
        if len(self.log) < 2 or self.wall_s <= 0:
            return 0.0
        return (self.log.rows[-1][0] - self.log.rows[0][0]) / self.wall_s


class GraphDriveError(RuntimeError):
    """The graph did not start or did not finish; the message names the node logs."""


def _profile_file(profile: ScriptedProfile, folder: Path) -> Path:
    import yaml

    path = folder / f"profile_{profile.name}.yaml"
    pts = [[t, s, v] for t, s, v in zip(profile.t, profile.steer, profile.v_des)]
    path.write_text(yaml.safe_dump({"name": profile.name, "points": pts}))
    return path


def run_graph_drive(cfg: GraphDriveConfig) -> GraphDriveResult:
    """Start the graph, drive ``cfg.duration`` simulated seconds, stop it, return the joined log."""
    import tempfile

    from dpm_ros.graph.env import environment, isolated_ros_env
    from dpm_ros.graph.monitor import GraphMonitor
    from dpm_ros.graph.processes import NodeGraph

    log_dir = Path(cfg.log_dir or tempfile.mkdtemp(prefix="dpm_ros_drive_"))
    log_dir.mkdir(parents=True, exist_ok=True)
    env = isolated_ros_env()
    n_steps = round(cfg.duration / 0.1)
    sim_params = {
        "mode": "lockstep",
        "track": cfg.track,
        "max_duration": n_steps * 0.1,  # one step more than logged: its commands close the last row
        "wait_for_subscribers": 3,  # pi_controller, profile_driver and the monitor
        "wait_for_all_outputs": True,
        **({"mu": float(cfg.mu)} if cfg.mu is not None and math.isfinite(cfg.mu) else {}),
        **({"corner_mu": [float(v) for v in cfg.corner_mu]} if cfg.corner_mu else {}),
        **cfg.sim_params,
    }
    with environment(env):  # the monitor lives in this process and must join the same domain
        with GraphMonitor() as mon, NodeGraph(env=env, log_dir=log_dir) as graph:
            graph.start("pi_controller", params_files=[config_file("pi_controller.yaml")])
            graph.start("profile_driver", params_files=[config_file("profile_driver.yaml")],
                        params={"profile": str(_profile_file(cfg.profile, log_dir))})
            # The commanders' publishers reach the monitor before the simulator exists, and the
            # simulator waits for the monitor before t_0: no message of the run is missed.
            if not mon.wait_for_publishers(["steering_cmd", "v_des", "pedal_cmd"], timeout=cfg.startup_timeout):
                raise GraphDriveError(f"pi_controller/profile_driver did not come up; logs in {log_dir}")
            sim = graph.start("vehicle_simulator", params_files=[config_file("vehicle_simulator.yaml")],
                              params=sim_params)
            if not mon.spin_until(lambda: len(mon.odom) > 0, cfg.startup_timeout):
                raise GraphDriveError(f"no odometry within {cfg.startup_timeout:.0f} s; node logs in {log_dir}")
            t0 = time.monotonic()
            budget = cfg.startup_timeout + 10.0 * cfg.duration
            done = mon.spin_until(lambda: not sim.running(), budget)
            wall = time.monotonic() - t0
            mon.spin_for(0.3)  # drain what is in flight
            if not done:
                raise GraphDriveError(f"simulator did not finish {cfg.duration:.0f} s within {budget:.0f} s; "
                                      f"node logs in {log_dir}")
            rcs = graph.stop_all()
            log = join_records(mon, limit=n_steps)
    bad = {k: v for k, v in rcs.items() if v != 0}
    if bad:
        raise GraphDriveError(f"nodes exited with errors {bad}; logs in {log_dir}")
    if len(log) < n_steps:
        raise GraphDriveError(f"recorded {len(log)} of {n_steps} steps completely; logs in {log_dir}")
    return GraphDriveResult(log=log, wall_s=wall, returncodes=rcs)


def join_records(mon, limit: int | None = None) -> DriveLog:
    """One :class:`DriveLog` row per odometry stamp that every other topic answered too."""
    from dpm_ros.graph.monitor import unique_by_stamp

    def by_stamp(key):
        return {r.t_ns: r for r in unique_by_stamp(mon.records[key])}

    steer, vdes, pedal = by_stamp("steering_cmd"), by_stamp("v_des"), by_stamp("pedal_cmd")
    act, front, rear = by_stamp("actuators"), by_stamp("front_axle_wrench"), by_stamp("rear_axle_wrench")
    slip, status = by_stamp("slip_angles"), by_stamp("vehicle_status")
    log = DriveLog()
    for o in unique_by_stamp(mon.records["odom"]):
        ns = o.t_ns
        if not all(ns in d for d in (steer, vdes, pedal, act, front, rear, slip, status)):
            continue
        st = status[ns].values
        log.append(t=ns * 1e-9, x=o.x, y=o.y, yaw=o.yaw, vx=o.vx, vy=o.vy, r=o.r,
                   steer_cmd=steer[ns].steer, v_des=vdes[ns].v_des, throttle_cmd=pedal[ns].throttle,
                   brake_cmd=pedal[ns].brake, steer=act[ns].steer, gear=act[ns].gear,
                   engine_rpm=float(st["engine_rpm"]), fy_front=front[ns].fy, fy_rear=rear[ns].fy,
                   alpha_front=slip[ns].alpha_front, alpha_rear=slip[ns].alpha_rear,
                   mu_min=min(float(st[f"mu_{w}"]) for w in ("fl", "fr", "rl", "rr")))
        if limit is not None and len(log) >= limit:
            break
    return log
