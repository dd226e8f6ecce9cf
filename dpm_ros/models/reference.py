"""The simulator's own tires seen through the DPM's per-axle Pacejka layer.

eq. (2)'s B, C, D, E for one axle from the simulator's Magic Formula tire (pure lateral slip, both
wheels at the static axle load, road friction μ).  The result is what a perfect DPM could at best
predict; the rest — load transfer, relaxation, combined slip, Ackermann — is model mismatch.
"""

from __future__ import annotations

import numpy as np

from dpm_ros.vehicle import layout as L
from dpm_ros.vehicle.params import VehicleParams


def axle_load(params: VehicleParams, axle: str) -> float:
    """Static load [N] of the axle ('front' or 'rear')."""
    if axle not in ("front", "rear"):
        raise ValueError("axle must be 'front' or 'rear'")
    share = params.lr / params.wheelbase if axle == "front" else params.lf / params.wheelbase
    return params.mass * float(params["chassis.gravity"]) * share


def true_axle_pacejka(params: VehicleParams, axle: str, mu: float = 1.0) -> tuple[float, float, float, float]:
    """(B, C, D, E) of eq. (2) that *equal* the simulator's pure-lateral tire curve of the axle.

    Both wheels at half the static axle load and no longitudinal slip: then the Magic Formula's
    pure-slip curve is eq. (2) exactly, with D per unit axle load (no fit, any μ).
    """
    p, fz, dfz = _wheel(params, axle)
    fz0 = p[L.FZ0]
    lk = 1.0 - p[L.K_MU] * (1.0 - mu)
    c = p[L.PCY1]
    d = (p[L.PDY1] + p[L.PDY2] * dfz) * mu
    e = min(p[L.PEY1] + p[L.PEY2] * dfz, 1.0)
    ky = p[L.PKY1] * fz0 * np.sin(2.0 * np.arctan(fz / (p[L.PKY2] * fz0))) * lk
    b = ky / (c * d * fz + 1e-9)
    return float(b), float(c), float(d), float(e)


def axle_longitudinal_peak(params: VehicleParams, axle: str, mu: float = 1.0) -> float:
    """Peak longitudinal force [N] of the axle's two tires at static load (the Magic Formula's Dx)."""
    p, fz, dfz = _wheel(params, axle)
    return float(2.0 * (p[L.PDX1] + p[L.PDX2] * dfz) * mu * fz)


def _wheel(params: VehicleParams, axle: str) -> tuple[np.ndarray, float, float]:
    """(MF parameters, one wheel's static load Fz [N], its load change dfz against the nominal load)."""
    p = params.scalar_array()
    fz = axle_load(params, axle) / 2.0
    return p, fz, (fz - p[L.FZ0]) / p[L.FZ0]
