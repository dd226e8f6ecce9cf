"""A DPM whose coefficients are the simulator's true tire values reproduces its lateral forces."""

from __future__ import annotations

import math

import numpy as np
import torch

from dpm_ros.control import PISpeedController
from dpm_ros.models import DeepPacejkaModel, ModelConfig, VehicleConstants
from dpm_ros.models.physics import pacejka
from dpm_ros.models.reference import axle_load, true_axle_pacejka
from dpm_ros.track import load_track
from dpm_ros.vehicle import VehicleSimulator, load_vehicle_params


def test_true_coefficients_reproduce_simulator_lateral_forces():
    params = load_vehicle_params()
    front = true_axle_pacejka(params, "front")
    rear = true_axle_pacejka(params, "rear")
    # A corner and a slalom at 10 m/s on μ = 1, pure lateral dynamics mostly (constant speed).
    sim = VehicleSimulator(params, load_track("flat_ground"))
    obs = sim.reset(vx=10.0)
    pi = PISpeedController()
    rows, truth = [], []
    for k in range(300):
        t = k * 0.1
        steer = 0.06 if t < 10 else 0.08 * math.sin(2 * math.pi * 0.4 * t)
        rows.append((obs.vx, obs.vy, obs.r, obs.steer, 10.0))
        truth.append((obs.fy_front, obs.fy_rear))
        thr, brk = pi.update(10.0, obs.vx, 0.1)
        obs = sim.step(steer, thr, brk)
    hist = torch.tensor(rows, dtype=torch.float64)[:, None, :].repeat(1, 4, 1)
    m = DeepPacejkaModel(ModelConfig(kind="dpm", vehicle=VehicleConstants.from_vehicle_params(params))).double()
    coeffs = torch.tensor([0.0, *front, *rear], dtype=torch.float64).repeat(len(rows), 1)
    _, lat = m.physics(hist, coeffs)
    pred = torch.stack((lat.fy_front, lat.fy_rear), dim=-1).numpy()
    truth = np.array(truth)
    for i, axle in enumerate(("front", "rear")):
        err = pred[20:, i] - truth[20:, i]  # skip the initial transient
        span = np.ptp(truth[20:, i])
        nrmse = np.sqrt(np.mean(err**2)) / span
        r2 = 1 - np.sum(err**2) / np.sum((truth[20:, i] - truth[20:, i].mean()) ** 2)
        assert span > 3000, f"{axle}: manoeuvre too gentle"
        print(f"{axle}: nrmse {nrmse:.3f} r2 {r2:.3f}")
        assert nrmse < 0.08 and r2 > 0.95, f"{axle}: nrmse {nrmse:.3f} r2 {r2:.3f}"


def test_true_coefficients_equal_the_magic_formula_at_any_friction():
    """eq. (2) with the derived B, C, D, E is the simulator's pure-lateral axle curve, at every μ."""
    from dpm_ros.vehicle.tire import magic_formula_np

    params = load_vehicle_params()
    alpha = np.linspace(-0.4, 0.4, 161)
    for mu in (1.0, 0.65, 0.4, 0.1):
        for axle in ("front", "rear"):
            fz = axle_load(params, axle)
            b, c, d, e = true_axle_pacejka(params, axle, mu)
            want = 2 * magic_formula_np(0.0, alpha, fz / 2, mu, params.scalar_array())[1]
            got = pacejka(torch.tensor(alpha, dtype=torch.float64), b, c, d, e, fz).numpy()
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-6, err_msg=f"{axle} μ {mu}")
            # and B·C·D·Fz is the axle's cornering stiffness
            a = 1e-5
            stiffness = 2 * magic_formula_np(0.0, a, fz / 2, mu, params.scalar_array())[1] / a
            assert abs(b * c * d * fz / stiffness - 1) < 1e-3
