"""A drive over the real ROS graph: simulator, PI and a driver node as separate processes.

The driver is ``profile_driver`` with a scripted profile (the default) or any node that answers
odometry with steering and v_des, e.g. ``maneuver_driver`` (``driver`` / ``driver_params``).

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
    """``profile`` is for ``profile_driver``; another ``driver`` takes ``profile=None`` and its
    parameters in ``driver_params`` (on top of ``config/<driver>.yaml`` when that exists)."""

    track: str
    profile: ScriptedProfile | None
    duration: float
    mu: float | None = None
    corner_mu: Sequence[float] | None = None
    log_dir: Path | None = None
    sim_params: dict = field(default_factory=dict)
    startup_timeout: float = 30.0
    driver: str = "profile_driver"
    driver_params: dict = field(default_factory=dict)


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

    from dpm_ros.graph.env import environment, session_env
    from dpm_ros.graph.monitor import GraphMonitor
    from dpm_ros.graph.processes import NodeGraph

    if (cfg.driver == "profile_driver") != (cfg.profile is not None):
        raise ValueError("give a profile exactly when the driver is profile_driver "
                         f"(driver {cfg.driver!r}, profile {getattr(cfg.profile, 'name', None)!r})")
    log_dir = Path(cfg.log_dir or tempfile.mkdtemp(prefix="dpm_ros_drive_"))
    log_dir.mkdir(parents=True, exist_ok=True)
    env = session_env()     # the user's DDS settings, else an isolated local domain
    n_steps = round(cfg.duration / 0.1)
    sim_params = {
        "mode": "lockstep",
        "track": cfg.track,
        "max_duration": n_steps * 0.1,  # one step more than logged: its commands close the last row
        "wait_for_subscribers": 3,  # pi_controller, the driver and the monitor
        "wait_for_all_outputs": True,
        # An experiment must not depend on timing: on a loaded 2-core machine one slow step must
        # not fall back to the held command (the node default of 1 s suits interactive use).
        "lockstep_timeout": 30.0,
        **({"mu": float(cfg.mu)} if cfg.mu is not None and math.isfinite(cfg.mu) else {}),
        **({"corner_mu": [float(v) for v in cfg.corner_mu]} if cfg.corner_mu else {}),
        **cfg.sim_params,
    }
    with environment(env):  # the monitor lives in this process and must join the same domain
        with GraphMonitor() as mon, NodeGraph(env=env, log_dir=log_dir) as graph:
            graph.guard(mon)        # a node that dies (at start or mid-run) ends the run at once, by name
            graph.start("pi_controller", params_files=[config_file("pi_controller.yaml")])
            driver_params = dict(cfg.driver_params)
            if cfg.profile is not None:
                driver_params = {"profile": str(_profile_file(cfg.profile, log_dir)), **driver_params}
            try:
                driver_files = [config_file(f"{cfg.driver}.yaml")]
            except FileNotFoundError:
                driver_files = []
            graph.start(cfg.driver, params_files=[f for f in driver_files if f.is_file()], params=driver_params)
            # The commanders' publishers reach the monitor before the simulator exists, and the
            # simulator waits for the monitor before t_0: no message of the run is missed.
            if not mon.wait_for_publishers(["steering_cmd", "v_des", "pedal_cmd"], timeout=cfg.startup_timeout):
                raise GraphDriveError(f"pi_controller/{cfg.driver} did not come up; logs in {log_dir}")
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


SIM_OUTPUTS = ("actuators", "front_axle_wrench", "rear_axle_wrench", "slip_angles", "vehicle_status")


def records_by_stamp(mon, key: str) -> dict:
    """``mon``'s records of ``key``, one per stamp."""
    from dpm_ros.graph.monitor import unique_by_stamp

    return {r.t_ns: r for r in unique_by_stamp(mon.records[key])}


def append_row(log: DriveLog, o, sim: dict, steer_cmd: float, v_des: float, pedal: tuple[float, float]) -> None:
    """One row: odometry ``o``, the simulator's outputs of its stamp (``sim``: SIM_OUTPUTS -> by stamp) and
    the commands given."""
    ns = o.t_ns
    act, front, rear, slip = (sim[k][ns] for k in SIM_OUTPUTS[:4])
    st = sim["vehicle_status"][ns].values
    log.append(t=ns * 1e-9, x=o.x, y=o.y, yaw=o.yaw, vx=o.vx, vy=o.vy, r=o.r,
               steer_cmd=steer_cmd, v_des=v_des, throttle_cmd=pedal[0], brake_cmd=pedal[1],
               steer=act.steer, gear=act.gear, engine_rpm=float(st["engine_rpm"]), fy_front=front.fy,
               fy_rear=rear.fy, alpha_front=slip.alpha_front, alpha_rear=slip.alpha_rear,
               mu_min=min(float(st[f"mu_{w}"]) for w in ("fl", "fr", "rl", "rr")))


def join_records(mon, limit: int | None = None) -> DriveLog:
    """One :class:`DriveLog` row per odometry stamp that every other topic answered too."""
    from dpm_ros.graph.monitor import unique_by_stamp

    steer, vdes, pedal = (records_by_stamp(mon, k) for k in ("steering_cmd", "v_des", "pedal_cmd"))
    sim = {k: records_by_stamp(mon, k) for k in SIM_OUTPUTS}
    log = DriveLog()
    for o in unique_by_stamp(mon.records["odom"]):
        ns = o.t_ns
        if not all(ns in d for d in (steer, vdes, pedal, *sim.values())):
            continue
        append_row(log, o, sim, steer[ns].steer, vdes[ns].v_des, (pedal[ns].throttle, pedal[ns].brake))
        if limit is not None and len(log) >= limit:
            break
    return log
