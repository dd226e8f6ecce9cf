"""Batched open-loop rollouts of a learned model for SMPPI, with the kinematic states integrated.

The model maps a history window (N, H, 5), newest first, each step (vx, vy, r, δ, v_des), to the
residual x_{t+1} − x_t.  Histories live in one preallocated buffer in *reverse* time order with the
batch innermost, so each step's window is a slice (a view) and nothing is concatenated inside the loop.  Pose (px, py, θ) is
integrated from the predicted (vx, vy, r) with the trapezoidal rule in the world frame.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import torch

Dynamics = Callable[[torch.Tensor], torch.Tensor]


class Trajectories(NamedTuple):
    """Predicted steps 1 … T of K rollouts; every field (K, T)."""

    px: torch.Tensor
    py: torch.Tensor
    yaw: torch.Tensor
    vx: torch.Tensor
    vy: torch.Tensor
    r: torch.Tensor

    def stacked(self) -> torch.Tensor:
        """(K, T, 6): px, py, yaw, vx, vy, r."""
        return torch.stack(tuple(self), dim=-1)


def stepper(model: Dynamics) -> Callable[[torch.Tensor, object], tuple[torch.Tensor, object]]:
    """``(window, carry) -> (residual, carry)`` of one prediction step.

    The model's own ``rollout_step`` (the DPM carries transient slip and its actuator angle from
    step to step), or a plain call for any other dynamics, which carries nothing.
    """
    step = getattr(model, "rollout_step", None)
    return step if step is not None else (lambda window, carry: (model(window), None))


def rollout(model: Dynamics, history: torch.Tensor, pose: torch.Tensor, actions: torch.Tensor,
            dt: float) -> Trajectories:
    """Roll ``actions`` (K, T, 2) out from ``history`` (H, 5) and ``pose`` (px, py, θ).

    ``history[0]`` holds the current state x_t; its action slot is ignored and filled with each
    rollout's first action (row k of a dataset: the state and the command that answers it).
    """
    k, t_len, _ = actions.shape
    h = history.shape[0]
    # (T + H, 5, K): index t_len is x_t, larger = older, smaller = predicted; the batch is innermost,
    # so each step's window buf[now:now + H] seen as (K, H, 5) is a view whose per-sample
    # features are contiguous rows (what makes the model's elementwise physics vectorize).
    buf = torch.empty((t_len + h, 5, k), dtype=actions.dtype, device=actions.device)
    buf[t_len:] = history.to(actions)[:, :, None]
    buf[1:t_len + 1, 3:5] = actions.flip(1).permute(1, 2, 0)    # action i answers the state at t_len − i
    step = stepper(model)
    carry = None
    for i in range(t_len):
        now = t_len - i
        res, carry = step(buf[now:now + h].permute(2, 0, 1), carry)
        torch.add(buf[now, :3], res.t(), out=buf[now - 1, :3])
    states = buf[:t_len + 1, :3].flip(0).permute(1, 2, 0)         # (3, K, T + 1), x_t first
    return trajectories(states[0], states[1], states[2], pose.to(actions), dt)


def trajectories(vx: torch.Tensor, vy: torch.Tensor, r: torch.Tensor, pose: torch.Tensor, dt: float) -> Trajectories:
    """Pose integrated from (vx, vy, r), each (K, T + 1) with x_t first: steps 1 … T (shared with
    the fast rollout, dpm_ros.mppi.fast_rollout)."""
    k = vx.shape[0]
    yaw = pose[2] + torch.cumsum(0.5 * (r[:, 1:] + r[:, :-1]) * dt, dim=1)
    yaw_prev = torch.cat([torch.full((k, 1), float(pose[2]), dtype=yaw.dtype, device=yaw.device), yaw[:, :-1]], 1)
    # world-frame velocity at both ends of each step, averaged (trapezoid)
    c0, s0, c1, s1 = torch.cos(yaw_prev), torch.sin(yaw_prev), torch.cos(yaw), torch.sin(yaw)
    dx = 0.5 * ((vx[:, :-1] * c0 - vy[:, :-1] * s0) + (vx[:, 1:] * c1 - vy[:, 1:] * s1)) * dt
    dy = 0.5 * ((vx[:, :-1] * s0 + vy[:, :-1] * c0) + (vx[:, 1:] * s1 + vy[:, 1:] * c1)) * dt
    px = pose[0] + torch.cumsum(dx, dim=1)
    py = pose[1] + torch.cumsum(dy, dim=1)
    return Trajectories(px, py, yaw, vx[:, 1:], vy[:, 1:], r[:, 1:])
