"""DPM-R's per-car setting C_α,th, derived from the fitted DPM on the user's own dry-road data.

Why: the DPM's Cα,r = F_y,r / α_r is the *model's* latent quantity, not the tire's physical
cornering stiffness (the Pacejka layer absorbs whatever the trunk needs; the fitted value on dry
road can sit far from a datasheet's stiffness).  ΔCα = max(0, C_α,th − Cα,r) must be ≈ 0 in normal
dry-road driving and grow on slippery roads, so C_α,th is read off the model's own Cα,r on dry
data: a low quantile over windows at moderate rear slip (below it the ratio is noise, above it the
tire saturates and Cα,r falls even on dry road).

The result lives next to the model file, ``<model>.calibration.yaml`` (rule, quantile, ranges,
numbers, data, command).  The one source of C_α,th the estimator uses: that file when present,
else the model file's own ``c_alpha_threshold``; the node's ``c_alpha_threshold`` parameter, when
set, overrides both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

RULE = ("C_α,th = the q-quantile of the fitted DPM's Cα,r = F_y,r/α_r over the dry-road windows with "
        "alpha_min ≤ |α_r| ≤ alpha_max and vx ≥ min_speed")
SUFFIX = ".calibration.yaml"


@dataclass(frozen=True)
class CalibrationRule:
    """The rule's settings; the defaults keep ΔCα = 0 on 90 % of moderate-slip dry-road windows."""

    quantile: float = 0.10
    alpha_min: float = 0.01        # [rad] below: Fy/α is dominated by noise in α
    alpha_max: float = 0.05        # [rad] above: the tire saturates, Fy/α falls on any road
    min_speed: float = 3.0         # [m/s] slip angles are ill-defined near standstill
    min_samples: int = 50

    def __post_init__(self) -> None:
        if not 0.0 < self.quantile < 1.0:
            raise ValueError(f"quantile must be in (0, 1), got {self.quantile}")
        if not 0.0 <= self.alpha_min < self.alpha_max:
            raise ValueError(f"need 0 ≤ alpha_min < alpha_max, got {self.alpha_min}, {self.alpha_max}")
        if not (math.isfinite(self.min_speed) and self.min_speed >= 0):
            raise ValueError(f"min_speed must be ≥ 0, got {self.min_speed}")


def calibration_path(model_path: str | Path) -> Path:
    """``models/dpm.pt`` -> ``models/dpm.calibration.yaml``."""
    p = Path(model_path)
    return p.with_name(p.stem + SUFFIX)


def calibrate(model, history: np.ndarray, rule: CalibrationRule | None = None) -> dict:
    """C_α,th and the numbers behind it from the model's latent read-out over ``history`` (M, H, 5)."""
    import torch

    rule = rule or CalibrationRule()
    if getattr(getattr(model, "config", None), "kind", None) != "dpm":
        raise ValueError("calibrate needs a DPM model file (C_α,th reads its latent rear stiffness)")
    model = model.eval()
    c, a = [], []
    with torch.no_grad():
        for i in range(0, len(history), 8192):
            lat = model.latent(torch.as_tensor(history[i:i + 8192], dtype=torch.float32))
            c.append(lat.c_alpha_rear.double().numpy())
            a.append(lat.alpha_rear.double().numpy())
    c_all = np.concatenate(c) if c else np.zeros(0)
    a_all = np.abs(np.concatenate(a)) if a else np.zeros(0)
    vx = np.asarray(history[:, 0, 0], dtype=np.float64) if len(history) else np.zeros(0)
    pick = (a_all >= rule.alpha_min) & (a_all <= rule.alpha_max) & (vx >= rule.min_speed) & np.isfinite(c_all)
    n = int(pick.sum())
    if n < rule.min_samples:
        raise ValueError(f"only {n} of {len(c_all)} windows have {rule.alpha_min} ≤ |α_r| ≤ {rule.alpha_max} rad at "
                         f"vx ≥ {rule.min_speed} m/s (need {rule.min_samples}): record more cornering on dry road")
    sel = c_all[pick]
    th = float(np.quantile(sel, rule.quantile))
    if not th > 0:
        raise ValueError(f"the model's Cα,r quantile is {th:g} N/rad (not positive): is this dry-road data?")
    return {"c_alpha_threshold": round(th, 1), "rule": RULE, "quantile": rule.quantile,
            "alpha_min": rule.alpha_min, "alpha_max": rule.alpha_max, "min_speed": rule.min_speed,
            "windows": int(len(c_all)), "windows_used": n,
            "c_alpha_rear": {"p05": float(np.quantile(sel, 0.05)), "p10": float(np.quantile(sel, 0.10)),
                             "median": float(np.median(sel)), "p90": float(np.quantile(sel, 0.90))},
            "share_with_delta_c_alpha_zero": float(np.mean(sel >= th)),
            "model_file_threshold": float(model.config.c_alpha_threshold)}


def write_calibration(model_path: str | Path, doc: dict) -> Path:
    path = calibration_path(model_path)
    head = ("# DPM-R calibration of the model next to this file (dpm-ros calibrate): the estimator's C_α,th.\n"
            "# Cα,r here is the DPM's latent F_y,r/α_r, not the tire's physical cornering stiffness.\n")
    path.write_text(head + yaml.safe_dump(doc, sort_keys=False, allow_unicode=True))
    return path


def load_calibration(model_path: str | Path) -> dict | None:
    """The calibration next to ``model_path``, or None; a malformed file is a ValueError (one line)."""
    path = calibration_path(model_path)
    if not path.is_file():
        return None
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ValueError(f"{path}: not valid YAML ({str(err).splitlines()[0]})") from None
    th = doc.get("c_alpha_threshold") if isinstance(doc, dict) else None
    if isinstance(th, bool) or not isinstance(th, (int, float)) or not (math.isfinite(th) and 0 < th <= 1e8):
        raise ValueError(f"{path}: c_alpha_threshold must be a number in (0, 1e8] N/rad, got {th!r}")
    return doc


def model_file_of(spec: str) -> Path:
    """The file behind a model spec ('dpm' / 'ffnn' = the shipped one, else a path)."""
    from dpm_ros.models.defaults import KINDS, default_model_path

    return Path(default_model_path(spec)) if spec in KINDS else Path(spec)


def resolve_threshold(spec: str, model, override: float | None = None) -> tuple[float, str]:
    """(C_α,th, where it came from): ``override`` if set (not None/NaN), else the calibration next to
    the model file, else the model file's own value."""
    if override is not None and not math.isnan(float(override)):
        return float(override), "parameter c_alpha_threshold"
    doc = load_calibration(model_file_of(spec))
    if doc is not None:
        return float(doc["c_alpha_threshold"]), str(calibration_path(model_file_of(spec)))
    return float(model.config.c_alpha_threshold), "the model file"
