"""Road friction lookup as flat arrays and a numba kernel, for use inside jitted simulator code.

The vehicle simulator needs μ under each wheel at every RK4 substep, so the lookup is a plain
``@njit`` function over :class:`FrictionTables` arrays: patches are tested from last to first
(later patches override earlier ones), each with a bounding-box reject before an even-odd
point-in-polygon test.  :meth:`dpm_ros.track.Track.friction` loops over the same kernel, so the
vectorised Python API and the jitted simulator always agree.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numba
import numpy as np


class FrictionTables(NamedTuple):
    """Friction patches packed into numba-friendly arrays.

    Attributes:
        default_mu: μ where no patch matches.
        poly_xy: ``(P, 2)`` float64 vertices of all patch polygons, concatenated.
        poly_start: ``(n,)`` int64 index of each patch's first vertex in ``poly_xy``.
        poly_count: ``(n,)`` int64 vertex count of each patch.
        poly_mu: ``(n,)`` float64 μ of each patch.
        poly_bbox: ``(n, 4)`` float64 ``xmin, ymin, xmax, ymax`` of each patch.
    """

    default_mu: float
    poly_xy: np.ndarray
    poly_start: np.ndarray
    poly_count: np.ndarray
    poly_mu: np.ndarray
    poly_bbox: np.ndarray


def build_tables(default_mu: float, polygons: Sequence[np.ndarray], mus: Sequence[float]) -> FrictionTables:
    """Pack patch polygons (in override order) and their μ into :class:`FrictionTables`."""
    polys = [np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in polygons]
    count = np.array([p.shape[0] for p in polys], dtype=np.int64)
    start = np.concatenate([[0], np.cumsum(count)[:-1]]).astype(np.int64) if polys else np.zeros(0, np.int64)
    xy = np.ascontiguousarray(np.concatenate(polys)) if polys else np.zeros((0, 2))
    bbox = np.array([[*p.min(axis=0), *p.max(axis=0)] for p in polys], dtype=np.float64).reshape(-1, 4)
    return FrictionTables(float(default_mu), xy, start, count, np.asarray(mus, dtype=np.float64).reshape(-1), bbox)


@numba.njit(cache=True, inline="always")
def _inside(x, y, xy, start, count):
    """Even-odd rule point-in-polygon test for vertices ``xy[start:start+count]``."""
    inside = False
    j = start + count - 1
    for i in range(start, start + count):
        yi = xy[i, 1]
        yj = xy[j, 1]
        if (yi > y) != (yj > y):
            xc = xy[i, 0] + (y - yi) * (xy[j, 0] - xy[i, 0]) / (yj - yi)
            if x < xc:
                inside = not inside
        j = i
    return inside


@numba.njit(cache=True)
def friction_at(x, y, default_mu, poly_xy, poly_start, poly_count, poly_mu, poly_bbox):
    """μ at ``(x, y)``: the last patch containing the point, else ``default_mu``."""
    for k in range(poly_mu.shape[0] - 1, -1, -1):
        if x < poly_bbox[k, 0] or x > poly_bbox[k, 2] or y < poly_bbox[k, 1] or y > poly_bbox[k, 3]:
            continue
        if _inside(x, y, poly_xy, poly_start[k], poly_count[k]):
            return poly_mu[k]
    return default_mu


@numba.njit(cache=True)
def friction_many(xs, ys, default_mu, poly_xy, poly_start, poly_count, poly_mu, poly_bbox):
    """:func:`friction_at` over 1-D arrays of points."""
    out = np.empty(xs.shape[0])
    for i in range(xs.shape[0]):
        out[i] = friction_at(xs[i], ys[i], default_mu, poly_xy, poly_start, poly_count, poly_mu, poly_bbox)
    return out
