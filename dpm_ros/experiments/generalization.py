"""Issue [I]: where does the DPM's physics prior pay off?  Data subsets, trained-model cache, open-loop rows.

Why one module: every study (data efficiency, friction and speed extrapolation, closed-loop model
quality) needs the same three things — a seeded, nested choice of training *episodes* (the same
for FF-NN and DPM), one training run per (subset, model, seed) with the settings of
``config/training.yaml`` (identical budget, early stopping and seeds for both models), and result
rows ``{experiment, model, seed, data_minutes, train_mu, eval, metric, value}``.  Trained models live
in a work folder keyed by what they were trained on, so a later study (or a resumed run) reuses them.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from dpm_ros.data.dataset import DatasetSettings, SplitArrays, all_windows, build_dataset
from dpm_ros.data.episodes import Episode

KINDS = ("ffnn", "dpm")
DRY_MU = 0.99


# ---------------------------------------------------------------- episode subsets
def episode_minutes(ep: Episode, dt: float = 0.1) -> float:
    return len(ep) * dt / 60.0


def nested_order(episodes: list[Episode], seed: int) -> list[Episode]:
    """The episodes in a seeded order whose every prefix is a subset (5 min ⊂ 10 min ⊂ …).

    Stratified so a short prefix still sees every maneuver: each maneuver's episodes are shuffled
    (seeded), then taken round-robin over the maneuvers (in a seeded maneuver order).  Friction
    levels come in the shuffled order, so a 5-minute prefix holds one episode of each maneuver at
    random μ.
    """
    rng = np.random.default_rng(seed)
    by_man: dict[str, list[Episode]] = {}
    for ep in sorted(episodes, key=lambda e: e.name):
        by_man.setdefault(str(ep.meta.get("maneuver", "any")), []).append(ep)
    mans = sorted(by_man)
    mans = [mans[i] for i in rng.permutation(len(mans))]
    queues = {m: [by_man[m][i] for i in rng.permutation(len(by_man[m]))] for m in mans}
    out: list[Episode] = []
    while any(queues.values()):
        for m in mans:
            if queues[m]:
                out.append(queues[m].pop(0))
    return out


def prefix_minutes(order: list[Episode], minutes: float, dt: float = 0.1) -> list[Episode]:
    """The shortest prefix of ``order`` with at least ``minutes`` of driving (all of it if less)."""
    out, total = [], 0.0
    for ep in order:
        if total >= minutes - 1e-6:
            break
        out.append(ep)
        total += episode_minutes(ep, dt)
    return out


def filter_episodes(episodes: list[Episode], mu_min: float | None = None,
                    maneuvers: list[str] | None = None) -> list[Episode]:
    """Episodes with campaign μ ≥ ``mu_min`` and maneuver in ``maneuvers`` (None: no condition)."""
    out = []
    for ep in episodes:
        mu = ep.meta.get("mu")
        if mu_min is not None and (mu is None or float(mu) < mu_min - 1e-9):
            continue
        if maneuvers is not None and ep.meta.get("maneuver") not in maneuvers:
            continue
        out.append(ep)
    return out


def speed_capped(episodes: list[Episode], v_max: float, min_s: float = 10.0, dt: float = 0.1) -> list[Episode]:
    """Each episode cut into its contiguous stretches with vx ≤ ``v_max`` of at least ``min_s`` seconds.

    Why: the campaign's random maneuver also reaches 40 km/h and slides, so dropping the high-speed
    and slide maneuvers alone would not hold the fast part of the state space out of training.  A
    stretch is named ``<episode>@<first row>`` (a stable key for the trained-model cache) and keeps
    the episode's meta; ground-truth channels are cut alike.
    """
    out = []
    n_min = max(2, int(round(min_s / dt)))
    for ep in episodes:
        ok = np.concatenate([[False], ep.state[:, 0] <= v_max + 1e-9, [False]])
        edges = np.flatnonzero(np.diff(ok.astype(np.int8)))
        for a, b in zip(edges[::2], edges[1::2]):
            if b - a >= n_min:
                out.append(Episode(f"{ep.name}@{a}", ep.t_ns[a:b], ep.state[a:b], ep.action[a:b],
                                   {k: v[a:b] for k, v in ep.truth.items()}, {**ep.meta, "v_cap": float(v_max)}))
    return out


def mu_label(episodes: list[Episode]) -> str:
    mus = sorted({float(e.meta["mu"]) for e in episodes if e.meta.get("mu") is not None})
    return f"{mus[0]:g}-{mus[-1]:g}" if mus else "n/a"


# ---------------------------------------------------------------- training runs (cached in the work folder)
@dataclass(frozen=True)
class TrainSpec:
    """What one model is trained on: a named condition, its episodes and the model/seed."""

    condition: str          # e.g. "all_5min", "mu>=0.7", "no_high_speed_slide"
    kind: str
    seed: int
    episodes: tuple[str, ...]
    data_minutes: float
    train_mu: str

    @property
    def key(self) -> str:
        safe = self.condition.replace(">=", "ge").replace("<=", "le").replace("/", "_").replace(" ", "")
        return f"{safe}_{self.kind}_seed{self.seed}"


@dataclass
class TrainedModel:
    spec: TrainSpec
    path: Path
    model: object
    meta: dict
    episodes: list[Episode] = field(default_factory=list, repr=False)


def train_or_load(spec: TrainSpec, episodes: list[Episode], cfg, vehicle, work: Path, provenance: dict,
                  resume: bool = True, threads: int = 1) -> TrainedModel:
    """Train ``spec`` on ``episodes`` (in that order, so nested subsets split alike) or load the finished run.

    A finished run is ``work/models/<key>.pt`` with its log whose ``episodes`` list matches; with
    ``resume`` it is loaded instead of trained again.
    """
    from dpm_ros.models.io import load_model
    from dpm_ros.models.train_run import run_training

    out = work / "models" / f"{spec.key}.pt"
    log = out.with_suffix(".json")
    if resume and out.is_file() and log.is_file():
        try:
            doc = json.loads(log.read_text())
        except (OSError, ValueError):
            doc = {}
        if doc.get("episodes") == list(spec.episodes) and doc.get("train") and \
                doc["train"].get("epochs") == cfg.train.epochs:
            model, meta = load_model(out)
            return TrainedModel(spec, out, model, meta, episodes)
    out.parent.mkdir(parents=True, exist_ok=True)
    data = build_dataset(episodes, cfg.dataset, cache_dir=work / "cache")
    prov = {**provenance, "label": spec.kind, "condition": spec.condition, "episodes": list(spec.episodes),
            "data_minutes": spec.data_minutes, "train_mu": spec.train_mu}
    run_training(spec.kind, spec.seed, data, cfg, vehicle, out, prov, progress=False, threads=threads)
    doc = json.loads(log.read_text())
    doc["episodes"] = list(spec.episodes)
    log.write_text(json.dumps(doc, indent=1))
    model, meta = load_model(out)
    return TrainedModel(spec, out, model, meta, episodes)


def specs_for(condition: str, episodes: list[Episode], seed: int, kinds=KINDS, dt: float = 0.1) -> list[TrainSpec]:
    """One spec per model kind on the same episodes (the fairness rule: identical data for both)."""
    names = tuple(e.name for e in episodes)
    minutes = round(sum(episode_minutes(e, dt) for e in episodes), 2)
    return [TrainSpec(condition, k, seed, names, minutes, mu_label(episodes)) for k in kinds]


# ---------------------------------------------------------------- result rows
def row(experiment: str, tm: TrainedModel | None, model: str, eval_name: str, metric: str, value: float,
        **extra) -> dict:
    spec = tm.spec if tm is not None else None
    r = {"experiment": experiment, "model": model, "seed": spec.seed if spec else extra.pop("seed", None),
         "data_minutes": spec.data_minutes if spec else extra.pop("data_minutes", None),
         "train_mu": spec.train_mu if spec else extra.pop("train_mu", None), "eval": eval_name, "metric": metric,
         "value": float(value) if value is not None and math.isfinite(float(value)) else None}
    if spec is not None:
        r["condition"] = spec.condition
    r.update(extra)
    return r


@dataclass
class EvalSet:
    """A named set of windows to score on: a drive, or the part of it under ``mask`` (e.g. its low-μ corners).

    One-step errors are taken over the masked windows; open-loop errors over the rollouts that start
    on a masked window and run on through the whole drive (the car leaves a corner as it drives).
    """

    name: str
    windows: SplitArrays
    mask: np.ndarray | None = None
    open_loop: bool = True

    def selected(self) -> SplitArrays:
        return self.windows if self.mask is None else mask_windows(self.windows, self.mask)


def mask_windows(w: SplitArrays, mask: np.ndarray) -> SplitArrays:
    return SplitArrays(w.history[mask], w.target[mask], {k: v[mask] for k, v in w.truth.items()},
                       w.episode[mask], w.row[mask])


def open_loop_masked(model, w: SplitArrays, mask: np.ndarray, steps: int = 30, stride: int = 10) -> np.ndarray | None:
    """Open-loop RMSE (steps, 3) over the rollouts that *start* on a masked window (None if none)."""
    import torch

    from dpm_ros.evaluation.rollout import rollout_starts
    from dpm_ros.mppi.rollout import stepper

    starts = rollout_starts(w, steps, stride)
    starts = starts[mask[starts]] if starts.size else starts
    if starts.size == 0:
        return None
    with torch.no_grad():
        hist = torch.as_tensor(w.history[starts], dtype=torch.float32).clone()
        sq = np.zeros((steps, 3))
        step, carry = stepper(model), None
        for j in range(1, steps + 1):
            res, carry = step(hist, carry)
            x_next = hist[:, 0, :3] + res
            rec = torch.as_tensor(w.history[starts + j], dtype=torch.float32)
            sq[j - 1] = ((x_next - rec[:, 0, :3]) ** 2).mean(dim=0).double().numpy()
            hist = torch.cat([torch.cat([x_next, rec[:, 0, 3:]], dim=1)[:, None], hist[:, :-1]], dim=1)
    return np.sqrt(sq)


def evaluate_rows(experiment: str, tm: TrainedModel, sets: list[EvalSet]) -> list[dict]:
    """One-step RMSE (vx, vy, r), open-loop 1/2/3 s errors and, for the DPM, latent-force nRMSE per set."""
    from dpm_ros.evaluation.estimation import latent, predict
    from dpm_ros.evaluation.metrics import STATES, nrmse_r2, rmse_emax

    kind = tm.spec.kind
    rows = []
    for s in sets:
        w = s.selected()
        if len(w) == 0:
            continue
        one = rmse_emax(predict(tm.model, w), w.target)
        rows += [row(experiment, tm, kind, s.name, f"rmse_{st}", one[st]["rmse"], samples=len(w)) for st in STATES]
        if s.open_loop:
            mask = np.ones(len(s.windows), bool) if s.mask is None else s.mask
            ol = open_loop_masked(tm.model, s.windows, mask)
            if ol is not None:
                for h in (1, 2, 3):
                    rows += [row(experiment, tm, kind, s.name, f"open_loop_{h}s_{st}", ol[h * 10 - 1, i])
                             for i, st in enumerate(STATES)]
        if kind == "dpm" and all(k in w.truth for k in ("fy_front", "fy_rear")) and len(w) > 2:
            lat = latent(tm.model, w)
            for axle in ("front", "rear"):
                m = nrmse_r2(lat[f"fy_{axle}"], w.truth[f"fy_{axle}"])
                rows.append(row(experiment, tm, kind, s.name, f"latent_fy_{axle}_nrmse", m["nrmse"]))
    return rows


def friction_sets(prefix: str, w: SplitArrays, edges: list[tuple[str, float, float]],
                  open_loop: bool = True) -> list[EvalSet]:
    """``w`` binned by the true μ under the car (``mu_min``): one set per bin [lo, hi) with samples."""
    mu = w.truth.get("mu_min")
    if mu is None:
        return []
    out = []
    for name, lo, hi in edges:
        mask = (mu >= lo - 1e-9) & (mu < hi - 1e-9)
        if mask.any():
            out.append(EvalSet(f"{prefix}_{name}", w, mask, open_loop=open_loop))
    return out


def in_process_drive(mu_levels: list[float], minutes: float, seed: int, maneuvers=None, v_max: float | None = None,
                     dt: float = 0.1) -> list[Episode]:
    """A held-out evaluation drive in-process (the lockstep graph gives the same floats), as episodes."""
    from dpm_ros.data.episodes import episode_from_drive_log
    from dpm_ros.driving.campaign import training_campaign
    from dpm_ros.experiments.maneuver_drive import run_episode

    kw = {"maneuvers": maneuvers} if maneuvers else {}
    if v_max:
        kw["v_max"] = v_max
    plan = training_campaign(minutes=minutes, seed=seed, mu_levels=mu_levels, **kw)
    return [episode_from_drive_log(run_episode(ep), name=f"eval/{ep.name}",
                                   meta={"maneuver": ep.maneuver, "mu": ep.mu, "track": ep.track}) for ep in plan]


def windows_of(episodes: list[Episode], settings: DatasetSettings) -> SplitArrays:
    return all_windows(episodes, settings)


def with_epochs(cfg, epochs: int | None):
    """``cfg`` with another epoch budget (the same for both models), or unchanged."""
    return cfg if not epochs else replace(cfg, train=replace(cfg.train, epochs=int(epochs)))
