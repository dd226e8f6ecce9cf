"""Planar heading ↔ quaternion, without ROS: the arithmetic the odometry message carries.

The nodes build ``geometry_msgs/Quaternion`` from :func:`yaw_to_quaternion_zw` and read it back
with :func:`quaternion_to_yaw`; in-process runs pass headings through :func:`as_transmitted` so a
controller sees the very same float as over the graph.
"""

from __future__ import annotations

import math


def yaw_to_quaternion_zw(yaw: float) -> tuple[float, float]:
    """(z, w) of the rotation about +z by ``yaw`` [rad] (x = y = 0)."""
    half = 0.5 * yaw
    return math.sin(half), math.cos(half)


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """Yaw [rad, (−π, π]] of a quaternion (full formula, so tilted inputs give their heading);
    NaN when a component is not finite (atan2 would turn an infinite one into a finite heading)."""
    if not all(math.isfinite(v) for v in (x, y, z, w)):
        return math.nan
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def as_transmitted(yaw: float) -> float:
    """The yaw a subscriber recovers from odometry carrying ``yaw``."""
    z, w = yaw_to_quaternion_zw(yaw)
    return quaternion_to_yaw(0.0, 0.0, z, w)
