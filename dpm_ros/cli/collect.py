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
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dpm_ros.driving.campaign import plan_summary, training_campaign, validation_campaign
    from dpm_ros.experiments.collect import collect

    if args.validation:
        kw = {"max_episode": args.max_episode_s} if args.max_episode_s else {}
        plan = validation_campaign(minutes=args.minutes or 4.0, seed=1 if args.seed is None else args.seed, **kw)
    else:
        kw = {"max_episode": args.max_episode_s} if args.max_episode_s else {}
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
    out = collect(plan, args.out, compression=args.compression)
    print(f"wrote {len(plan)} bags and {out / 'campaign.yaml'}")
    return 0
