"""Training of FF-NN and DPM with identical settings: Adam, MSE on the residual, early stopping.

Both models see the same normalized inputs and are scored on the residual scaled by the training
targets' standard deviation, so the loss weighs vx, vy and r alike for both.  Early stopping on the
test split (as in the paper), best weights restored.  Deterministic for a seed on one machine.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from torch import nn

from dpm_ros.data.dataset import TrainTestData
from dpm_ros.models.config import ModelConfig
from dpm_ros.models.io import build_model


@dataclass(frozen=True)
class TrainSettings:
    epochs: int = 200
    batch_size: int = 512
    lr: float = 1e-3
    weight_decay: float = 0.0
    patience: int = 20
    lr_decay_patience: int = 8
    lr_decay: float = 0.5
    seed: int = 0
    threads: int = 0          # 0 = torch default
    device: str = "cpu"

    def __post_init__(self) -> None:
        if self.epochs < 1 or self.batch_size < 1 or not (self.lr > 0 and math.isfinite(self.lr)):
            raise ValueError(f"invalid training settings {self}")


@dataclass
class TrainResult:
    model: nn.Module
    curve: list[dict] = field(default_factory=list)   # per epoch: train_loss, test_rmse{vx,vy,r}, lr
    best_epoch: int = -1
    seconds: float = 0.0

    def to_json(self) -> dict:
        return {"best_epoch": self.best_epoch, "seconds": self.seconds, "curve": self.curve}


def rmse_per_state(model: nn.Module, history: torch.Tensor, target: torch.Tensor, batch: int = 8192) -> np.ndarray:
    with torch.no_grad():
        sq = torch.zeros(3, dtype=torch.float64)
        for i in range(0, history.shape[0], batch):
            err = model(history[i:i + batch]) - target[i:i + batch]
            sq += err.double().pow(2).sum(dim=0).cpu()
        return np.sqrt((sq / max(1, history.shape[0])).numpy())


def train_model(config: ModelConfig, data: TrainTestData, settings: TrainSettings | None = None,
                progress: bool = False) -> TrainResult:
    """Train a model of ``config.kind`` on ``data.train``, early-stopping on ``data.test``."""
    s = settings or TrainSettings()
    if s.threads:
        torch.set_num_threads(s.threads)
    torch.manual_seed(s.seed)
    gen = torch.Generator().manual_seed(s.seed)
    dev = torch.device(s.device)
    x_tr = torch.as_tensor(data.train.history, dtype=torch.float32)
    y_tr = torch.as_tensor(data.train.target, dtype=torch.float32)
    x_te = torch.as_tensor(data.test.history, dtype=torch.float32).to(dev)
    y_te = torch.as_tensor(data.test.target, dtype=torch.float32).to(dev)
    if len(x_tr) == 0 or len(x_te) == 0:
        raise ValueError("training needs non-empty train and test splits")
    model = build_model(config)
    model.input_norm.fit(x_tr.reshape(len(x_tr), -1))
    model.target_std.copy_(y_tr.std(dim=0).clamp_min(1e-6))
    model.to(dev)
    x_tr, y_tr = x_tr.to(dev), y_tr.to(dev)
    scale = model.target_std.detach().clone()
    opt = torch.optim.Adam(model.parameters(), lr=s.lr, weight_decay=s.weight_decay)
    sched = torch.optim.lr_scheduler.ReduceLROnPlateau(opt, factor=s.lr_decay, patience=s.lr_decay_patience)
    result = TrainResult(model=model)
    best, best_state, since = math.inf, None, 0
    t0 = time.perf_counter()
    epochs = range(s.epochs)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(epochs, desc=f"train {config.kind}", unit="epoch")
        epochs = bar
    for epoch in epochs:
        model.train()
        perm = torch.randperm(len(x_tr), generator=gen).to(dev)
        total = 0.0
        for i in range(0, len(perm), s.batch_size):
            idx = perm[i:i + s.batch_size]
            loss = ((model(x_tr[idx]) - y_tr[idx]) / scale).pow(2).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        model.eval()
        rmse = rmse_per_state(model, x_te, y_te)
        score = float(np.sqrt(np.mean((rmse / scale.cpu().numpy()) ** 2)))
        sched.step(score)
        result.curve.append({"epoch": epoch, "train_loss": total / len(perm), "test_score": score,
                             "test_rmse": dict(zip(("vx", "vy", "r"), rmse.tolist())),
                             "lr": opt.param_groups[0]["lr"]})
        if bar is not None:
            bar.set_postfix(score=f"{score:.4f}", vy=f"{rmse[1]:.4f}", r=f"{rmse[2]:.4f}")
        if score < best - 1e-6:
            best, since, result.best_epoch = score, 0, epoch
            best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        else:
            since += 1
            if since >= s.patience:
                break
    if best_state is not None:
        model.load_state_dict(best_state)
    result.seconds = time.perf_counter() - t0
    model.eval()
    return result


def settings_dict(s: TrainSettings) -> dict:
    return asdict(s)
