"""The simulator: a vehicle on a track, advanced one control period at a time.

Commands (road-wheel steering angle, throttle, brake) are held for the control period (zero-order
hold, 10 Hz by default) while the dynamics integrate with fixed-step RK4 at ``substep`` seconds.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from dpm_ros.vehicle import layout as L
from dpm_ros.vehicle.dynamics import advance
from dpm_ros.vehicle.observation import VehicleObservation
from dpm_ros.vehicle.params import VehicleParams, load_vehicle_params
from dpm_ros.vehicle.powertrain import RPM_PER_RAD_S, initial_gear

if TYPE_CHECKING:
    from dpm_ros.track import Track


class VehicleSimulator:
    """High-fidelity two-track vehicle on a :class:`~dpm_ros.track.Track`.

    Args:
        params: vehicle parameters (default: the shipped XC90).
        track: track with friction map; flat ground at μ = 1 if omitted.
        control_dt: control period [s]; commands are held constant over it.
        substep: RK4 step [s]; ``control_dt`` must be an integer multiple of it.
    """

    def __init__(self, params: VehicleParams | None = None, track: Track | None = None, *,
                 control_dt: float = 0.1, substep: float = 0.001) -> None:
        if not (math.isfinite(control_dt) and control_dt > 0):
            raise ValueError(f"control_dt must be > 0, got {control_dt}")
        if not (math.isfinite(substep) and 0 < substep <= 0.01):
            raise ValueError(f"substep must be in (0, 0.01] s, got {substep}")
        n_sub = round(control_dt / substep)
        if n_sub < 1 or abs(n_sub * substep - control_dt) > 1e-9:
            raise ValueError(f"control_dt {control_dt} must be a multiple of substep {substep}")
        self.params = params or load_vehicle_params()
        if self.params["brakes.dead_time"] > control_dt:
            raise ValueError("brake dead time must not exceed the control period")
        if track is None:
            from dpm_ros.track import load_track

            track = load_track("flat_ground")
        self.control_dt = float(control_dt)
        self.substep = float(substep)
        self._n_sub = int(n_sub)
        self._p = self.params.scalar_array()
        self._curve_rpm = self.params.table("engine.torque_curve_rpm")
        self._curve_nm = self.params.table("engine.torque_curve_nm")
        self._ratios = self.params.table("transmission.gear_ratios")
        self._up_light = self.params.table("transmission.upshift_light_kmh")
        self._up_full = self.params.table("transmission.upshift_full_kmh")
        self._s = np.zeros(L.N_STATE)
        self._gb = np.zeros(L.N_GB)
        self._aux = np.zeros(L.N_AUX)
        self._mu = np.ones(4)
        self._brake_cmd = 0.0
        self._throttle_cmd = 0.0
        self._steer_cmd = 0.0
        self.time = 0.0
        self._track = track
        self._set_friction(track)
        self.reset()

    # ------------------------------------------------------------------------------------------
    @property
    def track(self) -> Track:
        return self._track

    def set_track(self, track: Track) -> None:
        """Use ``track`` from now on (friction map and start pose of the next reset)."""
        self._track = track
        self._set_friction(track)

    def _set_friction(self, track: Track) -> None:
        ft = track.friction_tables
        self._friction = (float(ft.default_mu), np.ascontiguousarray(ft.poly_xy, dtype=np.float64),
                          np.ascontiguousarray(ft.poly_start, dtype=np.int64),
                          np.ascontiguousarray(ft.poly_count, dtype=np.int64),
                          np.ascontiguousarray(ft.poly_mu, dtype=np.float64),
                          np.ascontiguousarray(ft.poly_bbox, dtype=np.float64))

    def reset(self, pose: tuple[float, float, float] | None = None, vx: float = 0.0) -> VehicleObservation:
        """Restart at ``pose`` (x, y, yaw; default the track's start pose) rolling at ``vx`` [m/s].

        Wheels spin freely at the rolling speed, the gearbox is in the light-throttle gear for that
        speed and the engine turns with the converter at coupling (or idles).  Time restarts at 0.
        """
        x, y, yaw = pose if pose is not None else self._track.start_pose
        vals = (x, y, yaw, vx)
        if not all(math.isfinite(v) for v in vals) or vx < 0:
            raise ValueError(f"reset pose and speed must be finite with vx >= 0, got {vals}")
        p = self._p
        s = np.zeros(L.N_STATE)
        s[L.X], s[L.Y], s[L.PSI], s[L.VX] = x, y, yaw, vx
        s[L.OMEGA:L.OMEGA + 4] = vx / p[L.R_W]
        gear = initial_gear(3.6 * vx, self._up_light)
        omega_t = vx / p[L.R_W] * self._ratios[gear - 1] * p[L.FINAL]
        s[L.OMEGA_E] = max(omega_t, p[L.IDLE_RPM] / RPM_PER_RAD_S)
        self._s = s
        self._gb = np.array([float(gear), 0.0, 0.0, 1e3, float(gear)])
        self._brake_cmd = self._throttle_cmd = self._steer_cmd = 0.0
        self.time = 0.0
        self._integrate(0, 0.0, 0.0, 0.0)
        return self.observation

    def step(self, steer: float, throttle: float, brake: float) -> VehicleObservation:
        """Hold (steer [rad], throttle [0,1], brake [0,1]) for one control period and integrate.

        Steering is clipped to ±max_angle, pedals to [0, 1].

        Raises:
            ValueError: a non-finite command (the caller decides the fallback).
        """
        if not (math.isfinite(steer) and math.isfinite(throttle) and math.isfinite(brake)):
            raise ValueError(f"non-finite command steer={steer} throttle={throttle} brake={brake}")
        throttle = min(max(float(throttle), 0.0), 1.0)
        brake = min(max(float(brake), 0.0), 1.0)
        steer = float(steer)
        brake_prev = self._brake_cmd
        self._steer_cmd, self._throttle_cmd, self._brake_cmd = steer, throttle, brake
        self._integrate(self._n_sub, steer, throttle, brake, brake_prev=brake_prev)
        self.time = round(self.time + self.control_dt, 9)
        return self.observation

    def _integrate(self, n_sub: int, steer: float, throttle: float, brake: float,
                   brake_prev: float | None = None) -> None:
        if brake_prev is None:
            brake_prev = brake
        advance(self._s, self._gb, self._aux, self._mu, n_sub, self.substep, steer, throttle,
                brake_prev, brake, self.params["brakes.dead_time"], self._p, self._curve_rpm,
                self._curve_nm, self._ratios, self._up_light, self._up_full, *self._friction)
        if not np.all(np.isfinite(self._s)):
            raise FloatingPointError(f"simulator state became non-finite at t={self.time:.3f} s")

    # ------------------------------------------------------------------------------------------
    @property
    def state_vector(self) -> np.ndarray:
        """Copy of the full internal state (see :mod:`dpm_ros.vehicle.layout`)."""
        return self._s.copy()

    @property
    def observation(self) -> VehicleObservation:
        s, a, p = self._s, self._aux, self.params
        vx, vy, r, delta = s[L.VX], s[L.VY], s[L.YAW_RATE], s[L.DELTA]
        lf, lr = p.lf, p.lr
        vx_safe = vx if abs(vx) > 1e-3 else 1e-3
        fx, fy, fz = a[L.A_FX:L.A_FX + 4].copy(), a[L.A_FY:L.A_FY + 4].copy(), a[L.A_FZ:L.A_FZ + 4].copy()
        return VehicleObservation(
            t=self.time, x=float(s[L.X]), y=float(s[L.Y]), yaw=float(math.remainder(s[L.PSI], 2 * math.pi)),
            vx=float(vx), vy=float(vy), r=float(r), ax=float(a[L.A_AX]), ay=float(a[L.A_AY]),
            steer=float(delta), throttle=float(s[L.THROTTLE]), brake=float(s[L.BRAKE_P]),
            gear=int(self._gb[L.GB_GEAR]), shifting=bool(self._gb[L.GB_SHIFTING] > 0.5),
            engine_rpm=float(s[L.OMEGA_E] * RPM_PER_RAD_S),
            wheel_speed=s[L.OMEGA:L.OMEGA + 4].copy(), wheel_torque=a[L.A_TORQUE:L.A_TORQUE + 4].copy(),
            mu=self._mu.copy(), fx=fx, fy=fy, fz=fz,
            slip_angle=a[L.A_ALPHA:L.A_ALPHA + 4].copy(), slip_ratio=a[L.A_KAPPA:L.A_KAPPA + 4].copy(),
            fx_front=float(fx[0] + fx[1]), fy_front=float(fy[0] + fy[1]), fz_front=float(fz[0] + fz[1]),
            fx_rear=float(fx[2] + fx[3]), fy_rear=float(fy[2] + fy[3]), fz_rear=float(fz[2] + fz[3]),
            alpha_front=float(math.atan((vy + lf * r) / vx_safe) - delta),
            alpha_rear=float(math.atan((vy - lr * r) / vx_safe)),
            beta=float(math.atan2(vy, max(abs(vx), 1e-3))),
        )
