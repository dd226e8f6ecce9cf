"""Combined-slip Magic Formula tire (MF 5.2 / PAC2002 style, no camber, no shifts).

Pure-slip curves with load dependency (PDX2/PDY2, PKX3, the PKY1·sin(2·atan) cornering-stiffness
law), combined by the cosine weighting functions Gxα and Gyκ.  Road friction μ acts as the MF
scaling factors LMUX = LMUY = μ (peak force) and, through ``stiffness_mu_sensitivity``,
LKX = LKY = 1 − s·(1 − μ).  This is the simulator's ground-truth tire; the DPM embeds a much simpler
per-axle pure lateral formula (paper eq. 2) and has to learn its coefficients.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from dpm_ros.vehicle import layout as L


@numba.njit(cache=True, error_model="numpy")
def magic_formula(kappa: float, alpha: float, fz: float, mu: float, p: np.ndarray) -> tuple[float, float]:
    """Tire forces (Fx, Fy) [N] for slip ratio ``kappa``, slip angle ``alpha`` [rad] (ISO sign:
    positive α gives positive Fy), vertical load ``fz`` [N] and road friction ``mu``."""
    if fz <= 0.0:
        return 0.0, 0.0
    fz0 = p[L.FZ0]
    dfz = (fz - fz0) / fz0
    lk = 1.0 - p[L.K_MU] * (1.0 - mu)
    # Pure longitudinal slip.
    cx = p[L.PCX1]
    dx = (p[L.PDX1] + p[L.PDX2] * dfz) * mu * fz
    ex = min(p[L.PEX1] + p[L.PEX2] * dfz, 1.0)
    kx = fz * (p[L.PKX1] + p[L.PKX2] * dfz) * math.exp(p[L.PKX3] * dfz) * lk
    bx = kx / (cx * dx + 1e-9)
    bxk = bx * kappa
    fx0 = dx * math.sin(cx * math.atan(bxk - ex * (bxk - math.atan(bxk))))
    # Pure lateral slip.
    cy = p[L.PCY1]
    dy = (p[L.PDY1] + p[L.PDY2] * dfz) * mu * fz
    ey = min(p[L.PEY1] + p[L.PEY2] * dfz, 1.0)
    ky = p[L.PKY1] * fz0 * math.sin(2.0 * math.atan(fz / (p[L.PKY2] * fz0))) * lk
    by = ky / (cy * dy + 1e-9)
    bya = by * alpha
    fy0 = dy * math.sin(cy * math.atan(bya - ey * (bya - math.atan(bya))))
    # Combined slip weighting (cos(atan(x)) written as 1/sqrt(1 + x²)).
    bxa = p[L.RBX1] / math.sqrt(1.0 + (p[L.RBX2] * kappa) ** 2)
    gxa = math.cos(p[L.RCX1] * math.atan(bxa * alpha))
    byk = p[L.RBY1] / math.sqrt(1.0 + (p[L.RBY2] * alpha) ** 2)
    gyk = math.cos(p[L.RCY1] * math.atan(byk * kappa))
    return gxa * fx0, gyk * fy0


def magic_formula_np(kappa, alpha, fz, mu, p: np.ndarray):
    """Vectorized convenience wrapper (plots and tests): broadcasts its array arguments."""
    k, a, z, m = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (kappa, alpha, fz, mu)))
    fx = np.empty(k.shape)
    fy = np.empty(k.shape)
    for idx in np.ndindex(k.shape):
        fx[idx], fy[idx] = magic_formula(float(k[idx]), float(a[idx]), float(z[idx]), float(m[idx]), p)
    return fx, fy
