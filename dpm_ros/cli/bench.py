"""``dpm-ros bench``: benchmarks that print figures (and JSON); never timed unit tests.

``bench sim``: simulated seconds per wall second for one vehicle in-process, and over the ROS
graph in lockstep (simulator, PI and profile driver as separate processes), measured in one run.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

from dpm_ros.cli.common import positive_float


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="benchmarks (print figures, optional JSON)", description=__doc__)
    bsub = p.add_subparsers(dest="bench", metavar="BENCH")
    s = bsub.add_parser("sim", help="simulator real-time factor in-process and over the graph")
    s.add_argument("--seconds", type=positive_float, default=120.0, help="simulated seconds in-process")
    s.add_argument("--graph-seconds", type=positive_float, default=30.0,
                   help="simulated seconds over the graph")
    s.add_argument("--skip-graph", action="store_true", help="only the in-process figure")
    s.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    s.set_defaults(func=run_sim)
    p.set_defaults(func=lambda a: (p.print_help(), 0)[1])


def bench_in_process(seconds: float) -> float:
    """Real-time factor of the simulator + PI + profile loop, after a warm-up (JIT compiled)."""
    from dpm_ros.control.profile import load_profile
    from dpm_ros.experiments.scripted_drive import ScriptedDriveConfig, run_scripted_drive
    from dpm_ros.track import load_track

    track = load_track("six_corner")
    profile = load_profile("demo")
    run_scripted_drive(ScriptedDriveConfig(track=track, profile=profile, duration=1.0))  # warm-up
    t0 = time.perf_counter()
    log = run_scripted_drive(ScriptedDriveConfig(track=track, profile=profile, duration=seconds))
    wall = time.perf_counter() - t0
    return (len(log) * 0.1) / wall


def run_sim(args: argparse.Namespace) -> int:
    result: dict[str, object] = {"machine": f"{platform.machine()} {platform.processor() or ''}".strip()}
    rt = bench_in_process(args.seconds)
    result["in_process_rt_factor"] = rt
    print(f"in-process:       {rt:8.1f} x real time  ({args.seconds:.0f} s simulated, target >= 100)")
    if not args.skip_graph:
        from dpm_ros.experiments.graph_drive import GraphDriveConfig, run_graph_drive
        from dpm_ros.control.profile import load_profile

        cfg = GraphDriveConfig(track="six_corner", profile=load_profile("demo"),
                               duration=args.graph_seconds)
        run = run_graph_drive(cfg)
        result["graph_lockstep_rt_factor"] = run.rt_factor
        print(f"graph (lockstep): {run.rt_factor:8.1f} x real time  ({args.graph_seconds:.0f} s simulated, "
              "target >= 20)")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0
