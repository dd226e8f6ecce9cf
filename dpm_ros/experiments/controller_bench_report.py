"""The controller benchmark's README: one table of the figures ``run_bench`` measured, nothing typed in."""

from __future__ import annotations

from pathlib import Path


def _ms(v) -> str:
    return "–" if v is None else f"{v:.1f}"


def _ratio(theirs, ours) -> str:
    return "–" if not theirs else f"{theirs / ours:.1f}×"


def controller_table(res: dict) -> list[str]:
    L = ["| device | K | T | dpm_ros [ms] | pytorch_mppi, compiled dynamics [ms] | speed-up | pytorch_mppi, eager model [ms] "
         "| speed-up | dpm_ros, paper-physics DPM [ms] | pytorch_mppi, eager paper-physics DPM [ms] | speed-up "
         "| FLOP bound [ms] | % of bound |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        ours, peer, eager = r["ms_dpm_ros"], r.get("ms_pytorch_mppi"), r.get("ms_pytorch_mppi_eager")
        paper, peer_paper = r.get("ms_dpm_ros_paper_physics"), r.get("ms_pytorch_mppi_eager_paper_physics")
        L.append(f"| {r.get('device', 'cpu')} | {r['K']} | {r['T']} | {_ms(ours)} | {_ms(peer)} | {_ratio(peer, ours)} | {_ms(eager)} | "
                 f"{_ratio(eager, ours)} | {_ms(paper)} | {_ms(peer_paper)} | {_ratio(peer_paper, paper) if paper else '–'} | "
                 f"{_ms(r['flop_bound_ms'])} | {r['percent_of_flop_bound']:.0f} % |")
    return L


def write_controller_report(res: dict, path: Path, notes: str = "") -> Path:
    m = res["machine"]
    L = ["# Controller benchmark: ms per SMPPI iteration", "",
         "Produced by the command below; the JSON next to it holds every number. Do not edit by hand.", "",
         "```", res.get("command", "?"), "```", "", f"git: `{res.get('git', '?')}`", ""]
    if res.get("rows"):
        L += _main_section(res, m)
    if res.get("fast_rows"):
        from dpm_ros.experiments.controller_bench_fast import fast_table

        L += ["## The fast rollout (`rollout: fast`), interleaved with its peers", "",
              "Each repeat times one SMPPI iteration of each candidate and one GEMM-rate sample back to back "
              "(rotating order); ms are medians, the ratios medians of the per-repeat ratios, so a load that "
              "drifts during the run moves all terms together.  torch: our torch rollout with the compiled "
              "model step; pytorch_mppi with our compiled dynamics; FLOP bound: the MLP's GEMM work at the "
              "GEMM rate of the same repeats.", "", *fast_table(res["fast_rows"]), ""]
    lat = res.get("latency")
    if lat:
        L += [f"State → command over DDS (lockstep graph with the estimator, DPM-R, K = {lat['K']}, controller threads "
              f"{lat.get('controller_threads', '?')}, {lat['steps']} steps): p50 {lat['p50_ms']:.1f} ms, "
              f"p99 {lat['p99_ms']:.1f} ms, max {lat['max_ms']:.1f} ms.", ""]
    if notes:
        L += ["## Notes", "", notes.strip(), ""]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(L))
    return path


def _main_section(res: dict, m: dict) -> list[str]:
    return [f"CPU `{m['processor']}`, torch {m['torch']}, {m['threads']} threads, measured GEMM rate "
         f"{m['gemm_gflops']:.0f} GFLOP/s (the FLOP bound is the MLP's GEMM work at that rate).  Median of the timed "
         "iterations; pytorch_mppi's SMPPI optimises the same problem (shipped DPM, same critics, K, T) in the same run.",
            "", *controller_table(res), "", f"Estimator step (one DPM latent read-out): {res['estimator_ms']:.2f} ms.", ""]
