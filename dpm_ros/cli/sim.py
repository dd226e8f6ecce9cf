"""``dpm-ros sim``: an in-process simulator run (no ROS) driven by a scripted profile via the PI."""

from __future__ import annotations

import argparse
from pathlib import Path

from dpm_ros.cli.common import add_track_args, load_track_from_args, positive_float


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sim", help="run the vehicle simulator in-process with a scripted profile",
                       description=__doc__)
    add_track_args(p)
    p.add_argument("--profile", default="demo", help="profile name in config/profiles or a YAML path")
    p.add_argument("--duration", type=positive_float, default=None,
                   help="simulated seconds (default: the profile's length)")
    p.add_argument("--vehicle", default=None, help="vehicle YAML (default: config/vehicle.yaml)")
    p.add_argument("--csv", type=Path, default=None, help="write the per-step log as CSV")
    p.add_argument("--plot", type=Path, default=None, help="write a trajectory/speed PNG")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import time

    from dpm_ros.control.pi import load_pi_gains
    from dpm_ros.control.profile import load_profile
    from dpm_ros.experiments.drive_log import format_summary
    from dpm_ros.experiments.scripted_drive import ScriptedDriveConfig, run_scripted_drive
    from dpm_ros.vehicle import load_vehicle_params

    profile = load_profile(args.profile)
    track = load_track_from_args(args)
    cfg = ScriptedDriveConfig(track=track, profile=profile, duration=args.duration or profile.duration,
                              params=load_vehicle_params(args.vehicle), gains=load_pi_gains())
    t0 = time.perf_counter()
    log = run_scripted_drive(cfg, progress=True)
    wall = time.perf_counter() - t0
    print(f"in-process run: track={track.name} profile={profile.name} ({wall:.2f} s wall)")
    print(format_summary(log.summary()))
    if args.csv:
        print(f"log: {log.write_csv(args.csv)}")
    if args.plot:
        from dpm_ros.experiments.plots import plot_drive

        print(f"plot: {plot_drive(log, track, args.plot)}")
    return 0
