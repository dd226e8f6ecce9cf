"""``dpm-ros experiment sensing``: the DPM estimator and DPM-R under realistic odometry (issue [L]).

Two parts, both in-process and deterministic (seeded sensing, 1 torch thread):

* **Estimation, open loop.**  The same two drives for every preset — the ``high_speed`` maneuver on
  ``six_corner`` on dry road (μ 1.0) and at μ 0.4, driven on the exact state — and the DPM
  estimator fed each preset's odometry of them (white noise and bias; latency and drops change
  only *when* an estimate is made, not what it is, and are left to the closed loop).  Per preset:
  latent Fy nRMSE/R² against the simulator's axle forces, and how well ΔCα separates the two roads
  (paper Fig. 8) on cornering samples (|α_r| ≥ 0.01 rad true): medians, dry false-alarm rate,
  AUC = P(ΔCα at μ 0.4 > ΔCα on dry road), and the v_ref the risk law gives.
* **Closed loop.**  DPM-R (Table I) on the circle at each μ and on the race track, per preset, with
  and without the remedy: a low-pass on the estimator's Cα,r (``stiffness_filter_tau`` of
  dpm_estimator) and/or a noise floor in the risk law (``risk_floor`` of smppi_controller: ΔCα
  below it counts as no risk).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dpm_ros.experiments.sensing_names import remedy_name, run_label

PRESETS = ("ideal", "rtk_ins", "consumer_ins", "wheel_imu_ekf")
MU_CIRCLE = (0.55, 0.5, 0.45, 0.4)
DRY_MU, LOW_MU = 1.0, 0.4
ALPHA_MIN = 0.01                  # [rad] true |α_r| of a "cornering" sample
FALSE_ALARM = 5000.0              # [N/rad] ΔCα above this on dry road is a false alarm (v_ref −1.8 m/s)


@dataclass(frozen=True)
class EstimationDrive:
    maneuver: str = "high_speed"
    track: str = "six_corner"
    duration: float = 90.0
    seed: int = 3


def drive_episodes(cfg: EstimationDrive = EstimationDrive()) -> dict[float, object]:
    """The dry and μ 0.4 drives (exact state), as :class:`~dpm_ros.data.episodes.Episode` per μ."""
    from dpm_ros.data.episodes import episode_from_drive_log
    from dpm_ros.experiments.maneuver_drive import ManeuverDriveConfig, run_maneuver_drive
    from dpm_ros.track import load_track

    out = {}
    for mu in (DRY_MU, LOW_MU):
        log = run_maneuver_drive(ManeuverDriveConfig(track=load_track(cfg.track, mu=mu), maneuver=cfg.maneuver,
                                                     duration=cfg.duration, seed=cfg.seed))
        out[mu] = episode_from_drive_log(log, f"{cfg.maneuver}_mu{mu}", {"mu": mu})
    return out


def sensed_episode(ep, preset: str, seed: int):
    """``ep`` with the odometry channels vx, vy, r as the preset measures them (every message kept)."""
    from dataclasses import replace as dc_replace

    from dpm_ros.vehicle.sensing import SensingModel, load_sensing

    cfg = load_sensing(preset)
    cfg = dc_replace(cfg, latency=0.0, jitter=0.0, drop_rate=0.0)
    model = SensingModel(cfg, seed=seed)
    state = ep.state.copy()
    for k in range(len(ep)):
        vx, vy, r = ep.state[k]
        model.measure(int(ep.t_ns[k]), 0.0, 0.0, 0.0, vx, vy, r)
        m = model.release()
        state[k] = (m.vx, m.vy, m.r)
    return dc_replace(ep, state=state)


def low_pass(values: np.ndarray, tau: float, dt: float = 0.1) -> np.ndarray:
    """The estimator's Cα,r filter (:class:`~dpm_ros.models.latent_estimator.StiffnessFilter`) over a series."""
    from dpm_ros.models.latent_estimator import StiffnessFilter

    f = StiffnessFilter(tau)
    return np.array([f(int(round(i * dt * 1e9)), float(v)) for i, v in enumerate(values)])


def floored(values: np.ndarray, floor: float) -> np.ndarray:
    """ΔCα as the risk law with a noise floor reads it (:class:`~dpm_ros.mppi.risk.RiskSpeedLaw`):
    below ``floor`` counts as 0."""
    values = np.asarray(values, dtype=float)
    return np.where(values < floor, 0.0, np.maximum(values, 0.0))


def v_ref_series(values: np.ndarray, law, rise: float = 0.2, dt: float = 0.1) -> np.ndarray:
    """The controller's v_ref over a ΔCα series: the risk law, falling at once and climbing at most
    ``rise`` [m/s²] (:meth:`~dpm_ros.mppi.controller.DrivingController.v_ref`, risk_v_ref_rise)."""
    out, prev = np.empty(len(values)), None
    for i, d in enumerate(values):
        v = law(float(d))
        if prev is not None:
            v = min(v, prev + rise * dt)
        out[i] = prev = v
    return out


def floor_trade_off(dry: np.ndarray, low: np.ndarray, dry_corner: np.ndarray, low_corner: np.ndarray,
                    floor: float, law) -> dict:
    """What a noise floor buys and costs on one preset's two drives: dry cornering samples still read
    as a risk (false alarms), μ 0.4 cornering samples read as none (missed risk), and the mean v_ref
    the controller would ask for on each road."""
    from dataclasses import replace as dc_replace

    law = dc_replace(law, floor=float(floor))
    fd, fl = floored(dry, floor), floored(low, floor)
    return {"floor": float(floor),
            "dry_alarm": float(np.mean(fd[dry_corner] > 0)) if dry_corner.any() else None,
            "low_missed": float(np.mean(fl[low_corner] == 0)) if low_corner.any() else None,
            "mean_v_ref_dry": float(np.mean(v_ref_series(dry, law))),
            "mean_v_ref_low": float(np.mean(v_ref_series(low, law)))}


def auc(low: np.ndarray, dry: np.ndarray) -> float:
    """P(a low-μ sample's ΔCα > a dry one's), ties count half (Mann-Whitney)."""
    if len(low) == 0 or len(dry) == 0:
        return float("nan")
    allv = np.concatenate([low, dry])
    order = np.argsort(allv, kind="mergesort")
    ranks = np.empty(len(allv))
    sv = allv[order]
    i = 0
    while i < len(sv):                       # average ranks of ties
        j = i
        while j + 1 < len(sv) and sv[j + 1] == sv[i]:
            j += 1
        ranks[order[i:j + 1]] = 0.5 * (i + j) + 1
        i = j + 1
    r_low = ranks[:len(low)].sum()
    return float((r_low - len(low) * (len(low) + 1) / 2) / (len(low) * len(dry)))


def estimation_metrics(model, threshold: float, episodes: dict, preset: str, seed: int = 0,
                       taus: tuple[float, ...] = (0.0,), floors: tuple[float, ...] = (0.0,),
                       floor_taus: tuple[float, ...] = (0.0,)) -> dict:
    """Latent-force nRMSE/R² and ΔCα separation of one preset (see the module docstring)."""
    from dpm_ros.data.dataset import DatasetSettings, all_windows
    from dpm_ros.evaluation.estimation import latent
    from dpm_ros.evaluation.metrics import nrmse_r2
    from dpm_ros.mppi.risk import RiskSpeedLaw

    law = RiskSpeedLaw()
    settings = DatasetSettings(history=model.config.history)
    out: dict = {"preset": preset, "by_mu": {}, "filters": {}, "floors": {}}
    series: dict[float, dict] = {}
    fy_est, fy_true = {"front": [], "rear": []}, {"front": [], "rear": []}
    for i, (mu, ep) in enumerate(episodes.items()):
        sensed = sensed_episode(ep, preset, seed + i) if preset != "ideal" else ep
        w = all_windows([sensed], settings)
        lat = latent(model, w)
        d_ca = np.maximum(0.0, threshold - lat["c_alpha_rear"])
        alpha_true = w.truth["alpha_rear"]
        t = (ep.t_ns[w.row] - ep.t_ns[0]) * 1e-9
        series[mu] = {"t": t, "delta_c_alpha": d_ca, "corner": np.abs(alpha_true) >= ALPHA_MIN,
                      "c_alpha_rear": lat["c_alpha_rear"]}
        for axle in ("front", "rear"):
            fy_est[axle].append(lat[f"fy_{axle}"])
            fy_true[axle].append(w.truth[f"fy_{axle}"])
        out["by_mu"][str(mu)] = {"samples": int(len(w)), "cornering": int(series[mu]["corner"].sum())}
    out["latent_fy"] = {axle: nrmse_r2(np.concatenate(fy_est[axle]), np.concatenate(fy_true[axle]))
                        for axle in ("front", "rear")}
    for tau in taus:
        f = {}
        for mu, s in series.items():
            d = np.maximum(0.0, threshold - low_pass(s["c_alpha_rear"], tau)) if tau > 0 else s["delta_c_alpha"]
            s[f"filtered_{tau:g}"] = d
            c = d[s["corner"]]
            f[str(mu)] = {"median": float(np.median(c)) if c.size else None,
                          "p90": float(np.percentile(c, 90)) if c.size else None,
                          "alarm_rate": float(np.mean(c > FALSE_ALARM)) if c.size else None,
                          "mean_v_ref": float(np.mean([law(v) for v in d]))}
        dry_c = series[DRY_MU][f"filtered_{tau:g}"][series[DRY_MU]["corner"]]
        low_c = series[LOW_MU][f"filtered_{tau:g}"][series[LOW_MU]["corner"]]
        f["auc"] = auc(low_c, dry_c)
        f["dry_false_alarm"] = f[str(DRY_MU)]["alarm_rate"]
        f["low_detect"] = f[str(LOW_MU)]["alarm_rate"]
        out["filters"][f"{tau:g}"] = f
    for tau in floor_taus:                      # the noise floor, on the raw and on the low-passed ΔCα
        dry, low = series[DRY_MU], series[LOW_MU]
        key = f"filtered_{tau:g}" if f"filtered_{tau:g}" in dry else "delta_c_alpha"
        out["floors"][f"{tau:g}"] = {f"{fl:g}": floor_trade_off(dry[key], low[key], dry["corner"], low["corner"], fl, law)
                                     for fl in floors}
    out["_series"] = series
    return out


# ---- closed loop ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SensingRun:
    preset: str
    track: str               # circle | racetrack_790
    mu: float | None
    laps: int
    filter_tau: float        # [s] the remedy: dpm_estimator's stiffness_filter_tau (0 = off)
    seed: int = 0
    risk_floor: float = 0.0  # [N/rad] the second remedy: smppi_controller's risk_floor (0 = off)
    model: str = "dpm"       # the DPM of controller and estimator: 'dpm' (shipped) or a model file

    @property
    def label(self) -> str:
        lab = run_label(self.preset, self.track, self.mu, self.filter_tau, self.risk_floor)
        return lab if self.model == "dpm" else f"{Path(self.model).stem}_{lab}"


def drive_dpmr(run: SensingRun, progress: bool = False):
    """One DPM-R run in-process with the preset's odometry (the lockstep graph's floats, see
    ``run_closed_loop``) -> :class:`~dpm_ros.experiments.closed_loop.ClosedLoopResult`."""
    import torch

    from dpm_ros.experiments.closed_loop import run_closed_loop
    from dpm_ros.experiments.control_experiments import controller_params, lap_time_budget
    from dpm_ros.models.defaults import resolve_model
    from dpm_ros.models.latent_estimator import LatentEstimator, configured_threshold
    from dpm_ros.mppi.settings import build_controller, load_controller_settings
    from dpm_ros.track import load_track
    from dpm_ros.vehicle.sensing import SensingModel, load_sensing

    torch.set_num_threads(1)
    track = load_track(run.track, mu=run.mu)
    v = load_controller_settings(overrides={**controller_params("dpmr"), "track": run.track,
                                            "risk_floor": run.risk_floor, "model": run.model})
    dpm = resolve_model(str(v["model"]))[0]
    est = LatentEstimator(dpm, configured_threshold(str(v["model"]), dpm), stiffness_filter_tau=run.filter_tau)
    sensing = SensingModel(load_sensing(run.preset), seed=run.seed, dt=0.1)
    res = run_closed_loop(track, build_controller(v, track), est, laps=run.laps,
                          max_time=run.laps * lap_time_budget(track), progress=progress, sensing=sensing)
    res.extra["sensing_counts"] = sensing.counts()
    return res


def run_row(run: SensingRun, res) -> dict:
    from dpm_ros.experiments.control_experiments import Run, summary_row
    from dpm_ros.track import load_track

    row = summary_row(Run("dpmr", run.track, run.mu, run.laps), res, load_track(run.track, mu=run.mu))
    row.update(preset=run.preset, filter_tau=run.filter_tau, risk_floor=run.risk_floor, seed=run.seed, model=run.model,
               sensing=res.extra.get("sensing_counts"))
    return row


def _job(run: SensingRun, out_dir: str) -> dict:
    """One closed-loop run in a worker: drive, save its log and its row (runs/<label>.json, what
    ``resume`` reuses), return the row."""
    from dpm_ros.experiments.control_experiments import save_log

    res = drive_dpmr(run)
    save_log(Path(out_dir) / "runs" / f"{run.label}.csv", res)
    row = run_row(run, res)
    (Path(out_dir) / "runs" / f"{run.label}.json").write_text(json.dumps(row, indent=1))
    return row


def reusable_row(run: SensingRun, out_dir: Path) -> dict | None:
    """The row of ``run`` an earlier invocation drove into ``out_dir`` (same laps and seed), else None.
    In-process runs are deterministic, so a row of the same code is the row this run would give."""
    f = Path(out_dir) / "runs" / f"{run.label}.json"
    if not f.is_file():
        return None
    try:
        row = json.loads(f.read_text())
    except ValueError:
        return None
    same = row.get("laps_total") == run.laps and row.get("seed") == run.seed
    return row if same and (Path(out_dir) / "runs" / f"{run.label}.csv").is_file() else None


def plan(presets, mus, circle_laps: int, race_laps: int, remedy_tau: float, seed: int = 0,
         remedy_presets=None, remedy_floor: float = 0.0) -> list[SensingRun]:
    """Every closed-loop run, μ by μ (the lowest first), then the race track: per preset without the
    remedy, and with it — the Cα,r low-pass ``remedy_tau`` and the risk law's noise floor
    ``remedy_floor`` together (either may be 0) — for ``remedy_presets`` (default: every preset but
    ``ideal``, whose odometry is exact)."""
    remedy = [p for p in presets if p != "ideal"] if remedy_presets is None else list(remedy_presets)
    fix = (float(remedy_tau), float(remedy_floor))
    if fix == (0.0, 0.0):
        remedy = []
    variants = {p: ((0.0, 0.0), fix) if p in remedy else ((0.0, 0.0),) for p in presets}
    runs = [SensingRun(p, "circle", float(mu), circle_laps, tau, seed, floor)
            for mu in sorted(mus) for p in presets for tau, floor in variants[p]]
    if race_laps > 0:
        runs += [SensingRun(p, "racetrack_790", None, race_laps, tau, seed, floor)
                 for p in presets for tau, floor in variants[p]]
    return runs


# ---- the whole experiment ---------------------------------------------------------------------------
FILTER_TAUS = (0.0, 0.3, 1.0, 2.0)     # open-loop trade-off: the Cα,r filter's time constant [s]
FLOORS = (0.0, 2000.0, 5000.0, 10000.0, 15000.0, 20000.0)   # open-loop trade-off: the risk law's noise floor [N/rad]


def run_experiment(out_dir: Path, presets=PRESETS, mus=MU_CIRCLE, circle_laps: int = 10, race_laps: int = 1,
                   race_presets=None, remedy_tau: float = 1.0, jobs: int = 1, seed: int = 0,
                   provenance: dict | None = None, remedy_presets=None, remedy_floor: float = 0.0,
                   resume: bool = False) -> dict:
    """Both parts -> ``out_dir/results.json``, plots and ``README.md``; returns the results.
    ``resume``: a closed-loop run an earlier invocation already drove into ``out_dir`` (its
    runs/<label>.json with the same laps and seed) is reused, not driven again."""
    import torch
    from tqdm import tqdm

    from dpm_ros.models.defaults import resolve_model
    from dpm_ros.models.latent_estimator import configured_threshold
    from dpm_ros.vehicle.sensing import load_sensing

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    configs = {p: load_sensing(p) for p in presets}          # a bad name fails before any driving
    torch.set_num_threads(1)
    dpm = resolve_model("dpm")[0]
    th = configured_threshold("dpm", dpm)
    episodes = drive_episodes()
    est, series = {}, {}
    for p in tqdm(presets, desc="estimation", unit="preset"):
        r = estimation_metrics(dpm, th, episodes, p, seed=seed, taus=tuple(sorted({*FILTER_TAUS, remedy_tau})),
                               floors=tuple(sorted({*FLOORS, remedy_floor})),
                               floor_taus=tuple(sorted({0.0, remedy_tau or 1.0})))
        series[p] = r.pop("_series")
        est[p] = r
    runs = plan(presets, mus, circle_laps, 0, remedy_tau, seed, remedy_presets, remedy_floor)
    race = [p for p in (race_presets if race_presets is not None else presets) if p in presets]
    if race_laps > 0:
        runs += [r for r in plan(race, (), 0, race_laps, remedy_tau, seed, remedy_presets, remedy_floor)
                 if r.track != "circle"]
    results = {"presets": {p: {"latency": c.latency, "jitter": c.jitter, "drop_rate": c.drop_rate,
                               "noise": {ch: vars(n) for ch, n in c.noise.items()}, "description": c.description}
                           for p, c in configs.items()},
               "threshold": th, "remedy_tau": remedy_tau, "remedy_floor": remedy_floor, "estimation": est,
               "closed_loop": [],
               "settings": {"circle_laps": circle_laps, "race_laps": race_laps, "mu": list(mus),
                            "race_presets": race, "seed": seed, "estimation_drive": vars(EstimationDrive()),
                            "planned_runs": [r.label for r in runs]},
               **(provenance or {})}
    from dpm_ros.experiments import sensing_report

    sensing_report.plot_estimation(series, est, th, out_dir / "estimation_delta_c_alpha.png")
    sensing_report.plot_trade_off(est, out_dir / "filter_trade_off.png")
    sensing_report.plot_floor_trade_off(est, out_dir / "floor_trade_off.png")
    order = {r.label: i for i, r in enumerate(runs)}

    def save(rows: list[dict]) -> None:
        """results.json and README after every run: an interrupted experiment keeps what it drove."""
        rows.sort(key=lambda row: order[run_label(row["preset"], row["track"], row["mu"], row["filter_tau"],
                                                  row.get("risk_floor", 0.0))])
        results["closed_loop"] = rows
        (out_dir / "results.json").write_text(json.dumps(results, indent=1))
        if rows:
            sensing_report.plot_closed_loop(out_dir, rows, out_dir / "closed_loop_lap.png")
        sensing_report.write_readme(results, out_dir)

    save([])
    rows = []
    if resume:
        rows = [row for row in (reusable_row(r, out_dir) for r in runs) if row is not None]
        done = {run_label(row["preset"], row["track"], row["mu"], row["filter_tau"], row.get("risk_floor", 0.0))
                for row in rows}
        runs = [r for r in runs if r.label not in done]
        results["settings"]["reused_runs"] = sorted(done)
        if rows:
            tqdm.write(f"resume: {len(rows)} run(s) reused from {out_dir / 'runs'}")
            save(rows)
    bar = tqdm(total=len(runs), desc="closed loop", unit="run")
    if jobs > 1 and len(runs) > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
            futs = {pool.submit(_job, r, str(out_dir)): r for r in runs}
            for f in as_completed(futs):
                rows.append(f.result())
                _report_row(rows[-1])
                save(rows)
                bar.update()
    else:
        for r in runs:
            rows.append(_job(r, str(out_dir)))
            _report_row(rows[-1])
            save(rows)
            bar.update()
    bar.close()
    save(rows)
    return results


def _report_row(row: dict) -> None:
    from tqdm import tqdm

    tqdm.write(f"{row['preset']:>13} {remedy_name(row['filter_tau'], row.get('risk_floor', 0.0))} {row['track']} "
               f"μ {row['mu']}: "
               f"{row['laps_completed']}/{row['laps_total']} laps, RMSE {row['rmse']:.3f} m, "
               f"mean {row['mean_speed']:.2f} m/s{' (left)' if row['left_track'] else ''}")
