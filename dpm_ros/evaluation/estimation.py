"""``dpm-ros evaluate``: the paper's estimation experiment (Tables II/III, Figs. 6-8) on trained models.

Every model file carries its kind, seed and dataset settings; the test split is rebuilt from the
training bags with exactly those settings (its hash is checked against the one the model was
trained on), the validation drive is used whole.  Several seeds per kind give mean ± std.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from dpm_ros.data.dataset import DatasetSettings, SplitArrays, all_windows
from dpm_ros.data.from_bags import dataset_from_folder, episodes_from_folder
from dpm_ros.evaluation.metrics import STATES, mean_std, nrmse_r2, rmse_emax
from dpm_ros.evaluation.predict import latent, predict
from dpm_ros.evaluation.rollout import open_loop_errors
from dpm_ros.evaluation.true_tires import errors_by_friction, friction_bins, true_tire_predictions
from dpm_ros.models.io import load_model

HORIZON_STEPS = 30          # 3 s at 0.1 s
LOW_MU = 0.55               # corners at or below this μ count as "low friction" for the stiffness check


@dataclass
class LoadedModel:
    path: Path
    model: torch.nn.Module
    meta: dict
    kind: str = field(init=False)
    seed: int = field(init=False)

    label: str = field(init=False)

    def __post_init__(self) -> None:
        self.kind = self.model.config.kind
        self.seed = int(self.meta.get("seed", -1))
        self.label = str(self.meta.get("label", self.kind))


def stiffness_by_friction(lat: dict[str, np.ndarray], mu: np.ndarray, episode: np.ndarray | None = None) -> dict:
    """Does the rear-stiffness estimate drop on low-μ corners and recover on dry road (paper Fig. 8)?

    For every stretch of samples on μ ≤ LOW_MU: its 10th-percentile estimate (``low_p10``), and the
    median over the dry (μ ≥ 0.99) stretch that follows it (``after``); both against the median over
    all dry samples (``dry_median``).  ``drop`` = worst low_p10 / dry_median, ``recovery`` = the
    lowest after / dry_median.
    """
    c = lat["c_alpha_rear"]
    episode = np.zeros(len(mu), dtype=np.int64) if episode is None else episode
    dry = mu >= 0.99
    dry_median = float(np.median(c[dry])) if dry.any() else float("nan")
    low = mu <= LOW_MU + 1e-9
    # label contiguous stretches of the same kind (low / dry / other) within an episode
    kind = np.where(low, 1, np.where(dry, 2, 0))
    starts = np.flatnonzero(np.r_[True, (kind[1:] != kind[:-1]) | (episode[1:] != episode[:-1])])
    ends = np.r_[starts[1:], len(mu)]
    patches = []
    for i, (a, b) in enumerate(zip(starts, ends)):
        if kind[a] != 1 or b - a < 5:
            continue
        patch = {"mu": float(np.median(mu[a:b])), "low_p10": float(np.percentile(c[a:b], 10)), "after": None}
        if i + 1 < len(starts) and kind[starts[i + 1]] == 2 and episode[starts[i + 1]] == episode[a]:
            patch["after"] = float(np.median(c[starts[i + 1]:ends[i + 1]]))
        patches.append(patch)
    drops = [p["low_p10"] / dry_median for p in patches]
    recov = [p["after"] / dry_median for p in patches if p["after"] is not None]
    return {"dry_median": dry_median, "patches": patches,
            "drop": float(max(drops)) if drops else float("nan"),
            "recovery": float(min(recov)) if recov else float("nan")}


def _aggregate(per_seed: list[dict]) -> dict:
    """{state: {rmse, emax}} over seeds → {state: {rmse: mean, emax: mean, rmse_std, emax_std, ...}}."""
    out = {}
    for s in STATES:
        r = mean_std([m[s]["rmse"] for m in per_seed])
        e = mean_std([m[s]["emax"] for m in per_seed])
        out[s] = {"rmse": r["mean"], "emax": e["mean"], "rmse_std": r["std"], "emax_std": e["std"],
                  "rmse_per_seed": r["values"], "emax_per_seed": e["values"]}
    return out


def evaluate(model_paths: list[Path], test_folder: Path, validation_folder: Path, out_dir: Path,
             cache_dir: str | None = None, provenance: dict | None = None) -> dict:
    """Evaluate every model, write ``results.json``, plots and ``README.md`` to ``out_dir``."""
    from dpm_ros.evaluation import plots
    from dpm_ros.evaluation.report import write_readme

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    models = [LoadedModel(Path(p), *load_model(p)) for p in model_paths]
    if not models:
        raise ValueError("no models to evaluate")
    kinds = sorted({m.label for m in models}, key=lambda k: (("ffnn", "dpm").index(k) if k in ("ffnn", "dpm") else 2, k))
    settings_of = {json.dumps(m.meta.get("dataset", {}), sort_keys=True) for m in models}
    if len(settings_of) != 1:
        raise ValueError("the models were trained with different dataset settings; evaluate them separately")
    settings = DatasetSettings(**json.loads(settings_of.pop()))
    data = dataset_from_folder(test_folder, settings, cache_dir=cache_dir, progress=True)
    stale = [str(m.path) for m in models if m.meta.get("data_hash") not in (None, data.content_hash)]
    val_eps = episodes_from_folder(validation_folder, progress=True)
    val = all_windows(val_eps, settings)
    if len(val) == 0:
        raise ValueError(f"{validation_folder}: no complete history windows")
    results: dict = {"test": {}, "validation": {}, "open_loop": {}, "models": [], "latent_fy": {},
                     "cornering_stiffness": {}}
    open_loop: dict[str, list[np.ndarray]] = {}
    per_seed: dict[str, dict[str, list]] = {k: {"test": [], "validation": []} for k in kinds}
    latent_rows: list[dict] = []
    bins = friction_bins(val)
    by_friction: dict[str, list[dict]] = {}
    for m in models:
        te = rmse_emax(predict(m.model, data.test), data.test.target)
        pred_val = predict(m.model, val)
        va = rmse_emax(pred_val, val.target)
        if bins is not None:
            by_friction.setdefault(m.label, []).append(errors_by_friction(pred_val, val, bins))
            if m.kind == "dpm":
                by_friction.setdefault(f"{m.label}+true_tires", []).append(
                    errors_by_friction(true_tire_predictions(m.model, val), val, bins))
        per_seed[m.label]["test"].append(te)
        per_seed[m.label]["validation"].append(va)
        ol = open_loop_errors(m.model, val, steps=HORIZON_STEPS)
        open_loop.setdefault(m.label, []).append(ol)
        row = {"path": str(m.path), "kind": m.kind, "label": m.label, "config": m.model.config.to_dict(), "seed": m.seed,
               "best_epoch": m.meta.get("best_epoch"), "train_seconds": m.meta.get("seconds"), "test": te, "validation": va}
        # latent forces and stiffness need the simulator's ground truth; a user's bags may have none
        has_truth = all(k in val.truth for k in ("fy_front", "fy_rear", "mu_min"))
        if m.kind == "dpm" and has_truth:
            lat = latent(m.model, val)
            row["latent_fy"] = {"front": nrmse_r2(lat["fy_front"], val.truth["fy_front"]),
                                "rear": nrmse_r2(lat["fy_rear"], val.truth["fy_rear"])}
            row["cornering_stiffness"] = stiffness_by_friction(lat, val.truth["mu_min"], val.episode)
            for key in ("steering_tau_s", "relaxation_length_m"):
                if key in m.meta:
                    row[key] = m.meta[key]
        if m.label == "dpm" and "latent_fy" in row:
            latent_rows.append(row)
            if len(latent_rows) == 1:
                _figures_of_first_dpm(m, lat, val, val_eps, out_dir)
        results["models"].append(row)
    for k in kinds:
        results["test"][k] = _aggregate(per_seed[k]["test"])
        results["validation"][k] = _aggregate(per_seed[k]["validation"])
        ol = np.stack(open_loop[k])                       # (seeds, steps, 3)
        results["open_loop"][k] = {f"{h:.0f}s": {s: float(ol[:, int(h * 10) - 1, i].mean()) for i, s in enumerate(STATES)}
                                   for h in (1.0, 2.0, 3.0)}
        open_loop[k] = ol.mean(axis=0)
    for axle in ("front", "rear"):
        if latent_rows:
            n = mean_std([r["latent_fy"][axle]["nrmse"] for r in latent_rows])
            r2 = mean_std([r["latent_fy"][axle]["r2"] for r in latent_rows])
            results["latent_fy"][axle] = {"nrmse": n["mean"], "r2": r2["mean"], "nrmse_std": n["std"],
                                          "r2_std": r2["std"]}
    # validation RMSE on dry / low-friction road, and the DPMs' layers with the true tires (mean over seeds)
    results["validation_by_friction"] = {
        lab: {b: {st: float(np.mean([r[b][st]["rmse"] for r in rows])) for st in STATES} for b in rows[0]}
        for lab, rows in by_friction.items()}
    by_label: dict[str, dict] = {}
    for r in results["models"]:
        if "latent_fy" in r:
            for axle in ("front", "rear"):
                d = by_label.setdefault(r["label"], {}).setdefault(axle, {"nrmse": [], "r2": []})
                d["nrmse"].append(r["latent_fy"][axle]["nrmse"])
                d["r2"].append(r["latent_fy"][axle]["r2"])
    results["latent_fy_by_label"] = {lab: {ax: {k: float(np.mean(v)) for k, v in d.items()} for ax, d in axes.items()}
                                     for lab, axes in by_label.items()}
    if latent_rows:
        results["cornering_stiffness"] = {
            key: mean_std([r["cornering_stiffness"][key] for r in latent_rows])["mean"]
            for key in ("dry_median", "drop", "recovery")}
    if "ffnn" in kinds and "dpm" in kinds:
        results["ratio_ffnn_over_dpm"] = {
            split: {s: results[split]["ffnn"][s]["rmse"] / results[split]["dpm"][s]["rmse"] for s in STATES}
            for split in ("test", "validation")}
    results["samples"] = {"train": len(data.train), "test": len(data.test), "validation": len(val)}
    results["stale_models"] = stale
    results.update(provenance or {})
    logs = [m.path.with_suffix(".json") for m in models if m.path.with_suffix(".json").is_file()]
    if logs:
        plots.plot_learning_curves(logs, out_dir / "learning_curves.png")
    plots.plot_open_loop(np.arange(1, HORIZON_STEPS + 1) * settings.dt, open_loop, out_dir / "open_loop.png")
    (out_dir / "results.json").write_text(json.dumps(results, indent=1))
    write_readme(results, out_dir)
    return results


def _figures_of_first_dpm(m: LoadedModel, lat: dict, val: SplitArrays, val_eps, out_dir: Path) -> None:
    """Figs. 7 and 8 for the first validation episode, from the first DPM seed."""
    from dpm_ros.evaluation import plots
    from dpm_ros.models.latent_estimator import configured_threshold

    first = val.episode == val.episode[0]
    ep = val_eps[int(val.episode[0])]
    t = (ep.t_ns[val.row[first]] - ep.t_ns[0]) * 1e-9
    plots.plot_latent_forces(t, {"front": val.truth["fy_front"][first], "rear": val.truth["fy_rear"][first]},
                             {"front": lat["fy_front"][first], "rear": lat["fy_rear"][first]},
                             out_dir / "latent_forces.png", title=f"latent Fy vs ground truth — {ep.name} (seed {m.seed})")
    plots.plot_cornering_stiffness(t, lat["c_alpha_rear"][first], val.truth["mu_min"][first],
                                   lat["alpha_rear"][first], configured_threshold(str(m.path), m.model),   # what DPM-R sees
                                   out_dir / "cornering_stiffness.png")
