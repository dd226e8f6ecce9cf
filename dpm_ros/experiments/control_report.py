"""README and figures of the control experiments, from their results.json rows and run logs."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

NAMES = {"ffnn": "FF-NN", "dpm": "DPM", "dpmr": "DPM-R", "oracle": "Oracle (true tires)"}


def table(rows: list[dict]) -> list[str]:
    ctrls = [c for c in NAMES if any(r["controller"] == c for r in rows)]
    mus = sorted({r["mu"] for r in rows}, key=lambda m: -1.0 if m is None else m, reverse=True)
    head = "| μ | " + " | ".join(f"{NAMES[c]} RMSE [m] | {NAMES[c]} laps | {NAMES[c]} mean v [m/s]" for c in ctrls) + " |"
    lines = [head, "|---|" + "---|---|---|" * len(ctrls)]
    for mu in mus:
        cells = []
        for c in ctrls:
            r = next((r for r in rows if r["controller"] == c and r["mu"] == mu), None)
            if r is None:
                cells += ["", "", ""]
                continue
            cells += [f"{r['rmse']:.3f}", f"{r['laps_completed']}/{r['laps_total']}" + (" (left)" if r["left_track"] else ""),
                      f"{r['mean_speed']:.2f} ({100 * r['mean_speed_ratio']:.0f} %)"]
        lines.append(f"| {'track' if mu is None else format(mu, 'g')} | " + " | ".join(cells) + " |")
    tops = [r for r in rows if r.get("top_speed_high_mu") is not None]
    if tops:
        lines += ["", "Top speed on the μ = 1.0 road (share of v_max = 40 km/h): " + ", ".join(
            f"{NAMES[r['controller']]} {r['top_speed_high_mu']:.2f} m/s ({100 * r['top_speed_high_mu_ratio']:.0f} %)"
            for r in tops) + "."]
    return lines


def plot_trajectories(out_dir: Path, rows: list[dict], track, mu: float, path: Path) -> Path | None:
    """Fig. 9: each controller's path at one μ."""
    from dpm_ros.track.plot import plot_track

    sel = [r for r in rows if r["mu"] == mu]
    if not sel:
        return None
    fig, axes = plt.subplots(1, len(sel), figsize=(5 * len(sel), 5))
    for ax, r in zip(np.atleast_1d(axes), sel):
        log = np.genfromtxt(out_dir / "runs" / f"{r['controller']}_{r['track']}_mu{r['mu']}.csv", delimiter=",", names=True)
        plot_track(track, ax=ax, colorbar=False)
        ax.plot(log["x"], log["y"], "r-", lw=0.8)
        ax.set_aspect("equal")
        ax.set_title(f"{NAMES[r['controller']]}: {r['laps_completed']}/{r['laps_total']} laps, RMSE {r['rmse']:.2f} m")
    fig.suptitle(f"circular track at μ = {mu:g}" if mu is not None else f"{track.name} (μ 1.0 / 0.4 patches)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_speed_traces(out_dir: Path, rows: list[dict], mu: float, path: Path) -> Path | None:
    sel = [r for r in rows if r["mu"] == mu]
    if not sel:
        return None
    fig, axes = plt.subplots(2, 1, figsize=(12, 6), sharex=True)
    for r in sel:
        base = str(out_dir / "runs" / f"{r['controller']}_{r['track']}_mu{r['mu']}")
        log = np.genfromtxt(base + ".csv", delimiter=",", names=True)
        axes[0].plot(log["t"], log["vx"], label=NAMES[r["controller"]])
        dca = Path(base + ".delta_c_alpha.csv")
        if dca.is_file():
            d = np.loadtxt(dca)
            if np.isfinite(d).any():
                axes[1].plot(log["t"], d / 1000.0, label=NAMES[r["controller"]])
    axes[0].set_ylabel("vx [m/s]")
    axes[0].legend()
    axes[1].set_ylabel("ΔCα [kN/rad]")
    axes[1].set_xlabel("t [s]")
    fig.suptitle(f"speed and ΔCα at μ = {mu:g}" if mu is not None else "speed and ΔCα")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def write_readme(out_dir: Path, doc: dict, title: str, figures: list[str], notes: str = "") -> Path:
    rows = doc["runs"]
    L = [f"# {title}", "", "Produced by the command below; `results.json` holds every number. Do not edit by hand.", "",
         "```", doc.get("command", "?"), "```", "", f"git: `{doc.get('git', '?')}` · mode: {doc.get('mode', '?')}", "",
         "Mean speed in brackets: the share of min(v_max, √(μ·g·R)) on the circle (v_max on the race track). "
         "A run ends when the car leaves the track.", "", *table(rows), ""]
    for f in figures:
        L += [f"![{f}]({f})", ""]
    if notes:
        L += ["## Notes", "", notes, ""]
    path = out_dir / "README.md"
    path.write_text("\n".join(L))
    return path
