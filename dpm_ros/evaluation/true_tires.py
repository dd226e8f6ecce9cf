"""Is the DPM's error in its physics layers or in its learned tires?  The same layers with the true tires.

For every DPM, the same model with the simulator's own tires at each window's true μ (the lowest
under its wheels; :class:`~dpm_ros.models.true_tires.TrueTireDPM`: learned Fx, actuator and
relaxation kept) is scored next to it on the validation drive, on dry road (μ ≥ 0.99) and on low
friction separately.
Where the true tires do better than the learned ones, the layers can carry the dynamics and the
learning falls short; where they do worse, the layers' structure (static loads, pure slip, one
track) is the limit.  Needs the simulator's ground truth μ and assumes the shipped vehicle file.
"""

from __future__ import annotations

import numpy as np
import torch

from dpm_ros.data.dataset import SplitArrays
from dpm_ros.evaluation.metrics import rmse_emax

DRY_MU = 0.99


def friction_bins(windows: SplitArrays) -> dict[str, np.ndarray] | None:
    """Masks of the windows on dry road and on lower friction (None without ground-truth μ)."""
    mu = windows.truth.get("mu_min")
    if mu is None:
        return None
    return {"all": np.ones(len(mu), dtype=bool), "dry": mu >= DRY_MU, "low": mu < DRY_MU}


def errors_by_friction(pred: np.ndarray, windows: SplitArrays, bins: dict[str, np.ndarray]) -> dict:
    """RMSE/E_max per state for each bin with samples."""
    return {name: rmse_emax(pred[mask], windows.target[mask]) for name, mask in bins.items() if mask.any()}


def true_tire_predictions(dpm: torch.nn.Module, windows: SplitArrays, params=None) -> np.ndarray:
    """One-step residuals of ``dpm`` with the simulator's tires at each window's true μ (M, 3)."""
    from dpm_ros.evaluation.predict import predict
    from dpm_ros.models.true_tires import TrueTireDPM
    from dpm_ros.vehicle import load_vehicle_params

    model = TrueTireDPM.from_dpm(dpm, params or load_vehicle_params())
    mu = np.round(np.asarray(windows.truth["mu_min"], dtype=np.float64), 4)
    out = np.zeros(windows.target.shape)
    for level in np.unique(mu):
        idx = np.flatnonzero(mu == level)
        model.set_friction(float(level))
        out[idx] = predict(model, SplitArrays(windows.history[idx], windows.target[idx], {},
                                              windows.episode[idx], windows.row[idx]))
    return out
