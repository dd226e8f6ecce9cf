"""Scripted drive in-process: simulator + PI low-level loop + a time-based steering/speed profile.

The step order is the one the lockstep ROS graph follows, message for message: the simulator's
state at t_k, the profile's (δ, v_des) for t_k, the PI's pedals for t_k, then one control period.
Times are integer nanoseconds with the nodes' arithmetic (:mod:`dpm_ros.timebase`).
"""

from __future__ import annotations

from dataclasses import dataclass

from dpm_ros.control.pi import PIGains, PISpeedController
from dpm_ros.control.profile import ScriptedProfile
from dpm_ros.experiments.drive_log import DriveLog
from dpm_ros.timebase import ns_to_sec, sec_to_ns
from dpm_ros.track import Track
from dpm_ros.vehicle import VehicleObservation, VehicleParams, VehicleSimulator


@dataclass(frozen=True)
class ScriptedDriveConfig:
    track: Track
    profile: ScriptedProfile
    duration: float
    params: VehicleParams | None = None
    gains: PIGains | None = None
    control_dt: float = 0.1
    substep: float = 0.001


class PiStep:
    """The PI node's arithmetic for one synchronized (odometry, v_des) pair at stamp ``ns``."""

    def __init__(self, gains: PIGains | None, rate_hz: float) -> None:
        self.pi = PISpeedController(gains)
        self.rate_hz = rate_hz
        self.prev_ns: int | None = None

    def __call__(self, ns: int, v_des: float, vx: float) -> tuple[float, float]:
        dt = 1.0 / self.rate_hz if self.prev_ns is None else (ns - self.prev_ns) * 1e-9
        self.prev_ns = ns
        return self.pi.update(v_des, vx, dt)


def log_row(log: DriveLog, t: float, o: VehicleObservation, steer: float, v_des: float, thr: float,
            brk: float) -> None:
    log.append(t=t, x=o.x, y=o.y, yaw=o.yaw, vx=o.vx, vy=o.vy, r=o.r, steer_cmd=steer, v_des=v_des,
               throttle_cmd=thr, brake_cmd=brk, steer=o.steer, gear=o.gear, engine_rpm=o.engine_rpm,
               fy_front=o.fy_front, fy_rear=o.fy_rear, alpha_front=o.alpha_front,
               alpha_rear=o.alpha_rear, mu_min=float(o.mu.min()))


def run_scripted_drive(cfg: ScriptedDriveConfig, progress: bool = False) -> DriveLog:
    """Drive ``cfg.profile`` for ``cfg.duration`` seconds; returns one row per control step."""
    sim = VehicleSimulator(cfg.params, cfg.track, control_dt=cfg.control_dt, substep=cfg.substep)
    obs = sim.reset()
    pi = PiStep(cfg.gains, 1.0 / cfg.control_dt)
    log = DriveLog()
    n = round(cfg.duration / cfg.control_dt)
    steps = range(n)
    if progress:
        from tqdm import tqdm

        steps = tqdm(steps, desc="sim", unit="step")
    ns0 = sec_to_ns(obs.t)
    for _ in steps:
        ns = sec_to_ns(obs.t)
        steer, v_des = cfg.profile((ns - ns0) * 1e-9)
        thr, brk = pi(ns, v_des, obs.vx)
        log_row(log, ns_to_sec(ns), obs, steer, v_des, thr, brk)
        obs = sim.step(steer, thr, brk)
    return log
