"""Engine, torque converter and the automatic gearbox's shift logic (numba kernels).

The torque converter is why the paper commands v_des instead of throttle: pump torque
(ωe|ωe| − ωt|ωt|)/K² and a torque ratio falling from ``stall_torque_ratio`` at stall to 1 at the
coupling point, so the throttle → wheel-torque map changes with slip and with every gear.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from dpm_ros.vehicle import layout as L

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)


@numba.njit(cache=True, error_model="numpy")
def engine_torque(throttle: float, omega_e: float, p: np.ndarray, curve_rpm: np.ndarray,
                  curve_nm: np.ndarray) -> float:
    """Crank torque [N m]: full-load curve × throttle, drag when closed, idle governor, rev limit."""
    rpm = omega_e * RPM_PER_RAD_S
    if rpm > p[L.REV_LIMIT]:
        throttle = 0.0
    t_max = np.interp(rpm, curve_rpm, curve_nm)
    drag = p[L.E_FRIC] + p[L.E_VISC] * max(omega_e, 0.0)
    idle_omega = p[L.IDLE_RPM] / RPM_PER_RAD_S
    governor = 0.0
    if omega_e < idle_omega:
        governor = min(p[L.IDLE_GAIN] * (idle_omega - omega_e) + drag, np.interp(p[L.IDLE_RPM], curve_rpm, curve_nm))
    return throttle * t_max - (1.0 - throttle) * drag + governor


@numba.njit(cache=True, error_model="numpy")
def torque_converter(omega_e: float, omega_t: float, p: np.ndarray) -> tuple[float, float]:
    """(pump torque, turbine torque) [N m] for engine speed ``omega_e`` and turbine ``omega_t``."""
    k = p[L.TC_K]
    pump = (omega_e * abs(omega_e) - omega_t * abs(omega_t)) / (k * k)
    ratio = 1.0
    if pump > 0.0 and omega_e > 1e-3:
        sr = omega_t / omega_e
        if sr < p[L.TC_SRC]:
            ratio = p[L.TC_TR] - (p[L.TC_TR] - 1.0) * max(sr, 0.0) / p[L.TC_SRC]
    return pump, ratio * pump


@numba.njit(cache=True, error_model="numpy")
def upshift_speed(gear: int, throttle: float, light: np.ndarray, full: np.ndarray) -> float:
    """Vehicle speed [km/h] above which ``gear`` shifts up, for pedal ``throttle``."""
    w = min(1.0, max(0.0, (throttle - 0.2) / 0.7))
    return light[gear - 1] + w * (full[gear - 1] - light[gear - 1])


@numba.njit(cache=True, error_model="numpy")
def update_gearbox(gb: np.ndarray, speed_kmh: float, throttle: float, h: float, p: np.ndarray,
                   light: np.ndarray, full: np.ndarray) -> None:
    """Advance the shift logic by ``h`` seconds; starts an up/down shift when the schedule says so.

    ``gb`` holds gear, shifting flag, time into the current shift and time since the last shift.
    Over a shift the ratio blends from the old gear's to the new one's (the clutch-to-clutch
    handover) while the output torque dips along a half sine (:func:`shift_torque_factor`).
    """
    gb[L.GB_SINCE] += h
    if gb[L.GB_SHIFTING] > 0.5:
        gb[L.GB_SHIFT_T] += h
        if gb[L.GB_SHIFT_T] >= p[L.SHIFT_TIME]:
            gb[L.GB_SHIFTING] = 0.0
            gb[L.GB_SHIFT_T] = 0.0
        return
    if gb[L.GB_SINCE] < p[L.SHIFT_GAP]:
        return
    gear = int(gb[L.GB_GEAR])
    gb[L.GB_FROM] = gear
    if gear < 8 and speed_kmh > upshift_speed(gear, throttle, light, full):
        gb[L.GB_GEAR] = gear + 1
    elif gear > 1 and speed_kmh < upshift_speed(gear - 1, throttle, light, full) - p[L.DOWN_HYST]:
        gb[L.GB_GEAR] = gear - 1
    else:
        return
    gb[L.GB_SHIFTING] = 1.0
    gb[L.GB_SHIFT_T] = 0.0
    gb[L.GB_SINCE] = 0.0


@numba.njit(cache=True, error_model="numpy")
def shift_torque_factor(gb: np.ndarray, p: np.ndarray) -> float:
    """Fraction of turbine torque reaching the output during a shift (1 outside shifts)."""
    if gb[L.GB_SHIFTING] < 0.5:
        return 1.0
    phase = min(1.0, gb[L.GB_SHIFT_T] / p[L.SHIFT_TIME])
    return 1.0 - p[L.SHIFT_DIP] * math.sin(math.pi * phase)


@numba.njit(cache=True, error_model="numpy")
def effective_ratio(gb: np.ndarray, p: np.ndarray, gear_ratios: np.ndarray) -> float:
    """Gearbox ratio now: the gear's ratio, or a smooth blend from the previous gear's mid-shift."""
    new = gear_ratios[int(gb[L.GB_GEAR]) - 1]
    if gb[L.GB_SHIFTING] < 0.5:
        return new
    old = gear_ratios[int(gb[L.GB_FROM]) - 1]
    phase = min(1.0, gb[L.GB_SHIFT_T] / p[L.SHIFT_TIME])
    w = phase * phase * (3.0 - 2.0 * phase)
    return old + (new - old) * w


def initial_gear(speed_kmh: float, light: np.ndarray) -> int:
    """Gear the light-throttle schedule would be in at ``speed_kmh`` (for starting at speed)."""
    gear = 1
    while gear < 8 and speed_kmh > light[gear - 1]:
        gear += 1
    return gear
