"""Smooth MPPI (Kim, Lee & Lee 2022): MPPI over the action *derivative*, integrated to actions.

Reading of the integration (issue [D]): **cumulative along the horizon**, as in the paper's lifted
system u_{t+1} = u_t + u̇_t·Δt.  Each sample's action sequence starts from the action applied last
(``u_prev``) and integrates its own derivative sequence: U_k[t] = u_prev + Δt·Σ_{τ ≤ t} V_k[τ].
So a derivative perturbation early in the horizon shifts every later action, which is what makes
the sampled sequences smooth; clamping to the action bounds happens after the integration.

One iteration: sample ε ~ N(0, Σ) (K, T, 2) → V_k = clip(V + ε, ±u̇_max) → U_k → rollouts with the
learned model → cost S_k = Σ_t c(x_t) + Σ_t ω·V_k[t]² (+ optional λ·γ·V Σ⁻¹ ε) → weights
w_k ∝ exp(−(S_k − min S)/λ) → V ← V + Σ_k w_k ε_k.  The first action is applied; V is shifted by one
step for the next iteration (warm start).

When no sample has a finite cost (every rollout left the model's range, or the costs overflow),
there is nothing to weight: w would be exp(inf − inf) = NaN.  The iteration then keeps the
previous plan shifted by one step (``PlanResult.fallback = "infeasible"``, counted in
``SMPPI.infeasible``), so the action stays finite and smooth.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Callable

import torch

from dpm_ros.mppi.config import SMPPIConfig
from dpm_ros.mppi.costs import CostContext, CostFunction
from dpm_ros.mppi.rollout import Dynamics, Trajectories, rollout


@dataclass
class PlanResult:
    action: tuple[float, float]        # (δ [rad], v_des [m/s]) to apply now
    actions: torch.Tensor              # (T, 2) the optimal sequence (after the update)
    min_cost: float
    mean_cost: float
    effective_samples: float           # 1 / Σ w²
    seconds: float                     # the iteration, without the trajectory of the optimal sequence
    rollouts: torch.Tensor | None = None   # (n, T, 2) px, py of a subsample, if asked
    fallback: str | None = None        # None: an update; "infeasible": no finite cost, previous plan shifted
    samples: int = 0                   # K this iteration used
    predict: Callable[[], torch.Tensor] | None = field(default=None, repr=False)
    _trajectory: torch.Tensor | None = field(default=None, repr=False)

    @property
    def trajectory(self) -> torch.Tensor:
        """(T, 6) predicted px, py, yaw, vx, vy, r of the optimal sequence.

        Rolled out on first use, not inside :meth:`SMPPI.plan`: it only feeds the published path,
        so a node sends the command first and pays for this one-sample rollout afterwards.
        """
        if self._trajectory is None:
            self._trajectory = self.predict()
        return self._trajectory


class SMPPI:
    def __init__(self, model: Dynamics, costs: CostFunction, config: SMPPIConfig | None = None) -> None:
        self.model = model
        self._model_lock = threading.Lock()       # plan() and a plan's late trajectory share the model
        self.reconfigure(costs, config or SMPPIConfig())

    def reconfigure(self, costs: CostFunction, config: SMPPIConfig) -> None:
        """New costs and settings (bounds, noise, seed): the plan restarts from zero derivatives."""
        self.config = cfg = config
        self.costs = costs
        self.device = torch.device(cfg.device)
        self.dtype = getattr(torch, cfg.dtype)
        if cfg.threads:
            torch.set_num_threads(cfg.threads)
        kw = {"device": self.device, "dtype": self.dtype}
        self.noise_std = torch.tensor(cfg.noise_std, **kw)
        self.rate_max = torch.tensor((cfg.steer_rate_limit, cfg.accel_limit), **kw)
        self.u_lo = torch.tensor((-cfg.steer_limit, cfg.speed_min), **kw)
        self.u_hi = torch.tensor((cfg.steer_limit, cfg.speed_max), **kw)
        self.smooth = torch.tensor(cfg.smoothness, **kw)
        self.gen = torch.Generator(device=self.device).manual_seed(cfg.seed)
        self.infeasible = 0                       # iterations with no finite cost (previous plan kept)
        self._fast, self.rollout_note = _fast_rollout(self.model, cfg, self.dtype)
        self.reset()

    def reset(self, u_prev: Sequence[float] = (0.0, 0.0)) -> None:
        """Forget the plan; the next iteration starts from ``u_prev`` with zero derivatives."""
        kw = {"device": self.device, "dtype": self.dtype}
        self.V = torch.zeros((self.config.horizon, 2), **kw)
        self.u_prev = torch.maximum(torch.minimum(torch.tensor(u_prev, **kw), self.u_hi), self.u_lo)

    def integrate(self, v: torch.Tensor) -> torch.Tensor:
        """Derivative sequences (..., T, 2) → action sequences, cumulative from ``u_prev``, clamped."""
        u = self.u_prev + torch.cumsum(v, dim=-2) * self.config.dt
        return torch.maximum(torch.minimum(u, self.u_hi), self.u_lo)

    @torch.no_grad()
    def plan(self, history: torch.Tensor, pose: torch.Tensor, v_ref: float, n_rollouts: int = 0,
             samples: int | None = None) -> PlanResult:
        """One SMPPI iteration from the current ``history`` (H, 5) and ``pose`` (px, py, θ).

        ``samples``: K for this iteration only (the realtime anytime policy, dpm_ros.mppi.anytime);
        None = ``config.samples``."""
        t0 = time.perf_counter()
        cfg = self.config
        n = cfg.samples if samples is None else int(samples)
        if n < 1:
            raise ValueError(f"SMPPI: samples must be >= 1, got {n}")
        history = torch.as_tensor(history, dtype=self.dtype, device=self.device)
        pose = torch.as_tensor(pose, dtype=self.dtype, device=self.device)
        if not (torch.isfinite(history).all() and torch.isfinite(pose).all()):
            raise ValueError("SMPPI: non-finite state or history")
        eps = torch.randn((n, cfg.horizon, 2), generator=self.gen, device=self.device,
                          dtype=self.dtype) * self.noise_std
        v = torch.maximum(torch.minimum(self.V + eps, self.rate_max), -self.rate_max)
        eps = v - self.V
        u = self.integrate(v)
        with self._model_lock:
            traj = self._roll(history, pose, u)
        ctx = CostContext(v_ref=float(v_ref))
        cost = self.costs(traj, ctx) + (self.smooth * v ** 2).sum(dim=(1, 2))
        if cfg.control_cost > 0:
            cost = cost + cfg.control_cost * cfg.temperature * (self.V / self.noise_std ** 2 * eps).sum(dim=(1, 2))
        cost = torch.nan_to_num(cost, nan=float("inf"), posinf=float("inf"), neginf=float("inf"))
        finite = torch.isfinite(cost)
        s_min = cost.min()
        fallback = None
        if bool(finite.any()):
            w = torch.exp(-(cost - s_min) / cfg.temperature)
            w = w / w.sum()
            self.V = self.V + (w[:, None, None] * eps).sum(dim=0)
            n_eff = float(1.0 / (w ** 2).sum())
        else:                                     # nothing to weight: keep the previous plan (shifted below)
            fallback = "infeasible"
            self.infeasible += 1
            n_eff = 0.0
        actions = self.integrate(self.V)
        action = (float(actions[0, 0]), float(actions[0, 1]))
        kept = actions.clone()
        result = PlanResult(action=action, actions=kept, predict=self._predictor(history, pose, kept),
                            min_cost=float(s_min), mean_cost=float(cost[finite].mean()) if finite.any() else float("inf"),
                            effective_samples=n_eff, seconds=0.0, fallback=fallback, samples=n)
        if n_rollouts > 0:
            idx = torch.linspace(0, n - 1, min(n_rollouts, n), device=self.device).long()
            result.rollouts = torch.stack((traj.px[idx], traj.py[idx]), dim=-1)
        # apply the first action, warm-start the rest
        self.u_prev = actions[0].clone()
        self.V = torch.cat([self.V[1:], self.V[-1:]], dim=0)
        result.seconds = time.perf_counter() - t0
        return result

    @property
    def rollout_path(self) -> str:
        """Which rollout the plans use: 'fast' (the kernel) or 'torch'."""
        return "torch" if self._fast is None else "fast"

    def _roll(self, history: torch.Tensor, pose: torch.Tensor, actions: torch.Tensor) -> Trajectories:
        """The rollout of ``actions`` (K, T, 2): the fast kernel (``rollout: fast``) or the torch model."""
        if self._fast is not None:
            return self._fast(history, pose, actions, self.config.dt)
        return rollout(self.model, history, pose, actions, self.config.dt)

    def _predictor(self, history: torch.Tensor, pose: torch.Tensor, actions: torch.Tensor) -> Callable[[], torch.Tensor]:
        def predict() -> torch.Tensor:
            with self._model_lock, torch.no_grad():
                return self._roll(history, pose, actions[None]).stacked()[0]
        return predict


def _fast_rollout(model: Dynamics, cfg: SMPPIConfig, dtype: torch.dtype):
    """(the fast rollout or None, why it was not taken or None) for ``cfg.rollout``.

    ``rollout: fast`` on a model or machine the kernel cannot serve (another model class or
    physics option, no C++ compiler) keeps the torch rollout and says why in one WARN line
    (``SMPPI.rollout_note``); the plan's floats are the same either way within float rounding.
    """
    if cfg.rollout != "fast":
        return None, None
    from dpm_ros.mppi.fast_rollout import FastRollout, FastRolloutError

    try:
        return FastRollout(model, dtype, threads=cfg.threads), None
    except FastRolloutError as err:
        note = f"rollout 'fast' not available ({err}); using the torch rollout"
        logging.getLogger("dpm_ros").warning(note)
        return None, note
