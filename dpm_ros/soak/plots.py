"""PNG of a soak: every node's RSS and the controller's cycle time over the run."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def plot_soak(result: dict[str, Any], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    samples = result["samples"]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    labels = sorted({k for s in samples for k in s["nodes"]})
    for label in labels:
        pts = [(s["t_s"] / 60.0, s["nodes"][label]["rss_mb"]) for s in samples if label in s["nodes"]]
        if pts:
            ax1.plot(*zip(*pts), marker=".", label=label)
    warm = result["windows"]["warmup_s"] / 60.0
    ax1.axvline(warm, color="grey", ls=":", lw=1)
    ax1.set_ylabel("RSS [MB]")
    ax1.legend(fontsize=8, ncol=2)
    ax1.set_title(f"soak {result['config']['mode']}, {result['config']['minutes']:g} min: "
                  f"{'PASS' if result['pass']['all'] else 'FAIL'}")
    pts = [(s["t_s"] / 60.0, s["cycle_p50_ms"], s["cycle_p99_ms"]) for s in samples if s["cycle_p50_ms"] is not None]
    if pts:
        t, p50, p99 = zip(*pts)
        ax2.plot(t, p50, marker=".", label="cycle p50 (per sample period)")
        ax2.plot(t, p99, marker=".", label="cycle p99 (per sample period)")
    w = result["windows"]["drift_window_s"] / 60.0
    end = result["duration_s"] / 60.0
    ax2.axvspan(0, w, color="C2", alpha=0.1, label="drift windows")
    ax2.axvspan(end - w, end, color="C2", alpha=0.1)
    ax2.set_xlabel("minutes since the simulator started")
    ax2.set_ylabel("controller cycle [ms]")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
