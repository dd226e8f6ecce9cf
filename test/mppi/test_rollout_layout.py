"""The rollout's batch-innermost buffer gives the same predictions as a plain step-by-step loop.

The reference below rebuilds every window with ``torch.cat`` in the model's ordinary (N, H, 5)
layout and calls the model's own ``forward`` (FF-NN) or ``rollout_step`` on that contiguous copy
(DPM); the fast path must match it for the shipped models and for a plain callable model.
"""

from __future__ import annotations

import pytest
import torch

from dpm_ros.models.defaults import load_default_model
from dpm_ros.mppi.rollout import rollout


def reference_states(model, history, actions):
    """(K, T, 3) predicted (vx, vy, r), one contiguous (K, H, 5) window per step."""
    k, t_len, _ = actions.shape
    win = history[None].expand(k, -1, -1).clone()
    step = getattr(model, "rollout_step", None)
    carry, out = None, []
    for i in range(t_len):
        win[:, 0, 3:5] = actions[:, i]
        if step is not None:
            res, carry = step(win.contiguous(), carry)
        else:
            res = model(win.contiguous())
        nxt = win[:, 0, :3] + res
        out.append(nxt)
        win = torch.cat([torch.cat([nxt, torch.zeros_like(nxt[:, :2])], 1)[:, None], win[:, :-1]], 1)
    return torch.stack(out, 1)


def sample_problem(k=64, t_len=12, seed=3):
    g = torch.Generator().manual_seed(seed)
    h = torch.zeros(4, 5)
    h[:, 0], h[:, 1], h[:, 2], h[:, 3], h[:, 4] = 8.0, 0.2, 0.35, 0.12, 8.0
    a = torch.stack([0.3 * torch.randn(k, t_len, generator=g).cumsum(1).clamp(-5, 5) * 0.1,
                     8.0 + torch.randn(k, t_len, generator=g).cumsum(1) * 0.3], -1)
    return h, a


@pytest.mark.parametrize("kind", ["ffnn", "dpm"])
def test_shipped_models_roll_out_like_a_plain_loop(kind):
    model = load_default_model(kind)[0].eval()
    h, a = sample_problem()
    with torch.no_grad():
        tr = rollout(model, h, torch.tensor([20.0, 0.0, 1.57]), a, 0.1)
        ref = reference_states(model, h, a)
    fast = torch.stack((tr.vx, tr.vy, tr.r), -1)
    torch.testing.assert_close(fast, ref, rtol=1e-4, atol=1e-4)
    assert float((ref[:, -1] - ref[:, 0]).abs().max()) > 0.1      # the actions did move the state


def test_a_plain_callable_model_sees_the_same_windows():
    seen = []

    class Linear(torch.nn.Module):
        def forward(self, w):
            seen.append(w.clone())
            return 0.1 * w[:, 0, 3:4] * torch.ones(w.shape[0], 3) - 0.05 * w[:, 1, :3]

    h, a = sample_problem(k=5, t_len=6)
    tr = rollout(Linear(), h, torch.tensor([0.0, 0.0, 0.0]), a, 0.1)
    ref = reference_states(Linear(), h, a)
    torch.testing.assert_close(torch.stack((tr.vx, tr.vy, tr.r), -1), ref)
    assert seen[0].shape == (5, 4, 5)
    torch.testing.assert_close(seen[0][:, 0, 3:], a[:, 0])
    torch.testing.assert_close(seen[0][:, 1:], h[None, 1:].expand(5, -1, -1))
