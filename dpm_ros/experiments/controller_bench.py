"""Controller benchmark: ms per SMPPI iteration, ours vs ``pytorch_mppi.SMPPI``, same model and costs.

Both optimise the same problem on the circle: the shipped DPM as dynamics, the Track + Slip +
Speed critics of ``config/smppi_controller.yaml``, K samples, T steps.  pytorch_mppi sees the
model through a ``dynamics(state, action)`` whose state is the flattened H-step history plus the
pose, and a ``running_cost(state, action)`` made of the same critics.  The FLOP bound is the MLP's
GEMM work (2·K·T·Σ fan_in·fan_out) at the GEMM rate measured in the same run.
"""

from __future__ import annotations

import copy
import statistics
import time

import torch

from dpm_ros.mppi.costs import CostContext
from dpm_ros.mppi.rollout import Trajectories


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def gemm_gflops(n: int = 1024, reps: int = 20, device: str = "cpu") -> float:
    """Sustained float32 GEMM rate [GFLOP/s] on ``device`` (CPU: with the current torch thread count)."""
    a, b = torch.randn(n, n, device=device), torch.randn(n, n, device=device)
    for _ in range(3):
        a @ b
    _sync(device)
    t = time.perf_counter()
    for _ in range(reps):
        a @ b
    _sync(device)
    return 2 * n ** 3 * reps / (time.perf_counter() - t) / 1e9


def mlp_flops(model, k: int, t: int) -> float:
    lin = [m for m in model.modules() if isinstance(m, torch.nn.Linear)]
    return 2.0 * k * t * sum(m.in_features * m.out_features for m in lin)


def _time(fn, iters: int) -> float:
    fn()
    fn()
    out = []
    for _ in range(iters):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return 1000.0 * statistics.median(out)


def bench_ours(settings: dict, track, k: int, t: int, iters: int, compile_: bool, model=None,
               device: str = "cpu") -> float:
    """ms per ``SMPPI.plan`` (it ends in a host read of the action, so CUDA time is included)."""
    from dpm_ros.mppi.settings import build_controller

    v = {**settings, "samples": k, "horizon": t, "compile": compile_}
    ctl = build_controller(v, track, model=model, device=device)
    h, pose = bench_history(), bench_pose()
    return _time(lambda: ctl.smppi.plan(h, pose, 8.0), iters)


PEER_STATE = 26      # 20 history values, pose (px, py, θ), the DPM's carry (α_f, α_r, δ_actuator)
_CARRY = slice(23, 26)


def _carried(model, history: torch.Tensor):
    """The model's carry at t (``DeepPacejkaModel.initial_carry``), or None for a model without one."""
    initial = getattr(model, "initial_carry", None)
    return initial(history) if initial is not None else None


def peer_dynamics(model, dt: float = 0.1):
    """pytorch_mppi's ``dynamics(state, action)`` doing our rollout's work for one step.

    state (:data:`PEER_STATE` values) = the 20 history values (newest first), the pose (px, py, θ)
    and the DPM's carry (zeros where it carries nothing); the model's ``rollout_step`` runs on the
    history with that carry, as in our rollout.
    """
    with torch.no_grad():
        pattern = _carried(model, torch.zeros(1, 4, 5))
    used = None if pattern is None else [c is not None for c in pattern]

    def dynamics(state, action):
        hist = state[:, :20].reshape(-1, 4, 5).clone()
        hist[:, 0, 3:] = action
        cols = state[:, _CARRY]
        carry = None if used is None else tuple(cols[:, i] if u else None for i, u in enumerate(used))
        res, carry = model.rollout_step(hist, carry)
        x_next = hist[:, 0, :3] + res
        px, py, yaw = state[:, 20], state[:, 21], state[:, 22]
        vx, vy, r = x_next[:, 0], x_next[:, 1], x_next[:, 2]
        yaw_n = yaw + r * dt
        px_n = px + (vx * torch.cos(yaw_n) - vy * torch.sin(yaw_n)) * dt
        py_n = py + (vx * torch.sin(yaw_n) + vy * torch.cos(yaw_n)) * dt
        if used is not None:
            cols = torch.stack([c if c is not None else cols[:, i] for i, c in enumerate(carry)], 1)
        newest = torch.cat([x_next, action], dim=1)[:, None]
        hist = torch.cat([newest, hist[:, :3]], dim=1)
        return torch.cat([hist.reshape(-1, 20), torch.stack([px_n, py_n, yaw_n], 1), cols], 1)

    return dynamics


def peer_state(model, history: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
    """The :data:`PEER_STATE`-value state of :func:`peer_dynamics` for ``history`` (4, 5) and ``pose``."""
    s0 = torch.zeros(PEER_STATE)
    s0[:20] = history.reshape(-1).float()
    s0[20:23] = pose.float()
    with torch.no_grad():
        for i, c in enumerate(_carried(model, s0[None, :20].reshape(1, 4, 5)) or ()):
            if c is not None:
                s0[_CARRY.start + i] = float(c)
    return s0


def bench_pytorch_mppi(settings: dict, track, model, k: int, t: int, iters: int, compile_: bool) -> float:
    """ms per ``pytorch_mppi.SMPPI.command()`` on the same problem as :func:`bench_ours`.

    Its dynamics (:func:`peer_dynamics`) does the same work per step as our rollout; with
    ``compile_`` it is compiled like our model step, so the figures compare the SMPPI
    implementations, not eager against compiled torch.
    """
    return _time(pytorch_mppi_command(settings, track, model, k, t, compile_), iters)


def pytorch_mppi_command(settings: dict, track, model, k: int, t: int, compile_: bool):
    """One ``pytorch_mppi.SMPPI.command()`` on the benchmark's problem, as a callable (no grad)."""
    from pytorch_mppi import SMPPI

    from dpm_ros.mppi.controller import COMPILE_OPTIONS
    from dpm_ros.mppi.settings import build_costs, steering_limits

    costs = build_costs(settings, track)
    steer_limit, steer_rate = steering_limits(settings)
    model = model.float().eval()
    ctx = CostContext(v_ref=8.0)

    def running_cost(state, action):
        traj = Trajectories(state[:, 20:21], state[:, 21:22], state[:, 22:23], state[:, 0:1], state[:, 1:2], state[:, 2:3])
        return costs(traj, ctx)

    s0 = peer_state(model, bench_history(), bench_pose())
    dynamics = peer_dynamics(model)
    step = torch.compile(dynamics, dynamic=False, options=COMPILE_OPTIONS) if compile_ else dynamics
    noise = torch.diag(torch.tensor([settings["noise_steer_rate"], settings["noise_accel"]]) ** 2)
    ctl = SMPPI(step, running_cost, PEER_STATE, noise, num_samples=k, horizon=t, lambda_=float(settings["temperature"]),
                u_min=torch.tensor([-steer_rate, -settings["accel_limit"]]),
                u_max=torch.tensor([steer_rate, settings["accel_limit"]]),
                action_min=torch.tensor([-steer_limit, 0.0]),
                action_max=torch.tensor([steer_limit, settings["speed_max"]]),
                w_action_seq_cost=1.0, delta_t=0.1)
    def command():
        with torch.no_grad():
            return ctl.command(s0)
    return command


def bench_history() -> torch.Tensor:
    """The benchmark's state: 7 m/s straight ahead, v_des 7 m/s, on the circle at (20, 0) heading +y."""
    h = torch.zeros(4, 5, dtype=torch.float64)
    h[:, 0] = h[:, 4] = 7.0
    return h


def bench_pose() -> torch.Tensor:
    return torch.tensor([20.0, 0.0, 1.5708], dtype=torch.float64)


def paper_physics(model):
    """The same trunk and weights with the paper's physics layers: one Euler step, kinematic slip, δ_t.

    Only for timing: it shows what the SMPPI loop costs with the DPM the paper describes, next to the
    shipped DPM whose physics (4 sub-steps, transient slip, a rate-limited steering actuator) is several times the elementwise work.
    """
    import dataclasses

    from dpm_ros.models.dpm import DeepPacejkaModel

    cfg = dataclasses.replace(model.config, substeps=1, relaxation=False, steering="command")
    variant = DeepPacejkaModel(cfg)
    variant.load_state_dict(model.state_dict(), strict=False)      # log_tau / log_rate / log_sigma are unused
    return variant.eval()


def bench_estimator(iters: int = 200) -> float:
    """ms per estimator step (one DPM forward on the H-step history) — the estimator node's work."""
    import numpy as np

    from dpm_ros.models.defaults import load_default_model
    from dpm_ros.models.latent_estimator import LatentEstimator

    est = LatentEstimator(load_default_model("dpm")[0])
    state = np.array([7.0, 0.1, 0.3])
    for k in range(4):
        est.record_command(k * 100_000_000, state, (0.15, 7.0))
    return _time(lambda: est.update(400_000_000, state), iters)


def bench_latency(k: int, seconds: float = 60.0, risk: bool = True, threads: int = 1) -> dict:
    """State → command latency over DDS [ms]: odometry received → steering received, in one monitor.

    The lockstep graph (simulator, PI, estimator, controller) with the shipped DPM at K samples;
    the latency includes the estimator (DPM-R waits for ΔCα of the same stamp) and one SMPPI plan.
    ``seconds`` of sim time at 10 Hz: 60 s gives ≈ 600 answers, so the p99 is not just the second
    largest of a few hundred.
    """
    import numpy as np

    from dpm_ros.experiments.graph_closed_loop import GraphLoopConfig, run_graph_closed_loop

    ctrl = {"model": "dpm", "risk_aware": risk, "samples": k, "threads": threads}
    res = run_graph_closed_loop(GraphLoopConfig(track="circle", mu=0.5, laps=100, max_time=seconds, controller=ctrl,
                                                estimator={} if risk else None))
    lat = 1000.0 * np.asarray(res.extra["state_to_command_s"])[5:]          # skip the first steps
    return {"K": k, "risk_aware": risk, "controller_threads": threads, "steps": int(lat.size), "p50_ms": float(np.percentile(lat, 50)),
            "p99_ms": float(np.percentile(lat, 99)), "max_ms": float(lat.max())}


def run_bench(ks: list[int], t: int, iters: int = 10, compile_: bool = True, threads: int = 2,
              peer: bool = True, progress: bool = True, latency_k: int | None = None,
              devices: list[str] | None = None) -> dict:
    """The figures for every K on every device (default: CPU, and CUDA when torch sees one).

    pytorch_mppi is measured on the CPU rows only (its CUDA path is not part of this comparison).
    """
    import platform

    from dpm_ros.models.defaults import load_default_model
    from dpm_ros.mppi.settings import load_controller_settings
    from dpm_ros.track import load_track

    torch.set_num_threads(threads)
    settings = load_controller_settings(overrides={"threads": threads, "model": "dpm"})
    track = load_track("circle", mu=0.5)
    model, _ = load_default_model("dpm")

    def fresh():                      # every controller compiles (patches) and converts its own copy
        return copy.deepcopy(model)

    devices = devices or (["cpu"] + (["cuda"] if torch.cuda.is_available() else []))
    rates = {d: gemm_gflops(device=d) for d in devices}
    rate = rates["cpu"] if "cpu" in rates else next(iter(rates.values()))
    rows = []
    for dev, k in ((d, k) for d in devices for k in ks):
        ours = bench_ours(settings, track, k, t, iters, compile_, model=fresh(), device=dev)
        paper = bench_ours(settings, track, k, t, iters, compile_, model=paper_physics(model), device=dev)
        theirs = theirs_eager = theirs_paper = None
        if peer and dev == "cpu":
            theirs = bench_pytorch_mppi(settings, track, fresh(), k, t, iters, compile_)
            theirs_eager = bench_pytorch_mppi(settings, track, fresh(), k, t, max(2, iters // 3), False) if compile_ else theirs
            # pytorch_mppi running a paper-physics DPM as given: the nearest we have to the setting of the
            # issue's reference figures (which it does not reproduce, results/bench/NOTES.md)
            theirs_paper = bench_pytorch_mppi(settings, track, paper_physics(model), k, t, max(2, iters // 3), False)
        bound = mlp_flops(model, k, t) / (rates[dev] * 1e9) * 1000.0
        row = {"K": k, "T": t, "device": dev, "threads": threads, "compiled": compile_, "ms_dpm_ros": ours,
               "ms_pytorch_mppi": theirs, "speedup": (theirs / ours) if theirs else None,
               "ms_pytorch_mppi_eager": theirs_eager, "ms_dpm_ros_paper_physics": paper,
               "ms_pytorch_mppi_eager_paper_physics": theirs_paper,
               "flop_bound_ms": bound, "percent_of_flop_bound": 100.0 * bound / ours}
        rows.append(row)
        if progress:
            print(f"{dev} K={k:5d} T={t}: dpm_ros {ours:7.1f} ms" + (f"   pytorch_mppi {theirs:7.1f} ms ({theirs / ours:.1f}×; "
                                                              f"eager model {theirs_eager:.0f} ms)" if theirs else "")
                  + f"   FLOP bound {bound:5.1f} ms ({100 * bound / ours:.0f} %)   paper-physics DPM {paper:6.1f} ms",
                  flush=True)
    est_ms = bench_estimator()
    if progress:
        print(f"estimator step: {est_ms:.2f} ms", flush=True)
    latency = None
    if latency_k:
        latency = bench_latency(latency_k, threads=threads)
        if progress:
            print(f"state -> command over DDS (lockstep graph, DPM-R, K={latency_k}, controller threads {threads}): p50 {latency['p50_ms']:.1f} ms, "
                  f"p99 {latency['p99_ms']:.1f} ms", flush=True)
    return {"rows": rows, "estimator_ms": est_ms, "latency": latency, "machine": {"processor": platform.processor() or platform.machine(),
                                       "torch": str(torch.__version__), "threads": threads, "gemm_gflops": rate,
                                       "gemm_gflops_by_device": rates,
                                       "cuda": torch.cuda.get_device_name(0) if "cuda" in devices else None}}
