"""``dpm-ros bag``: record, play, inspect and repair rosbag2-compatible MCAP bags.

``record`` and ``play`` run the ``bag_recorder`` / ``bag_player`` node in this process (on the
ROS domain of the environment: set ``ROS_DOMAIN_ID`` and ``ROS_AUTOMATIC_DISCOVERY_RANGE`` as for
any node); Ctrl-C stops them cleanly, and the recorder finalizes the bag.  ``info`` and ``repair``
need no ROS.  Bad input (wrong path, damaged bag, missing ``metadata.yaml``) is one line on stderr
and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from dpm_ros.cli.common import positive_float

_DOC_RECORD = "record topics into a bag directory (Ctrl-C finalizes it)"
_DOC_PLAY = "publish a bag with its original timing"
_DOC_INFO = "files, duration, topics, types and counts of a bag (like ros2 bag info)"
_DOC_REPAIR = "make a bag whose recording was killed readable again (summary + metadata.yaml)"


def _non_negative_float(text: str) -> float:
    v = float(text)
    if not v >= 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return v


def _non_negative_int(text: str) -> int:
    v = int(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return v


def _size(text: str) -> int:
    """Bytes, with an optional K/M/G suffix (powers of 1024)."""
    t = text.strip().upper().removesuffix("B").removesuffix("I")
    factor = 1
    if t and t[-1] in "KMG":
        factor = 1024 ** ("KMG".index(t[-1]) + 1)
        t = t[:-1]
    try:
        v = int(float(t) * factor)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a size: {text} (bytes, or with K/M/G)") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return v


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bag", help="record, play, inspect and repair MCAP bags", description=__doc__)
    bsub = p.add_subparsers(dest="bag", metavar="ACTION")

    r = bsub.add_parser("record", help=_DOC_RECORD, description=_DOC_RECORD)
    r.add_argument("topics", nargs="*", help="topics to record (default: all topics of the graph)")
    r.add_argument("-o", "--output", default="", help="bag directory (default rosbag2_<date>-<time>)")
    r.add_argument("-x", "--exclude", action="append", default=[], metavar="TOPIC",
                   help="do not record this topic or glob pattern (repeatable)")
    r.add_argument("--include-hidden", action="store_true", help="with no topics given, record hidden ones too")
    r.add_argument("--compression", choices=("none", "zstd", "lz4"), default="none", help="chunk compression")
    r.add_argument("--chunk-size", type=_size, default=None, help="bytes per chunk (K/M/G suffixes)")
    r.add_argument("--max-bag-size", type=_size, default=0, help="split after this many bytes (0: never)")
    r.add_argument("--max-bag-duration", type=_non_negative_float, default=0.0,
                   help="split after this many seconds of log time (0: never)")
    r.add_argument("--discovery-period", type=positive_float, default=None, help="graph scan period [s]")
    r.add_argument("--use-sim-time", action="store_true", help="log times from /clock")
    r.add_argument("--ros-args", dest="ros_args", nargs=argparse.REMAINDER, default=[],
                   help="further ROS arguments (-p name:=value, -r from:=to ...)")
    r.set_defaults(func=run_record)

    pl = bsub.add_parser("play", help=_DOC_PLAY, description=_DOC_PLAY)
    pl.add_argument("bag_path", metavar="BAG", help="bag directory or .mcap file")
    pl.add_argument("-r", "--rate", type=positive_float, default=1.0, help="speed factor")
    pl.add_argument("--start-offset", type=_non_negative_float, default=0.0, help="skip this many seconds")
    pl.add_argument("-l", "--loop", action="store_true", help="start over at the end")
    pl.add_argument("--topics", nargs="+", default=[], metavar="TOPIC", help="play only these topics")
    pl.add_argument("-x", "--exclude", action="append", default=[], metavar="TOPIC",
                    help="do not play this topic or glob pattern (repeatable)")
    pl.add_argument("--remap", action="append", default=[], metavar="FROM:=TO", help="rename a topic")
    pl.add_argument("--clock", nargs="?", type=positive_float, const=40.0, default=None, metavar="HZ",
                    help="publish /clock from the bag's time (default 40 Hz)")
    pl.add_argument("--wait-for-subscribers", type=_non_negative_int, default=0, metavar="N",
                    help="start once every topic has N subscribers")
    pl.add_argument("--wait-timeout", type=_non_negative_float, default=0.0,
                    help="play anyway after this many seconds of waiting (0: wait forever)")
    pl.add_argument("--ros-args", dest="ros_args", nargs=argparse.REMAINDER, default=[],
                    help="further ROS arguments (-p name:=value, -r from:=to ...)")
    pl.set_defaults(func=run_play)

    i = bsub.add_parser("info", help=_DOC_INFO, description=_DOC_INFO)
    i.add_argument("bag_path", metavar="BAG", help="bag directory or .mcap file")
    i.set_defaults(func=run_info)

    rp = bsub.add_parser("repair", help=_DOC_REPAIR, description=_DOC_REPAIR)
    rp.add_argument("bag_path", metavar="BAG", help="bag directory")
    rp.set_defaults(func=run_repair)

    p.set_defaults(func=lambda a: (p.print_help(), 0)[1])


def _error(action: str, message: Any) -> int:
    print(f"dpm-ros bag {action}: error: {' '.join(str(message).split())}", file=sys.stderr)
    return 2


def _param_args(params: dict[str, Any]) -> list[str]:
    from dpm_ros.graph.processes import format_param_value

    out: list[str] = []
    for key, value in params.items():
        if isinstance(value, (list, tuple)) and not value:
            continue  # the default is the empty list; -p cannot pass one
        out += ["-p", f"{key}:={format_param_value(value)}"]
    return out


def _ros_args(extra: Sequence[str]) -> list[str]:
    extra = list(extra)
    if extra and extra[0] == "--ros-args":
        extra = extra[1:]
    return extra


def run_record(args: argparse.Namespace) -> int:
    from dpm_ros.nodes import bag_recorder

    params: dict[str, Any] = {
        "output": args.output,
        "topics": list(args.topics),
        "exclude": list(args.exclude),
        "include_hidden": bool(args.include_hidden),
        "compression": args.compression,
        "max_bag_size": int(args.max_bag_size),
        "max_bag_duration": float(args.max_bag_duration),
        "use_sim_time": bool(args.use_sim_time),
    }
    if args.chunk_size is not None:
        params["chunk_size"] = int(args.chunk_size)
    if args.discovery_period is not None:
        params["discovery_period"] = float(args.discovery_period)
    if not params["output"]:
        params.pop("output")
    argv = ["bag_recorder", "--ros-args", *_param_args(params), *_ros_args(args.ros_args)]
    return bag_recorder.main(argv)


def run_play(args: argparse.Namespace) -> int:
    from dpm_ros.bag import BagError, BagReader

    try:  # check the bag here, for a plain one-line error instead of a node log line
        with BagReader(args.bag_path) as bag:
            problems = bag.problems
            topics = bag.topics()
    except BagError as err:
        return _error("play", err)
    if problems:
        return _error("play", problems[0])
    unknown = [t for t in args.topics if t not in topics]
    if unknown:
        return _error("play", f"topic {unknown[0]} is not in {args.bag_path} (it has: {', '.join(sorted(topics))})")
    for rule in args.remap:
        if ":=" not in rule:
            return _error("play", f"remap rule {rule!r} is not of the form from:=to")

    from dpm_ros.nodes import bag_player
    from dpm_ros.nodes.bag_recorder import excluded, message_class
    from dpm_ros.nodes.errors import NodeConfigError

    selected = [t for name, t in sorted(topics.items()) if (not args.topics or name in args.topics)
                and not excluded(name, args.exclude) and t.message_count]
    reasons = []
    for t in selected:
        try:
            message_class(t.type)
        except NodeConfigError as err:
            reasons.append(f"{t.name}: {err}")
    if not selected:
        return _error("play", f"nothing to play in {args.bag_path}: no messages on the selected topics")
    if len(reasons) == len(selected):
        return _error("play", f"nothing to play in {args.bag_path}: {reasons[0]}")

    params: dict[str, Any] = {
        "bag": str(args.bag_path),
        "rate": float(args.rate),
        "start_offset": float(args.start_offset),
        "loop": bool(args.loop),
        "topics": list(args.topics),
        "exclude": list(args.exclude),
        "remap": list(args.remap),
        "publish_clock": args.clock is not None,
        "wait_for_subscribers": int(args.wait_for_subscribers),
        "wait_timeout": float(args.wait_timeout),
    }
    if args.clock is not None:
        params["clock_rate"] = float(args.clock)
    argv = ["bag_player", "--ros-args", *_param_args(params), *_ros_args(args.ros_args)]
    return bag_player.main(argv)


def run_info(args: argparse.Namespace) -> int:
    from dpm_ros.bag import BagError, BagReader
    from dpm_ros.bag.info import summary

    try:
        with BagReader(args.bag_path) as bag:
            print(summary(bag))
            problems = bag.problems
    except BagError as err:
        return _error("info", err)
    sys.stdout.flush()
    for line in problems:
        _error("info", line)
    return 2 if problems else 0


def run_repair(args: argparse.Namespace) -> int:
    from dpm_ros.bag import BagError, repair

    try:
        report = repair(args.bag_path)
    except BagError as err:
        return _error("repair", err)
    except OSError as err:
        return _error("repair", f"{err.filename or args.bag_path}: {err.strerror or err}")
    for line in report.lines():
        print(line)
    return 0
