"""What the simulator reports after each control period: the state and the ground truth."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dpm_ros.planar import PlanarState

WHEEL_NAMES = ("fl", "fr", "rl", "rr")


@dataclass(frozen=True)
class VehicleObservation(PlanarState):
    """State and ground truth at time ``t`` (all SI units, REP 103 frames).

    Body states (``vx``, ``vy``, ``r``) are in ``base_link`` (x forward, y left, z up) at the centre
    of gravity; the pose (``x``, ``y``, ``yaw``) is in ``map``.  Per-wheel arrays are ordered
    fl, fr, rl, rr.  Tire forces are in each wheel's own frame (x along the wheel heading, y left);
    axle sums add the two wheels of an axle in that frame, which is the frame of the bicycle model's
    Fy,f and Fy,r.  ``alpha_front``/``alpha_rear`` follow the paper's eq. (1):
    atan((vy + lf·r)/vx) − δ and atan((vy − lr·r)/vx).  The pose and body states are the
    :class:`~dpm_ros.planar.PlanarState` fields (the first ones; it iterates over those six).
    """

    t: float
    ax: float                  # longitudinal acceleration [m/s²] (body frame, filtered for load transfer)
    ay: float                  # lateral acceleration [m/s²]
    steer: float               # applied road-wheel angle δ [rad]
    throttle: float            # applied throttle [0, 1]
    brake: float               # applied brake (after dead time and lag) [0, 1]
    gear: int                  # 1..8
    shifting: bool
    engine_rpm: float
    wheel_speed: np.ndarray    # (4,) spin [rad/s]
    wheel_torque: np.ndarray   # (4,) drive minus brake torque at the wheel [N·m]
    mu: np.ndarray             # (4,) road friction under each wheel
    fx: np.ndarray             # (4,) longitudinal tire force [N]
    fy: np.ndarray             # (4,) lateral tire force [N]
    fz: np.ndarray             # (4,) vertical load [N]
    slip_angle: np.ndarray     # (4,) transient slip angle used by the tire [rad] (ISO sign: tan α = −v_y,c/|v_x,c|)
    slip_ratio: np.ndarray     # (4,) transient slip ratio used by the tire
    fx_front: float
    fy_front: float
    fz_front: float
    fx_rear: float
    fy_rear: float
    fz_rear: float
    alpha_front: float
    alpha_rear: float
    beta: float                # body sideslip atan(vy/vx) [rad]

    @property
    def speed(self) -> float:
        return float(np.hypot(self.vx, self.vy))
