"""DPM: the Deep Pacejka Model — the FF-NN trunk whose last layer is read as tire parameters.

z4 = [Fx, Bf, Cf, Df, Ef, Br, Cr, Dr, Er] (paper eq. 9) → Pacejka layer (eq. 2, slip angles of
eq. 1, static axle loads) → bicycle-model layer (eq. 8) → x_{t+1} − x_t = ẋ·Δt.  With the physics
guard on, each coefficient is a sigmoid into a physical range; off, an unbounded affine map around
the same centre.  :meth:`forward_latent` also returns the latent forces and the risk metric.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
from torch import nn

from dpm_ros.models.config import CENTRE, RANGES, STATE_NAMES, ModelConfig
from dpm_ros.models.physics import bicycle_terms, delta_c_alpha, flow_angles, pacejka, slip_angles
from dpm_ros.models.trunk import Normalizer, Trunk, columns

COEFFICIENTS = ("Fx", "Bf", "Cf", "Df", "Ef", "Br", "Cr", "Dr", "Er")
# RANGES (guard on) and CENTRE (guard off): models.config, where coefficient_ranges is checked


class Latent(NamedTuple):
    """Latent read-out of one DPM forward pass; every field is (N,) except ``coefficients`` (N, 9)."""

    fy_front: torch.Tensor       # [N] front axle lateral force (wheel frame, +y left)
    fy_rear: torch.Tensor        # [N]
    fx: torch.Tensor             # [N] longitudinal force predicted by the network
    alpha_front: torch.Tensor    # [rad] (sign: see dpm_ros.models.physics)
    alpha_rear: torch.Tensor
    c_alpha_rear: torch.Tensor   # [N/rad] rear cornering-stiffness estimate Fy,r / α_r
    delta_c_alpha: torch.Tensor  # [N/rad] ΔCα (paper eq. 10)
    coefficients: torch.Tensor


class DeepPacejkaModel(nn.Module):
    """Same input/output contract as :class:`~dpm_ros.models.ffnn.FeedForwardModel`."""

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        if config.kind != "dpm":
            raise ValueError("DeepPacejkaModel needs a config of kind 'dpm'")
        config.check_vehicle()
        self.config = config
        self.input_norm = Normalizer(config.input_size)
        self.register_buffer("target_std", torch.ones(len(STATE_NAMES)))
        self.trunk = Trunk(config.input_size, config.hidden, len(COEFFICIENTS))
        self._register_coefficient_map()
        if config.steering in ("learned_lag", "rate_limited"):
            # steering actuator time constant τ = exp(log_tau) [s], starts at 0.05 s (a typical EPS)
            self.log_tau = nn.Parameter(torch.tensor(math.log(0.05)))
        if config.steering == "rate_limited":
            # actuator rate limit ρ = exp(log_rate) [rad/s], starts at the vehicle file's (1 rad/s if absent)
            self.log_rate = nn.Parameter(torch.tensor(math.log(config.vehicle.max_steer_rate or 1.0)))
        if config.tire_model == "friction_scaled":
            # per axle (front, rear): C ∈ (1, 2), E ∈ (−3, 0.5), K = B·C·D at μ̂ = 1, s ∈ (0, 1); start at
            # the unguarded centre's curve (B 10, C 1.3, D 1, E −0.5) and s = 0.5
            self.shape_c = nn.Parameter(torch.full((2,), math.log(0.3 / 0.7)))
            self.shape_e = nn.Parameter(torch.full((2,), math.log(2.5 / 1.0)))
            self.log_dry_stiffness = nn.Parameter(torch.full((2,), math.log(13.0)))
            self.stiffness_sensitivity = nn.Parameter(torch.zeros(2))
        if config.relaxation:
            # relaxation lengths σ_f, σ_r [m] = exp(log_sigma), start at 0.5 m (passenger tire)
            self.log_sigma = nn.Parameter(torch.full((2,), math.log(0.5)))

    def relaxation_lengths(self) -> torch.Tensor:
        """(σ_front, σ_rear) [m] of the transient slip (relaxation on)."""
        return torch.exp(self.log_sigma).clamp(0.02, 5.0)

    def steering_time_constant(self) -> torch.Tensor:
        """τ [s] of the steering actuator's first-order lag (steering 'learned_lag' or 'rate_limited')."""
        return torch.exp(self.log_tau).clamp(1e-3, 1.0)

    def steering_rate_limit(self) -> torch.Tensor:
        """ρ [rad/s] of the rate-limited steering actuator (steering 'rate_limited')."""
        return torch.exp(self.log_rate).clamp(0.05, 20.0)

    def _actuator_constants(self, h: float) -> tuple[torch.Tensor, torch.Tensor]:
        """(1 − e^(−h/τ), ρ·h) of :meth:`_actuator_step` for sub-steps of ``h`` (computed once per call)."""
        return 1.0 - torch.exp(-h / self.steering_time_constant()), self.steering_rate_limit() * h

    @staticmethod
    def _actuator_step(delta: torch.Tensor, cmd: torch.Tensor, gain: torch.Tensor, lim: torch.Tensor) -> torch.Tensor:
        """δ after one sub-step of δ̇ = clamp((cmd − δ)/τ, ±ρ): the exact first-order move, rate-limited."""
        return delta + torch.clamp((cmd - delta) * gain, -lim, lim)

    def _actuator_at_t(self, history: torch.Tensor) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """Rate-limited actuator angle at t, and its mean over each history interval.

        Run over the history's commands from the oldest one, which it is taken to have reached;
        ``means[j]`` is the mean angle over [t−j−1, t−j] (command of history step j + 1).
        """
        n = self.config.substeps
        gain, lim = self._actuator_constants(self.config.dt / n)
        last = history.shape[1] - 1
        delta = history[:, last, 3]
        means: list[torch.Tensor] = [delta] * last
        for j in range(last - 1, -1, -1):
            cmd, acc = history[:, j + 1, 3], None
            for _ in range(n):
                nxt = self._actuator_step(delta, cmd, gain, lim)
                acc = delta + nxt if acc is None else acc + (delta + nxt)
                delta = nxt
            # trapezoid mean; the halving is exact, so this equals summing 0.5·(δ + δ') per sub-step
            means[j] = acc * 0.5 / n
        return delta, means

    def steering_angle(self, history: torch.Tensor, step: int = 0, frac: float = 0.5) -> torch.Tensor:
        """δ (N,) at ``frac``·dt after the command of history ``step`` was issued.

        'command': that command itself (the paper).  'learned_lag': a first-order actuator that was
        at the previous command when the new one came, δ_j + (δ_{j+1} − δ_j)·exp(−frac·dt/τ).
        ('rate_limited' has a state of its own: :meth:`_actuator_at_t` and the carried angle.)
        """
        delta = history[:, step, 3]
        if self.config.steering == "command" or step + 1 >= history.shape[1]:
            return delta
        keep = torch.exp(-frac * self.config.dt / self.steering_time_constant())
        return delta + keep * (history[:, step + 1, 3] - delta)

    def _relax(self, alpha: torch.Tensor, alpha_kin: torch.Tensor, vx: torch.Tensor, sigma: torch.Tensor,
               dt: float) -> torch.Tensor:
        """Exact step of α̇ = (vx/σ)(α_kin − α) over ``dt`` with α_kin held (stable for any dt)."""
        return self._relax_over(alpha, alpha_kin, self._travel(vx, dt), sigma)

    def _travel(self, vx: torch.Tensor, dt: float) -> torch.Tensor:
        """−vx·dt [m] (vx floored) of :meth:`_relax`: shared by both axles' filters."""
        return -torch.clamp(vx, min=self.config.low_speed) * dt

    @staticmethod
    def _relax_over(alpha: torch.Tensor, alpha_kin: torch.Tensor, travel: torch.Tensor,
                    sigma: torch.Tensor) -> torch.Tensor:
        a = torch.exp(travel / sigma)
        return a * alpha + (1.0 - a) * alpha_kin

    def _transient_slip_at_t(self, history: torch.Tensor,
                             angles: list[torch.Tensor] | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """(α_f, α_r) at t, filtered from the kinematic slip over the history, oldest to newest.

        Over the interval [t−j−1, t−j] the steering is the one commanded at its start (history step
        j+1) seen through the steering mode (or ``angles[j]``, the rate-limited actuator's mean) and
        the state moves from x_{j+1} to x_j; the filter input is the midpoint slip.
        """
        cfg, veh = self.config, self.config.vehicle
        if angles is None and cfg.steering == "rate_limited":
            angles = self._actuator_at_t(history)[1]
        sig = self.relaxation_lengths()
        last = history.shape[1] - 1
        vx, vy, r = history[:, :, 0], history[:, :, 1], history[:, :, 2]
        # each state's flow angles once (a state is the end of one interval and the start of the next)
        flow = [flow_angles(vx[:, j], vy[:, j], r[:, j], veh.lf, veh.lr, cfg.low_speed) for j in range(last + 1)]
        a_f, a_r = self.steering_angle(history, last) - flow[last][0], flow[last][1]
        for j in range(last - 1, -1, -1):
            d = self.steering_angle(history, j + 1) if angles is None else angles[j]
            travel = self._travel(0.5 * (vx[:, j + 1] + vx[:, j]), cfg.dt)
            a_f = self._relax_over(a_f, 0.5 * ((d - flow[j + 1][0]) + (d - flow[j][0])), travel, sig[0])
            a_r = self._relax_over(a_r, 0.5 * (flow[j + 1][1] + flow[j][1]), travel, sig[1])
        return a_f, a_r

    def coefficients(self, z: torch.Tensor) -> torch.Tensor:
        """Map the last layer z4 (N, 9) to [Fx [N], Bf, Cf, Df, Ef, Br, Cr, Dr, Er].

        One broadcast expression over all nine columns (its layout follows z's: batch innermost in
        rollouts, see Trunk.forward_columns); the per-column constants are built once in __init__.
        """
        base, span, scale = (b.to(z.dtype) for b in (self.coef_base, self.coef_span, self.coef_scale))
        if self.config.physics_guard:
            out = base + span * torch.sigmoid(z + self.coef_offset.to(z.dtype))
        else:
            out = base + span * z
        out = out * scale
        return out if self.config.tire_model == "free" else self._friction_scaled(out)

    def tire_shape(self) -> dict[str, torch.Tensor]:
        """tire_model 'friction_scaled': the learned per-axle (front, rear) C, E, K and s."""
        return {"C": 1.0 + torch.sigmoid(self.shape_c), "E": -3.0 + 3.5 * torch.sigmoid(self.shape_e),
                "K": torch.exp(self.log_dry_stiffness), "s": torch.sigmoid(self.stiffness_sensitivity)}

    def _friction_scaled(self, out: torch.Tensor) -> torch.Tensor:
        """[Fx, Bf, Cf, Df, Ef, Br, ...] from Fx and μ̂ = D per axle and the learned curve shape."""
        shape = self.tire_shape()
        mu = torch.clamp(out[:, [3, 7]].t(), min=1e-3)               # (2, N): μ̂_f, μ̂_r
        c, e = shape["C"][:, None], shape["E"][:, None]
        b = shape["K"][:, None] * (1.0 - shape["s"][:, None] * (1.0 - mu)) / (c * mu)
        cols, n = [out[:, 0]], mu.shape[1]
        for axle in (0, 1):
            cols += [b[axle], c[axle].expand(n), mu[axle], e[axle].expand(n)]
        return torch.stack(cols, dim=0).t()

    def coefficient_ranges(self) -> dict:
        """The physics guard's [lo, hi] per coefficient kind (the model's own, or the default RANGES)."""
        return self.config.coefficient_ranges or RANGES

    def _register_coefficient_map(self) -> None:
        """Per-column constants of :meth:`coefficients` as non-persistent buffers (follow .to(), not saved).

        Kept in float64 and cast to z's dtype where used, so a float64 model gets the exact constants.
        """
        keys = [name if name == "Fx" else name[0] for name in COEFFICIENTS]
        ranges = self.coefficient_ranges()
        if self.config.physics_guard:
            base = [ranges[k][0] for k in keys]
            span = [ranges[k][1] - ranges[k][0] for k in keys]
        else:
            base = [CENTRE[k][0] for k in keys]
            span = [CENTRE[k][1] for k in keys]
        scale = [self.config.vehicle.mass * self.config.vehicle.gravity] + [1.0] * (len(keys) - 1)
        for name, values in (("coef_base", base), ("coef_span", span), ("coef_scale", scale),
                             ("coef_offset", [_logit_centre(k, ranges) for k in keys])):
            self.register_buffer(name, torch.tensor(values, dtype=torch.float64), persistent=False)

    def axle_loads(self, fx: torch.Tensor):
        """(Fz,f, Fz,r) [N]: static floats, or moved by Fx·h/L with ``load_transfer`` (floored at 10 %)."""
        veh = self.config.vehicle
        if not self.config.load_transfer:
            return veh.fz_front, veh.fz_rear
        shift = fx * (veh.cg_height / (veh.lf + veh.lr))
        return (torch.clamp(veh.fz_front - shift, min=0.1 * veh.fz_front),
                torch.clamp(veh.fz_rear + shift, min=0.1 * veh.fz_rear))

    def lateral_forces(self, a_f: torch.Tensor, a_r: torch.Tensor, fx: torch.Tensor, front: tuple, rear: tuple
                       ) -> tuple[torch.Tensor, torch.Tensor]:
        """The Pacejka layer: (Fy,f, Fy,r) from the slip angles and each axle's (B, C, D, E) (eq. 2,
        static axle loads unless ``load_transfer``; ``fx`` weighs ``combined_slip``)."""
        cfg, veh = self.config, self.config.vehicle
        fz_f, fz_r = self.axle_loads(fx)
        fy_f, fy_r = pacejka(a_f, *front, fz_f), pacejka(a_r, *rear, fz_r)  # type: ignore[call-arg]  # (B, C, D, E)
        if cfg.combined_slip == "ellipse":
            share = front_force_share(fx, veh.drive_front_share, veh.brake_front_share)
            fy_f = fy_f * _ellipse(fx * share, front[2] * fz_f)
            fy_r = fy_r * _ellipse(fx * (1.0 - share), rear[2] * fz_r)
        return fy_f, fy_r

    def physics(self, history: torch.Tensor, coeffs: torch.Tensor) -> tuple[torch.Tensor, Latent]:
        """Residual (N, 3) and latent read-out (at the state x_t) from coefficients (N, 9)."""
        res, latent, _ = self._physics(history, coeffs, None)
        return res, latent

    def _physics(self, history: torch.Tensor, coeffs: torch.Tensor, carry: tuple | None):
        """Sub-stepped Pacejka + bicycle layers; also returns the carry at t + dt.

        ``carry`` (:meth:`initial_carry` at t when None) replaces the history filter when given:
        rollouts pass on what the previous step returned instead of re-filtering predicted states.
        """
        cfg, veh = self.config, self.config.vehicle
        x = history[:, 0]
        vx0, vy0, r0 = x[:, 0], x[:, 1], x[:, 2]
        fx, bf, cf, df, ef, br, cr, dr, er = coeffs.unbind(dim=-1)
        h = cfg.dt / cfg.substeps
        vx, vy, r = vx0, vy0, r0
        latent = None
        actuated = cfg.steering == "rate_limited"
        a_f, a_r, d_act = (carry if carry is not None else self.initial_carry(history)) or (None, None, None)
        if actuated:
            gain, lim = self._actuator_constants(h)
        if cfg.relaxation:
            sig = self.relaxation_lengths()
        for i in range(cfg.substeps):
            if actuated:
                d_next = self._actuator_step(d_act, history[:, 0, 3], gain, lim)
                delta, d_act = 0.5 * (d_act + d_next), d_next
            else:
                delta = self.steering_angle(history, 0, (i + 0.5) / cfg.substeps)
            if not cfg.relaxation:
                a_f, a_r = slip_angles(vx, vy, r, delta, veh.lf, veh.lr, cfg.low_speed)
            elif i > 0:
                k_f, k_r = slip_angles(vx, vy, r, delta, veh.lf, veh.lr, cfg.low_speed)
                a_f, a_r = self._relax(a_f, k_f, vx, sig[0], h), self._relax(a_r, k_r, vx, sig[1], h)
            fy_f, fy_r = self.lateral_forces(a_f, a_r, fx, (bf, cf, df, ef), (br, cr, dr, er))
            if latent is None:
                latent = self._latent(fy_f, fy_r, fx, a_f, a_r, coeffs)
            dvx, dvy, dyaw = bicycle_terms(vx, vy, r, delta, fx, fy_f, fy_r, veh.mass, veh.yaw_inertia, veh.lf, veh.lr)
            vx, vy, r = vx + h * dvx, vy + h * dvy, r + h * dyaw
        a_f_next = a_r_next = None
        if cfg.relaxation:
            k_f, k_r = slip_angles(vx, vy, r, delta, veh.lf, veh.lr, cfg.low_speed)
            a_f_next, a_r_next = self._relax(a_f, k_f, vx, sig[0], h), self._relax(a_r, k_r, vx, sig[1], h)
        carry_next = (a_f_next, a_r_next, d_act) if (cfg.relaxation or actuated) else None
        return torch.stack((vx - vx0, vy - vy0, r - r0), dim=0).t(), latent, carry_next

    def initial_carry(self, history: torch.Tensor) -> tuple | None:
        """What a rollout carries from step to step, at t: (α_f, α_r, δ_actuator), None where unused.

        α_f, α_r: the transient slip filtered over the history (relaxation on); δ_actuator: the
        rate-limited actuator's angle (steering 'rate_limited').  None when the model carries nothing.
        ``rollout_step(history, None)`` starts from exactly this.
        """
        cfg = self.config
        if not (cfg.relaxation or cfg.steering == "rate_limited"):
            return None
        d_act = means = None
        if cfg.steering == "rate_limited":
            d_act, means = self._actuator_at_t(history)
        a_f, a_r = self._transient_slip_at_t(history, means) if cfg.relaxation else (None, None)
        return a_f, a_r, d_act

    def latent(self, history: torch.Tensor) -> Latent:
        """The latent read-out at x_t only (no bicycle integration): what the estimator needs."""
        cfg, veh = self.config, self.config.vehicle
        coeffs = self.coefficients(self.trunk(self.input_norm(history.reshape(history.shape[0], -1))))
        carry = self.initial_carry(history)
        if cfg.relaxation:
            a_f, a_r = carry[:2]
        else:
            x = history[:, 0]
            if cfg.steering == "rate_limited":
                d_t = carry[2]
                delta = 0.5 * (d_t + self._actuator_step(d_t, history[:, 0, 3], *self._actuator_constants(cfg.dt / cfg.substeps)))
            else:
                delta = self.steering_angle(history, 0, 0.5 / cfg.substeps)
            a_f, a_r = slip_angles(x[:, 0], x[:, 1], x[:, 2], delta, veh.lf, veh.lr, cfg.low_speed)
        fy_f, fy_r = self.lateral_forces(a_f, a_r, coeffs[:, 0], (coeffs[:, 1], coeffs[:, 2], coeffs[:, 3], coeffs[:, 4]),
                                         (coeffs[:, 5], coeffs[:, 6], coeffs[:, 7], coeffs[:, 8]))
        return self._latent(fy_f, fy_r, coeffs[:, 0], a_f, a_r, coeffs)

    def rollout_step(self, history: torch.Tensor, carry):
        """One prediction inside a rollout: residual and the carried transient slip for the next step.

        ``carry`` None (the first step) filters the slip (and runs the actuator) over the history like
        :meth:`forward`; later steps take what the previous step ended with instead of re-filtering
        predicted states.
        """
        z = self.trunk.forward_columns(self.input_norm.forward_columns(columns(history))).t()
        res, _, carry_next = self._physics(history, self.coefficients(z), carry)
        return res, carry_next

    def _latent(self, fy_f, fy_r, fx, a_f, a_r, coeffs) -> Latent:
        cfg, veh = self.config, self.config.vehicle
        br, cr, dr = coeffs[:, 5], coeffs[:, 6], coeffs[:, 7]
        small = a_r.abs() < cfg.stiffness_slip_min
        safe_a = torch.where(small, torch.ones_like(a_r), a_r)
        c_alpha = torch.where(small, veh.fz_rear * br * cr * dr, fy_r / safe_a)
        return Latent(fy_f, fy_r, fx, a_f, a_r, c_alpha, delta_c_alpha(c_alpha, cfg.c_alpha_threshold), coeffs)

    def forward_latent(self, history: torch.Tensor) -> tuple[torch.Tensor, Latent]:
        z = self.trunk(self.input_norm(history.reshape(history.shape[0], -1)))
        return self.physics(history, self.coefficients(z))

    def forward(self, history: torch.Tensor) -> torch.Tensor:
        return self.forward_latent(history)[0]


def front_force_share(fx: torch.Tensor, drive: float, brake: float) -> torch.Tensor:
    """The front axle's share of ``fx``: ``drive`` where it drives (≥ 0), ``brake`` where it brakes (fx's dtype)."""
    return torch.where(fx >= 0, fx.new_tensor(drive), fx.new_tensor(brake))


def _ellipse(fx_axle: torch.Tensor, peak: torch.Tensor) -> torch.Tensor:
    """√(1 − (Fx/peak)²), floored at 1 % so the gradient stays finite where an axle is saturated."""
    return torch.sqrt(torch.clamp(1.0 - (fx_axle / torch.clamp(peak.abs(), min=1.0)) ** 2, min=1e-4))


def _logit_centre(key: str, ranges: dict | None = None) -> float:
    """Offset so that z = 0 maps to the same centre with the guard on as off."""
    lo, hi = (ranges or RANGES)[key]
    c = CENTRE[key][0]
    p = min(max((c - lo) / (hi - lo), 1e-6), 1 - 1e-6)
    return math.log(p / (1 - p))
