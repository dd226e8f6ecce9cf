"""``dpm-ros``: one entry point for simulation runs, the demo and benchmarks.

Each subcommand lives in its own module exposing ``add_parser(subparsers)`` (which sets
``func``) so later features plug in without touching this file's logic.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from dpm_ros import __version__
from dpm_ros.cli import bag, bench, calibrate, collect, demo, evaluate, experiment, profile_drive, sim, train, up

SUBCOMMANDS = (sim, demo, up, experiment, profile_drive, bench, bag, collect, train, calibrate, evaluate)


class CliError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dpm-ros",
        description="Deep Pacejka Model + risk-aware SMPPI on ROS 2: simulation, demo, benchmarks.",
    )
    parser.add_argument("--version", action="version", version=f"dpm-ros {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in SUBCOMMANDS:
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)   # for provenance (results record their command)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("dpm-ros: interrupted", file=sys.stderr)
        return 130
    except (ValueError, OSError, RuntimeError) as err:
        print(f"dpm-ros {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
