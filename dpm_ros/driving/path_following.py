"""Centre-line following for the track maneuvers: pure pursuit plus a curvature speed envelope.

Everything here works on odometry (x, y, yaw, vx) and the track geometry (centre line, width,
curvature); nothing reads friction or ground truth.  Plain NumPy/``math``, no ROS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from dpm_ros.track import Track, TrackError


def wrap_angle(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class Tracking(NamedTuple):
    """One pure-pursuit evaluation."""

    steer: float  # [rad] pure-pursuit road-wheel angle (not yet clipped)
    s: float  # [m] arc length of the car's projection on the centre line
    offset: float  # [m] signed lateral offset from the centre line, + = left
    heading_error: float  # [rad] car yaw minus centre-line heading at s
    bearing: float  # [rad] direction of the target point in the body frame (+ = left)
    outside: bool  # |offset| > width / 2 (the paper's cost map M)


@dataclass(frozen=True)
class PurePursuit:
    """Pure pursuit on a closed centre line.

    The target point lies ``lookahead(v) = clip(lookahead_min + lookahead_time * v, ..,
    lookahead_max)`` ahead of the car's projection, optionally shifted sideways by ``target_offset``
    (+ = left); the road-wheel angle is ``atan(2 L sin(alpha) / l_d)`` with alpha the bearing of the
    target in the body frame and l_d its distance.
    """

    track: Track
    wheelbase: float
    lookahead_min: float = 4.0  # [m]
    lookahead_time: float = 0.6  # [s]
    lookahead_max: float = 14.0  # [m]

    def __post_init__(self) -> None:
        if self.track.path is None or self.track.width is None:
            raise TrackError(f"{self.track.name}: a track maneuver needs a track with a centre line")

    def lookahead(self, v: float) -> float:
        return min(max(self.lookahead_min + self.lookahead_time * max(v, 0.0), self.lookahead_min),
                   self.lookahead_max)

    def __call__(self, x: float, y: float, yaw: float, v: float, target_offset: float = 0.0,
                 lookahead: float | None = None) -> Tracking:
        s_arr, off_arr = self.track.project(x, y)
        s, off = float(s_arr), float(off_arr)
        ld = self.lookahead(v) if lookahead is None else float(lookahead)
        px, py, h = (float(v_) for v_ in self.track.pose_at(s + ld))
        if target_offset:
            px -= target_offset * math.sin(h)
            py += target_offset * math.cos(h)
        _, _, h_here = self.track.pose_at(s)
        dx, dy = px - x, py - y
        cy, sy = math.cos(yaw), math.sin(yaw)
        x_l = cy * dx + sy * dy
        y_l = -sy * dx + cy * dy
        alpha = math.atan2(y_l, x_l)
        dist = max(math.hypot(x_l, y_l), 1e-6)
        # a target behind the car (after a spin) asks for full lock toward it, not for sin(alpha) ~ 0
        alpha_c = min(max(alpha, -0.5 * math.pi), 0.5 * math.pi)
        steer = math.atan2(2.0 * self.wheelbase * math.sin(alpha_c), dist)
        outside = abs(off) > 0.5 * float(self.track.width)
        return Tracking(steer, s, off, wrap_angle(yaw - float(h_here)), alpha, outside)


class SpeedEnvelope:
    """Highest speed along the centre line for a lateral-acceleration budget and a braking budget.

    ``v_allowed(s, v, a_lat, a_brake)``: the minimum over the next ``horizon`` metres of
    ``sqrt(a_lat / |kappa(s')| + 2 a_brake max(0, s' - s - v * preview))`` — the speed from which the
    car can still brake (at ``a_brake``) to the corner speed ``sqrt(a_lat / |kappa|)`` of every point
    ahead, with ``preview`` seconds of reaction (the PI's and the brakes' lag).
    """

    def __init__(self, track: Track, spacing: float = 0.5, horizon: float = 70.0, preview: float = 0.6) -> None:
        if track.path is None:
            raise TrackError(f"{track.name}: flat ground has no centre line")
        self.length = float(track.length)
        n = max(8, int(math.ceil(self.length / spacing)))
        self.spacing = self.length / n
        s = np.arange(n) * self.spacing
        # the curvature of the pieces a sample interval touches (the fillet ends are caught)
        k0 = track.path.pose_at(s)[3]
        k1 = track.path.pose_at(s + 0.999 * self.spacing)[3]
        self.kappa_signed = np.where(np.abs(k1) > np.abs(k0), k1, k0)
        self.kappa = np.abs(self.kappa_signed)
        self.n = n
        self.window = int(math.ceil(horizon / self.spacing)) + 1
        self.preview = float(preview)
        self._ahead = np.arange(self.window) * self.spacing

    def kappa_at(self, s: float) -> float:
        """Signed curvature [1/m, + = left turn] of the sample at ``s``."""
        return float(self.kappa_signed[int(math.floor((s % self.length) / self.spacing)) % self.n])

    def curvature_ahead(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        """(distance ahead [m], |kappa| [1/m]) for the samples of the next ``horizon`` metres."""
        i0 = int(math.floor((s % self.length) / self.spacing))
        idx = (i0 + np.arange(self.window)) % self.n
        return self._ahead - ((s % self.length) - i0 * self.spacing), self.kappa[idx]

    def v_allowed(self, s: float, v: float, a_lat: float, a_brake: float) -> float:
        d, k = self.curvature_ahead(s)
        with np.errstate(divide="ignore"):
            v_corner2 = np.where(k > 1e-9, a_lat / np.maximum(k, 1e-12), np.inf)
        reach = np.maximum(d - max(v, 0.0) * self.preview, 0.0)
        return float(np.sqrt(np.min(v_corner2 + 2.0 * a_brake * reach)))
