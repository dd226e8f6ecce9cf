"""``dpm-ros``: one entry point for simulation runs, the demo and benchmarks.

Each subcommand lives in its own module exposing ``add_parser(subparsers)`` (which sets
``func``) so later features plug in without touching this file's logic.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from dpm_ros import __version__
from dpm_ros.cli import (
    bag,
    bench,
    calibrate,
    collect,
    demo,
    evaluate,
    experiment,
    generalization,
    profile_drive,
    sim,
    train,
    up,
)

SUBCOMMANDS = (sim, demo, up, experiment, profile_drive, bench, bag, collect, train, calibrate, evaluate,
               generalization)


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
    except (ValueError, OSError, RuntimeError, MemoryError) as err:
        # BagError and ModelFileError are ValueErrors; OSError/MemoryError come from user files
        return error_line(args.command, err)


def error_line(command: str, err: BaseException) -> int:
    """Print ``dpm-ros <command>: error: <one line>`` (the traceback too with ``DPM_ROS_TRACEBACK=1``); 2."""
    if os.environ.get("DPM_ROS_TRACEBACK"):
        import traceback

        traceback.print_exception(err)
    text = " ".join(str(err).split())
    if isinstance(err, OSError) and err.strerror:
        text = f"{err.filename}: {err.strerror}" if err.filename else err.strerror
    elif isinstance(err, MemoryError) or not text:
        text = f"{type(err).__name__}{': ' + text if text else ' (the input asks for more memory than there is)'}"
    print(f"dpm-ros {command}: error: {text}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
