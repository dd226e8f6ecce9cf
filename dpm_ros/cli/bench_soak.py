"""``dpm-ros bench soak`` and ``dpm-ros bench recorder``: an hour under load (issue [M]).

``soak``: ``dpm-ros up --record`` on the race track for N wall minutes (a subprocess, as a user runs
it), sampling every node's RSS, CPU share, fds and threads and the controller's cycle times each
``--sample-s``; passes when RSS grows <= 5 % after the warm-up, cycle p99 does not drift (10 %),
and the bag holds every message published on the recorded topics (by publication sequence number).
Exit 1 when a line fails (the JSON and PNG are still written).

``recorder``: synthetic publishers (10 topics at 100 Hz and one at 1 kHz, odometry- and
MarkerArray-sized) into a ``bag_recorder`` process; published / received / written per topic, the
recorder's CPU share and largest write time, the bag read back by rosbags and mcap_ros2; then the
rate stepped up until the recorder loses or lags.  Exit 1 on a loss at the stated rates.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dpm_ros.cli.common import positive_float


def add_parser(bsub: argparse._SubParsersAction) -> None:
    s = bsub.add_parser("soak", help="the closed loop (up --record) for N minutes: memory, cycle-time drift, "
                        "nothing lost in the bag", description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    s.add_argument("--minutes", type=positive_float, default=60.0, help="wall minutes from the simulator's start")
    s.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    s.add_argument("--track", default="racetrack_790")
    s.add_argument("--controller", choices=("dpmr", "dpm", "ffnn"), default="dpmr")
    s.add_argument("--sample-s", type=positive_float, default=60.0, help="seconds between samples (default 60)")
    s.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                   help="passed to up --set (repeatable), e.g. smppi_controller.samples=256")
    s.add_argument("--out", type=Path, default=None,
                   help="folder for the bag, logs and drive report (default runs/soak/<mode>-<time>)")
    s.add_argument("--json", type=Path, default=None, help="write the result here")
    s.add_argument("--plot", type=Path, default=None, help="PNG of RSS and cycle time (default: next to --json)")
    s.set_defaults(func=run_soak)
    p = bsub.add_parser("soak-plot", help="re-plot soak results (JSON) side by side: RSS, cycle p50/p99, load",
                        description="One column per soak JSON (bench soak --json): every node's RSS, the "
                        "controller's cycle p50/p99 per sample period and the machine's load average.")
    p.add_argument("json", type=Path, nargs="+", help="soak results written by bench soak --json")
    p.add_argument("--out", type=Path, required=True, help="the PNG")
    p.add_argument("--table", type=Path, default=None,
                   help="also write the summary and RSS tables (Markdown, with the load in the drift windows) here")
    p.set_defaults(func=run_soak_plot)
    r = bsub.add_parser("recorder", help="bag_recorder throughput: 10 topics at 100 Hz + 1 at 1 kHz, loss, CPU, "
                        "write latency, the rate where it breaks", description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("--seconds", type=positive_float, default=120.0, help="length of the stated-rate run")
    r.add_argument("--steps", type=lambda t: [float(v) for v in t.split(",") if v.strip()], default=[2, 4, 8, 16],
                   help="rate multipliers of the step-up runs after it (comma-separated; '' : none)")
    r.add_argument("--step-seconds", type=positive_float, default=20.0, help="length of each step-up run")
    r.add_argument("--marker-points", type=int, default=600, help="points per MarkerArray message (20 strips)")
    r.add_argument("--compression", choices=("none", "zstd", "lz4"), default="zstd",
                   help="the recorder's chunk compression (up --record uses zstd)")
    r.add_argument("--out", type=Path, default=None, help="folder for the bags (default: a temporary one, removed)")
    r.add_argument("--json", type=Path, default=None)
    r.set_defaults(func=run_recorder)


def _write(doc: dict, path: Path | None) -> None:
    if path:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(doc, indent=1) + "\n")
        print(f"bench: wrote {path}")


def run_soak(args: argparse.Namespace) -> int:
    import time

    from dpm_ros.provenance import command_line, git_commit
    from dpm_ros.soak.plots import plot_soak
    from dpm_ros.soak.soak import SoakConfig, summary_lines
    from dpm_ros.soak.soak import run_soak as soak

    cfg = SoakConfig(minutes=args.minutes, mode=args.mode, track=args.track, controller=args.controller,
                     sample_s=args.sample_s, sets=list(args.set))
    out = args.out or Path("runs/soak") / f"{args.mode}-{time.strftime('%Y%m%d-%H%M%S')}"
    res = soak(cfg, out)
    res["command"], res["git"] = command_line(), git_commit()
    for line in summary_lines(res):
        print(line)
    _write(res, args.json)
    plot = args.plot or (args.json.with_suffix(".png") if args.json else out / "soak.png")
    print(f"bench: wrote {plot_soak(res, plot)}")
    return 0 if res["pass"]["all"] else 1


def run_recorder(args: argparse.Namespace) -> int:
    from dpm_ros.provenance import command_line, git_commit
    from dpm_ros.soak.recorder_bench import BenchConfig, run_bench, summary_lines

    cfg = BenchConfig(seconds=args.seconds, steps=list(args.steps), step_seconds=args.step_seconds,
                      marker_points=args.marker_points, compression=args.compression)
    res = run_bench(cfg, args.out)
    res["command"], res["git"] = command_line(), git_commit()
    for line in summary_lines(res):
        print(line)
    _write(res, args.json)
    return 0 if res["pass"] else 1


def run_soak_plot(args: argparse.Namespace) -> int:
    from dpm_ros.soak.plots import plot_soaks

    results = []
    for path in args.json:
        try:
            doc = json.loads(path.read_text())
        except (OSError, ValueError) as err:
            print(f"bench soak-plot: cannot read {path} ({type(err).__name__}: {err})")
            return 2
        if not isinstance(doc, dict) or not {"samples", "config", "windows", "pass"} <= set(doc):
            print(f"bench soak-plot: {path} is not a soak result (bench soak --json)")
            return 2
        results.append(doc)
    print(f"bench: wrote {plot_soaks(results, args.out)}")
    if args.table:
        from dpm_ros.soak.report import tables

        args.table.parent.mkdir(parents=True, exist_ok=True)
        args.table.write_text(tables(results))
        print(f"bench: wrote {args.table}")
    return 0
