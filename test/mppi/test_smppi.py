"""SMPPI core: integration, bounds, warm start, seeding, convergence on a model with a known optimum."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torch import nn

from dpm_ros.mppi import SMPPI, RiskSpeedLaw, SMPPIConfig
from dpm_ros.mppi.costs import CostFunction, SpeedTracking
from dpm_ros.mppi.rollout import rollout


class SpeedFollower(nn.Module):
    """vx moves halfway to v_des each step; vy = 0; r = vx·δ / 2.9 (kinematic bicycle)."""

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        x, u = h[:, 0, :3], h[:, 0, 3:]
        r_new = x[:, 0] * torch.tan(u[:, 0]) / 2.9
        return torch.stack((0.5 * (u[:, 1] - x[:, 0]), -x[:, 1], r_new - x[:, 2]), dim=-1)


def history(vx=0.0):
    h = torch.zeros(4, 5, dtype=torch.float64)
    h[:, 0] = vx
    return h


def speed_only(dtype=torch.float32):
    return CostFunction([SpeedTracking()])


def test_integration_is_cumulative_from_the_last_action_and_clamped():
    s = SMPPI(SpeedFollower(), speed_only(), SMPPIConfig(samples=8, horizon=5, dtype="float64"))
    s.reset((0.1, 5.0))
    v = torch.tensor([[1.0, 2.0]] * 5, dtype=torch.float64)
    u = s.integrate(v)
    np.testing.assert_allclose(u[:, 0].numpy(), [0.2, 0.3, 0.4, 0.5, 0.5])      # δ clamps at 0.5 rad
    np.testing.assert_allclose(u[:, 1].numpy(), [5.2, 5.4, 5.6, 5.8, 6.0])


def test_converges_to_v_ref_and_respects_rate_bounds():
    cfg = SMPPIConfig(samples=256, horizon=15, dtype="float64", seed=3, smoothness=(0.0, 0.0))
    s = SMPPI(SpeedFollower(), speed_only(), cfg)
    vx = 0.0
    prev = s.u_prev.clone()
    for _ in range(60):
        res = s.plan(history(vx), torch.zeros(3), v_ref=6.0)
        a = torch.tensor(res.action, dtype=torch.float64)
        assert abs(float(a[1] - prev[1])) <= cfg.accel_limit * cfg.dt + 1e-9       # |v̇_des| bound
        assert abs(float(a[0] - prev[0])) <= cfg.steer_rate_limit * cfg.dt + 1e-9  # |δ̇| bound
        d = torch.diff(res.actions, dim=0).abs()
        assert float(d[:, 0].max()) <= cfg.steer_rate_limit * cfg.dt + 1e-9
        prev = a
        vx = vx + 0.5 * (res.action[1] - vx)
        assert 1.0 <= res.effective_samples <= cfg.samples
    assert vx == pytest.approx(6.0, abs=0.3)
    assert res.trajectory.shape == (15, 6)


def test_seeded_and_warm_started():
    def run(seed):
        s = SMPPI(SpeedFollower(), speed_only(), SMPPIConfig(samples=64, horizon=10, seed=seed, dtype="float64"))
        return [s.plan(history(2.0), torch.zeros(3), 5.0).action for _ in range(3)], s

    a, s = run(1)
    b, _ = run(1)
    c, _ = run(2)
    assert a == b and a != c
    before = s.V.clone()
    s.plan(history(2.0), torch.zeros(3), 5.0)
    s.reset()
    assert torch.count_nonzero(s.V) == 0 and before.abs().sum() > 0


def test_non_finite_state_is_refused():
    s = SMPPI(SpeedFollower(), speed_only(), SMPPIConfig(samples=8, horizon=3))
    h = history(1.0)
    h[0, 1] = math.nan
    with pytest.raises(ValueError, match="non-finite"):
        s.plan(h, torch.zeros(3), 5.0)


def test_rollout_kinematics_straight_and_circle():
    class Hold(nn.Module):
        def forward(self, h):
            return torch.zeros(h.shape[0], 3, dtype=h.dtype)

    h = torch.zeros(4, 5, dtype=torch.float64)
    h[:, 0] = 10.0
    a = torch.zeros(1, 20, 2, dtype=torch.float64)
    tr = rollout(Hold(), h, torch.tensor([1.0, 2.0, math.pi / 2], dtype=torch.float64), a, 0.1)
    np.testing.assert_allclose(tr.px[0].numpy(), 1.0, atol=1e-12)
    np.testing.assert_allclose(tr.py[0].numpy(), 2.0 + np.arange(1, 21), atol=1e-12)
    h[:, 2] = 0.5                                         # r = 0.5 rad/s at 10 m/s: R = 20 m
    tr = rollout(Hold(), h, torch.tensor([20.0, 0.0, math.pi / 2], dtype=torch.float64), a, 0.1)
    radius = torch.sqrt(tr.px ** 2 + tr.py ** 2)
    assert float((radius - 20.0).abs().max()) < 0.05


def test_config_validation():
    for bad in ({"samples": 0}, {"temperature": 0.0}, {"noise_std": (0.0, 1.0)}, {"speed_min": 5.0, "speed_max": 4.0},
                {"dtype": "half"}, {"horizon": 2.5}):
        with pytest.raises(ValueError):
            SMPPIConfig(**bad)
    with pytest.raises(ValueError, match="unknown"):
        SMPPIConfig.from_dict({"K": 5})


def test_risk_law():
    law = RiskSpeedLaw(v_max=11.11, v_min=3.0, w1=1.5, w2=1e-3, w3=1.0)
    assert law(0.0) == pytest.approx(11.11)
    assert law(-5.0) == pytest.approx(11.11)
    assert law(9000.0) == pytest.approx(11.11 - 1.5 * math.log(10.0))
    assert law(1e12) == 3.0 and law(math.nan) == 3.0
    vals = [law(d) for d in np.linspace(0, 1e5, 50)]
    assert all(b <= a for a, b in zip(vals, vals[1:]))
    with pytest.raises(ValueError):
        RiskSpeedLaw(v_min=20.0, v_max=10.0)
