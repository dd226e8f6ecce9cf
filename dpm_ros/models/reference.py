"""The simulator's own tires seen through the DPM's per-axle Pacejka layer.

Fits eq. (2)'s B, C, D, E for one axle to the simulator's Magic Formula tire (pure lateral slip,
both wheels at the static axle load, road friction μ).  The result is what a perfect DPM could at
best predict; the rest — load transfer, relaxation, combined slip, Ackermann — is model mismatch.
"""

from __future__ import annotations

import numpy as np
import torch

from dpm_ros.models.physics import pacejka
from dpm_ros.vehicle.params import VehicleParams
from dpm_ros.vehicle.tire import magic_formula_np


def fit_axle_pacejka(params: VehicleParams, axle: str, mu: float = 1.0,
                     alpha_max: float = 0.3) -> tuple[float, float, float, float]:
    """(B, C, D, E) of the axle ('front' or 'rear') that best match the simulator's tires."""
    if axle not in ("front", "rear"):
        raise ValueError("axle must be 'front' or 'rear'")
    g = float(params["chassis.gravity"])
    share = params.lr / params.wheelbase if axle == "front" else params.lf / params.wheelbase
    fz_axle = params.mass * g * share
    alpha = np.linspace(-alpha_max, alpha_max, 301)
    _, fy_wheel = magic_formula_np(0.0, alpha, fz_axle / 2.0, mu, params.scalar_array())
    target = torch.tensor(2.0 * fy_wheel, dtype=torch.float64)
    a = torch.tensor(alpha, dtype=torch.float64)
    theta = torch.tensor([10.0, 1.3, 0.9 * mu, -0.5], dtype=torch.float64, requires_grad=True)
    opt = torch.optim.LBFGS([theta], max_iter=500, tolerance_grad=1e-12, tolerance_change=1e-14,
                            line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        loss = ((pacejka(a, theta[0], theta[1], theta[2], theta[3], fz_axle) - target) / fz_axle).pow(2).mean()
        loss.backward()
        return loss

    opt.step(closure)
    b, c, d, e = (float(v) for v in theta.detach())
    return b, c, d, e
