"""Closed-loop drives in-process: simulator + PI + (estimator) + SMPPI controller, lockstep order.

Per control step t_k: the simulator's state → the estimator's ΔCα from the history up to x_k →
the controller's (δ, v_des) → the PI's pedals → one period.  The ROS graph in lockstep runs the
same sequence over topics.  A run ends after ``laps`` laps or when the car leaves the track.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from dpm_ros.experiments.drive_log import DriveLog
from dpm_ros.experiments.scripted_drive import PiStep, log_row
from dpm_ros.frames import as_transmitted
from dpm_ros.models.latent_estimator import LatentEstimator
from dpm_ros.mppi.controller import DrivingController
from dpm_ros.timebase import ns_to_sec, sec_to_ns
from dpm_ros.track import Track
from dpm_ros.vehicle import VehicleSimulator


@dataclass
class ClosedLoopResult:
    log: DriveLog
    laps_completed: int
    left_track: bool
    rmse: float                 # [m] lateral tracking error to the centre line (circle: |‖p‖ − R|)
    mean_speed: float           # [m/s]
    seconds_per_step: float
    extra: dict = field(default_factory=dict)


class LapCounter:
    """Counts laps by unwrapped arc length along a closed track."""

    def __init__(self, track: Track, x: float, y: float) -> None:
        self.track = track
        self.s0 = float(track.project(x, y)[0])
        self.prev = self.s0
        self.progress = 0.0

    def update(self, x: float, y: float) -> float:
        s = float(self.track.project(x, y)[0])
        ds = s - self.prev
        half = 0.5 * self.track.length
        if ds < -half:
            ds += self.track.length
        elif ds > half:
            ds -= self.track.length
        self.progress += ds
        self.prev = s
        return self.progress / self.track.length


class StopRule:
    """A run ends when the car leaves the track or completes ``laps`` laps (checked per new state)."""

    def __init__(self, track: Track, laps: int, x: float, y: float) -> None:
        self.track, self.laps = track, laps
        self.counter = LapCounter(track, x, y) if track.closed and track.width is not None else None
        self.lap = 0.0
        self.left = False

    def update(self, x: float, y: float) -> bool:
        """Feed the state after a step; True when the run is over."""
        if self.counter is not None:
            self.lap = self.counter.update(x, y)
        if bool(self.track.is_outside(x, y)):
            self.left = True
        return self.left or (self.counter is not None and self.lap >= self.laps)

    @property
    def laps_completed(self) -> int:
        return int(math.floor(self.lap + 1e-9))


def summarize(log: DriveLog, track: Track, rule: StopRule, seconds_per_step: float = float("nan"),
              extra: dict | None = None) -> ClosedLoopResult:
    """Metrics of a closed-loop drive: lateral RMSE to the centre line, mean speed, laps."""
    x, y = log.column("x"), log.column("y")
    err = np.abs(np.asarray(track.distance_to_centerline(x, y), dtype=np.float64)) if len(x) else np.zeros(0)
    vx = log.column("vx")
    return ClosedLoopResult(log=log, laps_completed=rule.laps_completed, left_track=rule.left,
                            rmse=float(np.sqrt(np.mean(err ** 2))) if err.size else float("nan"),
                            mean_speed=float(np.mean(vx)) if len(vx) else 0.0,
                            seconds_per_step=seconds_per_step, extra=dict(extra or {}))


def run_closed_loop(track: Track, controller: DrivingController, estimator: LatentEstimator | None,
                    laps: int, max_time: float, params=None, gains=None, start_speed: float = 0.0,
                    progress: bool = False, on_state: Callable[[object], None] | None = None,
                    sensing=None) -> ClosedLoopResult:
    """``on_state(observation)`` runs before each plan (the oracle's true μ; nothing else reads ground truth).

    ``sensing`` (a :class:`~dpm_ros.vehicle.sensing.SensingModel`, as the simulator node's ``sensing``
    parameter): the estimator, controller and PI see its odometry messages, not the exact state; at a
    step without a message (dropped, or still in flight) nothing is planned and the simulator holds
    the last commands, as the lockstep graph does (msg_docs/sensing.md).  The log stays the true state.
    """
    import time

    sim = VehicleSimulator(params, track, control_dt=0.1)
    obs = sim.reset(vx=start_speed) if start_speed else sim.reset()
    pi = PiStep(gains, 10.0)
    log = DriveLog()
    rule = StopRule(track, laps, obs.x, obs.y)
    n = int(round(max_time / 0.1))
    steps = range(n)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(steps, desc=f"drive {track.name}", unit="step", leave=False)
        steps = bar
    dca, vrefs, t_ctrl = [], [], 0.0
    if sensing is not None:
        sensing.reset()
    held = (0.0, 0.0, 0.5, math.nan, math.nan, None)   # steer, throttle, brake (the node's failsafe_hold_brake), ...
    sensed: list[tuple] = []                           # with sensing: the odometry messages and their answers
    for _ in steps:
        ns = sec_to_ns(obs.t)
        seen = obs
        if sensing is not None:
            m = sensing.observe(ns, obs)
            if m is None:                                  # no odometry this step: the car holds its commands
                steer, thr, brk, d_ca, v_ref, v_des = held
                log_row(log, ns_to_sec(ns), obs, steer, math.nan if v_des is None else v_des, thr, brk)
                dca.append(d_ca)
                vrefs.append(v_ref)
                obs = sim.step(steer, thr, brk)
                if rule.update(obs.x, obs.y):
                    break
                continue
            ns, seen = m.stamp_ns, m.apply_to(obs)
        state, pose = (seen.vx, seen.vy, seen.r), (seen.x, seen.y, as_transmitted(seen.yaw))   # as over odometry
        d_ca = None
        if on_state is not None:
            on_state(obs)
        if estimator is not None:
            d_ca = estimator.update(ns, state).delta_c_alpha
        t0 = time.perf_counter()
        out = controller.step(ns, state, pose, delta_c_alpha=d_ca)
        t_ctrl += time.perf_counter() - t0
        if estimator is not None:
            estimator.record_command(ns, state, (out.steer, out.v_des))
        thr, brk = pi(ns, out.v_des, seen.vx)
        log_row(log, ns_to_sec(sec_to_ns(obs.t)), obs, out.steer, out.v_des, thr, brk)
        dca.append(math.nan if d_ca is None else d_ca)
        vrefs.append(out.v_ref)
        held = (out.steer, thr, brk, dca[-1], out.v_ref, out.v_des)
        if sensing is not None:
            sensed.append((ns, seen.x, seen.y, seen.vx, seen.vy, seen.r, out.steer, out.v_des, thr, brk))
        obs = sim.step(out.steer, thr, brk)
        if rule.update(obs.x, obs.y):
            break
        if bar is not None:
            bar.set_postfix(lap=f"{rule.lap:.2f}", v=f"{obs.vx:.1f}")
    extra = {"delta_c_alpha": np.asarray(dca), "v_ref": np.asarray(vrefs)}
    if sensing is not None:   # (stamp, x, y, vx, vy, r measured; steer, v_des, throttle, brake answering it)
        extra["sensed"] = np.asarray(sensed, dtype=np.float64).reshape(-1, 10)
    return summarize(log, track, rule, t_ctrl / max(1, len(log)), extra)
