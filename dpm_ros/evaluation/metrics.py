"""Error metrics of the paper's Tables II/III and of the latent-force comparison."""

from __future__ import annotations

from typing import Any

import numpy as np

STATES = ("vx", "vy", "r")


def rmse_emax(pred: np.ndarray, target: np.ndarray) -> dict[str, dict[str, float]]:
    """Per state: RMSE and maximum absolute error (E_max) of (M, 3) predictions."""
    err = np.asarray(pred, dtype=np.float64) - np.asarray(target, dtype=np.float64)
    if err.ndim != 2 or err.shape[1] != len(STATES) or err.shape[0] == 0:
        raise ValueError(f"need non-empty (M, 3) predictions, got shape {err.shape}")
    return {s: {"rmse": float(np.sqrt(np.mean(err[:, i] ** 2))), "emax": float(np.max(np.abs(err[:, i])))}
            for i, s in enumerate(STATES)}


def nrmse_r2(estimate: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    """RMSE normalized by the truth's range (max − min), and the coefficient of determination R²."""
    est, tru = np.asarray(estimate, dtype=np.float64), np.asarray(truth, dtype=np.float64)
    if est.shape != tru.shape or est.size < 2:
        raise ValueError("estimate and truth need the same shape and at least two samples")
    rmse = float(np.sqrt(np.mean((est - tru) ** 2)))
    span = float(np.max(tru) - np.min(tru))
    ss_tot = float(np.sum((tru - tru.mean()) ** 2))
    return {"rmse": rmse, "nrmse": rmse / span if span > 0 else float("inf"),
            "r2": 1.0 - float(np.sum((est - tru) ** 2)) / ss_tot if ss_tot > 0 else float("nan")}


def mean_std(values: list[float]) -> dict[str, Any]:
    """Mean and (population) standard deviation over seeds, with the per-seed values."""
    a = np.asarray(values, dtype=np.float64)
    return {"mean": float(a.mean()), "std": float(a.std()), "values": [float(v) for v in a]}
