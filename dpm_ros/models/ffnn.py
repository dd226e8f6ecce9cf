"""FF-NN: the paper's baseline — an MLP from the (state, action) history to the state residual."""

from __future__ import annotations

import torch
from torch import nn

from dpm_ros.models.config import STATE_NAMES, ModelConfig
from dpm_ros.models.trunk import Normalizer, Trunk, columns


class FeedForwardModel(nn.Module):
    """x_{t+1} − x_t = F(H_t).

    Input ``history`` (N, H, 5): index 0 is the newest step t, each step (vx, vy, r, δ, v_des).
    Output (N, 3): the residual (Δvx, Δvy, Δr) over ``config.dt``.  The last layer predicts the
    residual in units of ``target_std`` (set from the training data), so both models train on
    well-scaled targets.
    """

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        if config.kind != "ffnn":
            raise ValueError("FeedForwardModel needs a config of kind 'ffnn'")
        self.config = config
        self.input_norm = Normalizer(config.input_size)
        self.register_buffer("target_std", torch.ones(len(STATE_NAMES)))
        self.trunk = Trunk(config.input_size, config.hidden, len(STATE_NAMES))

    def forward(self, history: torch.Tensor) -> torch.Tensor:
        z = self.trunk(self.input_norm(history.reshape(history.shape[0], -1)))
        return z * self.target_std

    def rollout_step(self, history: torch.Tensor, carry=None):
        """``forward`` in the rollout layout (see :func:`columns`); carries nothing."""
        z = self.trunk.forward_columns(self.input_norm.forward_columns(columns(history)))
        return (z * self.target_std[:, None]).t(), None

