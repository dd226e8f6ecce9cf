"""An SMPPI dynamics that knows the road: the shipped DPM with the simulator's own tires at the true μ.

The upper bound of the control experiments (issue [D]: "the true simulator model for an upper
bound").  The DPM's learned Pacejka coefficients are replaced by eq. (2) set equal to the simulator's
Magic Formula tire at the road's true friction (exactly: :func:`~dpm_ros.models.reference.true_axle_pacejka`);
Fx, the steering actuator, the transient slip and the bicycle layer stay the shipped DPM's.  The
lateral force each axle has left under its share of Fx follows the friction ellipse,
Fy = Fy0·√(1 − (Fx_axle / Fx_peak)²) (drive split by the AWD share, braking by the brake split):
without it the car on μ = 0.4 spins under full throttle in a plan that thinks the rear still grips.
What the simulator has beyond this (load transfer, the MF's own combined-slip weighting, two
tracks, the drivetrain) remains model mismatch, so this bounds what *knowing μ* is worth, not
what a perfect model could do.
(The simulator itself, a 1 ms two-track model with a gearbox, costs seconds per plan batched over
K × T here.)

μ is ground truth: in-process experiments set it before every plan (:meth:`TrueTireDPM.set_friction`).
The controller node cannot use this model — it never receives ground truth.
"""

from __future__ import annotations

import math

import torch

from dpm_ros.models.dpm import DeepPacejkaModel, front_force_share
from dpm_ros.models.physics import pacejka
from dpm_ros.models.reference import axle_longitudinal_peak, true_axle_pacejka

MU_RANGE = (0.01, 2.0)           # the track schema's (0, 2], floored


class TrueTireDPM(DeepPacejkaModel):
    """:class:`DeepPacejkaModel` whose tire coefficients are the simulator's at the friction last set."""

    def __init__(self, config, params) -> None:
        super().__init__(config)
        self.vehicle_params = params
        # (Bf, Cf, Df, Ef, Br, Cr, Dr, Er) at the current μ; a buffer, so an in-place update reaches a
        # compiled rollout without recompiling
        self.register_buffer("true_tires", torch.zeros(8, dtype=torch.float64), persistent=False)
        # peak longitudinal force of the (front, rear) axle [N] at the current μ
        self.register_buffer("long_peaks", torch.ones(2, dtype=torch.float64), persistent=False)
        self.drive_front_share = float(params["transmission.awd_front_share"])
        self.brake_front_share = float(params["brakes.front_share"])
        self._fits: dict[float, tuple[float, ...]] = {}
        self.mu: float | None = None

    @classmethod
    def from_dpm(cls, dpm: DeepPacejkaModel, params, mu: float = 1.0) -> TrueTireDPM:
        """A copy of ``dpm`` (weights, normalization, actuator, relaxation) with the true tires at ``mu``."""
        if getattr(getattr(dpm, "config", None), "kind", None) != "dpm":
            raise ValueError("the true-tire model is built on a DPM")
        ref = next(dpm.parameters())
        model = cls(dpm.config, params)
        model.load_state_dict(dpm.state_dict())
        model = model.to(device=ref.device, dtype=ref.dtype)
        model.set_friction(mu)
        return model.eval()

    def set_friction(self, mu: float) -> None:
        """Use the tires at road friction ``mu`` from now on (each level computed once, then cached)."""
        mu = float(mu)
        if not (math.isfinite(mu) and MU_RANGE[0] <= mu <= MU_RANGE[1]):
            raise ValueError(f"road friction must be in [{MU_RANGE[0]}, {MU_RANGE[1]}], got {mu!r}")
        key = round(mu, 6)
        if key not in self._fits:
            vp = self.vehicle_params
            self._fits[key] = (*true_axle_pacejka(vp, "front", key), *true_axle_pacejka(vp, "rear", key),
                               axle_longitudinal_peak(vp, "front", key), axle_longitudinal_peak(vp, "rear", key))
        if key != self.mu:
            with torch.no_grad():
                values = torch.tensor(self._fits[key], dtype=torch.float64)
                self.true_tires.copy_(values[:8])
                self.long_peaks.copy_(values[8:])
            self.mu = key

    def lateral_forces(self, a_f, a_r, fx, front, rear):
        """The true pure-slip forces, reduced by the friction ellipse for each axle's share of ``fx``."""
        fz_f, fz_r = self.axle_loads(fx)          # its own ellipse below replaces a learned model's
        fy_f, fy_r = pacejka(a_f, *front, fz_f), pacejka(a_r, *rear, fz_r)
        peaks = self.long_peaks.to(fx.dtype)
        share = front_force_share(fx, self.drive_front_share, self.brake_front_share)
        return fy_f * _ellipse(fx * share, peaks[0]), fy_r * _ellipse(fx * (1.0 - share), peaks[1])

    def coefficients(self, z: torch.Tensor) -> torch.Tensor:
        """The learned Fx and the true tires; batch innermost like the DPM's own map."""
        fx = super().coefficients(z)[:, :1]
        tires = self.true_tires.to(fx.dtype)[:, None].expand(8, fx.shape[0])
        return torch.cat((fx.t(), tires), dim=0).t()


def _ellipse(fx_axle: torch.Tensor, peak: torch.Tensor) -> torch.Tensor:
    """Share of the lateral force left to an axle that transmits ``fx_axle``: √(1 − (Fx/Fx_peak)²) ≥ 0."""
    return torch.sqrt(torch.clamp(1.0 - (fx_axle / peak) ** 2, min=0.0))
