"""Model configuration: sizes, time step, physics options (the vehicle constants are ``vehicle.chassis``'s)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

from dpm_ros.limits import MAX_HIDDEN_LAYERS, MAX_HIDDEN_WIDTH, MAX_HISTORY, MAX_SUBSTEPS
from dpm_ros.vehicle.chassis import VehicleConstants

STATE_NAMES = ("vx", "vy", "r")
ACTION_NAMES = ("delta", "v_des")
FEATURES_PER_STEP = len(STATE_NAMES) + len(ACTION_NAMES)
STEERING_MODES = ("command", "learned_lag", "rate_limited")
TIRE_MODELS = ("free", "friction_scaled")
COMBINED_SLIP = ("none", "ellipse")
# Physical ranges of the DPM's coefficients (physics guard on) and the centre/scale of the unbounded
# map (guard off); Fx is in units of m·g.  Here, not in ``dpm``, because ``coefficient_ranges`` is
# checked against them when a config is built.
RANGES = {"Fx": (-1.5, 1.5), "B": (1.0, 40.0), "C": (0.5, 2.5), "D": (0.02, 1.6), "E": (-4.0, 1.0)}
CENTRE = {"Fx": (0.0, 0.3), "B": (10.0, 4.0), "C": (1.3, 0.3), "D": (0.8, 0.3), "E": (-0.5, 0.5)}


@dataclass(frozen=True)
class ModelConfig:
    """Everything needed to rebuild a model from a file.

    ``steering`` picks the δ the DPM's slip angles and bicycle layer use: ``"command"`` is the
    paper's δ_t; ``"learned_lag"`` is δ_t − w·(δ_t − δ_{t−1}) with one learned w ∈ (0, 1), which
    absorbs an actuator and tire-relaxation lag of up to one period (both δ's are in the history, so
    a controller can roll it out).  ``"rate_limited"`` is the structure of a real steering actuator,
    δ̇ = clamp((δ_cmd − δ)/τ, ±ρ) with τ and ρ learned (ρ starts at the vehicle's ``max_steer_rate``):
    it is run over the commands of the whole history from the oldest one, so a command step larger
    than the actuator covers in one period is still being followed periods later (a first-order lag
    cannot say that); rollouts carry its state from step to step.  ``substeps`` integrates the bicycle layer in that many Euler
    steps over ``dt`` with the network's coefficients held and the slip angles re-evaluated: at
    low speed the lateral dynamics are faster than 1/dt and a single step overshoots.

    ``relaxation`` makes the Pacejka layer see a transient slip angle instead of eq. (1)'s
    kinematic one: α̇ = (vx/σ)(α_kin − α) per axle (the single-contact-point transient tire of
    Pacejka, *Tire and Vehicle Dynamics*, ch. 7), σ a learned relaxation length.  Its value at t is
    filtered from the kinematic slip of the H history steps, and it keeps evolving over the sub-steps.

    ``hidden`` are the widths of the three hidden layers (the paper's four fully connected layers
    are three hidden + the output layer).  ``physics_guard`` bounds the DPM's Pacejka coefficients
    to physical ranges (``coefficient_ranges``, default ``dpm.RANGES``); off, they are unbounded
    affine maps of the last layer.

    ``tire_model`` ``"free"`` (the paper): every sample gets its own B, C, D, E per axle.
    ``"friction_scaled"``: the sample's freedom per axle is a friction level μ̂ (read from the D
    output); C, E, the dry cornering stiffness K = B·C·D at μ̂ = 1 and its friction sensitivity s
    are learned constants per axle, and B = K·(1 − s(1 − μ̂))/(C·μ̂) as in the Magic Formula's
    stiffness law.  The force then has to follow the slip along one learned curve shape; with free
    coefficients the network was seen to carry the force level in D and bend the curve early
    (results/estimation/NOTES.md).

    ``combined_slip`` ``"ellipse"``: each axle's lateral force is scaled by √(1 − (Fx_axle/(D·Fz))²)
    (floored), Fx split by the vehicle's drive or brake share and the learned D standing for μ —
    a tire that transmits drive or brake force has less left to corner with.  ``load_transfer``:
    the axle loads move by Fx·h/L (CoG height h, wheelbase L) from their static values.
    """

    kind: str                                  # "ffnn" | "dpm"
    vehicle: VehicleConstants
    history: int = 4
    hidden: tuple[int, ...] = (64, 64, 64)
    dt: float = 0.1
    physics_guard: bool = True
    low_speed: float = 1.0                     # [m/s] vx floor in the slip-angle formula
    # [N/rad] C_α,th of the risk metric (paper eq. 10), as trained (config/training.yaml).  Not what DPM-R
    # drives with: the estimator's one source is models.calibration.resolve_threshold (the node's
    # c_alpha_threshold parameter > <model>.calibration.yaml > this value, the fallback for an uncalibrated
    # model).  Latent.delta_c_alpha uses this value (the estimation report's latent read-out).
    c_alpha_threshold: float = 60000.0
    stiffness_slip_min: float = 0.005          # [rad] below |α| the analytic stiffness B·C·D·Fz is used
    steering: str = "command"                  # δ in the physics layers: see STEERING_MODES
    substeps: int = 1                          # Euler sub-steps of the bicycle layer over dt (paper: 1)
    relaxation: bool = False                   # transient slip with a learned relaxation length per axle
    coefficient_ranges: dict | None = None     # physics guard's {B, C, D, E, Fx: [lo, hi]}; None: dpm.RANGES
    tire_model: str = "free"                   # see TIRE_MODELS and DeepPacejkaModel.coefficients
    combined_slip: str = "none"                # "ellipse": Fy shrinks with each axle's share of Fx (see above)
    load_transfer: bool = False                # axle loads shift with Fx (CoG height) instead of static
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in ("ffnn", "dpm"):
            raise ValueError(f"model kind must be 'ffnn' or 'dpm', got {self.kind!r}")
        if not (isinstance(self.history, int) and not isinstance(self.history, bool)
                and 1 <= self.history <= MAX_HISTORY):
            raise ValueError(f"history must be an integer in 1..{MAX_HISTORY}, got {self.history!r}")
        if isinstance(self.hidden, list):
            object.__setattr__(self, "hidden", tuple(self.hidden))
        if (not isinstance(self.hidden, tuple) or not 1 <= len(self.hidden) <= MAX_HIDDEN_LAYERS
                or any(not isinstance(w, int) or not 1 <= w <= MAX_HIDDEN_WIDTH for w in self.hidden)):
            raise ValueError(f"hidden must be 1..{MAX_HIDDEN_LAYERS} widths in 1..{MAX_HIDDEN_WIDTH}, "
                             f"got {_short(self.hidden)}")
        if self.steering not in STEERING_MODES:
            raise ValueError(f"steering must be one of {STEERING_MODES}, got {self.steering!r}")
        if self.tire_model not in TIRE_MODELS:
            raise ValueError(f"tire_model must be one of {TIRE_MODELS}, got {self.tire_model!r}")
        if self.combined_slip not in COMBINED_SLIP:
            raise ValueError(f"combined_slip must be one of {COMBINED_SLIP}, got {self.combined_slip!r}")
        if not (isinstance(self.substeps, int) and 1 <= self.substeps <= MAX_SUBSTEPS):
            raise ValueError(f"substeps must be an integer in 1..{MAX_SUBSTEPS}, got {self.substeps!r}")
        if (self.steering != "command" or self.relaxation) and self.history < 2:
            raise ValueError(f"steering {self.steering!r} and relaxation need a history of at least 2 steps")
        if self.coefficient_ranges is not None:
            object.__setattr__(self, "coefficient_ranges", _checked_ranges(self.coefficient_ranges))
        for k in ("dt", "low_speed", "c_alpha_threshold", "stiffness_slip_min"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{k} must be > 0, got {v!r}")

    def check_vehicle(self) -> None:
        """The vehicle values the chosen physics options need (checked when a DPM is built)."""
        if self.combined_slip == "ellipse" and None in (self.vehicle.drive_front_share, self.vehicle.brake_front_share):
            raise ValueError("combined_slip 'ellipse' needs the vehicle's drive and brake front shares "
                             "(transmission.awd_front_share, brakes.front_share in the vehicle file)")
        if self.load_transfer and self.vehicle.cg_height is None:
            raise ValueError("load_transfer needs the vehicle's CoG height (chassis.cg_height in the vehicle file)")

    @property
    def input_size(self) -> int:
        return self.history * FEATURES_PER_STEP

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["hidden"] = list(self.hidden)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ModelConfig:
        d = dict(d)
        d["vehicle"] = VehicleConstants(**d["vehicle"])
        d["hidden"] = tuple(int(w) for w in d["hidden"])
        return cls(**d)


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _checked_ranges(ranges: dict) -> dict[str, list[float]]:
    """``{B, C, D, E, Fx: [lo, hi]}`` with every key, finite lo < hi, and the unguarded map's centre inside."""
    if not isinstance(ranges, dict) or set(ranges) != set(CENTRE):
        raise ValueError(f"coefficient_ranges needs exactly the keys {sorted(CENTRE)}, got {ranges!r}")
    out = {}
    for key, pair in ranges.items():
        try:
            lo, hi = (float(v) for v in pair)
        except (TypeError, ValueError):
            raise ValueError(f"coefficient_ranges[{key!r}] must be [lo, hi], got {pair!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < CENTRE[key][0] < hi):
            raise ValueError(f"coefficient_ranges[{key!r}] = {pair!r}: need finite lo < {CENTRE[key][0]} < hi")
        out[key] = [lo, hi]
    return out
