"""Scripted drive in-process: simulator + PI low-level loop + a time-based steering/speed profile.

The step order is the one the lockstep ROS graph follows, message for message: the simulator's
state at t_k, the profile's (δ, v_des) for t_k, the PI's pedals for t_k, then one control period.
Times pass through message-stamp quantization (:mod:`dpm_ros.timebase`) like they do on the graph.
"""

from __future__ import annotations

from dataclasses import dataclass

from dpm_ros.control.pi import PIGains, PISpeedController
from dpm_ros.control.profile import ScriptedProfile
from dpm_ros.experiments.drive_log import DriveLog
from dpm_ros.timebase import quantize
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
    """The PI node's arithmetic for one synchronized (odometry, v_des) pair."""

    def __init__(self, gains: PIGains | None, control_dt: float) -> None:
        self.pi = PISpeedController(gains)
        self.control_dt = control_dt
        self.last_t: float | None = None

    def __call__(self, t: float, v_des: float, vx: float) -> tuple[float, float]:
        dt = self.control_dt if self.last_t is None else t - self.last_t
        self.last_t = t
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
    pi = PiStep(cfg.gains, cfg.control_dt)
    log = DriveLog()
    n = round(cfg.duration / cfg.control_dt)
    steps = range(n)
    if progress:
        from tqdm import tqdm

        steps = tqdm(steps, desc="sim", unit="step")
    t0 = quantize(obs.t)
    for _ in steps:
        t = quantize(obs.t)
        steer, v_des = cfg.profile(t - t0)
        thr, brk = pi(t, v_des, obs.vx)
        log_row(log, t, obs, steer, v_des, thr, brk)
        obs = sim.step(steer, thr, brk)
    return log
