"""``results/estimation/README.md`` from ``results.json``: the paper's tables in Markdown."""

from __future__ import annotations

from pathlib import Path

from dpm_ros.evaluation.metrics import STATES

NAMES = {"ffnn": "FF-NN", "dpm": "DPM", "dpm_paper": "DPM, paper's layers (dpm_paper)",
         "dpm_noguard": "DPM, no physics guard (dpm_noguard)"}
UNITS = {"vx": "m/s", "vy": "m/s", "r": "rad/s"}


def _table(block: dict) -> list[str]:
    lines = ["| model | " + " | ".join(f"{s} RMSE | {s} E_max" for s in STATES) + " |",
             "|---|" + "---|---|" * len(STATES)]
    for kind, per_state in block.items():
        cells = []
        for s in STATES:
            v = per_state[s]
            cells.append(f"{v['rmse']:.4f} ± {v['rmse_std']:.4f}")
            cells.append(f"{v['emax']:.3f} ± {v['emax_std']:.3f}")
        lines.append(f"| {NAMES.get(kind, kind)} | " + " | ".join(cells) + " |")
    return lines


def _friction_table(block: dict) -> list[str]:
    """Validation RMSE on dry road and on low friction, and each DPM's layers with the true tires."""
    bins = [b for b in ("dry", "low") if any(b in v for v in block.values())]
    L = ["### The same drive by road friction, and the DPM's layers with the simulator's tires", "",
         "Validation RMSE on dry road (μ ≥ 0.99) and on lower friction.  *+ true tires*: the same DPM with its "
         "learned Pacejka coefficients replaced by the simulator's own tires at each window's true μ (the lowest under its wheels; Fx, "
         "actuator, relaxation kept; `dpm_ros/evaluation/true_tires.py`).  Better than the learned tires: "
         "the layers can carry the dynamics and the learning falls short; worse: the layers' structure "
         "(static loads, pure slip, one track) is the limit.", "",
         "| model | " + " | ".join(f"{s} {b}" for b in bins for s in ("vy", "r")) + " |",
         "|---|" + "---|" * (2 * len(bins))]
    for label, by_bin in block.items():
        base, _, extra = label.partition("+")
        name = NAMES.get(base, base) + (" + true tires" if extra else "")
        L.append(f"| {name} | " + " | ".join(f"{by_bin[b][s]:.4f}" if b in by_bin else "" for b in bins
                                             for s in ("vy", "r")) + " |")
    return L + [""]


def write_readme(results: dict, out_dir: Path) -> Path:
    """Write the README of an estimation result folder; every number comes from ``results``."""
    seeds = sorted({m["seed"] for m in results["models"]})
    L = ["# Estimation results (paper Tables II/III, Figs. 6-8)", "",
         "Produced by the command below; `results.json` holds every number here and per-seed values.",
         "Do not edit by hand: rerun the command.", "",
         "```", results.get("command", "?"), "```", "",
         f"git: `{results.get('git', '?')}` · seeds {seeds} (mean ± std over seeds) · samples: "
         f"train {results['samples']['train']}, test {results['samples']['test']}, validation "
         f"{results['samples']['validation']} (10 Hz). Errors are of the one-step residual x(t+1) − x(t) "
         f"in {', '.join(f'{s} [{u}]' for s, u in UNITS.items())}.", ""]
    if results.get("stale_models"):
        L += [f"**Warning:** trained on different data than `--test` gives: {results['stale_models']}", ""]
    L += ["## Test split (Table II)", "", *_table(results["test"]), "",
          "## Unseen-friction validation drive (Table III)", "", *_table(results["validation"]), ""]
    if "ratio_ffnn_over_dpm" in results:
        r = results["ratio_ffnn_over_dpm"]
        L += ["FF-NN RMSE / DPM RMSE (>1: DPM better): " + "; ".join(
            f"{split} " + ", ".join(f"{s} {r[split][s]:.2f}×" for s in STATES) for split in ("test", "validation")), ""]
    if results.get("validation_by_friction"):
        L += _friction_table(results["validation_by_friction"])
    if results.get("latent_fy"):
        L += ["## Latent lateral tire forces vs ground truth (validation, Fig. 7)", "",
              "The DPM never saw a force label; nRMSE is the RMSE over the ground truth's range.", "",
              "| axle | nRMSE | R² |", "|---|---|---|"]
        for axle, v in results["latent_fy"].items():
            L.append(f"| {axle} | {100 * v['nrmse']:.1f} % ± {100 * v['nrmse_std']:.1f} | {v['r2']:.3f} ± {v['r2_std']:.3f} |")
        for label, by_axle in results.get("latent_fy_by_label", {}).items():
            if label != "dpm":
                L.append(f"| {NAMES.get(label, label)}: front / rear | {100 * by_axle['front']['nrmse']:.1f} % / "
                         f"{100 * by_axle['rear']['nrmse']:.1f} % | {by_axle['front']['r2']:.3f} / {by_axle['rear']['r2']:.3f} |")
        L += ["", "The headline rows are the DPM (`dpm`); other DPM variants follow.  Plot: DPM seed 0, first "
              "validation episode.", "", "![latent forces](latent_forces.png)", ""]
    if results.get("cornering_stiffness"):
        c = results["cornering_stiffness"]
        L += ["## Rear cornering stiffness (Fig. 8)", "",
              f"Median estimate on μ = 1.0 road: {c['dry_median']:.0f} N/rad. On every corner with μ ≤ 0.55 the "
              f"10th-percentile estimate falls to at most {c['drop']:.2f}× that, and on the dry road after each "
              f"such corner it is back to at least {c['recovery']:.2f}× (means over seeds).", "",
              "ΔCα in the figure uses the dpm_estimator's C_α,th (`config/dpm_estimator.yaml`), i.e. what DPM-R sees.", "",
              "![cornering stiffness](cornering_stiffness.png)", ""]
    L += ["## Open-loop prediction over a 3 s horizon", "",
          "Fed their own predictions and the recorded actions (what SMPPI relies on); RMSE of the state.", "",
          "| model | horizon | vx [m/s] | vy [m/s] | r [rad/s] |", "|---|---|---|---|---|"]
    for kind, by_h in results["open_loop"].items():
        for h, v in by_h.items():
            L.append(f"| {NAMES.get(kind, kind)} | {h} | {v['vx']:.3f} | {v['vy']:.3f} | {v['r']:.3f} |")
    L += ["", "![open loop](open_loop.png)", "", "## Learning curves (Fig. 6)", "",
          "![learning curves](learning_curves.png)", ""]
    if results.get("notes"):
        L += ["## Notes", "", results["notes"], ""]
    path = Path(out_dir) / "README.md"
    path.write_text("\n".join(L))
    return path
