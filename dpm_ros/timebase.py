"""One time representation for in-process runs and ROS messages: integer nanoseconds.

Stamps travel as integer (sec, nanosec); every consumer works in integer nanoseconds and forms
float seconds only as ``ns * 1e-9`` or ``(ns - ns0) * 1e-9``.  In-process runs use the same
arithmetic, which is what makes a lockstep graph run and an in-process run agree bit for bit.
"""

from __future__ import annotations

import math

NS_PER_S = 1_000_000_000


def sec_to_ns(t: float) -> int:
    """Seconds -> integer nanoseconds (rounded)."""
    if not math.isfinite(t):
        raise ValueError(f"time must be finite, got {t}")
    return int(round(t * 1e9))


def ns_to_sec(ns: int) -> float:
    return ns * 1e-9
