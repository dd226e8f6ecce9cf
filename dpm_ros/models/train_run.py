"""One training run as ``dpm-ros train`` does it: data → model → file with provenance and a log."""

from __future__ import annotations

import json
import platform
from dataclasses import asdict
from pathlib import Path

import torch

from dpm_ros.data.dataset import TrainTestData
from dpm_ros.models.config import VehicleConstants
from dpm_ros.models.io import save_model
from dpm_ros.models.training import TrainResult, train_model
from dpm_ros.models.training_config import TrainingConfig


def run_training(kind: str, seed: int, data: TrainTestData, cfg: TrainingConfig, vehicle: VehicleConstants,
                 out: Path, provenance: dict, progress: bool = True, threads: int = 0,
                 device: str = "cpu") -> TrainResult:
    """Train one model and write ``out`` (the model) and ``out.with_suffix('.json')`` (its log)."""
    from dataclasses import replace

    settings = replace(cfg.train, seed=seed, threads=threads, device=device)
    model_cfg = cfg.model_config(kind, vehicle)
    res = train_model(model_cfg, data, settings, progress=progress)
    best = res.curve[res.best_epoch] if res.best_epoch >= 0 else {}
    meta = {**provenance, "kind": kind, "seed": seed, "dataset": asdict(cfg.dataset),
            "data_hash": data.content_hash, "train": asdict(settings), "best_epoch": res.best_epoch,
            "test_rmse": best.get("test_rmse"), "seconds": round(res.seconds, 1),
            "torch": str(torch.__version__), "machine": platform.processor() or platform.machine()}
    if hasattr(res.model, "log_tau"):
        meta["steering_tau_s"] = float(res.model.steering_time_constant().detach())
    if hasattr(res.model, "log_rate"):
        meta["steering_rate_rad_s"] = float(res.model.steering_rate_limit().detach())
    if hasattr(res.model, "log_sigma"):
        meta["relaxation_length_m"] = [float(v) for v in res.model.relaxation_lengths().detach()]
    save_model(res.model.cpu(), out, meta)
    log = {**meta, "curve": res.curve}
    out.with_suffix(".json").write_text(json.dumps(log, indent=1))
    return res
