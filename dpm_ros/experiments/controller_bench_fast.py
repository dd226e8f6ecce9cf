"""The fast rollout's rows of ``dpm-ros bench controller --fast``: ours (fast), ours (torch), the peer, the bound.

Why a separate, interleaved measurement: on a shared machine the absolute times drift by 2× within
minutes, so the ratios the issue asks for (% of the FLOP bound, × over pytorch_mppi with our
compiled dynamics) are only meaningful when every term is measured at the same moment.  Each
repeat times one SMPPI iteration of each candidate and one GEMM rate sample back to back, in
rotating order; the row holds the medians and the median of the per-repeat ratios.
"""

from __future__ import annotations

import copy
import os
import statistics
import time

import torch

from dpm_ros.experiments.controller_bench import bench_history, bench_pose, mlp_flops, pytorch_mppi_command


def _gemm_once(n: int = 1024, reps: int = 3) -> tuple[float, float]:
    """One sample of the float32 GEMM rate [GFLOP/s] at the current thread count: (per wall s, per CPU s)."""
    a, b = torch.randn(n, n), torch.randn(n, n)
    a @ b
    t, c = time.perf_counter(), time.process_time()
    for _ in range(reps):
        a @ b
    flop = 2 * n ** 3 * reps / 1e9
    return flop / (time.perf_counter() - t), flop / max(time.process_time() - c, 1e-9)


def _ours(settings, track, model, k, t, rollout, compile_):
    from dpm_ros.mppi.settings import build_controller

    v = {**settings, "samples": k, "horizon": t, "compile": compile_ and rollout == "torch", "rollout": rollout}
    ctl = build_controller(v, track, model=model)
    if ctl.smppi.rollout_path != rollout:
        raise RuntimeError(f"rollout {rollout!r} not available: {ctl.smppi.rollout_note}")
    h, pose = bench_history(), bench_pose()
    return lambda: ctl.smppi.plan(h, pose, 8.0)


def fast_rows(ks: list[int], t: int = 30, threads_list: tuple[int, ...] = (2, 1), repeats: int = 9,
              compile_: bool = True, peer: bool = True, progress: bool = True, with_torch: bool = True,
              on_row=None) -> list[dict]:
    """One row per (threads, K): fast / torch / pytorch_mppi (compiled dynamics) / GEMM rate, interleaved.

    ``with_torch`` False leaves our torch rollout out (its compile per K and thread count takes
    minutes on a loaded machine); ``on_row(rows)`` is called after each row (the CLI writes the
    JSON then, so an interrupted run keeps what it measured)."""
    from dpm_ros.models.defaults import load_default_model
    from dpm_ros.mppi.settings import load_controller_settings
    from dpm_ros.track import load_track

    model, _ = load_default_model("dpm")
    track = load_track("circle", mu=0.5)
    rows = []
    for threads in threads_list:
        torch.set_num_threads(threads)
        settings = load_controller_settings(overrides={"threads": threads, "model": "dpm"})
        for k in ks:
            cand = {"fast": _ours(settings, track, copy.deepcopy(model), k, t, "fast", compile_)}
            if with_torch:
                cand["torch"] = _ours(settings, track, copy.deepcopy(model), k, t, "torch", compile_)
            if peer:
                cand["peer"] = pytorch_mppi_command(settings, track, copy.deepcopy(model), k, t, compile_)
            for fn in cand.values():             # warm: compiled shapes, caches
                fn()
                fn()
            times: dict[str, list[float]] = {name: [] for name in cand}
            cpu: dict[str, list[float]] = {name: [] for name in cand}
            gemm: list[float] = []
            gemm_cpu: list[float] = []
            names = list(cand)
            for rep in range(repeats):
                order = names[rep % len(names):] + names[:rep % len(names)]
                for name in order:
                    t0, c0 = time.perf_counter(), time.process_time()
                    cand[name]()
                    times[name].append(1000.0 * (time.perf_counter() - t0))
                    cpu[name].append(1000.0 * (time.process_time() - c0))
                g_wall, g_cpu = _gemm_once()
                gemm.append(g_wall)
                gemm_cpu.append(g_cpu)
            flops = mlp_flops(model, k, t)
            bounds = [flops / (g * 1e9) * 1000.0 for g in gemm]
            bounds_cpu = [flops / (g * 1e9) * 1000.0 for g in gemm_cpu]
            med = {name: statistics.median(v) for name, v in times.items()}
            med_cpu = {name: statistics.median(v) for name, v in cpu.items()}
            # CPU time (all threads of the process): what a loaded machine does not inflate by
            # waiting for a core; with 2 threads it counts both (work, not parallel speed-up)
            cpu_fig = {"cpu_ms_fast": med_cpu["fast"], "cpu_ms_torch": med_cpu.get("torch"),
                       "cpu_ms_pytorch_mppi": med_cpu.get("peer"), "gemm_gflops_per_cpu_s": statistics.median(gemm_cpu),
                       "cpu_flop_bound_ms": statistics.median(bounds_cpu),
                       "cpu_percent_of_bound_fast": 100.0 * statistics.median(b / f for b, f in zip(bounds_cpu, cpu["fast"])),
                       "cpu_speedup_fast_vs_pytorch_mppi": (statistics.median(p / f for p, f in zip(cpu["peer"], cpu["fast"]))
                                                            if peer else None),
                       "cpu_speedup_fast_vs_torch": (statistics.median(o / f for o, f in zip(cpu["torch"], cpu["fast"]))
                                                     if with_torch else None)}
            row = {"K": k, "T": t, "threads": threads, "repeats": repeats,
                   "ms_fast": med["fast"], "ms_torch": med.get("torch"), "ms_pytorch_mppi": med.get("peer"),
                   "gemm_gflops": statistics.median(gemm), "flop_bound_ms": statistics.median(bounds),
                   # medians of the per-repeat ratios: each from one moment of the machine's load
                   "percent_of_bound_fast": 100.0 * statistics.median(b / f for b, f in zip(bounds, times["fast"])),
                   "percent_of_bound_torch": (100.0 * statistics.median(b / f for b, f in zip(bounds, times["torch"]))
                                              if with_torch else None),
                   "speedup_fast_vs_pytorch_mppi": (statistics.median(p / f for p, f in zip(times["peer"], times["fast"]))
                                                    if peer else None),
                   "speedup_torch_vs_pytorch_mppi": (statistics.median(p / f for p, f in zip(times["peer"], times["torch"]))
                                                     if peer and with_torch else None),
                   "speedup_fast_vs_torch": (statistics.median(o / f for o, f in zip(times["torch"], times["fast"]))
                                             if with_torch else None),
                   **cpu_fig, "load_1min_after": os.getloadavg()[0]}
            rows.append(row)
            if on_row is not None:
                on_row(rows)
            if progress:
                print(f"fast rows: threads {threads} K={k:5d}: fast {row['ms_fast']:6.1f} ms "
                      f"({row['percent_of_bound_fast']:.0f} % of bound), "
                      + (f"torch {row['ms_torch']:6.1f} ms, " if with_torch else "")
                      + (f"pytorch_mppi {row['ms_pytorch_mppi']:6.1f} ms ({row['speedup_fast_vs_pytorch_mppi']:.1f}x), "
                         if peer else "")
                      + f"bound {row['flop_bound_ms']:.1f} ms, load {row['load_1min_after']:.1f}; CPU time: fast "
                      f"{row['cpu_ms_fast']:.1f} ms ({row['cpu_percent_of_bound_fast']:.0f} % of bound), "
                      + (f"{row['cpu_speedup_fast_vs_pytorch_mppi']:.1f}x pytorch_mppi, " if peer else "")
                      + (f"{row['cpu_speedup_fast_vs_torch']:.1f}x torch" if with_torch else ""), flush=True)
    return rows


def fast_table(rows: list[dict]) -> list[str]:
    """Markdown rows of :func:`fast_rows` (bench_report appends them under their own heading)."""
    def ms(v):
        return "–" if v is None else f"{v:.1f}"

    def x(v):
        return "–" if v is None else f"{v:.1f}×"

    def pct(v):
        return "–" if v is None else f"{v:.0f} %"
    L = ["| threads | K | T | fast [ms] | torch [ms] | pytorch_mppi, compiled dynamics [ms] | fast vs pytorch_mppi "
         "| torch vs pytorch_mppi | FLOP bound [ms] | fast % of bound | torch % of bound | load (1 min) "
         "| CPU s: fast [ms] | CPU s: fast % of bound | CPU s: fast vs pytorch_mppi | CPU s: fast vs torch |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        L.append(f"| {r['threads']} | {r['K']} | {r['T']} | {ms(r['ms_fast'])} | {ms(r['ms_torch'])} | "
                 f"{ms(r['ms_pytorch_mppi'])} | {x(r['speedup_fast_vs_pytorch_mppi'])} | "
                 f"{x(r['speedup_torch_vs_pytorch_mppi'])} | {ms(r['flop_bound_ms'])} | "
                 f"{r['percent_of_bound_fast']:.0f} % | {pct(r['percent_of_bound_torch'])} | {r['load_1min_after']:.1f} | "
                 f"{ms(r.get('cpu_ms_fast'))} | {r.get('cpu_percent_of_bound_fast', float('nan')):.0f} % | "
                 f"{x(r.get('cpu_speedup_fast_vs_pytorch_mppi'))} | {x(r.get('cpu_speedup_fast_vs_torch'))} |")
    return L
