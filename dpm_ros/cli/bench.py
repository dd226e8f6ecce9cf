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
    c = bsub.add_parser("controller", help="ms per SMPPI iteration with the DPM, vs pytorch_mppi's SMPPI")
    c.add_argument("--K", type=lambda t: [int(v) for v in t.split(",")], default=[256, 1024, 2048, 4096, 8192])
    c.add_argument("--T", type=int, default=30)
    c.add_argument("--iters", type=int, default=10, help="timed iterations per K (median reported)")
    c.add_argument("--threads", type=int, default=2)
    c.add_argument("--device", type=lambda t: [d.strip() for d in t.split(",") if d.strip()], default=None,
                   help="devices to measure, e.g. cpu,cuda (default: cpu, and cuda when torch sees one)")
    c.add_argument("--eager", action="store_true", help="do not torch.compile our model step")
    c.add_argument("--no-peer", action="store_true", help="skip pytorch_mppi (pip install pytorch-mppi)")
    c.add_argument("--latency-K", type=int, default=2048,
                   help="also measure state -> command latency over the lockstep graph at this K (0: skip)")
    c.add_argument("--fast", action="store_true",
                   help="also the fast rollout's rows (rollout: fast vs torch vs pytorch_mppi vs the FLOP bound, "
                        "interleaved repeats, at 1 thread and --threads)")
    c.add_argument("--fast-only", action="store_true", help="only the fast rollout's rows (implies --fast)")
    c.add_argument("--repeats", type=int, default=9, help="--fast: interleaved repeats per row (median reported)")
    c.add_argument("--fast-no-torch", action="store_true",
                   help="--fast: leave our torch rollout out of the fast rows (its compile takes minutes per K on a loaded machine)")
    c.add_argument("--json", type=Path, default=None)
    c.add_argument("--report", type=Path, default=None,
                   help="also write a README (Markdown table of the figures, command, git) to this file")
    c.add_argument("--notes", type=Path, default=None, help="Markdown file appended to --report under 'Notes'")
    c.add_argument("--report-only", action="store_true",
                   help="rebuild --report from the figures in --json (no measuring), e.g. after editing --notes")
    c.set_defaults(func=run_controller)
    f = bsub.add_parser("faults", help="the fault report: every bad-input and failure case, as a user meets it")
    f.add_argument("--json", type=Path, default=None, help="write every row as JSON")
    f.add_argument("--report", type=Path, default=None, help="write a Markdown table (results/faults/README.md)")
    f.add_argument("--group", type=lambda t: [g.strip() for g in t.split(",") if g.strip()], default=None,
                   help="only these groups (comma-separated: files, nodes, stamps, supervisor, controller)")
    f.add_argument("--only", default="", help="only cases whose name contains this text")
    f.set_defaults(func=run_faults)
    from dpm_ros.cli.bench_startup import add_parser as add_startup_parser

    add_startup_parser(bsub)
    from dpm_ros.cli.bench_multihost import add_parser as add_multihost_parser

    add_multihost_parser(bsub)
    from dpm_ros.cli.bench_realtime import add_parser as add_realtime_parser

    add_realtime_parser(bsub)
    from dpm_ros.cli.bench_soak import add_parser as add_soak_parsers

    add_soak_parsers(bsub)
    p.set_defaults(func=lambda a: (p.print_help(), 0)[1])


def run_controller(args: argparse.Namespace) -> int:
    from dpm_ros.experiments.controller_bench import run_bench
    from dpm_ros.experiments.controller_bench_report import write_controller_report

    notes = args.notes.read_text() if args.notes else ""
    if args.report_only:
        if not (args.json and args.report):
            raise ValueError("--report-only needs --json (the figures) and --report (the README to write)")
        write_controller_report(json.loads(args.json.read_text()), args.report, notes)
        print(f"bench: wrote {args.report} from {args.json}")
        return 0

    peer = not args.no_peer
    if peer:
        try:
            import pytorch_mppi  # noqa: F401
        except ImportError:
            raise RuntimeError("pytorch_mppi is not installed (pip install pytorch-mppi, or --no-peer)") from None
    if args.device and "cuda" in args.device:
        import torch

        if not torch.cuda.is_available():
            raise RuntimeError("--device cuda: torch sees no CUDA device")
    if args.fast_only:
        import os
        import platform

        import torch

        res = {"rows": [], "estimator_ms": None, "latency": None,
               "machine": {"processor": platform.processor() or platform.machine(), "torch": str(torch.__version__),
                           "threads": args.threads, "gemm_gflops": None, "cpus": os.cpu_count(),
                           "load_1min_before": os.getloadavg()[0]}}
    else:
        res = run_bench(args.K, args.T, args.iters, compile_=not args.eager, threads=args.threads, peer=peer,
                        latency_k=args.latency_K or None, devices=args.device)
    if args.fast or args.fast_only:
        from dpm_ros.experiments.controller_bench_fast import fast_rows
        from dpm_ros.provenance import command_line, git_commit

        res["command"], res["git"] = command_line(), git_commit()

        def save(rows):                  # after every row: an interrupted run keeps what it measured
            res["fast_rows"] = rows
            if args.json:
                args.json.parent.mkdir(parents=True, exist_ok=True)
                args.json.write_text(json.dumps({**res, "complete": False}, indent=1))

        threads_list = (args.threads,) + ((1,) if args.threads != 1 else ())
        res["fast_rows"] = fast_rows(args.K, args.T, threads_list, repeats=args.repeats, compile_=not args.eager,
                                     peer=peer, with_torch=not args.fast_no_torch, on_row=save)
        res["complete"] = True
    from dpm_ros.provenance import command_line, git_commit

    res["command"], res["git"] = command_line(), git_commit()
    if args.report:
        write_controller_report(res, args.report, notes)
        print(f"bench: wrote {args.report}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(res, indent=1))
        print(f"bench: wrote {args.json}")
    return 0


def run_faults(args: argparse.Namespace) -> int:
    """Run the fault cases; exit 1 when any fails (the report still gets written)."""
    from dpm_ros.faults.cases import all_cases
    from dpm_ros.faults.report import write_json, write_markdown
    from dpm_ros.faults.runner import run_cases
    from dpm_ros.graph.env import isolated_ros_env
    from dpm_ros.provenance import command_line, git_commit

    cases = all_cases(args.group)
    results = run_cases(cases, isolated_ros_env(), select=args.only)
    for r in results:
        print(f"{'pass' if r.passed else 'FAIL'}  {r.case}: {r.observed}")
    extra = {"command": command_line(), "git": git_commit()}
    if args.json:
        write_json(results, args.json, extra)
        print(f"bench: wrote {args.json}")
    if args.report:
        write_markdown(results, args.report, extra)
        print(f"bench: wrote {args.report}")
    failed = [r.case for r in results if not r.passed]
    print(f"faults: {len(results) - len(failed)}/{len(results)} cases pass")
    return 1 if failed else 0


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


def bench_graph(seconds: float) -> float:
    """Real-time factor of vehicle_simulator (lockstep) + pi_controller + profile_driver processes.

    Measured between the first and the last odometry stamp seen by an odometry-only monitor, so
    process start-up and discovery are excluded and the monitor adds almost no load.
    """
    import tempfile

    from dpm_ros.graph.env import environment, isolated_ros_env
    from dpm_ros.graph.monitor import GraphMonitor
    from dpm_ros.graph.processes import NodeGraph
    from dpm_ros.paths import config_file

    env = isolated_ros_env()
    with environment(env):
        with GraphMonitor(topics=("odom",)) as mon, \
                NodeGraph(env=env, log_dir=tempfile.mkdtemp(prefix="dpm_ros_bench_")) as graph:
            graph.start("pi_controller", params_files=[config_file("pi_controller.yaml")])
            graph.start("profile_driver", params_files=[config_file("profile_driver.yaml")])
            sim = graph.start("vehicle_simulator", params_files=[config_file("vehicle_simulator.yaml")],
                              params={"mode": "lockstep", "track": "six_corner", "max_duration": seconds,
                                      "wait_for_subscribers": 3,  # PI, driver, monitor
                                      "lockstep_timeout": 30.0})
            if not mon.spin_until(lambda: not sim.running(), 60.0 + 5.0 * seconds):
                raise RuntimeError(f"graph benchmark did not finish; logs in {graph.log_dir}")
            mon.spin_for(0.2)
            odom = mon.odom
            if len(odom) < 10 or graph.stop_all().get("vehicle_simulator") != 0:
                raise RuntimeError(f"graph benchmark failed; logs in {graph.log_dir}")
            first = min(odom, key=lambda r: r.t_ns)
            last = max(odom, key=lambda r: r.t_ns)
            moving = [r for r in odom if r.t_ns > first.t_ns]
            start = min(moving, key=lambda r: r.wall)  # wall clock of the first stepped state
            return (last.t_ns - start.t_ns) * 1e-9 / max(last.wall - start.wall, 1e-9)


def run_sim(args: argparse.Namespace) -> int:
    result: dict[str, object] = {"machine": f"{platform.machine()} {platform.processor() or ''}".strip()}
    rt = bench_in_process(args.seconds)
    result["in_process_rt_factor"] = rt
    print(f"in-process:       {rt:8.1f} x real time  ({args.seconds:.0f} s simulated, target >= 100)")
    if not args.skip_graph:
        rt_graph = bench_graph(args.graph_seconds)
        result["graph_lockstep_rt_factor"] = rt_graph
        print(f"graph (lockstep): {rt_graph:8.1f} x real time  ({args.graph_seconds:.0f} s simulated, "
              "target >= 20)")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0
