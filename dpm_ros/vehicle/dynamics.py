"""Two-track vehicle dynamics: the state derivative and the fixed-step RK4 integrator (numba).

Planar body (X, Y, ψ, vx, vy, r), four wheel spins, transient (relaxation-length) slip per wheel
and direction, lagged accelerations for lateral/longitudinal load transfer, steering, brake and
throttle actuator states, and the engine speed behind a torque converter.  Everything that changes
discontinuously — the gear, the friction under each wheel, the delayed brake command — is held over
one RK4 substep and updated between substeps.

Wheel resistances (brake and rolling resistance) act like dry friction: they oppose the spin and
can hold a wheel at rest but never drive it backwards.  A wheel whose spin would change sign under
them, or that is nearly at rest while they can hold it, is set to exactly zero after the substep.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from dpm_ros.track.friction_kernel import friction_at
from dpm_ros.vehicle import layout as L
from dpm_ros.vehicle.powertrain import (
    effective_ratio,
    engine_torque,
    shift_torque_factor,
    torque_converter,
    update_gearbox,
)
from dpm_ros.vehicle.tire import magic_formula

OMEGA_HOLD = 0.05  # [rad/s] a wheel slower than this that resistances can hold is held at rest


@numba.njit(cache=True, error_model="numpy")
def wheel_positions(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame (x, y) of the wheel contact points, order fl, fr, rl, rr."""
    lf = p[L.LF]
    lr = p[L.WHEELBASE] - lf
    xs = np.array([lf, lf, -lr, -lr])
    ys = np.array([0.5 * p[L.TRACK_F], -0.5 * p[L.TRACK_F], 0.5 * p[L.TRACK_R], -0.5 * p[L.TRACK_R]])
    return xs, ys


@numba.njit(cache=True, error_model="numpy")
def derivative(s: np.ndarray, ds: np.ndarray, aux: np.ndarray, steer_cmd: float, throttle_cmd: float,
               brake_cmd: float, mu: np.ndarray, gear_ratio: float, torque_factor: float,
               p: np.ndarray, curve_rpm: np.ndarray, curve_nm: np.ndarray) -> None:
    """Write ds/dt of state ``s`` into ``ds`` and the ground-truth forces into ``aux``."""
    m = p[L.MASS]
    lf = p[L.LF]
    wb = p[L.WHEELBASE]
    lr = wb - lf
    g = p[L.G]
    rw = p[L.R_W]
    vx = s[L.VX]
    vy = s[L.VY]
    r = s[L.YAW_RATE]
    psi = s[L.PSI]
    delta = s[L.DELTA]
    hf = 0.5 * p[L.TRACK_F]
    hr = 0.5 * p[L.TRACK_R]

    # Kinematics of the body.
    ds[L.X] = vx * math.cos(psi) - vy * math.sin(psi)
    ds[L.Y] = vx * math.sin(psi) + vy * math.cos(psi)
    ds[L.PSI] = r

    # Actuators: steering (lag + rate limit), brake pressure, throttle.
    dd = (min(max(steer_cmd, -p[L.STEER_MAX]), p[L.STEER_MAX]) - delta) / p[L.STEER_LAG]
    ds[L.DELTA] = min(max(dd, -p[L.STEER_RATE]), p[L.STEER_RATE])
    ds[L.BRAKE_P] = (brake_cmd - s[L.BRAKE_P]) / p[L.BRAKE_LAG]
    ds[L.THROTTLE] = (throttle_cmd - s[L.THROTTLE]) / p[L.THR_LAG]

    # Per-wheel steer angles (Ackermann blend).
    t_d = math.tan(delta)
    ack = p[L.ACKERMANN]
    tf = p[L.TRACK_F]
    dl = ack * math.atan(wb * t_d / (wb - 0.5 * tf * t_d)) + (1.0 - ack) * delta
    dr = ack * math.atan(wb * t_d / (wb + 0.5 * tf * t_d)) + (1.0 - ack) * delta

    # Vertical loads: static + lagged longitudinal and lateral transfer.
    fz_f = 0.5 * m * g * lr / wb
    fz_r = 0.5 * m * g * lf / wb
    d_long = 0.5 * m * s[L.AX_F] * p[L.H_CG] / wb
    d_lat_f = m * s[L.AY_F] * p[L.H_CG] * p[L.ROLL_SHARE_F] / p[L.TRACK_F]
    d_lat_r = m * s[L.AY_F] * p[L.H_CG] * (1.0 - p[L.ROLL_SHARE_F]) / p[L.TRACK_R]

    # Drivetrain: centre differential (front share φ) and open axle differentials.
    phi = p[L.AWD_F]
    omega_front = 0.5 * (s[L.OMEGA] + s[L.OMEGA + 1])
    omega_rear = 0.5 * (s[L.OMEGA + 2] + s[L.OMEGA + 3])
    ratio = gear_ratio * p[L.FINAL]
    omega_t = ratio * (phi * omega_front + (1.0 - phi) * omega_rear)
    omega_e = s[L.OMEGA_E]
    pump, turbine = torque_converter(omega_e, omega_t, p)
    t_out = turbine * torque_factor * ratio
    if t_out > 0.0:
        t_out *= p[L.ETA]
    ds[L.OMEGA_E] = (engine_torque(s[L.THROTTLE], omega_e, p, curve_rpm, curve_nm) - pump) / p[L.J_E]

    brake = max(s[L.BRAKE_P], 0.0) * p[L.BRAKE_MAX]
    low_v = p[L.V_LOW]
    sx_max = p[L.S_MAX]
    fx_b = 0.0
    fy_b = 0.0
    mz = 0.0
    for i in range(4):
        front = i < 2
        if i == 0:
            xi, yi, dwi, fzi = lf, hf, dl, max(fz_f - d_long - d_lat_f, 0.0)
        elif i == 1:
            xi, yi, dwi, fzi = lf, -hf, dr, max(fz_f - d_long + d_lat_f, 0.0)
        elif i == 2:
            xi, yi, dwi, fzi = -lr, hr, 0.0, max(fz_r + d_long - d_lat_r, 0.0)
        else:
            xi, yi, dwi, fzi = -lr, -hr, 0.0, max(fz_r + d_long + d_lat_r, 0.0)
        t_drive = 0.5 * t_out * (phi if front else 1.0 - phi)
        t_brake = 0.5 * brake * (p[L.BRAKE_F] if front else 1.0 - p[L.BRAKE_F])
        # Contact-point velocity in the wheel frame.
        vxi = vx - r * yi
        vyi = vy + r * xi
        c = math.cos(dwi)
        sn = math.sin(dwi)
        vcx = vxi * c + vyi * sn
        vcy = -vxi * sn + vyi * c
        omega = s[L.OMEGA + i]
        v_slip = omega * rw - vcx
        kappa = s[L.SX + i]
        alpha = math.atan(s[L.SY + i])
        # ABS: release brake torque as the wheel slips past the threshold.
        if kappa < -p[L.ABS_START]:
            t_brake *= max(0.0, 1.0 - (-kappa - p[L.ABS_START]) / (p[L.ABS_FULL] - p[L.ABS_START]))
        fxi, fyi = magic_formula(kappa, alpha, fzi, mu[i], p)
        w_low = max(0.0, 1.0 - abs(vcx) / low_v)
        fxi += p[L.D_LOW] * w_low * v_slip * min(1.0, fzi / p[L.FZ0])
        fyi -= p[L.D_LOW] * w_low * vcy * min(1.0, fzi / p[L.FZ0])
        # Transient slip (relaxation lengths); bounded so a spinning wheel at rest stays finite.
        dsx = (v_slip - abs(vcx) * kappa) / p[L.SIGMA_X]
        dsy = (-vcy - abs(vcx) * s[L.SY + i]) / p[L.SIGMA_Y]
        if (kappa >= sx_max and dsx > 0.0) or (kappa <= -sx_max and dsx < 0.0):
            dsx = 0.0
        if (s[L.SY + i] >= sx_max and dsy > 0.0) or (s[L.SY + i] <= -sx_max and dsy < 0.0):
            dsy = 0.0
        ds[L.SX + i] = dsx
        ds[L.SY + i] = dsy
        # Wheel spin with dry-friction-like resistances.
        t_res = t_brake + p[L.F_RR] * fzi * rw
        t_net = t_drive - rw * fxi
        if abs(omega) > OMEGA_HOLD:
            t_applied = t_res if omega > 0.0 else -t_res
        elif abs(t_net) <= t_res:
            t_applied = t_net
        else:
            t_applied = t_res if t_net > 0.0 else -t_res
        ds[L.OMEGA + i] = (t_net - t_applied) / p[L.J_W]
        # Forces into the body frame.
        fxb = fxi * c - fyi * sn
        fyb = fxi * sn + fyi * c
        fx_b += fxb
        fy_b += fyb
        mz += xi * fyb - yi * fxb
        aux[L.A_FX + i] = fxi
        aux[L.A_FY + i] = fyi
        aux[L.A_FZ + i] = fzi
        aux[L.A_ALPHA + i] = alpha
        aux[L.A_KAPPA + i] = kappa
        aux[L.A_TORQUE + i] = t_drive - t_applied
        aux[L.A_TNET + i] = t_net
        aux[L.A_TRES + i] = t_res
        aux[L.A_DELTA_W + i] = dwi

    drag = 0.5 * p[L.RHO] * p[L.CD] * p[L.AREA] * vx * abs(vx)
    ax = (fx_b - drag) / m
    ay = fy_b / m
    ds[L.VX] = ax + vy * r
    ds[L.VY] = ay - vx * r
    ds[L.YAW_RATE] = mz / p[L.IZ]
    ds[L.AX_F] = (ax - s[L.AX_F]) / p[L.LT_LAG]
    ds[L.AY_F] = (ay - s[L.AY_F]) / p[L.LT_LAG]
    aux[L.A_AX] = ax
    aux[L.A_AY] = ay


@numba.njit(cache=True, error_model="numpy")
def wheel_friction(s: np.ndarray, p: np.ndarray, mu: np.ndarray, default_mu: float, poly_xy: np.ndarray,
                   poly_start: np.ndarray, poly_count: np.ndarray, poly_mu: np.ndarray,
                   poly_bbox: np.ndarray) -> None:
    """Road friction under each wheel from the track's friction map."""
    lf = p[L.LF]
    lr = p[L.WHEELBASE] - lf
    c = math.cos(s[L.PSI])
    sn = math.sin(s[L.PSI])
    for i in range(4):
        xi = lf if i < 2 else -lr
        yi = 0.5 * (p[L.TRACK_F] if i < 2 else p[L.TRACK_R]) * (1.0 if i % 2 == 0 else -1.0)
        wx = s[L.X] + c * xi - sn * yi
        wy = s[L.Y] + sn * xi + c * yi
        mu[i] = friction_at(wx, wy, default_mu, poly_xy, poly_start, poly_count, poly_mu, poly_bbox)


@numba.njit(cache=True, error_model="numpy")
def advance(s: np.ndarray, gb: np.ndarray, aux: np.ndarray, mu: np.ndarray, n_sub: int, h: float,
            steer_cmd: float, throttle_cmd: float, brake_prev: float, brake_cmd: float,
            brake_switch_in: float, p: np.ndarray, curve_rpm: np.ndarray, curve_nm: np.ndarray,
            gear_ratios: np.ndarray, up_light: np.ndarray, up_full: np.ndarray, default_mu: float,
            poly_xy: np.ndarray, poly_start: np.ndarray, poly_count: np.ndarray, poly_mu: np.ndarray,
            poly_bbox: np.ndarray) -> None:
    """Integrate ``n_sub`` RK4 substeps of ``h`` seconds in place (zero-order-hold commands).

    The brake command switches from ``brake_prev`` to ``brake_cmd`` ``brake_switch_in`` seconds
    into the interval (the brake dead time).  On return ``aux`` and ``mu`` describe the final state.
    """
    n = s.shape[0]
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    tmp = np.empty(n)
    omega_old = np.empty(4)
    for step in range(n_sub):
        t_local = step * h
        brake = brake_cmd if t_local >= brake_switch_in - 1e-12 else brake_prev
        wheel_friction(s, p, mu, default_mu, poly_xy, poly_start, poly_count, poly_mu, poly_bbox)
        speed_kmh = 3.6 * p[L.R_W] * 0.25 * (s[L.OMEGA] + s[L.OMEGA + 1] + s[L.OMEGA + 2] + s[L.OMEGA + 3])
        update_gearbox(gb, speed_kmh, s[L.THROTTLE], h, p, up_light, up_full)
        ratio = effective_ratio(gb, p, gear_ratios)
        factor = shift_torque_factor(gb, p)
        for i in range(4):
            omega_old[i] = s[L.OMEGA + i]
        derivative(s, k1, aux, steer_cmd, throttle_cmd, brake, mu, ratio, factor, p, curve_rpm, curve_nm)
        for j in range(n):
            tmp[j] = s[j] + 0.5 * h * k1[j]
        derivative(tmp, k2, aux, steer_cmd, throttle_cmd, brake, mu, ratio, factor, p, curve_rpm, curve_nm)
        for j in range(n):
            tmp[j] = s[j] + 0.5 * h * k2[j]
        derivative(tmp, k3, aux, steer_cmd, throttle_cmd, brake, mu, ratio, factor, p, curve_rpm, curve_nm)
        for j in range(n):
            tmp[j] = s[j] + h * k3[j]
        derivative(tmp, k4, aux, steer_cmd, throttle_cmd, brake, mu, ratio, factor, p, curve_rpm, curve_nm)
        for j in range(n):
            s[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        # Resistances never reverse a wheel; a wheel they can hold stays at rest.
        for i in range(4):
            w_new = s[L.OMEGA + i]
            if omega_old[i] * w_new < 0.0 or (abs(w_new) < OMEGA_HOLD and abs(aux[L.A_TNET + i]) <= aux[L.A_TRES + i]):
                s[L.OMEGA + i] = 0.0
    # Ground truth consistent with the final state.
    wheel_friction(s, p, mu, default_mu, poly_xy, poly_start, poly_count, poly_mu, poly_bbox)
    ratio = effective_ratio(gb, p, gear_ratios)
    derivative(s, k1, aux, steer_cmd, throttle_cmd, brake_cmd, mu, ratio, shift_torque_factor(gb, p), p,
               curve_rpm, curve_nm)
