"""Cost terms ("critics") of the SMPPI objective, each separate, weighted and switchable.

c(x) = Track + Slip + Speed (paper eq. 11-14), evaluated on every predicted step of every rollout.
Each critic maps a :class:`~dpm_ros.mppi.rollout.Trajectories` batch and the run-time context
(v_ref) to a (K, T) cost; :class:`CostFunction` sums the enabled ones with their weights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch

from dpm_ros.mppi.costmap import CostMap
from dpm_ros.mppi.rollout import Trajectories


@dataclass
class CostContext:
    v_ref: float          # [m/s] reference speed for this iteration (fixed, or the risk law's)


class Critic:
    name = "critic"

    def __init__(self, weight: float = 1.0, enabled: bool = True) -> None:
        if not (math.isfinite(weight) and weight >= 0):
            raise ValueError(f"{self.name}: weight must be ≥ 0, got {weight!r}")
        self.weight = float(weight)
        self.enabled = bool(enabled)

    def __call__(self, traj: Trajectories, ctx: CostContext) -> torch.Tensor:  # pragma: no cover - interface
        raise NotImplementedError


class TrackBoundary(Critic):
    """weight·M(px, py): the impulse-like penalty for leaving the track (paper: 10000).

    ``absorbing``: a rollout that has left the track counts as outside for the rest of the horizon
    (leaving ends the run).  Per-step M alone rewards a short excursion: when every sample left the
    track, the cheapest was the one that crossed the outside band fastest, and the plan sped up
    towards the edge (race track, measured).  With it, leaving later is always cheaper.
    """

    name = "track"

    def __init__(self, cost_map: CostMap, weight: float = 10000.0, enabled: bool = True,
                 absorbing: bool = False) -> None:
        super().__init__(weight, enabled)
        self.cost_map = cost_map
        self.absorbing = bool(absorbing)

    def __call__(self, traj: Trajectories, ctx: CostContext) -> torch.Tensor:
        m = self.cost_map(traj.px, traj.py)
        return torch.cummax(m, dim=-1).values if self.absorbing else m


class CircleTracking(Critic):
    """(√(px² + py²) − R)²: stay on the circle of radius R around the origin (circular track)."""

    name = "circle"

    def __init__(self, radius: float = 20.0, weight: float = 1.0, enabled: bool = True) -> None:
        super().__init__(weight, enabled)
        if not (math.isfinite(radius) and radius > 0):
            raise ValueError(f"circle radius must be > 0, got {radius!r}")
        self.radius = float(radius)

    def __call__(self, traj: Trajectories, ctx: CostContext) -> torch.Tensor:
        return (torch.sqrt(traj.px ** 2 + traj.py ** 2) - self.radius) ** 2


class SlipPenalty(Critic):
    """α² + hard·I(|α| > α_th) with the body slip angle α = −atan(vy / |vx|) (paper eq. 13)."""

    name = "slip"

    def __init__(self, threshold: float = 0.1, hard: float = 10000.0, weight: float = 1.0,
                 enabled: bool = True, low_speed: float = 1.0) -> None:
        super().__init__(weight, enabled)
        if not (math.isfinite(threshold) and threshold > 0):
            raise ValueError(f"slip threshold must be > 0 rad, got {threshold!r}")
        self.threshold, self.hard, self.low_speed = float(threshold), float(hard), float(low_speed)

    def __call__(self, traj: Trajectories, ctx: CostContext) -> torch.Tensor:
        alpha = -torch.atan(traj.vy / torch.clamp(traj.vx.abs(), min=self.low_speed))
        return alpha ** 2 + self.hard * (alpha.abs() > self.threshold).to(alpha.dtype)


class SpeedTracking(Critic):
    """(vx − v_ref)² (paper eq. 14)."""

    name = "speed"

    def __call__(self, traj: Trajectories, ctx: CostContext) -> torch.Tensor:
        return (traj.vx - ctx.v_ref) ** 2


@dataclass
class CostFunction:
    critics: list[Critic] = field(default_factory=list)

    def __call__(self, traj: Trajectories, ctx: CostContext) -> torch.Tensor:
        """Σ over enabled critics of weight·cost, summed over the horizon: (K,)."""
        total = torch.zeros(traj.px.shape[0], dtype=traj.px.dtype, device=traj.px.device)
        for c in self.critics:
            if c.enabled and c.weight > 0:
                total = total + c.weight * c(traj, ctx).sum(dim=1)
        return total

    def breakdown(self, traj: Trajectories, ctx: CostContext) -> dict[str, torch.Tensor]:
        """Per-critic weighted cost (K,) — for diagnostics."""
        return {c.name: c.weight * c(traj, ctx).sum(dim=1) for c in self.critics if c.enabled}

    def by_name(self, name: str) -> Critic:
        for c in self.critics:
            if c.name == name:
                return c
        raise KeyError(name)


def default_costs(track, device="cpu", dtype=torch.float32, slip_threshold: float = 0.1,
                  edge_margin: float = 0.0, absorbing: bool = False, cost_map: CostMap | None = None) -> CostFunction:
    """Track (+ circle tracking on the circle), Slip, Speed with the paper's weights.

    ``cost_map``: reuse one built for this track and margin (building projects the track over a
    grid, ≈ 1 s on the race track) instead of building it again.
    """
    if cost_map is None:
        cost_map = CostMap(track, edge_margin=edge_margin, device=device, dtype=dtype)
    critics: list[Critic] = [TrackBoundary(cost_map, absorbing=absorbing)]
    if track.kind == "circle":
        critics.append(CircleTracking(radius=float(track.radius)))
    critics += [SlipPenalty(threshold=slip_threshold), SpeedTracking()]
    return CostFunction(critics)
