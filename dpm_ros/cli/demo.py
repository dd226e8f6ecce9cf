"""``dpm-ros demo``: the main job — DPM-R drives the circular track at μ = 0.5 over the ROS graph.

Starts vehicle_simulator (lockstep), pi_controller, dpm_estimator, smppi_controller (the shipped
DPM, risk-aware v_ref) and bag_recorder as separate processes, drives 2 laps (or until the car
leaves the track), prints the tracking RMSE, laps completed and mean speed, and writes the bag,
the log CSV and a trajectory PNG under ``runs/demo/``.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from dpm_ros.cli.common import positive_float


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="the main job: DPM-R drives 2 laps of the circle at μ 0.5 (ROS graph)",
                       description=__doc__)
    p.add_argument("--mu", type=positive_float, default=0.5, help="road friction of the circle")
    p.add_argument("--laps", type=int, default=2, help="laps to drive")
    p.add_argument("--controller", choices=("dpmr", "dpm", "ffnn"), default="dpmr",
                   help="dpmr: DPM + risk-aware v_ref (default); dpm / ffnn: fixed v_ref")
    p.add_argument("--out", type=Path, default=Path("runs/demo"),
                   help="output folder (a previous demo's output there is replaced; anything else is refused)")
    p.add_argument("--samples", type=int, default=None, help="SMPPI samples K (default: config/smppi_controller.yaml)")
    p.set_defaults(func=run)


#: what a demo writes into --out: only a folder holding nothing else is replaced
OUTPUTS = frozenset({"bag", "logs", "drive.csv", "trajectory.png"})


def _clear_previous_output(out: Path) -> None:
    """Remove a previous demo's output folder; refuse any other existing path (e.g. ``--out .``)."""
    if not out.exists():
        return
    if not out.is_dir() or any(p.name not in OUTPUTS for p in out.iterdir()):
        raise ValueError(f"--out {out}: exists and holds more than a previous demo's output "
                         f"({', '.join(sorted(OUTPUTS))}); choose a new or empty folder")
    shutil.rmtree(out)


def run(args: argparse.Namespace) -> int:
    import time

    from dpm_ros.experiments.control_experiments import controller_params
    from dpm_ros.experiments.graph_closed_loop import GraphLoopConfig, run_graph_closed_loop
    from dpm_ros.experiments.plots import plot_closed_loop
    from dpm_ros.graph.env import describe_dds, session_env
    from dpm_ros.track import load_track

    if args.laps < 1:
        raise ValueError("--laps must be at least 1")
    _clear_previous_output(args.out)
    args.out.mkdir(parents=True)
    ctrl = controller_params(args.controller)
    if args.samples:
        ctrl["samples"] = int(args.samples)
    max_time = 60.0 * args.laps
    env = session_env()       # the user's exported DDS settings, else an isolated local domain
    print(f"demo: {args.controller.upper()} on the circle (R 20 m) at μ {args.mu:g}, {args.laps} laps, lockstep ROS graph")
    print(f"demo: DDS {describe_dds(env)}")
    t0 = time.monotonic()
    res = run_graph_closed_loop(GraphLoopConfig(track="circle", mu=args.mu, laps=args.laps, max_time=max_time,
                                                controller=ctrl, estimator={} if ctrl["risk_aware"] else None,
                                                bag=args.out / "bag", log_dir=args.out / "logs", env=env),
                                 progress=True)
    wall = time.monotonic() - t0
    track = load_track("circle", mu=args.mu)
    ok = res.laps_completed >= args.laps and not res.left_track
    print(f"laps completed: {res.laps_completed}/{args.laps}{'  (left the track)' if res.left_track else ''}")
    print(f"tracking RMSE:  {res.rmse:.3f} m (distance to the R = 20 m centre line)")
    print(f"mean speed:     {res.mean_speed:.2f} m/s  (friction limit √(μgR) = {(args.mu * 9.81 * 20) ** 0.5:.2f} m/s)")
    print(f"wall time:      {wall:.0f} s for {len(res.log)} steps")
    print(f"bag:  {args.out / 'bag'}")
    print(f"log:  {res.log.write_csv(args.out / 'drive.csv')}")
    png = plot_closed_loop(res, track, args.out / "trajectory.png",
                           title=f"dpm-ros demo: {args.controller.upper()} at μ = {args.mu:g}")
    print(f"plot: {png}")
    return 0 if ok else 1
