"""Train on what the car will see (issue [L]): DPMs trained on data recorded with different odometry
sensing, compared on the estimator and in DPM-R's closed loop under each preset.

The models come from ``dpm-ros collect --sensing PRESET`` → ``dpm-ros train`` → ``dpm-ros calibrate``
(results/sensing/training/README.md has the commands); this module only evaluates them, in-process and
deterministic: per model and preset the latent-force nRMSE/R² and ΔCα separation on the sensing
experiment's two open-loop drives (:func:`~dpm_ros.experiments.sensing_experiment.estimation_metrics`),
and DPM-R on the circle with that preset's odometry.
"""

from __future__ import annotations

import json
from pathlib import Path


def parse_models(text: str) -> dict[str, str]:
    """'ideal=a.pt,consumer_ins=b.pt' -> {label: file}; every file must exist (one-line error)."""
    out: dict[str, str] = {}
    for item in (v.strip() for v in text.split(",") if v.strip()):
        label, sep, path = item.partition("=")
        if not sep or not label.strip() or not path.strip():
            raise ValueError(f"--compare-models wants LABEL=MODEL_FILE items, got {item!r}")
        if not Path(path.strip()).is_file():
            raise ValueError(f"--compare-models: model file {path.strip()} does not exist")
        out[label.strip()] = path.strip()
    if not out:
        raise ValueError("--compare-models: no models given")
    return out


def compare_models(models: dict[str, str], presets, mus, laps: int, out_dir: Path, seed: int = 0,
                   provenance: dict | None = None) -> dict:
    """Estimation and closed loop of every model under every preset -> ``out_dir/results.json`` and
    ``README.md`` (written after every run)."""
    import torch
    from tqdm import tqdm

    from dpm_ros.experiments.control_experiments import save_log
    from dpm_ros.experiments.sensing_experiment import (
        SensingRun,
        drive_dpmr,
        drive_episodes,
        estimation_metrics,
        run_row,
    )
    from dpm_ros.models.defaults import resolve_model
    from dpm_ros.models.latent_estimator import configured_threshold

    out_dir = Path(out_dir)
    (out_dir / "runs").mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    episodes = drive_episodes()
    res: dict = {"models": {}, "estimation": {}, "closed_loop": [],
                 "settings": {"presets": list(presets), "mu": list(mus), "laps": laps, "seed": seed},
                 **(provenance or {})}
    for label, path in models.items():
        dpm, meta, _ = resolve_model(path)
        th = configured_threshold(path, dpm)
        res["models"][label] = {"file": path, "threshold": th, "meta": {k: meta.get(k) for k in ("data", "command")
                                                                        if isinstance(meta, dict) and k in meta}}
        for p in tqdm(presets, desc=f"estimation {label}", unit="preset"):
            r = estimation_metrics(dpm, th, episodes, p, seed=seed)
            r.pop("_series")
            res["estimation"][f"{label}/{p}"] = {"model": label, "preset": p, "latent_fy": r["latent_fy"],
                                                 **{k: r["filters"]["0"][k] for k in ("auc", "dry_false_alarm",
                                                                                      "low_detect")}}
    write(res, out_dir)
    runs = [(label, SensingRun(p, "circle", float(mu), laps, 0.0, seed, 0.0, path))     # the models side by side
            for mu in sorted(mus) for p in presets for label, path in models.items()]
    for label, run in tqdm(runs, desc="closed loop", unit="run"):
        r = drive_dpmr(run)
        save_log(out_dir / "runs" / f"{label}_{run.preset}_mu{run.mu}.csv", r)
        row = run_row(run, r)
        row["model_label"] = label
        res["closed_loop"].append(row)
        tqdm.write(f"{label} model, {run.preset} odometry, μ {run.mu}: {row['laps_completed']}/{laps} laps, "
                   f"RMSE {row['rmse']:.3f} m, mean {row['mean_speed']:.2f} m/s")
        write(res, out_dir)
    return res


def write(res: dict, out_dir: Path) -> None:
    (out_dir / "results.json").write_text(json.dumps(res, indent=1))
    lines = ["# Training on what the car will see: DPMs trained on data with different odometry sensing", "",
             "Produced by the command below (models from the commands in NOTES); `results.json` holds every number.", "",
             "```", res.get("command", "dpm-ros experiment sensing --compare-models ..."), "```", "",
             f"git: `{res.get('git', '?')}` · in-process, deterministic (sensing seed {res['settings']['seed']})", "",
             "| model (trained on) | C_α,th [N/rad] | file |", "|---|---|---|"]
    for label, m in res["models"].items():
        lines.append(f"| {label} | {m['threshold']:.0f} | `{m['file']}` |")
    lines += ["", "**Estimation** (the sensing experiment's open-loop drives, `high_speed` on `six_corner` at μ 1.0 and "
              "0.4, the odometry as the preset reports it): latent Fy against the simulator's axle forces; ΔCα on "
              "cornering samples: AUC, false alarms = dry samples > 5000 N/rad, detections = μ 0.4 samples above it.", "",
              "| model (trained on) | odometry | Fy,f nRMSE | Fy,f R² | Fy,r nRMSE | Fy,r R² | AUC | false alarms dry | "
              "detections μ 0.4 |", "|---|---|---|---|---|---|---|---|---|"]
    for e in res["estimation"].values():
        f, r = e["latent_fy"]["front"], e["latent_fy"]["rear"]
        lines.append(f"| {e['model']} | {e['preset']} | {f['nrmse']:.3f} | {f['r2']:.3f} | {r['nrmse']:.3f} | "
                     f"{r['r2']:.3f} | {e['auc']:.3f} | {100 * e['dry_false_alarm']:.0f} % | {100 * e['low_detect']:.0f} % |")
    if res["closed_loop"]:
        lines += ["", f"**DPM-R closed loop** (circle R = 20 m, {res['settings']['laps']} lap(s) per run, no remedy; "
                  "mean speed in brackets: share of √(μgR)):", "",
                  "| model (trained on) | odometry | μ | laps | RMSE [m] | mean v [m/s] |", "|---|---|---|---|---|---|"]
        for r in res["closed_loop"]:
            lines.append(f"| {r['model_label']} | {r['preset']} | {r['mu']:g} | {r['laps_completed']}/{r['laps_total']}"
                         f"{' (left)' if r['left_track'] else ''} | {r['rmse']:.3f} | {r['mean_speed']:.2f} "
                         f"({100 * r['mean_speed_ratio']:.0f} %) |")
    notes = out_dir / "NOTES.md"
    if notes.is_file():
        lines += ["", "## Notes", "", notes.read_text().strip()]
    (out_dir / "README.md").write_text("\n".join(lines) + "\n")
