"""``dpm-ros bench realtime-load``: the realtime graph with and without a CPU hog on every core.

Runs ``dpm-ros up`` (realtime, wall clock, 10 Hz; DPM-R on the circle at μ 0.5 by default) as a
subprocess and measures a quiet window, then one with a busy process per core (started and stopped
by the benchmark, each with a hard time limit): the controller's missed deadlines, the samples it
planned with, state→command p50/p99, the PI's stale-v_des episodes, and the laps driven under the
hog (see ``dpm_ros/experiments/realtime_load.py``).  Issue [J]'s lines are checked and printed.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
from pathlib import Path

from dpm_ros.cli.common import positive_float


def add_parser(bsub: argparse._SubParsersAction) -> None:
    s = bsub.add_parser("realtime-load", help="realtime graph with and without a CPU hog: deadline misses, samples, "
                        "latency, PI stale-v_des, laps under load", description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    s.add_argument("--seconds", type=positive_float, default=60.0,
                   help="[s wall] each window: quiet, and the least the hog window lasts (default 60)")
    s.add_argument("--laps", type=int, default=10,
                   help="the hog window also lasts until this many laps were driven in it (0: just --seconds)")
    s.add_argument("--hog-max-seconds", type=positive_float, default=300.0, help="[s wall] the hog window's limit")
    s.add_argument("--settle", type=float, default=10.0, help="[s wall] driving before the quiet window")
    s.add_argument("--hog-procs", type=int, default=0, help="busy processes (default: one per core)")
    s.add_argument("--controller", choices=("dpmr", "dpm", "ffnn"), default="dpmr")
    s.add_argument("--track", default="circle")
    s.add_argument("--mu", type=float, default=0.5)
    s.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                   help="a node parameter for the run (as dpm-ros up --set), e.g. smppi_controller.samples=512")
    s.add_argument("--ready-timeout", type=positive_float, default=900.0,
                   help="[s wall] start to first odometry (a first start compiles every K of the ladder)")
    s.add_argument("--precompile", action="store_true",
                   help="first compile the controller's K ladder into the compile cache without up's 300 s ready "
                        "limit (a first start on a loaded machine compiles every K and can take longer)")
    s.add_argument("--log-dir", type=Path, default=None, help="node logs (default: a new temporary folder)")
    s.add_argument("--json", type=Path, default=None, help="write the figures as JSON")
    s.set_defaults(func=run_realtime_load)


def checks(res: dict, samples: int | None) -> dict:
    """Issue [J] item 2's lines: with the hog ≤ 1 % missed and no stale-v_des braking, DPM-R all
    laps in the lane; without it K stays at ``samples``."""
    q, h = res["quiet"], res["hog"]
    laps = res["settings"]["laps_wanted_under_hog"]
    drive = h.get("drive") or {}
    out = {
        "hog_missed_le_1pct": h["missed_pct"] is not None and h["missed_pct"] <= 1.0,
        "hog_no_stale_v_des": h["pi_stale_v_des_episodes"] == 0,
        "quiet_k_stays_at_samples": samples is not None
        and {k for k, n in q["samples_used"].items() if n} == {str(samples)},
    }
    if laps:
        out["hog_laps"] = f"{drive.get('laps_completed', 0)}/{laps}"
        out["hog_all_laps_in_lane"] = drive.get("laps_completed", 0) >= laps and not drive.get("left_lane", True)
    return out


def run_realtime_load(args: argparse.Namespace) -> int:
    import torch

    from dpm_ros.experiments.realtime_load import LoadConfig
    from dpm_ros.experiments.realtime_load import run_realtime_load as run
    from dpm_ros.provenance import command_line, git_commit

    if args.laps < 0 or args.hog_procs < 0 or args.settle < 0:
        raise ValueError("--laps, --hog-procs and --settle must be >= 0")
    if args.hog_max_seconds < args.seconds:
        raise ValueError("--hog-max-seconds must be >= --seconds")
    cfg = LoadConfig(seconds_quiet=args.seconds, seconds_hog=args.seconds, hog_max_seconds=args.hog_max_seconds,
                     laps=args.laps, settle=args.settle, hog_procs=args.hog_procs, controller=args.controller,
                     track=args.track, mu=args.mu, node_params=tuple(args.set), ready_timeout=args.ready_timeout,
                     log_dir=args.log_dir, precompile=args.precompile)
    res = run(cfg)
    ready = res.get("controller_ready") or {}
    samples = int(ready["samples"]) if ready.get("samples", "").isdigit() else None
    res["checks"] = checks(res, samples)
    res.update({"what": "dpm-ros up (realtime, 10 Hz) with and without a busy process per core",
                "cpus": os.cpu_count(), "machine": platform.machine(), "torch": torch.__version__,
                "python": platform.python_version(), "command": command_line(), "git": git_commit()})
    for name in ("quiet", "hog"):
        w = res[name]
        d = w.get("drive") or {}
        print(f"realtime-load: {name}: {w['missed']} of {w['ticks']} ticks missed ({w['missed_pct']} %), "
              f"K {w['samples_used']}, state->command p50 {w['state_to_command_ms_p50']} ms p99 "
              f"{w['state_to_command_ms_p99']} ms, PI stale-v_des {w['pi_stale_v_des_episodes']}, "
              f"laps {d.get('laps')}, out of lane {d.get('time_out_of_lane_s')} s")
    print("realtime-load: load average (1 min) " + ", ".join(f"{k} {v}" for k, v in res["load_avg_1min"].items()))
    print("realtime-load: checks " + ", ".join(f"{k}: {v}" for k, v in res["checks"].items()))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(res, indent=1) + "\n")
        print(f"bench: wrote {args.json}")
    return 0
