"""Plots and README of ``dpm-ros experiment sensing`` (results/sensing), from its results."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_estimation(series: dict, est: dict, threshold: float, path: Path) -> None:
    """Open loop (Fig. 8 style): ΔCα over the dry and the μ 0.4 drive, one row per preset."""
    plt = _plt()
    presets = list(series)
    fig, axes = plt.subplots(len(presets), 1, figsize=(10, 2.2 * len(presets)), sharex=True, squeeze=False)
    for ax, p in zip(axes[:, 0], presets):
        for mu, color in (("1.0", "tab:blue"), ("0.4", "tab:red")):
            s = series[p][float(mu)]
            ax.plot(s["t"], s["delta_c_alpha"] / 1e3, color=color, lw=0.8, label=f"μ {mu}")
        auc = est[p]["filters"]["0"]["auc"]
        ax.set_title(f"{p}: AUC {auc:.3f}, latent Fy,r R² {est[p]['latent_fy']['rear']['r2']:.3f}", fontsize=9)
        ax.set_ylabel("ΔCα [kN/rad]")
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("t [s] (high_speed maneuver on six_corner)")
    fig.suptitle(f"ΔCα = max(0, C_α,th − Cα,r), C_α,th = {threshold:.0f} N/rad, no filter")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_trade_off(est: dict, path: Path) -> None:
    """The remedy's trade-off: separation (AUC) and dry-road false alarms against the filter's delay τ."""
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.6))
    for p, r in est.items():
        taus = sorted(float(t) for t in r["filters"])
        a1.plot(taus, [r["filters"][f"{t:g}"]["auc"] for t in taus], "o-", label=p)
        a2.plot(taus, [100 * r["filters"][f"{t:g}"]["dry_false_alarm"] for t in taus], "o-", label=p)
    a1.set_xlabel("filter τ = delay to 63 % [s]")
    a1.set_ylabel("AUC: P(ΔCα at μ 0.4 > dry)")
    a2.set_xlabel("filter τ = delay to 63 % [s]")
    a2.set_ylabel("dry cornering samples with ΔCα > 5000 [%]")
    a1.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_floor_trade_off(est: dict, path: Path) -> None:
    """The noise floor's trade-off per preset: dry cornering samples still read as a risk (false
    alarms) against μ 0.4 cornering samples read as none (missed risk), one point per floor, for
    the raw and the low-passed Cα,r."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for i, (p, r) in enumerate(est.items()):
        for tau, ls in zip(r.get("floors", {}), ("-", "--")):
            pts = list(r["floors"][tau].values())
            x = [100 * q["low_missed"] for q in pts]
            y = [100 * q["dry_alarm"] for q in pts]
            ax.plot(x, y, ls, marker="o", color=f"C{i}", label=f"{p}, τ {tau} s", ms=4)
            for q, xx, yy in zip(pts, x, y):
                if q["floor"] in (0.0, 10000.0):
                    ax.annotate(f"{q['floor'] / 1e3:g}k", (xx, yy), fontsize=6, xytext=(2, 2), textcoords="offset points")
    ax.set_xlabel("missed risk: μ 0.4 cornering samples read as ΔCα = 0 [%]")
    ax.set_ylabel("false alarms: dry cornering samples with ΔCα > 0 [%]")
    ax.set_title("risk_floor from 0 to 20k N/rad (labels: floor)", fontsize=9)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_closed_loop(out_dir: Path, rows: list[dict], path: Path) -> None:
    """ΔCα and v_ref over the first lap at μ 0.4 on the circle, per preset (with/without the remedy)."""
    from dpm_ros.experiments.sensing_names import remedy_name, run_label

    plt = _plt()
    presets = list(dict.fromkeys(r["preset"] for r in rows))
    fig, axes = plt.subplots(2, len(presets), figsize=(3.6 * len(presets), 5.5), sharex=True, sharey="row", squeeze=False)
    for j, p in enumerate(presets):
        for r in rows:
            if r["preset"] != p or r["track"] != "circle" or r["mu"] != 0.4:
                continue
            stem = out_dir / "runs" / run_label(p, "circle", 0.4, r["filter_tau"], r.get("risk_floor", 0.0))
            try:
                d = np.loadtxt(f"{stem}.delta_c_alpha.csv")
                v = np.loadtxt(f"{stem}.v_ref.csv")
            except OSError:
                continue
            t = 0.1 * np.arange(len(d))
            lab = "no remedy" if remedy_name(r["filter_tau"], r.get("risk_floor", 0.0)) == "off" else \
                remedy_name(r["filter_tau"], r.get("risk_floor", 0.0))
            axes[0, j].plot(t, d / 1e3, lw=0.8, label=lab)
            axes[1, j].plot(t, v, lw=0.8, label=lab)
        axes[0, j].set_title(p, fontsize=9)
        axes[1, j].set_xlabel("t [s]")
        axes[0, j].legend(fontsize=7)
    axes[0, 0].set_ylabel("ΔCα [kN/rad]")
    axes[1, 0].set_ylabel("v_ref [m/s]")
    fig.suptitle("DPM-R on the circle at μ 0.4: ΔCα and v_ref over the drive")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _f(v, fmt=".3f") -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)


def write_readme(res: dict, out_dir: Path) -> None:
    from dpm_ros.experiments.sensing_names import remedy_name, run_label

    est, rows = res["estimation"], res["closed_loop"]
    s = res["settings"]
    lines = ["# DPM estimator and DPM-R under realistic odometry (issue [L])", "",
             "Produced by the command below; `results.json` holds every number. Do not edit by hand.", "",
             "```", res.get("command", "dpm-ros experiment sensing"), "```", "",
             f"git: `{res.get('git', '?')}` · in-process, deterministic (seeded sensing, seed {s['seed']}) · "
             f"C_α,th {res['threshold']:.0f} N/rad · remedy in the closed loop: "
             f"{remedy_name(res['remedy_tau'], res.get('remedy_floor', 0.0))} (Cα,r low-pass: `dpm_estimator` "
             "`stiffness_filter_tau`; noise floor: `smppi_controller` `risk_floor`)", "",
             "Presets: `config/sensing.yaml` (figures and sources); the model: `dpm_ros/vehicle/sensing.py`, "
             "[msg_docs/sensing.md](../../msg_docs/sensing.md).", "",
             "## Estimation, open loop", "",
             "The same two drives for every preset (`high_speed` maneuver on `six_corner`, "
             f"{s['estimation_drive']['duration']:g} s each, dry μ 1.0 and μ 0.4, driven on the exact state); the "
             "estimator gets the preset's odometry of them (noise and bias; latency and drops are left to the closed "
             "loop).  Latent Fy against the simulator's axle forces over both drives; ΔCα on cornering samples "
             "(true |α_r| ≥ 0.01 rad): AUC = P(ΔCα at μ 0.4 > ΔCα dry), false alarms = dry samples with "
             "ΔCα > 5000 N/rad (v_ref −1.8 m/s), detections = μ 0.4 samples above it.", "",
             "| preset | Fy,f nRMSE | Fy,f R² | Fy,r nRMSE | Fy,r R² | ΔCα median dry | ΔCα median μ 0.4 | AUC | "
             "false alarms dry | detections μ 0.4 |", "|---|---|---|---|---|---|---|---|---|---|"]
    for p, r in est.items():
        f0 = r["filters"]["0"]
        lf = r["latent_fy"]
        lines.append(f"| {p} | {_f(lf['front']['nrmse'])} | {_f(lf['front']['r2'])} | {_f(lf['rear']['nrmse'])} | "
                     f"{_f(lf['rear']['r2'])} | {_f(f0['1.0']['median'], '.0f')} | {_f(f0['0.4']['median'], '.0f')} | "
                     f"{_f(f0['auc'])} | {100 * f0['dry_false_alarm']:.0f} % | {100 * f0['low_detect']:.0f} % |")
    lines += ["", "![estimation_delta_c_alpha.png](estimation_delta_c_alpha.png)", "",
              "**The remedy's trade-off** (open loop): the Cα,r low-pass of time constant τ delays a change of "
              "ΔCα by about τ (63 % of a step after τ) and buys separation:", "",
              "| preset | " + " | ".join(f"τ {t} s: AUC / false alarms" for t in est[next(iter(est))]["filters"]) + " |",
              "|---|" + "---|" * len(est[next(iter(est))]["filters"])]
    for p, r in est.items():
        lines.append(f"| {p} | " + " | ".join(f"{_f(f['auc'])} / {100 * f['dry_false_alarm']:.0f} %"
                                              for f in r["filters"].values()) + " |")
    lines += ["", "![filter_trade_off.png](filter_trade_off.png)", ""]
    first = est[next(iter(est))].get("floors") or {}
    if first:
        lines += ["**The noise floor's trade-off** (open loop, `risk_floor`): a ΔCα below the floor counts as no "
                  "risk.  Per floor: false alarms = dry cornering samples still read as a risk (ΔCα > 0), missed = "
                  "μ 0.4 cornering samples read as none, and the mean v_ref the controller would ask for over each "
                  "drive (the risk law with its 0.2 m/s² climb).", "",
                  "| preset | Cα,r low-pass τ | floor [N/rad] | false alarms dry | missed μ 0.4 | mean v_ref dry | "
                  "mean v_ref μ 0.4 |", "|---|---|---|---|---|---|---|"]
        for p, r in est.items():
            for tau, by_floor in r["floors"].items():
                for q in by_floor.values():
                    lines.append(f"| {p} | {tau} s | {q['floor']:.0f} | {100 * q['dry_alarm']:.0f} % | "
                                 f"{100 * q['low_missed']:.0f} % | {q['mean_v_ref_dry']:.2f} | {q['mean_v_ref_low']:.2f} |")
        lines += ["", "![floor_trade_off.png](floor_trade_off.png)", ""]
    lines += [
              "## Closed loop: DPM-R (Table I) per preset", "",
              f"Circle R = 20 m at each μ, {s['circle_laps']} lap(s) per run; race track `racetrack_790`, "
              f"{s['race_laps']} lap(s), presets {', '.join(s['race_presets']) or 'none'}.  Laps, RMSE and speed "
              "from the true state; mean speed in brackets: share of min(v_max, √(μgR)) (v_max on the race track).", "",
              "| preset | remedy | track | μ | laps | RMSE [m] | mean v [m/s] | odometry lost (dropped + superseded) |",
              "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        sc = r.get("sensing") or {}
        lost = (sc.get("dropped", 0) + sc.get("superseded", 0))
        lap = f"{r['laps_completed']}/{r['laps_total']}" + (" (left)" if r["left_track"] else "")
        lines.append(f"| {r['preset']} | {remedy_name(r['filter_tau'], r.get('risk_floor', 0.0))} | "
                     f"{r['track']} | {_f(r['mu'], 'g') if r['mu'] is not None else '–'} | {lap} | {_f(r['rmse'])} | "
                     f"{_f(r['mean_speed'], '.2f')} ({100 * r['mean_speed_ratio']:.0f} %) | "
                     f"{lost} of {sc.get('measured', '?')} |")
    done = {run_label(r["preset"], r["track"], r["mu"], r["filter_tau"], r.get("risk_floor", 0.0)) for r in rows}
    if s.get("reused_runs"):
        lines += ["", f"{len(s['reused_runs'])} of these runs were driven by an earlier invocation into the same "
                  "folder and reused (`--resume`: the same run, laps and seed; in-process runs are deterministic): "
                  + ", ".join(f"`{m}`" for m in s["reused_runs"]) + "."]
    missing = [lab for lab in s.get("planned_runs", []) if lab not in done]
    if missing:
        lines += ["", f"**Not driven** ({len(missing)} of {len(s['planned_runs'])} planned runs; the experiment "
                  "was stopped, see the notes): " + ", ".join(f"`{m}`" for m in missing) + "."]
    lines += ["", "![closed_loop_lap.png](closed_loop_lap.png)", ""]
    notes = out_dir / "NOTES.md"
    if notes.is_file():
        lines += ["## Notes", "", notes.read_text().strip(), ""]
    (out_dir / "README.md").write_text("\n".join(lines))


def rebuild(out_dir: Path) -> None:
    """README and the closed-loop plot again from ``out_dir/results.json`` (after an interrupted run)."""
    import json

    res = json.loads((Path(out_dir) / "results.json").read_text())
    if res["closed_loop"]:
        plot_closed_loop(Path(out_dir), res["closed_loop"], Path(out_dir) / "closed_loop_lap.png")
    write_readme(res, Path(out_dir))
