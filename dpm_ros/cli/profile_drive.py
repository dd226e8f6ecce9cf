"""``dpm-ros profile-drive``: a scripted profile over the ROS graph (no MPC).

Starts the simulator (lockstep), the PI low-level controller and the scripted profile driver as
separate ROS processes, drives a profile, prints a summary, writes the log CSV and a PNG under
``runs/profile/``, and checks that an in-process run of the same profile gives bit-identical states.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from dpm_ros.cli.common import add_track_args, positive_float


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("profile-drive", help="the ROS graph drives a scripted steering/speed profile",
                       description=__doc__)
    add_track_args(p, default="flat_ground")
    p.add_argument("--profile", default="demo", help="profile name or YAML path")
    p.add_argument("--duration", type=positive_float, default=None, help="simulated seconds")
    p.add_argument("--out", type=Path, default=Path("runs/profile"), help="output folder")
    p.add_argument("--no-compare", action="store_true", help="skip the in-process comparison run")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dpm_ros.control.pi import load_pi_gains
    from dpm_ros.control.profile import load_profile
    from dpm_ros.experiments.drive_log import compare_logs, format_summary
    from dpm_ros.experiments.graph_drive import GraphDriveConfig, run_graph_drive
    from dpm_ros.experiments.plots import plot_drive
    from dpm_ros.experiments.scripted_drive import ScriptedDriveConfig, run_scripted_drive
    from dpm_ros.track import load_track

    profile = load_profile(args.profile)
    duration = args.duration or profile.duration
    track = load_track(args.track, mu=args.mu, corner_mu=args.corner_mu)
    print(f"profile-drive: vehicle_simulator (lockstep) + pi_controller + profile_driver on '{track.name}', "
          f"{duration:.0f} s of profile '{profile.name}'")
    run = run_graph_drive(GraphDriveConfig(track=args.track, mu=args.mu, corner_mu=args.corner_mu,
                                           profile=profile, duration=duration, log_dir=args.out / "logs"))
    log = run.log
    print(f"graph run: {len(log)} steps in {run.wall_s:.1f} s wall ({run.rt_factor:.1f} x real time)")
    print(format_summary(log.summary()))
    args.out.mkdir(parents=True, exist_ok=True)
    print(f"log:  {log.write_csv(args.out / 'drive.csv')}")
    print(f"plot: {plot_drive(log, track, args.out / 'drive.png', title='dpm-ros profile-drive (ROS graph, lockstep)')}")
    if not args.no_compare:
        ref = run_scripted_drive(ScriptedDriveConfig(track=track, profile=profile, duration=duration,
                                                     gains=load_pi_gains()))
        same, why = compare_logs(ref, log)
        print(f"in-process run of the same profile: {'bit-identical' if same else 'DIFFERENT: ' + why} "
              f"({len(log)} steps)")
        if not same:
            return 1
    return 0
