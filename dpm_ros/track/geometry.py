"""Centre-line geometry: constant-curvature paths, filleted polygons, lane strips and projection.

A track's centre line is a :class:`Path` made of straight lines and circular arcs, so points, headings
and offset curves can be evaluated exactly at any arc length.  For projection (nearest point, arc
length and signed lateral offset) it is sampled into a dense polyline and handed to
:class:`PolylineProjector`, a numba brute-force search pruned by bounding circles of consecutive
segment groups: exact for the polyline and fast enough for 10^5 points per call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, eq=False)
class Path:
    """Chain of constant-curvature pieces (lines have ``kappa == 0``), parameterised by arc length.

    Piece ``i`` starts at arc length ``s0[i]`` at point ``(x0[i], y0[i])`` with heading ``h0[i]``
    and has curvature ``kappa[i]`` (+ = turning left) over ``seg_len[i]`` metres.
    """

    s0: np.ndarray
    seg_len: np.ndarray
    x0: np.ndarray
    y0: np.ndarray
    h0: np.ndarray
    kappa: np.ndarray
    closed: bool

    @property
    def length(self) -> float:
        """Total arc length [m]."""
        return float(self.s0[-1] + self.seg_len[-1])

    def _wrap(self, s: np.ndarray) -> np.ndarray:
        if self.closed:
            return np.mod(s, self.length)
        return np.clip(s, 0.0, self.length)

    def pose_at(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Evaluate the path at arc lengths ``s`` (wrapped on closed paths, clipped on open ones).

        Returns:
            ``(x, y, heading, kappa)`` arrays shaped like ``s``.
        """
        s = self._wrap(np.asarray(s, dtype=np.float64))
        i = np.clip(np.searchsorted(self.s0, s, side="right") - 1, 0, self.s0.size - 1)
        u = s - self.s0[i]
        h0, k = self.h0[i], self.kappa[i]
        h = h0 + k * u
        straight = np.abs(k) < 1e-12
        k_safe = np.where(straight, 1.0, k)
        dx = np.where(straight, u * np.cos(h0), (np.sin(h) - np.sin(h0)) / k_safe)
        dy = np.where(straight, u * np.sin(h0), (np.cos(h0) - np.cos(h)) / k_safe)
        return self.x0[i] + dx, self.y0[i] + dy, h, k

    def sample(self, spacing: float) -> tuple[np.ndarray, np.ndarray]:
        """Sample points at uniform arc-length steps of at most ``spacing``.

        Closed paths do not repeat the first point; open paths include both ends.

        Returns:
            ``(xy (N, 2), s (N,))``.
        """
        n = max(3, int(math.ceil(self.length / spacing - 1e-9)))
        if self.closed:
            s = np.arange(n) * (self.length / n)
        else:
            s = np.linspace(0.0, self.length, n + 1)
        x, y, _, _ = self.pose_at(s)
        return np.column_stack([x, y]), s


def _path_from_pieces(pieces: list[tuple[float, float, float, float, float]], closed: bool) -> Path:
    """Build a :class:`Path` from ``(x0, y0, h0, kappa, length)`` tuples, dropping empty pieces."""
    pieces = [p for p in pieces if p[4] > 1e-12]
    arr = np.array(pieces, dtype=np.float64).reshape(-1, 5)
    seg_len = arr[:, 4].copy()
    s0 = np.concatenate([[0.0], np.cumsum(seg_len)[:-1]])
    return Path(s0, seg_len, arr[:, 0].copy(), arr[:, 1].copy(), arr[:, 2].copy(), arr[:, 3].copy(), closed)


def circle_path(radius: float) -> Path:
    """Counter-clockwise circle of ``radius`` around the origin, starting at ``(radius, 0)``."""
    return _path_from_pieces([(radius, 0.0, math.pi / 2, 1.0 / radius, _TWO_PI * radius)], closed=True)


class FilletedPolygon(NamedTuple):
    """Result of :func:`filleted_polygon`."""

    path: Path
    corner_ranges: np.ndarray  # (n, 2) arc-length range [entry, exit] of the fillet at vertex i
    turn_angles: np.ndarray  # (n,) signed turning angle at vertex i [rad], + = left


def filleted_polygon(vertices: np.ndarray, radii: np.ndarray) -> FilletedPolygon:
    """Closed loop through ``vertices`` in order, turning through vertex ``i`` on an arc of ``radii[i]``.

    The path starts where the fillet of the last vertex ends, i.e. at the beginning of the straight
    that leads into corner 0, so corner ``i``'s fillet is the ``i``-th arc along the path.

    Args:
        vertices: ``(n, 2)`` polygon corners, n >= 3, in driving order (counter-clockwise for a
            left-turning loop; concave vertices give right-hand corners).
        radii: ``(n,)`` fillet radius per vertex [m].

    Returns:
        The path, each corner's arc-length range and its signed turning angle.

    Raises:
        ValueError: degenerate vertices or a radius whose fillet does not fit on its adjacent edges.
    """
    v = np.asarray(vertices, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
        raise ValueError(f"need at least 3 [x, y] vertices, got shape {v.shape}")
    n = v.shape[0]
    if r.shape != (n,):
        raise ValueError(f"need one radius per vertex ({n}), got {r.size}")
    if not np.all(np.isfinite(v)) or not np.all(np.isfinite(r)):
        raise ValueError("vertices and radii must be finite")
    if np.any(r <= 0):
        raise ValueError(f"radius {int(np.argmax(r <= 0))} must be > 0")
    edge = np.roll(v, -1, axis=0) - v  # edge k: v[k] -> v[k+1]
    elen = np.hypot(edge[:, 0], edge[:, 1])
    if np.any(elen < 1e-9):
        k = int(np.argmax(elen < 1e-9))
        raise ValueError(f"vertices {k} and {(k + 1) % n} coincide")
    u = edge / elen[:, None]
    phi = np.arctan2(u[:, 1], u[:, 0])
    turn = np.mod(phi - np.roll(phi, 1) + math.pi, _TWO_PI) - math.pi  # at vertex k: edge k-1 -> k
    for k in range(n):
        if abs(turn[k]) < 1e-6:
            raise ValueError(f"vertex {k} is collinear with its neighbours (no corner)")
        if abs(turn[k]) > math.pi - 1e-3:
            raise ValueError(f"vertex {k} reverses direction (turn of 180 deg)")
    tang = r * np.tan(np.abs(turn) / 2.0)  # tangent length of each fillet
    for k in range(n):
        k1 = (k + 1) % n
        if tang[k] + tang[k1] > elen[k] + 1e-9:
            raise ValueError(
                f"radius {k} ({r[k]:g} m) and/or radius {k1} ({r[k1]:g} m) too large: fillets need "
                f"{tang[k] + tang[k1]:.2f} m of the {elen[k]:.2f} m edge between vertices {k} and {k1}"
            )
    pieces = []
    for k in range(n):
        kp = k - 1  # edge leading into vertex k (python wraps -1)
        start = v[kp] + u[kp] * tang[kp]
        pieces.append((start[0], start[1], phi[kp], 0.0, max(0.0, elen[kp] - tang[kp] - tang[k])))
        entry = v[k] - u[kp] * tang[k]
        pieces.append((entry[0], entry[1], phi[kp], math.copysign(1.0 / r[k], turn[k]), r[k] * abs(turn[k])))
    straight = np.maximum(0.0, np.roll(elen, 1) - np.roll(tang, 1) - tang)  # into corner k
    arc = r * np.abs(turn)
    ends = np.cumsum(np.column_stack([straight, arc]).ravel())
    ranges = np.column_stack([ends[0::2], ends[1::2]])
    return FilletedPolygon(_path_from_pieces(pieces, closed=True), ranges, turn)


def strip_polygon(
    path: Path, s_start: float, s_end: float, left: float, right: float, spacing: float = 1.0
) -> np.ndarray:
    """Polygon covering the path between two arc lengths, ``left``/``right`` metres either side.

    On tight arcs the inner half-width is capped at 90 % of the curvature radius so the offset
    curve never folds over itself.

    Returns:
        ``(M, 2)`` vertices: left edge forwards, then right edge backwards (not repeated).
    """
    n = max(2, int(math.ceil((s_end - s_start) / spacing)) + 1)
    s = np.linspace(s_start, s_end, n)
    if path.closed:
        knots = np.concatenate([path.s0 + m * path.length for m in (-1, 0, 1)])
    else:
        knots = path.s0
    s = np.unique(np.concatenate([s, knots[(knots > s_start) & (knots < s_end)]]))
    x, y, h, k = path.pose_at(s)
    kl, kr = k[k > 1e-12], -k[k < -1e-12]
    if kl.size:
        left = min(left, 0.9 / kl.max())
    if kr.size:
        right = min(right, 0.9 / kr.max())
    nx, ny = -np.sin(h), np.cos(h)
    lft = np.column_stack([x + left * nx, y + left * ny])
    rgt = np.column_stack([x - right * nx, y - right * ny])
    return np.concatenate([lft, rgt[::-1]])


@numba.njit(cache=True)
def _scan(x, y, a, b, p0, d, seglen, best_d2, best_k, best_t):
    """Closest of segments ``a..b-1`` to ``(x, y)``, improving on the current best."""
    for k in range(a, b):
        rx = x - p0[k, 0]
        ry = y - p0[k, 1]
        t = (rx * d[k, 0] + ry * d[k, 1]) / seglen[k]
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
        ex = rx - t * seglen[k] * d[k, 0]
        ey = ry - t * seglen[k] * d[k, 1]
        d2 = ex * ex + ey * ey
        if d2 < best_d2:
            best_d2 = d2
            best_k = k
            best_t = t
    return best_d2, best_k, best_t


@numba.njit(cache=True)
def _project_kernel(px, py, p0, d, seglen, s_a, s_b, vtan, gc, gr, gstart, gcount, closed, length, out_s, out_off):
    ng = gc.shape[0]
    lb = np.empty(ng)
    for i in range(px.size):
        x = px[i]
        y = py[i]
        g0 = 0
        lbmin = np.inf
        for g in range(ng):
            v = math.sqrt((x - gc[g, 0]) ** 2 + (y - gc[g, 1]) ** 2) - gr[g]
            lb[g] = v
            if v < lbmin:
                lbmin = v
                g0 = g
        best_d2, best_k, best_t = _scan(x, y, gstart[g0], gstart[g0] + gcount[g0], p0, d, seglen, np.inf, -1, 0.0)
        for g in range(ng):
            if g != g0 and lb[g] * abs(lb[g]) < best_d2:
                best_d2, best_k, best_t = _scan(
                    x, y, gstart[g], gstart[g] + gcount[g], p0, d, seglen, best_d2, best_k, best_t
                )
        k = best_k
        t = best_t
        qx = p0[k, 0] + t * seglen[k] * d[k, 0]
        qy = p0[k, 1] + t * seglen[k] * d[k, 1]
        if t <= 0.0:
            tx, ty = vtan[k, 0], vtan[k, 1]
        elif t >= 1.0:
            tx, ty = vtan[k + 1, 0], vtan[k + 1, 1]
        else:
            tx, ty = d[k, 0], d[k, 1]
        dist = math.sqrt(best_d2)
        out_off[i] = dist if tx * (y - qy) - ty * (x - qx) >= 0.0 else -dist
        s = s_a[k] + t * (s_b[k] - s_a[k])
        if closed and s >= length:
            s -= length
        out_s[i] = s


class PolylineProjector:
    """Nearest-point projection onto a polyline, giving arc length and signed lateral offset.

    Args:
        points: ``(N, 2)`` polyline vertices (closed polylines do not repeat the first point).
        s: ``(N,)`` arc length of each vertex (e.g. the exact path arc length it was sampled at).
        closed: whether the last vertex connects back to the first.
        length: total arc length (the ``s`` of the closing vertex on closed polylines).
    """

    def __init__(self, points: np.ndarray, s: np.ndarray, closed: bool, length: float) -> None:
        pts = np.asarray(points, dtype=np.float64)
        s = np.asarray(s, dtype=np.float64)
        if closed:
            ends = np.roll(pts, -1, axis=0)
            s_b = np.append(s[1:], length)
        else:
            pts, ends, s, s_b = pts[:-1], pts[1:], s[:-1], s[1:]
        vec = ends - pts
        seglen = np.hypot(vec[:, 0], vec[:, 1])
        keep = seglen > 1e-12
        pts, ends, vec, seglen, s, s_b = pts[keep], ends[keep], vec[keep], seglen[keep], s[keep], s_b[keep]
        d = vec / seglen[:, None]
        m = d.shape[0]
        # tangent at vertex k (start of segment k); row m is the end vertex of the last segment
        vtan = np.empty((m + 1, 2))
        prev = np.roll(d, 1, axis=0) if closed else np.vstack([d[:1], d[:-1]])
        bis = prev + d
        nb = np.hypot(bis[:, 0], bis[:, 1])
        vtan[:m] = np.where(nb[:, None] > 1e-9, bis / np.maximum(nb, 1e-300)[:, None], d)
        vtan[m] = vtan[0] if closed else d[-1]
        group = max(8, int(math.sqrt(m)))
        gstart = np.arange(0, m, group, dtype=np.int64)
        gcount = np.minimum(group, m - gstart).astype(np.int64)
        gc = np.empty((gstart.size, 2))
        gr = np.empty(gstart.size)
        for g, (a, c) in enumerate(zip(gstart, gcount)):
            verts = np.vstack([pts[a : a + c], ends[a + c - 1 : a + c]])
            gc[g] = verts.mean(axis=0)
            gr[g] = np.hypot(*(verts - gc[g]).T).max() * (1 + 1e-9) + 1e-9
        self._args = (pts, d, seglen, s, s_b, vtan, gc, gr, gstart, gcount, bool(closed), float(length))

    def project(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Arc length and signed lateral offset (+ = left of the direction of travel) of points.

        Returns:
            ``(s, offset)`` arrays with the broadcast shape of ``x`` and ``y``.
        """
        x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
        shape = x.shape
        xf = np.ascontiguousarray(x.ravel())
        yf = np.ascontiguousarray(y.ravel())
        out_s = np.empty(xf.size)
        out_off = np.empty(xf.size)
        _project_kernel(xf, yf, *self._args, out_s, out_off)
        return out_s.reshape(shape), out_off.reshape(shape)
