"""The DPM estimator without ROS: history → latent forces, slip, stiffness and ΔCα per control step.

At the state x_k the command that will answer it is not known yet; the window's newest action
slot holds the last command u_{k−1} (:class:`~dpm_ros.control.history.StateHistory`).  The node and
the in-process experiments call :meth:`update` the same way, so both publish the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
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


class LatentEstimator:
    def __init__(self, model: torch.nn.Module, c_alpha_threshold: float | None = None) -> None:
        """``c_alpha_threshold`` [N/rad] (C_α,th of eq. 10) overrides the model file's value."""
        if getattr(getattr(model, "config", None), "kind", None) != "dpm":
            raise ValueError("the latent estimator needs a DPM (its latent forces are the point)")
        th = model.config.c_alpha_threshold if c_alpha_threshold is None else float(c_alpha_threshold)
        if not (th > 0 and th < float("inf")):
            raise ValueError(f"c_alpha_threshold must be a positive number, got {c_alpha_threshold!r}")
        self.c_alpha_threshold = th
        self.model = model.eval()
        self.history = StateHistory(length=model.config.history, dt=model.config.dt)
        self._dtype = next(model.parameters()).dtype

    def record_command(self, stamp_ns: int, state, action) -> None:
        """The command (δ, v_des) that answered the state at ``stamp_ns``."""
        self.history.push(stamp_ns, state, action)

    @torch.inference_mode()
    def update(self, stamp_ns: int, state) -> LatentEstimate:
        window = torch.as_tensor(self.history.window(stamp_ns, state), dtype=self._dtype)[None]
        lat = self.model.latent(window)
        c_alpha = float(lat.c_alpha_rear[0])
        return LatentEstimate(float(lat.fy_front[0]), float(lat.fy_rear[0]), float(lat.alpha_front[0]),
                              float(lat.alpha_rear[0]), c_alpha, max(0.0, self.c_alpha_threshold - c_alpha),
                              self.history.full and self.history.is_contiguous_with(stamp_ns))
