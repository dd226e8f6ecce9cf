"""The DPM's differentiable physics layers: slip angles, the Pacejka layer, the bicycle-model layer.

Sign convention.  The paper's eq. (1) gives α_f = atan((vy + lf·r)/vx) − δ; a tire produces force
*against* that slip.  We use the opposite sign, α_f = δ − atan((vy + lf·r)/vx) and
α_r = −atan((vy − lr·r)/vx) (ISO/REP 103: positive α gives a force toward +y), so eq. (2) with
B, C, D > 0 yields forces in base_link's +y and the cornering stiffness Fy/α is positive, as eq. (10)
assumes.  Everything else is eq. (2) and eq. (8) as written.
"""

from __future__ import annotations

import torch


def slip_angles(vx: torch.Tensor, vy: torch.Tensor, r: torch.Tensor, delta: torch.Tensor, lf: float,
                lr: float, low_speed: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Front and rear slip angles [rad]; vx is floored at ``low_speed`` so v → 0 stays finite."""
    flow_f, alpha_r = flow_angles(vx, vy, r, lf, lr, low_speed)
    return delta - flow_f, alpha_r


def flow_angles(vx: torch.Tensor, vy: torch.Tensor, r: torch.Tensor, lf: float, lr: float,
                low_speed: float) -> tuple[torch.Tensor, torch.Tensor]:
    """The parts of :func:`slip_angles` that do not depend on δ: (atan((vy + lf·r)/vx), α_r).

    α_f = δ − the first; a filter that sees one state under several steering angles computes this once.
    """
    vx_safe = torch.clamp(vx, min=low_speed)
    return torch.atan((vy + lf * r) / vx_safe), -torch.atan((vy - lr * r) / vx_safe)


def pacejka(alpha: torch.Tensor, b: torch.Tensor, c: torch.Tensor, d: torch.Tensor, e: torch.Tensor,
            fz: float) -> torch.Tensor:
    """Paper eq. (2): Fy = Fz·D·sin(C·atan(B·α − E·(B·α − atan(B·α))))."""
    ba = b * alpha
    return fz * d * torch.sin(c * torch.atan(ba - e * (ba - torch.atan(ba))))


def bicycle(vx: torch.Tensor, vy: torch.Tensor, r: torch.Tensor, delta: torch.Tensor, fx: torch.Tensor,
            fy_f: torch.Tensor, fy_r: torch.Tensor, mass: float, yaw_inertia: float, lf: float,
            lr: float) -> torch.Tensor:
    """Paper eq. (8): ẋ = (v̇x, v̇y, ṙ) of the dynamic bicycle model, stacked on the last axis."""
    return torch.stack(bicycle_terms(vx, vy, r, delta, fx, fy_f, fy_r, mass, yaw_inertia, lf, lr), dim=-1)


def bicycle_terms(vx: torch.Tensor, vy: torch.Tensor, r: torch.Tensor, delta: torch.Tensor, fx: torch.Tensor,
                  fy_f: torch.Tensor, fy_r: torch.Tensor, mass: float, yaw_inertia: float, lf: float,
                  lr: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """:func:`bicycle` as three separate tensors (v̇x, v̇y, ṙ): no stacked copy inside rollouts."""
    cos_d = torch.cos(delta)
    sin_d = torch.sin(delta)
    dvx = (fx - fy_f * sin_d + mass * vy * r) / mass
    dvy = (fy_r + fy_f * cos_d - mass * vx * r) / mass
    dr = (fy_f * cos_d * lf - fy_r * lr) / yaw_inertia
    return dvx, dvy, dr


def delta_c_alpha(c_alpha: torch.Tensor, threshold: float) -> torch.Tensor:
    """Paper eq. (10): ΔCα = max(0, Cα,th − Cα), the drop of rear cornering stiffness."""
    return torch.clamp(threshold - c_alpha, min=0.0)
