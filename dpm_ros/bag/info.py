"""``dpm-ros bag info``: a bag's files, size, duration, times and topics, laid out like ``ros2 bag info``."""

from __future__ import annotations

import datetime as dt

from dpm_ros.bag.metadata import NO_START_NS
from dpm_ros.bag.reader import BagReader

_LABEL = 19  # width of the label column, as in ros2 bag info


def format_size(n: int) -> str:
    size = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if size < 1024 or unit == "TiB":
            return f"{int(size)} {unit}" if unit == "B" else f"{size:.1f} {unit}"
        size /= 1024
    return f"{n} B"  # pragma: no cover


def format_time(ns: int) -> str:
    """``Dec 13 2025 09:18:00.123456789 (1765617480.123456789)`` in local time."""
    sec, frac = divmod(int(ns), 1_000_000_000)
    try:
        stamp = dt.datetime.fromtimestamp(sec).strftime("%b %d %Y %H:%M:%S")
    except (OverflowError, OSError, ValueError):
        stamp = "?"
    return f"{stamp}.{frac:09d} ({sec}.{frac:09d})"


def format_duration(ns: int) -> str:
    sec, frac = divmod(int(ns), 1_000_000_000)
    return f"{sec}.{frac:09d}s"


def _row(label: str, value: str) -> str:
    return f"{label + ':':<{_LABEL}}{value}"


def summary(bag: BagReader) -> str:
    """The info text of an open bag (counts are what the files actually hold)."""
    meta = bag.readable
    files = bag.files
    lines = [_row("Files", files[0].name if files else "")]
    lines += [" " * _LABEL + f.name for f in files[1:]]
    lines.append(_row("Bag size", format_size(sum(s.size for s in bag.scans))))
    lines.append(_row("Storage id", meta.storage_identifier))
    lines.append(_row("ROS Distro", bag.metadata.ros_distro or "unknown"))
    compression = sorted({s.compression for s in bag.scans if s.compression})
    lines.append(_row("Chunk compression", ", ".join(compression) or "none"))
    if meta.message_count and meta.starting_time_ns != NO_START_NS:
        lines.append(_row("Duration", format_duration(meta.duration_ns)))
        lines.append(_row("Start", format_time(meta.starting_time_ns)))
        lines.append(_row("End", format_time(meta.starting_time_ns + meta.duration_ns)))
    else:
        lines.append(_row("Duration", format_duration(0)))
    lines.append(_row("Messages", str(meta.message_count)))
    topics = sorted(bag.topics().values(), key=lambda t: t.name)
    width = max((len(t.name) for t in topics), default=0)
    type_width = max((len(t.type) for t in topics), default=0)
    rows = [f"Topic: {t.name:<{width}} | Type: {t.type:<{type_width}} | Count: {t.message_count} | "
            f"Serialization Format: {t.serialization_format}" for t in topics]
    lines.append(_row("Topic information", rows[0] if rows else "none"))
    lines += [" " * _LABEL + r for r in rows[1:]]
    return "\n".join(lines)
