"""The paper's 2-D cost map M(px, py): 1 outside the track boundary, 0 inside, as a torch grid.

``edge_margin`` moves the boundary that inward on both sides: the plan then keeps the centre of
gravity that far from the edge, a margin for the car's half width and for the model's errors.

Built once per track from :meth:`dpm_ros.track.Track.is_outside` at ``resolution``; a lookup is a
gather, so thousands of rollout points cost one indexing op.  Points off the grid count as outside.
"""

from __future__ import annotations

import numpy as np
import torch


class CostMap:
    def __init__(self, track, resolution: float = 0.25, margin: float = 5.0, edge_margin: float = 0.0,
                 device: str | torch.device = "cpu", dtype: torch.dtype = torch.float32) -> None:
        if not (resolution > 0):
            raise ValueError("cost map resolution must be > 0")
        self.edge_margin = float(edge_margin)
        self.track_name = track.name
        self.bounded = track.width is not None
        if not self.bounded:                   # flat ground: nowhere is outside
            self.origin = (0.0, 0.0)
            self.resolution = resolution
            self.grid = torch.zeros((1, 1), dtype=dtype, device=device)
            return
        pts = np.asarray(track.centerline)
        half = 0.5 * track.width + margin
        x0, y0 = pts[:, 0].min() - half, pts[:, 1].min() - half
        x1, y1 = pts[:, 0].max() + half, pts[:, 1].max() + half
        nx, ny = int(np.ceil((x1 - x0) / resolution)) + 1, int(np.ceil((y1 - y0) / resolution)) + 1
        xs = x0 + (np.arange(nx) + 0.5) * resolution
        ys = y0 + (np.arange(ny) + 0.5) * resolution
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        outside = np.asarray(track.is_outside(gx.ravel(), gy.ravel(), self.edge_margin), dtype=np.float64).reshape(nx, ny)
        self.origin = (float(x0), float(y0))
        self.resolution = float(resolution)
        self.grid = torch.as_tensor(outside, dtype=dtype, device=device)

    def to(self, device, dtype=None) -> CostMap:
        self.grid = self.grid.to(device=device, dtype=dtype or self.grid.dtype)
        return self

    def __call__(self, px: torch.Tensor, py: torch.Tensor) -> torch.Tensor:
        """M at the points (any shape): 1.0 outside (or off the grid), 0.0 inside."""
        if not self.bounded:
            return torch.zeros_like(px)
        nx, ny = self.grid.shape
        ix = torch.floor((px - self.origin[0]) / self.resolution)
        iy = torch.floor((py - self.origin[1]) / self.resolution)
        off = (ix < 0) | (ix >= nx) | (iy < 0) | (iy >= ny) | ~torch.isfinite(px) | ~torch.isfinite(py)
        ixc = ix.clamp(0, nx - 1).nan_to_num(0).long()
        iyc = iy.clamp(0, ny - 1).nan_to_num(0).long()
        vals = self.grid[ixc, iyc]
        return torch.where(off, torch.ones_like(vals), vals)
