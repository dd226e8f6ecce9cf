"""The paper's control experiments (Sec. VI-B): circular track (Table I, Fig. 9) and race track
(Figs. 10-11), in-process or over the lockstep ROS graph (same numbers, see the tests).

All controllers share ``config/smppi_controller.yaml``; they differ only in ``model`` and
``risk_aware`` (:func:`controller_params`).  Nothing is tuned per controller.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dpm_ros.mppi.kinds import controller_params

V_MAX = 11.11           # 40 km/h
CIRCLE_R = 20.0
G = 9.81


@dataclass(frozen=True)
class Run:
    controller: str     # ffnn | dpm | dpmr | oracle (upper bound, in-process only)
    track: str
    mu: float | None
    laps: int


def oracle_model(track, model_spec: str = "dpm"):
    """The upper bound's dynamics and its per-step feed: the DPM ``model_spec`` (the controller's
    ``model``: 'dpm' or a file) with the simulator's tires at the true μ under the car
    (:class:`~dpm_ros.models.true_tires.TrueTireDPM`), and ``on_state``."""
    from dpm_ros.models.defaults import resolve_model
    from dpm_ros.models.true_tires import TrueTireDPM
    from dpm_ros.vehicle import load_vehicle_params

    model = TrueTireDPM.from_dpm(resolve_model(model_spec)[0], load_vehicle_params(), mu=track.default_mu)

    def on_state(obs) -> None:
        model.set_friction(float(track.friction(obs.x, obs.y)))

    return model, on_state


def lap_time_budget(track) -> float:
    """Simulated seconds allowed per lap: the lap at 3 m/s (a run that crawls slower is stopped)."""
    return float(track.length) / 3.0


def check_mode(controller: str, in_process: bool) -> None:
    """Refuse the oracle over the graph: it reads the true road friction, which no node may receive."""
    if controller == "oracle" and not in_process:
        raise ValueError("the oracle controller reads the true road friction: in-process only, --in-process "
                         "(over the graph the controller never receives ground truth)")


#: the dpm_estimator parameters an in-process run applies (the others are the node's transport)
ESTIMATOR_IN_PROCESS = ("c_alpha_threshold",)


def drive(run: Run, in_process: bool, overrides: dict | None = None, log_dir: Path | None = None,
          progress: bool = False, estimator: dict | None = None):
    """One run → :class:`~dpm_ros.experiments.closed_loop.ClosedLoopResult`.  ``overrides``: smppi_controller
    settings; ``estimator``: dpm_estimator parameters (DPM-R only; in-process: :data:`ESTIMATOR_IN_PROCESS`)."""
    from dpm_ros.track import load_track

    track = load_track(run.track, mu=run.mu)
    ctrl = {**controller_params(run.controller), **(overrides or {})}
    max_time = run.laps * lap_time_budget(track)
    check_mode(run.controller, in_process)
    if in_process:
        import torch

        from dpm_ros.experiments.closed_loop import run_closed_loop
        from dpm_ros.models.defaults import resolve_model
        from dpm_ros.models.latent_estimator import LatentEstimator, configured_threshold
        from dpm_ros.mppi.settings import build_controller, load_controller_settings

        torch.set_num_threads(1)
        v = load_controller_settings(overrides={**ctrl, "track": run.track})
        est = None
        if ctrl["risk_aware"]:                 # DPM-R's estimator runs the controller's own DPM
            dpm = resolve_model(str(v["model"]))[0]
            th = (estimator or {}).get("c_alpha_threshold")
            est = LatentEstimator(dpm, configured_threshold(str(v["model"]), dpm) if th is None else float(th))
        model, on_state = oracle_model(track, str(v["model"])) if run.controller == "oracle" else (None, None)
        return run_closed_loop(track, build_controller(v, track, model=model), est, laps=run.laps,
                               max_time=max_time, progress=progress, on_state=on_state)
    from dpm_ros.experiments.graph_closed_loop import GraphLoopConfig, run_graph_closed_loop

    return run_graph_closed_loop(GraphLoopConfig(track=run.track, mu=run.mu, laps=run.laps, max_time=max_time,
                                                 controller=ctrl,
                                                 estimator={**(estimator or {}), "model": str(ctrl.get("model", "dpm"))}
                                                 if ctrl["risk_aware"] else None,
                                                 log_dir=log_dir), progress=progress)


def summary_row(run: Run, res, track) -> dict:
    limit = math.sqrt(run.mu * G * CIRCLE_R) if track.kind == "circle" and run.mu else float("nan")
    ref = min(V_MAX, limit) if math.isfinite(limit) else V_MAX
    row = {"controller": run.controller, "track": run.track, "mu": run.mu, "laps_completed": res.laps_completed,
           "laps_total": run.laps, "left_track": res.left_track, "rmse": res.rmse, "mean_speed": res.mean_speed,
           "mean_speed_ratio": res.mean_speed / ref, "friction_limit_speed": limit, "steps": len(res.log),
           "seconds_per_step": res.seconds_per_step}
    if track.kind != "circle":
        row["top_speed_high_mu"] = top_speed_on(res.log, mu_min=0.99)
        row["top_speed_high_mu_ratio"] = row["top_speed_high_mu"] / V_MAX
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in row.items()}


def top_speed_on(log, mu_min: float) -> float:
    """Highest vx [m/s] while every wheel was on road with μ ≥ ``mu_min`` (the race track's dry straights)."""
    if len(log) == 0:
        return float("nan")
    vx, mu = log.column("vx"), log.column("mu_min")
    dry = mu >= mu_min
    return float(vx[dry].max()) if dry.any() else float("nan")


def save_run(out_dir: Path, run: Run, res) -> Path:
    """The run's log as CSV (plus ΔCα and v_ref columns) under ``out_dir/runs``."""
    return save_log(out_dir / "runs" / f"{run.controller}_{run.track}_mu{run.mu}.csv", res)


def save_log(path: Path, res) -> Path:
    """A closed-loop result's log as CSV at ``path``, its ΔCα and v_ref beside it (``<stem>.<key>.csv``)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    res.log.write_csv(path)
    for key in ("delta_c_alpha", "v_ref"):
        arr = np.asarray(res.extra.get(key, []), dtype=float)
        if arr.size == len(res.log):
            np.savetxt(str(path)[:-4] + f".{key}.csv", arr, fmt="%.6g")
    return path


def write_results(out_dir: Path, rows: list[dict], provenance: dict) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    doc = {"runs": rows, **provenance}
    path = out_dir / "results.json"
    path.write_text(json.dumps(doc, indent=1))
    return path
