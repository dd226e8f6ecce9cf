"""``dpm-ros collect``: the paper's training-data campaign (or the validation drive) over the ROS graph.

Runs vehicle_simulator (lockstep), pi_controller, maneuver_driver and bag_recorder as separate
processes, one bag per episode, faster than real time; deterministic for a seed.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from dpm_ros.cli.common import positive_float


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("collect", help="record the training (or validation) campaign as bags", description=__doc__)
    p.add_argument("--out", type=Path, required=True, help="new folder for the bags (e.g. bags/train)")
    p.add_argument("--minutes", type=positive_float, default=None,
                   help="simulated minutes (training default 70, validation default 4)")
    p.add_argument("--seed", type=int, default=None, help="campaign seed (training default 0, validation 1)")
    p.add_argument("--validation", action="store_true",
                   help="the unseen-friction validation drive: six_corner with corner μ 0.45…0.95, rest 1.0")
    p.add_argument("--max-episodes", type=int, default=None, help="record only the first N episodes of the plan")
    p.add_argument("--max-episode-s", type=positive_float, default=None,
                   help="longest episode [s] (training default 90, validation 120)")
    p.add_argument("--mu-levels", type=lambda t: [float(v) for v in t.split(",")], default=None,
                   help="training friction levels (default 0.4,0.5,...,1.0)")
    p.add_argument("--compression", choices=("none", "zstd", "lz4"), default="zstd", help="MCAP chunk compression")
    p.add_argument("--dry-run", action="store_true", help="print the plan and exit")
    p.add_argument("--external", action="store_true",
                   help="drive YOUR simulator (already running) over the topics of --interface; default "
                        "maneuvers slide,random, default 20 minutes; friction is your simulator's")
    p.add_argument("--interface", type=Path, default=None, help="topic contract YAML (with --external)")
    p.add_argument("--surface", default=None,
                   help="with --external: your label of the road being driven (e.g. dry, wet; default ext); "
                        "episode names become 000_slide_<surface>")
    p.add_argument("--maneuvers", type=lambda t: [v for v in t.split(",") if v], default=None,
                   help="maneuvers to drive (default: all four; with --external slide,random)")
    p.add_argument("--v-max", type=positive_float, default=None, help="highest v_des [m/s] (default 40 km/h)")
    p.add_argument("--sensing", default="ideal",
                   help="odometry sensing preset of the simulator (config/sensing.yaml: ideal, rtk_ins, consumer_ins, "
                        "wheel_imu_ekf, or file.yaml[:name]): record what a car with that state estimator sees "
                        "(ground truth stays exact; msg_docs/sensing.md)")
    p.add_argument("--sensing-seed", type=int, default=0, help="seed of the sensing model (+ the episode index)")
    p.set_defaults(func=run)


def _plan_options(args: argparse.Namespace) -> dict:
    """Campaign keyword arguments given on the command line (episode length, maneuvers, v_max)."""
    kw = {"max_episode": args.max_episode_s} if args.max_episode_s else {}
    if args.maneuvers:
        kw["maneuvers"] = args.maneuvers
    if args.v_max:
        kw["v_max"] = args.v_max
    return kw


def run(args: argparse.Namespace) -> int:
    from dpm_ros.driving.campaign import plan_summary, training_campaign, validation_campaign
    from dpm_ros.experiments.collect import collect

    if args.external:
        return run_external(args)
    if args.surface:
        raise ValueError("--surface labels an --external recording; our campaign's episodes are named by μ")
    if args.sensing != "ideal":
        from dpm_ros.vehicle.sensing import load_sensing

        load_sensing(args.sensing)                      # a bad preset fails now, in one line
    if args.validation:
        kw = {"max_episode": args.max_episode_s} if args.max_episode_s else {}
        plan = validation_campaign(minutes=args.minutes or 4.0, seed=1 if args.seed is None else args.seed, **kw)
    else:
        kw = _plan_options(args)
        if args.mu_levels:
            kw["mu_levels"] = args.mu_levels
        plan = training_campaign(minutes=args.minutes or 70.0, seed=0 if args.seed is None else args.seed, **kw)
    if args.max_episodes is not None:
        plan = plan[: max(0, args.max_episodes)]
    summary = plan_summary(plan)
    print(f"collect: {len(plan)} episodes, {summary['total'] / 60:.1f} simulated minutes -> {args.out}")
    if args.dry_run:
        for ep in plan:
            print(f"  {ep.name:<28} {ep.track:<12} {ep.duration:6.1f} s  seed {ep.seed}")
        return 0
    if args.sensing != "ideal":
        print(f"collect: odometry as the sensing preset '{args.sensing}' reports it (seed {args.sensing_seed})")
    out = collect(plan, args.out, compression=args.compression, sensing=args.sensing, sensing_seed=args.sensing_seed)
    print(f"wrote {len(plan)} bags and {out / 'campaign.yaml'}")
    return 0


def run_external(args: argparse.Namespace) -> int:
    from dpm_ros.driving.campaign import external_campaign, plan_summary
    from dpm_ros.experiments.collect_external import collect_external
    from dpm_ros.graph.env import session_env
    from dpm_ros.graph.stack import StackSettings, interface_of

    if args.validation or args.mu_levels:
        raise ValueError("--external: friction is your simulator's; --validation / --mu-levels do not apply")
    if args.sensing != "ideal":
        raise ValueError("--external: the odometry is your simulator's (or your estimator's); --sensing does not apply")
    plan = external_campaign(minutes=args.minutes or 20.0, seed=0 if args.seed is None else args.seed,
                             surface=args.surface or "ext", **_plan_options(args))
    if args.max_episodes is not None:
        plan = plan[: max(0, args.max_episodes)]
    settings = StackSettings(interface=str(args.interface or ""), external=True)
    iface = interface_of(settings)
    summary = plan_summary(plan)
    print(f"collect --external: {len(plan)} episodes, {summary['total'] / 60:.1f} minutes of your simulator's time "
          f"-> {args.out}; odometry on {iface.topics['odom'].absolute}, ROS_DOMAIN_ID={session_env()['ROS_DOMAIN_ID']}")
    if args.dry_run:
        for ep in plan:
            print(f"  {ep.name:<28} {ep.duration:6.1f} s  seed {ep.seed}")
        return 0
    out = collect_external(plan, args.out, settings, compression=args.compression)
    print(f"wrote {len(plan)} bags and {out / 'campaign.yaml'}")
    return 0
