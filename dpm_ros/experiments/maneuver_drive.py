"""One maneuver episode in-process: simulator + PI low-level loop + a :mod:`dpm_ros.driving` driver.

The step order and arithmetic are those of the lockstep graph (``vehicle_simulator``,
``pi_controller``, ``maneuver_driver``): the state at t_k, the driver's (δ, v_des) for
``t = (ns_k - ns_0) * 1e-9`` from the odometry floats — yaw read back through the odometry
quaternion as the node does — the PI's pedals for t_k, then one control period.  So a graph run
gives the same floats (see ``test/driving/test_maneuver_graph.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

from dpm_ros.control.pi import PIGains
from dpm_ros.driving.campaign import Episode
from dpm_ros.driving.maneuvers import V_MAX, DriverState, ManeuverDriver, make_driver, yaw_through_quaternion
from dpm_ros.experiments.drive_log import DriveLog
from dpm_ros.experiments.scripted_drive import PiStep, log_row
from dpm_ros.timebase import ns_to_sec, sec_to_ns
from dpm_ros.track import Track
from dpm_ros.vehicle import VehicleObservation, VehicleParams, VehicleSimulator


@dataclass(frozen=True)
class ManeuverDriveConfig:
    """``track`` carries the friction the simulator drives on; the driver gets its geometry only."""

    track: Track
    maneuver: str
    duration: float
    seed: int = 0
    v_max: float = V_MAX
    params: VehicleParams | None = None
    gains: PIGains | None = None
    control_dt: float = 0.1
    substep: float = 0.001


def driver_state(o: VehicleObservation) -> DriverState:
    """What the driver node reads from the odometry message of observation ``o``."""
    return DriverState(float(o.x), float(o.y), yaw_through_quaternion(float(o.yaw)), float(o.vx), float(o.vy),
                       float(o.r))


def run_maneuver_drive(cfg: ManeuverDriveConfig, driver: ManeuverDriver | None = None,
                       progress: bool = False) -> DriveLog:
    """Drive one episode of ``cfg.duration`` seconds; one log row per control step.

    ``driver`` defaults to ``make_driver(cfg.maneuver, cfg.track, cfg.seed, cfg.v_max, cfg.params)``
    (pass one to inspect its internal state afterwards).
    """
    sim = VehicleSimulator(cfg.params, cfg.track, control_dt=cfg.control_dt, substep=cfg.substep)
    if driver is None:
        driver = make_driver(cfg.maneuver, cfg.track, cfg.seed, cfg.v_max, cfg.params)
    obs = sim.reset()
    pi = PiStep(cfg.gains, 1.0 / cfg.control_dt)
    log = DriveLog()
    steps = range(round(cfg.duration / cfg.control_dt))
    if progress:
        from tqdm import tqdm

        steps = tqdm(steps, desc=cfg.maneuver, unit="step")
    ns0 = sec_to_ns(obs.t)
    for _ in steps:
        ns = sec_to_ns(obs.t)
        steer, v_des = driver.command((ns - ns0) * 1e-9, driver_state(obs))
        thr, brk = pi(ns, v_des, obs.vx)
        log_row(log, ns_to_sec(ns), obs, steer, v_des, thr, brk)
        obs = sim.step(steer, thr, brk)
    return log


def run_episode(ep: Episode, gains: PIGains | None = None, params: VehicleParams | None = None,
                progress: bool = False) -> DriveLog:
    """One campaign episode (its track at its friction, its seed) in-process."""
    cfg = ManeuverDriveConfig(track=ep.load_track(), maneuver=ep.maneuver, duration=ep.duration, seed=ep.seed,
                              v_max=ep.v_max, params=params, gains=gains)
    return run_maneuver_drive(cfg, progress=progress)
