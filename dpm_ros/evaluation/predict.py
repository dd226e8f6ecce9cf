"""A model's outputs over dataset windows, in batches: one-step residuals and the DPM's latent read-out.

Its own module so that the estimation report and the true-tire reference both use it without
importing each other.
"""

from __future__ import annotations

import numpy as np
import torch

from dpm_ros.data.dataset import SplitArrays


def predict(model: torch.nn.Module, windows: SplitArrays, batch: int = 8192) -> np.ndarray:
    """Residual predictions (M, 3) for every window."""
    out = []
    with torch.no_grad():
        for i in range(0, len(windows), batch):
            out.append(model(torch.as_tensor(windows.history[i:i + batch], dtype=torch.float32)).double().numpy())
    return np.concatenate(out) if out else np.zeros((0, 3))


def latent(model: torch.nn.Module, windows: SplitArrays, batch: int = 8192) -> dict[str, np.ndarray]:
    """The DPM's latent read-out for every window, as NumPy arrays."""
    parts: dict[str, list[np.ndarray]] = {}
    with torch.no_grad():
        for i in range(0, len(windows), batch):
            lat = model.latent(torch.as_tensor(windows.history[i:i + batch], dtype=torch.float32))
            for k in ("fy_front", "fy_rear", "alpha_rear", "c_alpha_rear", "delta_c_alpha"):
                parts.setdefault(k, []).append(getattr(lat, k).double().numpy())
    return {k: np.concatenate(v) for k, v in parts.items()}
