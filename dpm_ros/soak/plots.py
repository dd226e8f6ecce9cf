"""PNG of soaks: every node's RSS and the controller's cycle time (with the machine's load) over the run.

One column per soak result, so the lockstep and realtime hours sit side by side
(``dpm-ros bench soak-plot A.json B.json --out PNG`` re-plots committed results).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any


def plot_soak(result: dict[str, Any], path: Path) -> Path:
    return plot_soaks([result], path)


def _title(result: dict[str, Any]) -> str:
    verdict = "PASS" if result["pass"]["all"] else "FAIL: " + ", ".join(
        k for k, v in result["pass"].items() if k != "all" and not v)
    return f"soak {result['config']['mode']}, {result['duration_s'] / 60:.0f} min: {verdict}"


def plot_soaks(results: Sequence[dict[str, Any]], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not results:
        raise ValueError("no soak results to plot")
    n = len(results)
    fig, axes = plt.subplots(2, n, figsize=(7.5 * n, 7.5), sharex="col", squeeze=False)
    for col, result in enumerate(results):
        ax1, ax2 = axes[0][col], axes[1][col]
        samples = result["samples"]
        labels = sorted({k for s in samples for k in s["nodes"]})
        warm_s = result["windows"]["warmup_s"]
        for label in labels:     # growth relative to the node's first sample after the warm-up: the pass line
            pts = [(s["t_s"], s["nodes"][label]["rss_mb"]) for s in samples if label in s["nodes"]]
            ref = next((mb for t, mb in pts if t >= warm_s), None)
            if pts and ref:
                r = result.get("rss", {}).get(label, {})
                name = f"{label} ({ref:.0f} MB, {r['growth_pct']:+.1f} %)" if r.get("growth_pct") is not None else label
                ax1.plot([t / 60.0 for t, _ in pts], [100.0 * (mb - ref) / ref for _, mb in pts], marker=".", ms=3,
                         label=name)
        ax1.axvline(warm_s / 60.0, color="grey", ls=":", lw=1, label="end of warm-up (growth from here)")
        ax1.axhline(result.get("limits", {}).get("max_rss_growth_pct", 5.0), color="red", ls="--", lw=1,
                    label="pass line")
        ax1.set_ylabel("RSS growth since the warm-up [%]")
        ax1.legend(fontsize=7, ncol=2)
        ax1.set_title(_title(result), fontsize=10)
        pts = [(s["t_s"] / 60.0, s["cycle_p50_ms"], s["cycle_p99_ms"]) for s in samples
               if s.get("cycle_p50_ms") is not None]
        if pts:
            t, p50, p99 = zip(*pts)
            ax2.plot(t, p50, marker=".", label="cycle p50 (per sample period)")
            ax2.plot(t, p99, marker=".", label="cycle p99 (per sample period)")
        w = result["windows"]["drift_window_s"] / 60.0
        end = result["duration_s"] / 60.0
        d = result.get("cycle_drift", {})
        drift = f" (p99 {d.get('first_p99_ms')} -> {d.get('last_p99_ms')} ms, {d.get('drift_pct')} %)" if d else ""
        ax2.axvspan(0, w, color="C2", alpha=0.1, label="drift windows" + drift)
        ax2.axvspan(end - w, end, color="C2", alpha=0.1)
        ax2.set_xlabel("minutes since the simulator started")
        ax2.set_ylabel("controller cycle [ms]")
        ax2.set_ylim(bottom=0)
        load = [(s["t_s"] / 60.0, s["load_avg_1_5_15"][0]) for s in samples if s.get("load_avg_1_5_15")]
        handles, names = ax2.get_legend_handles_labels()
        if load:       # the machine's load: a reader judges the drift line against it
            ax3 = ax2.twinx()
            ax3.plot(*zip(*load), color="grey", ls="--", lw=1, label="machine load avg (1 min)")
            ax3.set_ylabel(f"load average ({result['machine_start']['cpus']} CPUs)")
            ax3.set_ylim(bottom=0)
            h3, n3 = ax3.get_legend_handles_labels()
            handles, names = handles + h3, names + n3
        ax2.legend(handles, names, fontsize=7, loc="upper left")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
