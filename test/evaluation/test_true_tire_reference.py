"""The evaluation's true-tire reference: each window is predicted at its own true μ."""

from __future__ import annotations

import numpy as np
import torch

from dpm_ros.data.dataset import SplitArrays
from dpm_ros.evaluation.true_tires import errors_by_friction, friction_bins, true_tire_predictions
from dpm_ros.models.defaults import load_default_model
from dpm_ros.models.true_tires import TrueTireDPM
from dpm_ros.vehicle import load_vehicle_params


def _windows(mu):
    g = np.random.default_rng(0)
    n = len(mu)
    h = g.normal(size=(n, 4, 5)) * [1.0, 0.3, 0.3, 0.1, 1.0] + [8.0, 0, 0, 0, 8.0]
    return SplitArrays(history=h, target=g.normal(size=(n, 3)) * 0.01, truth={"mu_min": np.asarray(mu)},
                       episode=np.zeros(n, dtype=np.int64), row=np.arange(n))


def test_each_window_is_predicted_at_its_own_friction():
    dpm = load_default_model("dpm")[0]
    w = _windows([1.0, 0.4, 1.0, 0.65, 0.4])
    got = true_tire_predictions(dpm, w)
    ref = TrueTireDPM.from_dpm(dpm, load_vehicle_params())
    for i, mu in enumerate(w.truth["mu_min"]):
        ref.set_friction(mu)
        with torch.no_grad():
            want = ref(torch.as_tensor(w.history[i:i + 1], dtype=torch.float32)).double().numpy()[0]
        np.testing.assert_allclose(got[i], want, rtol=1e-5, atol=1e-7)
    assert not np.allclose(got[0], got[1])         # the friction matters


def test_friction_bins_and_errors():
    w = _windows([1.0, 0.4, 0.995, 0.65])
    bins = friction_bins(w)
    assert bins["dry"].tolist() == [True, False, True, False] and bins["all"].all()
    err = errors_by_friction(w.target + 0.1, w, bins)
    assert set(err) == {"all", "dry", "low"} and abs(err["dry"]["vy"]["rmse"] - 0.1) < 1e-12
    assert friction_bins(SplitArrays(w.history, w.target, {}, w.episode, w.row)) is None
