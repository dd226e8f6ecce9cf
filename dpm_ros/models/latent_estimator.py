"""The DPM estimator without ROS: history → latent forces, slip, stiffness and ΔCα per control step.

At the state x_k the command that will answer it is not known yet; the window's newest action
slot holds the last command u_{k−1} (:class:`~dpm_ros.control.history.StateHistory`).  The node and
the in-process experiments call :meth:`update` the same way, so both publish the same numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from dpm_ros.control.history import StateHistory


@dataclass
class LatentEstimate:
    fy_front: float
    fy_rear: float
    alpha_front: float
    alpha_rear: float
    c_alpha_rear: float
    delta_c_alpha: float
    history_full: bool


def configured_threshold(model_spec: str = "dpm", model: torch.nn.Module | None = None) -> float:
    """The C_α,th the node uses with ``model_spec``, for in-process runs and plots: the value of
    ``config/dpm_estimator.yaml`` if set (not NaN), else the calibration next to the model file,
    else the model file's own (:func:`dpm_ros.models.calibration.resolve_threshold`)."""
    import yaml

    from dpm_ros.models.calibration import resolve_threshold
    from dpm_ros.paths import config_file

    doc = yaml.safe_load(config_file("dpm_estimator.yaml").read_text())
    value = doc["dpm_estimator"]["ros__parameters"].get("c_alpha_threshold")
    if model is None:
        from dpm_ros.models.defaults import resolve_model

        model = resolve_model(model_spec)[0]
    return resolve_threshold(model_spec, model, None if value is None else float(value))[0]


class StiffnessFilter:
    """First-order low-pass on the rear stiffness Cα,r before ΔCα = max(0, C_α,th − Cα,r) (the remedy
    for noisy odometry, msg_docs/sensing.md), on stamps.  Filtering Cα,r and not ΔCα: the clip at 0
    would rectify the noise, and a filtered ΔCα would sit above 0 on dry road.

    y_k = y_{k−1} + a·(x_k − y_{k−1}), a = Δt/(τ + Δt) with Δt the stamp step; ``tau`` = 0 is off (y = x).
    The trade-off is the delay: a step in ΔCα reaches 63 % after about τ, and the std of white noise
    falls by √(a/(2 − a)).  A stamp that does not advance (time went back) restarts the filter.
    """

    def __init__(self, tau: float = 0.0) -> None:
        tau = float(tau)
        if not (math.isfinite(tau) and tau >= 0):
            raise ValueError(f"stiffness_filter_tau must be a finite number >= 0 s, got {tau!r}")
        self.tau = tau
        self.reset()

    def reset(self) -> None:
        self._y: float | None = None
        self._ns: int | None = None

    def __call__(self, stamp_ns: int, x: float) -> float:
        if self.tau <= 0 or not math.isfinite(x):
            return x
        if self._y is None or self._ns is None or stamp_ns <= self._ns:
            self._y = x
        else:
            dt = (stamp_ns - self._ns) * 1e-9
            self._y += dt / (self.tau + dt) * (x - self._y)
        self._ns = int(stamp_ns)
        return self._y


class LatentEstimator:
    def __init__(self, model: torch.nn.Module, c_alpha_threshold: float | None = None,
                 stiffness_filter_tau: float = 0.0) -> None:
        """``c_alpha_threshold`` [N/rad] (C_α,th of eq. 10) overrides the model file's value;
        ``stiffness_filter_tau`` [s] > 0 low-passes Cα,r, and so ΔCα (:class:`StiffnessFilter`)."""
        if getattr(getattr(model, "config", None), "kind", None) != "dpm":
            raise ValueError("the latent estimator needs a DPM (its latent forces are the point)")
        th = model.config.c_alpha_threshold if c_alpha_threshold is None else float(c_alpha_threshold)
        if not (th > 0 and th < float("inf")):
            raise ValueError(f"c_alpha_threshold must be a positive number, got {c_alpha_threshold!r}")
        self.c_alpha_threshold = th
        self.model = model.eval()
        self.history = StateHistory(length=model.config.history, dt=model.config.dt)
        self.filter = StiffnessFilter(stiffness_filter_tau)
        self._dtype = next(model.parameters()).dtype

    def record_command(self, stamp_ns: int, state, action) -> None:
        """The command (δ, v_des) that answered the state at ``stamp_ns``."""
        self.history.push(stamp_ns, state, action)

    @torch.inference_mode()
    def update(self, stamp_ns: int, state) -> LatentEstimate:
        window = torch.as_tensor(self.history.window(stamp_ns, state), dtype=self._dtype)[None]
        lat = self.model.latent(window)
        c_alpha = self.filter(int(stamp_ns), float(lat.c_alpha_rear[0]))     # = the raw value when off
        return LatentEstimate(float(lat.fy_front[0]), float(lat.fy_rear[0]), float(lat.alpha_front[0]),
                              float(lat.alpha_rear[0]), c_alpha, max(0.0, self.c_alpha_threshold - c_alpha),
                              self.history.full and self.history.is_contiguous_with(stamp_ns))
