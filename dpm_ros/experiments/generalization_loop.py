"""Issue [I], closed loop: the circle driven with trained models, and each model's error on SMPPI's samples.

``drive_circle`` is :func:`dpm_ros.experiments.closed_loop.run_closed_loop` (in-process, lockstep
order, deterministic) with a model from the study instead of the shipped one; FF-NN, DPM and DPM-R
share every controller setting (``config/smppi_controller.yaml`` plus the study's overrides, the
same for all three).  DPM-R's C_α,th is calibrated per model by the rule of ``dpm-ros calibrate``
on the dry-road (μ = 1) windows of that model's own training episodes.

``sampled_rollout_errors`` answers *why* closed loop differs where one-step errors do not: along a
replayed circle run it draws the action sequences SMPPI itself samples at that state (the same
generator state, noise, clamps and integration), drives each of them on a copy of the true
simulator (PI pedals included) and rolls every model out on them from the same history.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import torch

from dpm_ros.evaluation.metrics import STATES


def dpmr_threshold(dpm, dry_history: np.ndarray) -> float | None:
    """DPM-R's C_α,th for ``dpm`` by the calibrate rule on dry-road histories (None: too few windows)."""
    from dpm_ros.models.calibration import calibrate

    try:
        return float(calibrate(dpm, dry_history)["c_alpha_threshold"])
    except ValueError:
        return None


def controller_settings(controller: str, overrides: dict | None = None) -> dict:
    from dpm_ros.experiments.control_experiments import controller_params
    from dpm_ros.mppi.settings import load_controller_settings

    return load_controller_settings(overrides={**controller_params(controller), "track": "circle",
                                               **(overrides or {})})


def drive_circle(model, controller: str, mu: float, laps: int, overrides: dict | None = None,
                 threshold: float | None = None):
    """One in-process circle run of ``controller`` (ffnn | dpm | dpmr) with ``model`` at friction ``mu``."""
    from dpm_ros.experiments.closed_loop import run_closed_loop
    from dpm_ros.experiments.control_experiments import lap_time_budget
    from dpm_ros.models.latent_estimator import LatentEstimator
    from dpm_ros.mppi.settings import build_controller
    from dpm_ros.track import load_track

    torch.set_num_threads(1)
    track = load_track("circle", mu=mu)
    v = controller_settings(controller, overrides)
    est = LatentEstimator(model, threshold) if controller == "dpmr" else None
    ctl = build_controller(v, track, model=model)
    return run_closed_loop(track, ctl, est, laps=laps, max_time=laps * lap_time_budget(track))


def circle_summary(res, mu: float, laps: int) -> dict:
    from dpm_ros.experiments.control_experiments import CIRCLE_R, V_MAX, G

    ref = min(V_MAX, math.sqrt(mu * G * CIRCLE_R))
    return {"laps_completed": res.laps_completed, "laps_total": laps, "left_track": bool(res.left_track),
            "rmse": res.rmse, "mean_speed": res.mean_speed, "mean_speed_ratio": res.mean_speed / ref,
            "steps": len(res.log)}


def sampled_rollout_errors(models: dict[str, torch.nn.Module], mu: float, replay_model, replay_controller: str = "dpm",
                           steps: int = 300, every: int = 10, warmup: int = 20, samples_per_state: int = 16,
                           horizon: int | None = None, overrides: dict | None = None, seed: int = 0,
                           progress: bool = False) -> dict[str, np.ndarray]:
    """Per model: errors (N, T, 5) of vx, vy, r, px, py against the true simulator on SMPPI's samples.

    The replay is one circle run of ``replay_controller`` with ``replay_model`` at ``mu``; every
    ``every`` steps after ``warmup`` it takes ``samples_per_state`` of the K sequences SMPPI samples
    at that step (evenly spaced, chosen before the plan, so the run itself is unchanged).
    """
    from dpm_ros.experiments.control_experiments import lap_time_budget
    from dpm_ros.experiments.scripted_drive import PiStep
    from dpm_ros.frames import as_transmitted
    from dpm_ros.mppi.rollout import rollout
    from dpm_ros.mppi.settings import build_controller
    from dpm_ros.timebase import sec_to_ns
    from dpm_ros.track import load_track
    from dpm_ros.vehicle import VehicleSimulator

    torch.set_num_threads(1)
    track = load_track("circle", mu=mu)
    v = controller_settings(replay_controller, overrides)
    ctl = build_controller(v, track, model=replay_model)
    sm = ctl.smppi
    cfg = sm.config
    t_len = horizon or cfg.horizon
    sim = VehicleSimulator(None, track, control_dt=0.1)
    obs = sim.reset()
    pi = PiStep(None, 10.0)
    errs: dict[str, list[np.ndarray]] = {k: [] for k in models}
    n_steps = min(steps, int(round(lap_time_budget(track) / 0.1)))
    it = range(n_steps)
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc=f"replay μ {mu}", unit="step", leave=False)
    rng = np.random.default_rng(seed)
    for k in it:
        ns = sec_to_ns(obs.t)
        state, pose = (obs.vx, obs.vy, obs.r), (obs.x, obs.y, as_transmitted(obs.yaw))
        if k >= warmup and (k - warmup) % every == 0 and ctl.history.is_contiguous_with(ns):
            window = torch.as_tensor(ctl.history.window(ns, np.asarray(state)), dtype=sm.dtype)
            g = torch.Generator().manual_seed(0)
            g.set_state(sm.gen.get_state())
            eps = torch.randn((cfg.samples, cfg.horizon, 2), generator=g, dtype=sm.dtype) * sm.noise_std
            vv = torch.maximum(torch.minimum(sm.V + eps, sm.rate_max), -sm.rate_max)
            u = sm.integrate(vv)[:, :t_len]
            idx = np.sort(rng.choice(cfg.samples, size=min(samples_per_state, cfg.samples), replace=False))
            u = u[torch.as_tensor(idx)]
            truth = _true_rollouts(sim, pi, ns, obs.vx, u.numpy())                          # (S, T, 5)
            pose_t = torch.as_tensor(pose, dtype=sm.dtype)
            for name, m in models.items():
                with torch.no_grad():
                    tr = rollout(m, window.to(torch.float32), pose_t.to(torch.float32), u.to(torch.float32), cfg.dt)
                pred = torch.stack((tr.vx, tr.vy, tr.r, tr.px, tr.py), dim=-1).double().numpy()
                errs[name].append(pred - truth)
        out = ctl.step(ns, state, pose)
        thr, brk = pi(ns, out.v_des, obs.vx)
        obs = sim.step(out.steer, thr, brk)
        if bool(track.is_outside(obs.x, obs.y)):
            break
    return {k: np.concatenate(v, axis=0) if v else np.zeros((0, t_len, 5)) for k, v in errs.items()}


def _true_rollouts(sim, pi, ns: int, vx0: float, u: np.ndarray) -> np.ndarray:
    """(S, T, 5) vx, vy, r, px, py of the true simulator (and PI) driven by each sequence ``u[s]`` from now."""
    out = np.zeros((u.shape[0], u.shape[1], 5))
    for s in range(u.shape[0]):
        sim_s, pi_s = copy.deepcopy(sim), copy.deepcopy(pi)
        vx, t_ns = float(vx0), ns
        for t in range(u.shape[1]):
            thr, brk = pi_s(t_ns, float(u[s, t, 1]), vx)
            o = sim_s.step(float(u[s, t, 0]), thr, brk)
            out[s, t] = (o.vx, o.vy, o.r, o.x, o.y)
            vx, t_ns = float(o.vx), t_ns + 100_000_000
    return out


def rollout_error_summary(err: np.ndarray) -> dict[str, float]:
    """RMSE of vx, vy, r and position at 1, 2, 3 s over all sampled rollouts (keys like ``vy_2s``)."""
    out = {}
    for h in (1, 2, 3):
        j = h * 10 - 1
        if err.shape[0] == 0 or j >= err.shape[1]:
            continue
        for i, st in enumerate(STATES):
            out[f"{st}_{h}s"] = float(np.sqrt(np.mean(err[:, j, i] ** 2)))
        out[f"pos_{h}s"] = float(np.sqrt(np.mean(err[:, j, 3] ** 2 + err[:, j, 4] ** 2)))
    return out
