"""The shared MLP trunk and the input normalization that is saved with every model."""

from __future__ import annotations

import torch
from torch import nn


class Normalizer(nn.Module):
    """Per-feature affine normalization ``(x − mean) / std``; statistics live in the state dict."""

    def __init__(self, size: int) -> None:
        super().__init__()
        self.register_buffer("mean", torch.zeros(size))
        self.register_buffer("std", torch.ones(size))

    @torch.no_grad()
    def fit(self, x: torch.Tensor, min_std: float = 1e-6) -> None:
        """Set the statistics from samples ``x`` (N, size)."""
        self.mean.copy_(x.mean(dim=0))
        self.std.copy_(x.std(dim=0).clamp_min(min_std))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std

    def forward_columns(self, x_t: torch.Tensor) -> torch.Tensor:
        """The same on ``x_t`` = xᵀ (size, N): one sample per column (the rollout layout)."""
        return (x_t - self.mean[:, None]) / self.std[:, None]


class Trunk(nn.Module):
    """``len(hidden)`` ReLU hidden layers and a linear output layer (paper eqs. 5-7)."""

    def __init__(self, inputs: int, hidden: tuple[int, ...], outputs: int) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        width = inputs
        for h in hidden:
            layers += [nn.Linear(width, h), nn.ReLU()]
            width = h
        self.hidden = nn.Sequential(*layers)
        self.out = nn.Linear(width, outputs)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.out(self.hidden(x))

    def forward_columns(self, x_t: torch.Tensor) -> torch.Tensor:
        """``forward`` on ``x_t`` = xᵀ (inputs, N) → (outputs, N), one sample per column.

        Rollouts keep the batch innermost so that each per-sample output row is contiguous and the
        elementwise physics after the last layer vectorizes.  The layouts of the products are the
        fastest measured here for each layer's shape (MKL, ``dpm-ros bench controller``): the hidden
        layers batch-major, x·Wᵀ (the transposed input is a free view), the narrow last layer W·hᵀ.
        """
        h = x_t.t()
        for layer in self.hidden:
            h = torch.mm(h, layer.weight.t()) + layer.bias if isinstance(layer, nn.Linear) else layer(h)
        return torch.mm(self.out.weight, h.t()) + self.out.bias[:, None]

def columns(history: torch.Tensor) -> torch.Tensor:
    """(N, H, 5) history → (H·5, N), one sample per column; a view when the batch is innermost.

    Rollouts store their histories batch-innermost (``dpm_ros.mppi.rollout``), so this costs nothing
    there; any other layout is copied once.
    """
    return history.permute(1, 2, 0).reshape(-1, history.shape[0])
