"""Open-loop multi-step prediction: what SMPPI relies on over its horizon.

From a start row k the model is fed its own predicted states and the *recorded* actions for
``steps`` periods; the error against the recorded states is taken at every step.  Starts are every
``stride`` rows where rows k … k+steps are consecutive windows of one episode.  A model with a
``rollout_step`` (the DPM) is stepped exactly as SMPPI's rollout steps it: the transient slip and
the steering actuator it ends one step with are carried into the next, not re-filtered from the
predicted history.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from dpm_ros.data.dataset import SplitArrays
from dpm_ros.mppi.rollout import stepper


def rollout_starts(windows: SplitArrays, steps: int, stride: int) -> np.ndarray:
    """Indices i into ``windows`` such that i … i+steps are rows k … k+steps of one episode."""
    n = len(windows)
    if n <= steps:
        return np.zeros(0, dtype=np.int64)
    i = np.arange(n - steps)
    ok = (windows.episode[i + steps] == windows.episode[i]) & (windows.row[i + steps] - windows.row[i] == steps)
    starts = i[ok]
    if starts.size == 0:
        return starts
    keep, last = [], -stride
    for s in starts:                 # thin to one start per `stride` rows
        if s - last >= stride:
            keep.append(s)
            last = s
    return np.asarray(keep, dtype=np.int64)


@torch.no_grad()
def open_loop_errors(model: nn.Module, windows: SplitArrays, steps: int = 30, stride: int = 10) -> np.ndarray:
    """RMSE of (vx, vy, r) after 1 … ``steps`` predicted periods, shape (steps, 3)."""
    starts = rollout_starts(windows, steps, stride)
    if starts.size == 0:
        raise ValueError(f"no stretch of {steps + 1} consecutive windows to roll out over")
    dtype = next(model.parameters()).dtype
    dev = next(model.parameters()).device
    hist = torch.as_tensor(windows.history[starts], dtype=dtype, device=dev).clone()   # (N, H, 5)
    sq = np.zeros((steps, 3))
    step = stepper(model)
    carry = None
    for j in range(1, steps + 1):
        res, carry = step(hist, carry)
        x_next = hist[:, 0, :3] + res
        rec = torch.as_tensor(windows.history[starts + j], dtype=dtype, device=dev)  # recorded x, u at k+j
        sq[j - 1] = ((x_next - rec[:, 0, :3]) ** 2).mean(dim=0).double().cpu().numpy()
        newest = torch.cat([x_next, rec[:, 0, 3:]], dim=1)
        hist = torch.cat([newest[:, None], hist[:, :-1]], dim=1)
    return np.sqrt(sq)
