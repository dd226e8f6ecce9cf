"""Issue [I]'s four studies, each a list of result rows; every finished piece is kept in the work folder.

* ``data-efficiency``: nested episode subsets (5 ⊂ 10 ⊂ 20 ⊂ 35 ⊂ 70 min by default), both models,
  every seed; validation one-step RMSE, open-loop 1–3 s errors, latent-force nRMSE.
* ``friction``: trained on μ ≥ 0.7 only (and, as the reference, on all of it); scored on the
  validation drive by corner μ and on a held-out drive at μ 0.4–0.6; circle in closed loop.
* ``speed``: trained without the high-speed and slide maneuvers and at vx ≤ 30 km/h; scored on those
  maneuvers' campaign episodes and above 30 km/h; circle in closed loop on dry road (40 km/h) and at μ 0.5.
* ``closed-loop-quality``: every model the other studies trained, on the action sequences SMPPI
  samples along a replayed circle run, against the true simulator from the same states.

Resume: the work folder holds each trained model (``models/``) and each finished evaluation or
drive (``rows/<study>/<key>.json``); with ``resume`` they are read back instead of redone.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dpm_ros.experiments import generalization as g

STUDIES = ("data-efficiency", "friction", "speed", "closed-loop-quality")
#: the validation drive's corners (μ 0.45 … 0.95) and dry road, by the true μ under the car
VAL_BINS = [("mu<0.7", 0.0, 0.7), ("mu0.7-0.99", 0.7, g.DRY_MU), ("dry", g.DRY_MU, 9.0)]


@dataclass
class StudyContext:
    train_episodes: list            # the campaign (bags/train), every episode with meta maneuver, mu
    validation_episodes: list
    cfg: object                     # TrainingConfig (epochs possibly overridden, equal for both models)
    vehicle: object
    work: Path
    seeds: list[int]
    provenance: dict
    resume: bool = True
    minutes: list[float] = field(default_factory=lambda: [5.0, 10.0, 20.0, 35.0, 70.0])
    circle_mu: list[float] = field(default_factory=lambda: [0.6, 0.5, 0.45])
    laps: int = 3
    controller_overrides: dict = field(default_factory=lambda: {"compile": False})
    progress: bool = True
    closed_loop_seeds: list[int] | None = None    # seeds that drive the circle (None: every seed)

    def drives(self, seed: int) -> bool:
        return self.closed_loop_seeds is None or seed in self.closed_loop_seeds

    def rows_path(self, study: str, key: str) -> Path:
        return self.work / "rows" / study / f"{key}.json"

    def cached_rows(self, study: str, key: str) -> list[dict] | None:
        p = self.rows_path(study, key)
        if self.resume and p.is_file():
            try:
                return json.loads(p.read_text())
            except ValueError:
                return None
        return None

    def save_rows(self, study: str, key: str, rows: list[dict]) -> list[dict]:
        p = self.rows_path(study, key)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(rows, indent=0))
        return rows


def _bar(items, desc: str, on: bool):
    if not on:
        return items
    from tqdm import tqdm

    return tqdm(items, desc=desc, unit="run")


def validation_sets(ctx: StudyContext) -> list[g.EvalSet]:
    w = g.windows_of(ctx.validation_episodes, ctx.cfg.dataset)
    return [g.EvalSet("validation", w)] + g.friction_sets("validation", w, VAL_BINS)


def _train_and_eval(ctx: StudyContext, study: str, condition: str, episodes: list, seed: int,
                    sets: list[g.EvalSet]) -> tuple[list[dict], dict]:
    """Both models on ``episodes`` (one seed), each scored on ``sets``; rows and the trained models."""
    rows, trained = [], {}
    for spec in g.specs_for(condition, episodes, seed):
        tm = g.train_or_load(spec, episodes, ctx.cfg, ctx.vehicle, ctx.work, ctx.provenance, resume=ctx.resume)
        trained[spec.kind] = tm
        key = f"eval_{spec.key}"
        cached = ctx.cached_rows(study, key)
        if cached is None:
            meta = tm.meta
            extra = [g.row(study, tm, spec.kind, "training", "best_epoch", meta.get("best_epoch", float("nan"))),
                     g.row(study, tm, spec.kind, "training", "train_seconds", meta.get("seconds", float("nan")))]
            cached = ctx.save_rows(study, key, extra + g.evaluate_rows(study, tm, sets))
        rows += cached
    return rows, trained


# ---------------------------------------------------------------- 1. data efficiency
def data_efficiency(ctx: StudyContext) -> list[dict]:
    sets = validation_sets(ctx)
    rows = []
    jobs = [(s, m) for s in ctx.seeds for m in ctx.minutes]
    for seed, minutes in _bar(jobs, "data-efficiency", ctx.progress):
        order = g.nested_order(ctx.train_episodes, seed)
        eps = g.prefix_minutes(order, minutes, ctx.cfg.dataset.dt)
        r, _ = _train_and_eval(ctx, "data-efficiency", f"all_{minutes:g}min_order{seed}", eps, seed, sets)
        rows += r
    return rows


# ---------------------------------------------------------------- closed loop on the circle
def _closed_loop_rows(ctx: StudyContext, study: str, trained: dict, seed: int, mus: list[float]) -> list[dict]:
    from dpm_ros.experiments.generalization_loop import circle_summary, dpmr_threshold, drive_circle

    rows = []
    dpm = trained["dpm"]
    threshold = None
    for ctrl in ("ffnn", "dpm", "dpmr"):
        tm = trained["ffnn" if ctrl == "ffnn" else "dpm"]
        for mu in mus:
            key = f"circle_{tm.spec.key}_{ctrl}_mu{mu:g}_laps{ctx.laps}"
            cached = ctx.cached_rows(study, key)
            if cached is None:
                if ctrl == "dpmr" and threshold is None:
                    dry = [e for e in dpm.episodes if float(e.meta.get("mu", 0)) >= g.DRY_MU]
                    threshold = dpmr_threshold(dpm.model, g.windows_of(dry, ctx.cfg.dataset).history) if dry else None
                    if threshold is None:
                        threshold = float(dpm.model.config.c_alpha_threshold)   # reported fallback below
                res = drive_circle(tm.model, ctrl, mu, ctx.laps, ctx.controller_overrides,
                                   threshold if ctrl == "dpmr" else None)
                summ = circle_summary(res, mu, ctx.laps)
                ev = f"circle_mu{mu:g}"
                cached = [g.row(study, tm, ctrl, ev, k, float(v)) for k, v in summ.items()]
                if ctrl == "dpmr":
                    cached.append(g.row(study, tm, ctrl, ev, "c_alpha_threshold", threshold))
                ctx.save_rows(study, key, cached)
            rows += cached
    return rows


# ---------------------------------------------------------------- 2. friction extrapolation
def friction(ctx: StudyContext, low_mu_drive: list | None = None) -> list[dict]:
    sets = validation_sets(ctx)
    low = low_mu_drive if low_mu_drive is not None else _low_mu_drive(ctx)
    wl = g.windows_of(low, ctx.cfg.dataset)
    sets += [g.EvalSet("drive_mu0.4-0.6", wl)] + g.friction_sets(
        "drive", wl, [("mu0.4", 0.35, 0.45), ("mu0.5", 0.45, 0.55), ("mu0.6", 0.55, 0.65)], open_loop=True)
    high = g.filter_episodes(ctx.train_episodes, mu_min=0.7)
    rows, restricted = [], {}
    for seed in _bar(list(ctx.seeds), "friction", ctx.progress):
        order = g.nested_order(high, seed)
        r, restricted[seed] = _train_and_eval(ctx, "friction", "mu>=0.7", order, seed, sets)
        rows += r
        full = g.nested_order(ctx.train_episodes, seed)
        r, _ = _train_and_eval(ctx, "friction", f"all_{_total(full, ctx):g}min_order{seed}", full, seed, sets)
        rows += r
    return rows + _circles(ctx, "friction", restricted, ctx.circle_mu)


def _circles(ctx: StudyContext, study: str, trained: dict, mus: list[float]) -> list[dict]:
    """Closed loop after every seed's training and open-loop rows (those are kept if the drives run out of time)."""
    rows = []
    for seed in _bar([s for s in ctx.seeds if ctx.drives(s)], f"{study} circle", ctx.progress):
        rows += _closed_loop_rows(ctx, study, trained[seed], seed, mus)
    return rows


def _total(eps, ctx) -> float:
    """The data-efficiency study's name for the whole campaign (its largest subset, when that holds every
    episode), so its models are reused; else the minutes of ``eps``."""
    total = sum(g.episode_minutes(e, ctx.cfg.dataset.dt) for e in eps)
    if ctx.minutes and total >= max(ctx.minutes) - 1e-6 and \
            len(g.prefix_minutes(eps, max(ctx.minutes), ctx.cfg.dataset.dt)) == len(eps):
        return max(ctx.minutes)
    return round(total, 1)


def _low_mu_drive(ctx: StudyContext) -> list:
    cache = ctx.work / "drives" / "low_mu_0.4-0.6.npz"
    return _cached_drive(cache, lambda: g.in_process_drive([0.4, 0.5, 0.6], minutes=6.0, seed=101))


def _cached_drive(path: Path, make) -> list:
    """A held-out in-process drive, kept in the work folder (deterministic; cached for speed only)."""
    from dpm_ros.data.episodes import Episode

    if path.is_file():
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            return [Episode(m["name"], z[f"{i}/t_ns"], z[f"{i}/state"], z[f"{i}/action"],
                            {k: z[f"{i}/truth/{k}"] for k in m["truth"]}, m["meta"]) for i, m in enumerate(meta)]
    eps = make()
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays, meta = {}, []
    for i, e in enumerate(eps):
        arrays.update({f"{i}/t_ns": e.t_ns, f"{i}/state": e.state, f"{i}/action": e.action})
        arrays.update({f"{i}/truth/{k}": v for k, v in e.truth.items()})
        meta.append({"name": e.name, "truth": sorted(e.truth), "meta": e.meta})
    np.savez(path, meta=np.array(json.dumps(meta)), **arrays)
    return eps


# ---------------------------------------------------------------- 3. speed / excitation extrapolation
SPEED_HELD_OUT = ("high_speed", "slide")
SPEED_KEPT = ("zigzag", "random")
SPEED_CAP = 30.0 / 3.6            # m/s: training keeps vx ≤ 30 km/h; 40 km/h is the campaign's top speed
SPEED_CONDITION = "v<=30kmh_no_high_speed_slide"


def speed_sets(ctx: StudyContext) -> list[g.EvalSet]:
    """Where the speed-restricted models are scored: the held-out maneuvers and everything above 30 km/h."""
    sets = validation_sets(ctx)
    w = g.windows_of(ctx.validation_episodes, ctx.cfg.dataset)
    fast = w.history[:, 0, 0] > SPEED_CAP
    if fast.any():
        sets.append(g.EvalSet("validation_v>30kmh", w, fast))
    for man in SPEED_HELD_OUT:
        held = [e for e in ctx.train_episodes if e.meta.get("maneuver") == man]
        if held:
            wh = g.windows_of(held, ctx.cfg.dataset)
            sets.append(g.EvalSet(f"campaign_{man}", wh))
            if man == "high_speed" and (wh.history[:, 0, 0] > SPEED_CAP).any():
                sets.append(g.EvalSet("campaign_high_speed_v>30kmh", wh, wh.history[:, 0, 0] > SPEED_CAP))
    return sets


def speed(ctx: StudyContext) -> list[dict]:
    """Trained on zig-zag and random episodes cut to vx ≤ 30 km/h (the random maneuver reaches 40 km/h
    and slides too, so dropping maneuvers alone would not hold the fast states out); scored at
    > 30 km/h and on the held-out maneuvers; circle at μ 1 (v_ref 40 km/h) and μ 0.5."""
    sets = speed_sets(ctx)
    low = g.speed_capped(g.filter_episodes(ctx.train_episodes, maneuvers=list(SPEED_KEPT)), SPEED_CAP,
                         dt=ctx.cfg.dataset.dt)
    rows, restricted = [], {}
    for seed in _bar(list(ctx.seeds), "speed", ctx.progress):
        r, restricted[seed] = _train_and_eval(ctx, "speed", SPEED_CONDITION, g.nested_order(low, seed), seed, sets)
        rows += r
        full = g.nested_order(ctx.train_episodes, seed)
        r, _ = _train_and_eval(ctx, "speed", f"all_{_total(full, ctx):g}min_order{seed}", full, seed, sets)
        rows += r
    return rows + _circles(ctx, "speed", restricted, [1.0, 0.5])


# ---------------------------------------------------------------- 4. closed-loop model quality
def closed_loop_quality(ctx: StudyContext, mus: list[float] | None = None, steps: int = 300,
                        samples_per_state: int = 16) -> list[dict]:
    """Every trained model in the work folder on SMPPI's sampled sequences along a replayed circle run."""
    from dpm_ros.experiments.generalization_loop import rollout_error_summary, sampled_rollout_errors
    from dpm_ros.models.defaults import load_default_model
    from dpm_ros.models.io import load_model

    files = sorted((ctx.work / "models").glob("*.pt"))
    if not files:
        raise ValueError(f"{ctx.work / 'models'}: no trained models yet (run another study first)")
    models, metas = {}, {}
    for f in files:
        m, meta = load_model(f)
        models[f.stem], metas[f.stem] = m, meta
    replay = load_default_model("dpm")[0]
    rows = []
    for mu in (mus or [0.5]):
        key = f"replay_mu{mu:g}_steps{steps}_s{samples_per_state}_n{len(files)}"
        cached = ctx.cached_rows("closed-loop-quality", key)
        if cached is None:
            errs = sampled_rollout_errors(models, mu, replay, "dpm", steps=steps, samples_per_state=samples_per_state,
                                          overrides=ctx.controller_overrides, progress=ctx.progress)
            cached = []
            for name, e in errs.items():
                meta = metas[name]
                for metric, value in rollout_error_summary(e).items():
                    cached.append({"experiment": "closed-loop-quality", "model": meta.get("kind"),
                                   "seed": meta.get("seed"), "data_minutes": meta.get("data_minutes"),
                                   "train_mu": meta.get("train_mu"), "eval": f"smppi_samples_circle_mu{mu:g}",
                                   "metric": f"sampled_{metric}", "value": value, "condition": meta.get("condition"),
                                   "rollouts": int(e.shape[0])})
            ctx.save_rows("closed-loop-quality", key, cached)
        rows += cached
    return rows


def run_study(name: str, ctx: StudyContext) -> list[dict]:
    if name not in STUDIES:
        raise ValueError(f"--study is one of {', '.join(STUDIES)}, got {name!r}")
    return {"data-efficiency": data_efficiency, "friction": friction, "speed": speed,
            "closed-loop-quality": closed_loop_quality}[name](ctx)
