"""Score a drive from what any simulator publishes: odometry (and the commands seen on the wire).

Why: an external run (``dpm-ros up --external --report``) has no ground truth and no access to our
simulator, yet must be comparable with ours: laps, lateral tracking RMSE to the centre line, mean
speed, time out of the lane and the controller's missed deadlines, all from the odometry stream
(x, y, vx with stamps) and the stamps and arrival times of the steering commands.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def laps_of(track, x: np.ndarray, y: np.ndarray) -> float:
    """Signed laps driven along a closed track (unwrapped arc length / length); 0 for open tracks."""
    if not track.closed or len(x) < 2:
        return 0.0
    s = np.asarray(track.project(x, y)[0], dtype=np.float64)
    ds = np.diff(s)
    half = 0.5 * track.length
    ds = np.where(ds < -half, ds + track.length, np.where(ds > half, ds - track.length, ds))
    return float(np.sum(ds) / track.length)


def deadline_misses(odom: Sequence[tuple[int, float]], commands: Sequence[tuple[int, float]]) -> int:
    """Odometry periods the controller did not answer in time: for each odometry message k (stamp
    t_k, arrival w_k) but the last, no steering command stamped t_k or later arrived before
    odometry k+1 did.  ``odom`` and ``commands`` are (stamp ns, wall arrival s) pairs as seen by one
    observer; counted from the first command on (start-up is not a miss).  A repeated stamp (a
    lockstep simulator's resend while it waits for the answer) is the same period: only its first
    arrival counts, so waiting for a slow plan is no miss, stepping without the answer is."""
    if not commands or len(odom) < 2:
        return 0
    first_arrival: dict[int, float] = {}
    for t_k, w_k in odom:
        first_arrival[t_k] = min(w_k, first_arrival.get(t_k, w_k))
    od = sorted(first_arrival.items(), key=lambda r: r[1])
    if len(od) < 2:
        return 0
    cmd = sorted(commands, key=lambda r: r[1])
    first = cmd[0][1]
    misses, j = 0, 0
    newest = -1                       # the newest command stamp that has arrived so far
    for (t_k, w_k), (_, w_next) in zip(od[:-1], od[1:]):
        while j < len(cmd) and cmd[j][1] < w_next:
            newest = max(newest, cmd[j][0])
            j += 1
        if w_k >= first and newest < t_k:
            misses += 1
    return misses


def score_drive(track, t_ns: Sequence[int], x: Sequence[float] | np.ndarray, y: Sequence[float] | np.ndarray,
                vx: Sequence[float] | np.ndarray,
                odom_wall: Sequence[float] = (), commands: Sequence[tuple[int, float]] | None = None) -> dict:
    """The report's numbers (see the module docstring); time out of lane sums the odometry periods
    whose state lies outside the track's lane."""
    timing = list(zip((int(v) for v in t_ns), (float(w) for w in odom_wall))) if len(odom_wall) else []
    t = np.asarray(t_ns, dtype=np.int64)
    x, y, vx = (np.asarray(a, dtype=np.float64) for a in (x, y, vx))
    if len(t) == 0:
        raise ValueError("no odometry was received: nothing to score (is the simulator publishing?)")
    order = np.argsort(t, kind="stable")
    t, x, y, vx = t[order], x[order], y[order], vx[order]
    keep = np.r_[True, np.diff(t) > 0]            # repeated stamps (resends) count once
    t, x, y, vx = t[keep], x[keep], y[keep], vx[keep]
    dt = np.diff(t) * 1e-9
    outside = np.asarray(track.is_outside(x, y), dtype=bool) if track.width is not None else np.zeros(len(x), bool)
    err = np.abs(np.asarray(track.distance_to_centerline(x, y), dtype=np.float64))
    laps = laps_of(track, x, y)
    out = {
        "track": track.name,
        "odometry_messages": int(len(t)),
        "duration_s": float((t[-1] - t[0]) * 1e-9),
        "distance_m": float(np.sum(np.hypot(np.diff(x), np.diff(y)))),
        "laps": round(laps, 3),
        "laps_completed": int(math.floor(laps + 1e-9)) if laps > 0 else 0,
        "tracking_rmse_m": float(np.sqrt(np.mean(err ** 2))),
        "max_lateral_error_m": float(np.max(err)),
        "mean_speed_mps": float(np.sum(vx[:-1] * dt) / np.sum(dt)) if dt.size and np.sum(dt) > 0 else float(vx[0]),
        "max_speed_mps": float(np.max(vx)),
        "time_out_of_lane_s": float(np.sum(dt[outside[:-1]])) if dt.size else 0.0,
        "left_lane": bool(outside.any()),
        "deadline_misses": deadline_misses(timing, commands) if timing and commands is not None else None,
    }
    return out


def format_score(s: dict) -> str:
    misses = "n/a" if s.get("deadline_misses") is None else s["deadline_misses"]
    return (f"{s['laps']:.2f} laps ({s['laps_completed']} completed), tracking RMSE {s['tracking_rmse_m']:.2f} m, "
            f"mean speed {s['mean_speed_mps']:.2f} m/s, {s['time_out_of_lane_s']:.1f} s out of lane, "
            f"{misses} deadline misses over {s['duration_s']:.1f} s")
