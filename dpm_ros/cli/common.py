"""Argument helpers shared by subcommands."""

from __future__ import annotations

import argparse
import math


def add_track_args(p: argparse.ArgumentParser, default: str = "flat_ground") -> None:
    p.add_argument("--track", default=default,
                   help="track name from config/tracks (circle, six_corner, racetrack_790, flat_ground) or a YAML path")
    p.add_argument("--mu", type=float, default=None, help="road friction everywhere (default: the track's)")
    p.add_argument("--corner-mu", type=lambda s: [float(v) for v in s.split(",")], default=None,
                   help="comma-separated friction per corner patch (six_corner: 6 values)")


def positive_float(text: str) -> float:
    v = float(text)
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return v


def load_track_from_args(args: argparse.Namespace):
    from dpm_ros.track import load_track

    return load_track(args.track, mu=args.mu, corner_mu=args.corner_mu)


DATASET_CACHE = ".cache/datasets"


def add_cache_dir_arg(p: argparse.ArgumentParser) -> None:
    """``--cache-dir``: the dataset cache keyed by the bag files' hash; '' disables it.

    Kept a string: argparse's ``type=Path`` turns '' into Path('.'), the current folder.
    """
    p.add_argument("--cache-dir", default=DATASET_CACHE,
                   help=f"dataset cache keyed by the bag files' hash (default {DATASET_CACHE}; '' to disable)")


def cache_dir_of(args: argparse.Namespace) -> str | None:
    return args.cache_dir if args.cache_dir else None
