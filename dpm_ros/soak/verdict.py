"""The soak's pass lines, as plain functions of the samples (no ROS).

* RSS: every node's resident memory grows at most ``max_growth_pct`` from the sample at the end
  of the warm-up (minute 5 of an hour; ``warmup_s``, scaled for shorter runs) to the last sample.
* Cycle p99: the controller's cycle-time p99 of the last window within ``max_drift_pct`` (either
  way) of the first window's (10 min of an hour; ``window_s``, scaled).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

HOUR_S = 3600.0


MIN_WARMUP_S = 30.0     # a node's first half minute (imports, numba/torch warm-up) is no leak, however short the run


def scaled_windows(duration_s: float) -> tuple[float, float]:
    """(warm-up, drift window) [s]: minute 5 and 10 minutes of an hour, the same fractions when shorter
    (the warm-up at least ``MIN_WARMUP_S``, at most half the run)."""
    warmup = min(300.0, max(MIN_WARMUP_S, duration_s * 300.0 / HOUR_S), duration_s / 2)
    return warmup, min(600.0, duration_s * 600.0 / HOUR_S)


def rss_growth(samples: Sequence[tuple[float, float]], warmup_s: float) -> dict[str, float | None]:
    """``samples``: (seconds since the start, RSS MB) of one node.  Growth from the first sample at or
    after ``warmup_s`` to the last one, in %."""
    after = [s for s in samples if s[0] >= warmup_s]
    if len(after) < 2:
        return {"from_s": None, "to_s": None, "from_mb": None, "to_mb": None, "growth_pct": None}
    (t0, a), (t1, b) = after[0], after[-1]
    return {"from_s": round(t0, 1), "to_s": round(t1, 1), "from_mb": round(a, 2), "to_mb": round(b, 2),
            "growth_pct": round(100.0 * (b - a) / a, 3) if a > 0 else None}


def p99_drift(cycles: Sequence[tuple[float, float]], duration_s: float, window_s: float) -> dict[str, float | None]:
    """``cycles``: (seconds since the start, cycle ms).  p99 of [0, w) and of (duration - w, duration]."""
    t = np.array([c[0] for c in cycles], dtype=float)
    v = np.array([c[1] for c in cycles], dtype=float)
    first = v[t < window_s]
    last = v[t > duration_s - window_s]
    if len(first) < 10 or len(last) < 10:
        return {"first_p99_ms": None, "last_p99_ms": None, "drift_pct": None, "first_n": len(first),
                "last_n": len(last)}
    a, b = float(np.percentile(first, 99)), float(np.percentile(last, 99))
    return {"first_p99_ms": round(a, 3), "last_p99_ms": round(b, 3), "drift_pct": round(100.0 * (b - a) / a, 3),
            "first_n": len(first), "last_n": len(last)}


def percentiles(values: Sequence[float]) -> tuple[float | None, float | None]:
    if not len(values):
        return None, None
    a = np.asarray(values, dtype=float)
    return round(float(np.percentile(a, 50)), 3), round(float(np.percentile(a, 99)), 3)
