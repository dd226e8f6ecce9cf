"""One time representation for in-process runs and ROS messages, so both compute the same floats.

Message stamps are integer (sec, nanosec); every consumer converts them back to float seconds with
:func:`stamp_to_seconds`.  In-process runs pass their times through the same round trip, which is
what makes a lockstep graph run and an in-process run agree bit for bit.
"""

from __future__ import annotations

import math


def seconds_to_stamp(t: float) -> tuple[int, int]:
    """Float seconds -> (sec, nanosec), rounding to the nearest nanosecond."""
    if not math.isfinite(t):
        raise ValueError(f"time must be finite, got {t}")
    ns = round(t * 1e9)
    return ns // 1_000_000_000, ns % 1_000_000_000


def stamp_to_seconds(sec: int, nanosec: int) -> float:
    """(sec, nanosec) -> float seconds."""
    return (sec * 1_000_000_000 + nanosec) * 1e-9


def quantize(t: float) -> float:
    """``t`` as a consumer of its message stamp sees it."""
    return stamp_to_seconds(*seconds_to_stamp(t))
