"""`config/training.yaml` → dataset, model and training settings (one file, both models)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import yaml

from dpm_ros.data.dataset import DatasetSettings
from dpm_ros.models.config import ModelConfig, VehicleConstants
from dpm_ros.models.training import TrainSettings

DPM_ONLY = ("physics_guard", "steering", "substeps", "relaxation", "low_speed", "c_alpha_threshold",
            "coefficient_ranges", "tire_model", "combined_slip", "load_transfer")


@dataclass(frozen=True)
class TrainingConfig:
    dataset: DatasetSettings
    model: dict[str, Any]         # ModelConfig fields shared by both kinds
    dpm: dict[str, Any]           # ModelConfig fields only the DPM uses
    train: TrainSettings
    seeds: tuple[int, ...]

    def model_config(self, kind: str, vehicle: VehicleConstants) -> ModelConfig:
        kw = dict(self.model)
        if kind == "dpm":
            kw.update(self.dpm)
        if "hidden" in kw:
            kw["hidden"] = tuple(int(w) for w in kw["hidden"])
        return ModelConfig(kind=kind, vehicle=vehicle, history=self.dataset.history, dt=self.dataset.dt, **kw)


def _only(section: dict, allowed: set[str], where: str) -> dict:
    unknown = set(section) - allowed
    if unknown:
        raise ValueError(f"{where}: unknown keys {sorted(unknown)} (allowed: {sorted(allowed)})")
    return dict(section)


def load_training_config(path: str | Path | None = None) -> TrainingConfig:
    """Read and validate a training YAML (default: the package's ``config/training.yaml``)."""
    if path is None:
        from dpm_ros.paths import config_file

        path = config_file("training.yaml")
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"training config {path} does not exist")
    doc = yaml.safe_load(path.read_text()) or {}
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: expected a mapping at the top level")
    _only(doc, {"dataset", "model", "train", "seeds", "dpm"}, str(path))
    ds_fields = {f.name for f in fields(DatasetSettings)}
    tr_fields = {f.name for f in fields(TrainSettings)}
    dataset = DatasetSettings(**_only(doc.get("dataset") or {}, ds_fields, f"{path} dataset"))
    train = TrainSettings(**_only(doc.get("train") or {}, tr_fields - {"seed"}, f"{path} train"))
    model = _only(doc.get("model") or {}, {"hidden"}, f"{path} model")
    dpm = _only(doc.get("dpm") or {}, set(DPM_ONLY), f"{path} dpm")
    seeds = doc.get("seeds", [0])
    if not isinstance(seeds, list) or not seeds or not all(isinstance(s, int) for s in seeds):
        raise ValueError(f"{path}: seeds must be a non-empty list of integers, got {seeds!r}")
    cfg = TrainingConfig(dataset, model, dpm, train, tuple(seeds))
    cfg.model_config("dpm", VehicleConstants(1.0, 1.0, 1.0, 1.0))   # validates the model fields now
    return cfg
