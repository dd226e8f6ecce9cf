"""PNG figures of the estimation experiment (paper Figs. 6-8)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

COLORS = {"ffnn": "tab:blue", "dpm": "tab:red"}


def plot_learning_curves(logs: list[Path], path: Path) -> Path:
    """Test RMSE of vx, vy, r per epoch for every training log (``.json`` from ``dpm-ros train``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    seen = set()
    for log_path in logs:
        log = json.loads(Path(log_path).read_text())
        kind = log.get("kind", "?")
        ep = [c["epoch"] for c in log["curve"]]
        for ax, s in zip(axes, ("vx", "vy", "r")):
            label = kind.upper().replace("FFNN", "FF-NN") if kind not in seen else None
            ax.plot(ep, [c["test_rmse"][s] for c in log["curve"]], color=COLORS.get(kind, "k"), lw=1,
                    alpha=0.8, label=label)
        seen.add(kind)
    for ax, s, unit in zip(axes, ("vx", "vy", "r"), ("m/s", "m/s", "rad/s")):
        ax.set_yscale("log")
        ax.set_xlabel("epoch")
        ax.set_ylabel(f"test RMSE of Δ{s} [{unit}]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.suptitle("learning curves (test split), one line per seed")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_latent_forces(t: np.ndarray, truth: dict[str, np.ndarray], est: dict[str, np.ndarray], path: Path,
                       title: str = "") -> Path:
    """Latent Fy,f and Fy,r of the DPM against the simulator's ground truth (paper Fig. 7)."""
    fig, axes = plt.subplots(2, 1, figsize=(12, 6), sharex=True)
    for ax, axle in zip(axes, ("front", "rear")):
        ax.plot(t, truth[axle] / 1000, "k-", lw=1.2, label="ground truth")
        ax.plot(t, est[axle] / 1000, "r--", lw=1, label="DPM (latent)")
        ax.set_ylabel(f"Fy,{axle[0]} [kN]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title or "latent lateral tire forces on the validation drive")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_cornering_stiffness(t: np.ndarray, c_alpha: np.ndarray, mu: np.ndarray, alpha_r: np.ndarray,
                             threshold: float, path: Path) -> Path:
    """Rear cornering-stiffness estimate (log scale) with the true μ and the rear slip angle (Fig. 8)."""
    fig, axes = plt.subplots(4, 1, figsize=(12, 9), sharex=True)
    axes[0].semilogy(t, np.clip(np.abs(c_alpha), 1.0, None), "r-", lw=1, label="|Cα,r| estimate")
    axes[0].axhline(threshold, color="k", ls=":", label="Cα,th")
    axes[0].set_ylabel("Cα,r [N/rad]")
    axes[0].legend(loc="lower right")
    axes[1].plot(t, np.maximum(0.0, threshold - c_alpha) / 1000.0, "m-", lw=1)
    axes[1].set_ylabel("ΔCα [kN/rad]")
    axes[2].plot(t, mu, "k-")
    axes[2].set_ylabel("true μ (min of wheels)")
    axes[3].plot(t, np.degrees(alpha_r), "b-", lw=1)
    axes[3].set_ylabel("α_r [deg]")
    axes[3].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
    fig.suptitle("rear cornering stiffness along the validation drive")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_open_loop(horizon_s: np.ndarray, errors: dict[str, Any], path: Path) -> Path:
    """RMSE of vx, vy, r vs prediction horizon for each model (open-loop rollouts)."""
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for kind, err in errors.items():
        for i, (ax, s) in enumerate(zip(axes, ("vx", "vy", "r"))):
            ax.plot(horizon_s, err[:, i], color=COLORS.get(kind, "k"), label=kind.upper().replace("FFNN", "FF-NN"))
    for ax, s, unit in zip(axes, ("vx", "vy", "r"), ("m/s", "m/s", "rad/s")):
        ax.set_xlabel("horizon [s]")
        ax.set_ylabel(f"RMSE of {s} [{unit}]")
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle("open-loop multi-step prediction error on the validation drive")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
