"""Estimation metrics against hand values; open-loop rollouts on exact and perturbed models."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from dpm_ros.data import DatasetSettings, Episode, all_windows
from dpm_ros.evaluation.metrics import mean_std, nrmse_r2, rmse_emax
from dpm_ros.evaluation.rollout import open_loop_errors, rollout_starts


def test_rmse_emax_hand_values():
    pred = np.array([[1.0, 0.0, 0.0], [3.0, 0.0, -2.0]])
    tgt = np.zeros((2, 3))
    m = rmse_emax(pred, tgt)
    assert m["vx"] == {"rmse": pytest.approx(np.sqrt(5.0)), "emax": 3.0}
    assert m["vy"] == {"rmse": 0.0, "emax": 0.0}
    assert m["r"]["emax"] == 2.0
    with pytest.raises(ValueError):
        rmse_emax(np.zeros((0, 3)), np.zeros((0, 3)))


def test_nrmse_r2_hand_values():
    truth = np.array([0.0, 1.0, 2.0, 3.0])
    assert nrmse_r2(truth, truth) == {"rmse": 0.0, "nrmse": 0.0, "r2": 1.0}
    m = nrmse_r2(np.full(4, 1.5), truth)              # predicting the mean: R² = 0
    assert m["r2"] == pytest.approx(0.0) and m["nrmse"] == pytest.approx(np.sqrt(1.25) / 3.0)
    assert mean_std([1.0, 3.0]) == {"mean": 2.0, "std": 1.0, "values": [1.0, 3.0]}


class ExactLinear(nn.Module):
    """x_{t+1} = a·x_t + b·u_t: the residual model the test episode was generated with."""

    def __init__(self, a: float, b: float) -> None:
        super().__init__()
        self.a = nn.Parameter(torch.tensor(a, dtype=torch.float64))
        self.b = b

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        x, u = h[:, 0, :3], h[:, 0, 3:4]
        return (self.a - 1.0) * x + self.b * u


def _episode(a: float, b: float, n: int = 120, gap_at: int = 60) -> Episode:
    rng = np.random.default_rng(0)
    u = rng.normal(size=(n, 2))
    x = np.zeros((n, 3))
    for k in range(n - 1):
        x[k + 1] = a * x[k] + b * u[k, 0]
    t = np.arange(n, dtype=np.int64) * 100_000_000
    t[gap_at:] += 500_000_000                            # a gap: no window or rollout may cross it
    return Episode(name="lin", t_ns=t, state=x, action=u)


def test_open_loop_is_exact_for_the_true_model_and_grows_for_a_wrong_one():
    ep = _episode(0.9, 0.1)
    win = all_windows([ep], DatasetSettings())
    starts = rollout_starts(win, steps=10, stride=5)
    assert starts.size > 0
    for s in starts:                                     # never across the gap
        assert win.row[s + 10] - win.row[s] == 10
        assert (win.row[s] < 60) == (win.row[s + 10] < 60)
    exact = open_loop_errors(ExactLinear(0.9, 0.1), win, steps=10, stride=5)
    assert exact.shape == (10, 3) and exact.max() < 1e-12
    wrong = open_loop_errors(ExactLinear(0.8, 0.1), win, steps=10, stride=5)
    assert wrong[0, 0] > 0 and wrong[-1, 0] > wrong[0, 0]   # errors compound over the horizon
    with pytest.raises(ValueError, match="consecutive"):
        open_loop_errors(ExactLinear(0.9, 0.1), win, steps=200)


def test_open_loop_steps_the_dpm_as_smppi_rollouts_do():
    """The DPM's carried slip and actuator angle: the evaluation's 3 s error is the planner's."""
    from dpm_ros.models.defaults import load_default_model
    from dpm_ros.mppi.rollout import rollout

    model = load_default_model("dpm")[0].double().eval()
    rng = np.random.default_rng(3)
    n = 40
    u = np.stack([0.15 * np.sign(np.sin(np.arange(n) / 3.0)), 8.0 + rng.normal(size=n) * 0.2], 1)
    x = np.zeros((n, 3))
    x[:, 0] = 8.0
    ep = Episode(name="zigzag", t_ns=np.arange(n, dtype=np.int64) * 100_000_000, state=x, action=u)
    win = all_windows([ep], DatasetSettings())
    steps = 10
    err = open_loop_errors(model, win, steps=steps, stride=100)
    s = int(rollout_starts(win, steps, 100)[0])
    hist = torch.as_tensor(win.history[s])
    acts = torch.as_tensor(np.stack([win.history[s + j, 0, 3:] for j in range(steps)]))[None]
    with torch.no_grad():
        tr = rollout(model, hist, torch.zeros(3, dtype=torch.float64), acts, 0.1)
    pred = torch.stack((tr.vx, tr.vy, tr.r), -1)[0].numpy()
    truth = np.stack([win.history[s + j, 0, :3] for j in range(1, steps + 1)])
    np.testing.assert_allclose(err, np.abs(pred - truth), rtol=1e-9, atol=1e-12)
