"""The numba μ kernel: even-odd polygons, override order, agreement with Track.friction, speed."""

from __future__ import annotations

import time

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.path import Path as MplPath

from dpm_ros.track import FrictionTables, friction_at, load_track
from dpm_ros.track.friction_kernel import build_tables

VALIDATION_MU = [0.45, 0.55, 0.65, 0.75, 0.85, 0.95]
SQUARE = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
# L-shape (concave) and a square with a square hole written as one even-odd ring via a bridge
L_SHAPE = np.array([[0, 0], [10, 0], [10, 4], [4, 4], [4, 10], [0, 10]], dtype=float)


def _mu(tables: FrictionTables, x: float, y: float) -> float:
    return friction_at(x, y, *tables)


def _reference(track, x, y):
    """Independent oracle: matplotlib point-in-polygon, last containing patch wins."""
    out = np.full(x.shape, track.default_mu)
    pts = np.column_stack([x, y])
    for p in track.patches:
        out[MplPath(p.polygon).contains_points(pts)] = p.mu
    return out


def test_tables_layout_and_dtypes():
    t = load_track("six_corner", corner_mu=VALIDATION_MU)
    tab = t.friction_tables
    assert isinstance(tab, FrictionTables)
    assert tab.poly_xy.dtype == np.float64 and tab.poly_xy.shape[1] == 2
    assert tab.poly_start.dtype == np.int64 and tab.poly_count.dtype == np.int64
    assert tab.poly_mu.tolist() == VALIDATION_MU and tab.poly_bbox.shape == (6, 4)
    assert tab.poly_start[-1] + tab.poly_count[-1] == tab.poly_xy.shape[0]
    for k, p in enumerate(t.patches):
        seg = tab.poly_xy[tab.poly_start[k] : tab.poly_start[k] + tab.poly_count[k]]
        np.testing.assert_array_equal(seg, p.polygon)
        np.testing.assert_array_equal(tab.poly_bbox[k], [*p.polygon.min(0), *p.polygon.max(0)])


def test_square_inside_outside_and_default():
    tab = build_tables(0.9, [SQUARE], [0.3])
    assert _mu(tab, 5.0, 5.0) == 0.3
    assert _mu(tab, -0.1, 5.0) == 0.9 and _mu(tab, 10.1, 5.0) == 0.9 and _mu(tab, 5.0, 11.0) == 0.9
    assert _mu(build_tables(0.7, [], []), 5.0, 5.0) == 0.7  # no patches at all


def test_concave_polygon_even_odd():
    tab = build_tables(1.0, [L_SHAPE], [0.5])
    assert _mu(tab, 2.0, 8.0) == 0.5 and _mu(tab, 8.0, 2.0) == 0.5
    assert _mu(tab, 7.0, 7.0) == 1.0  # inside the bbox, outside the L
    # a self-overlapping ring: the doubly covered square [2, 4]^2 counts as outside (even-odd)
    ring = np.array([[0, 0], [4, 0], [4, 4], [2, 4], [2, 2], [6, 2], [6, 6], [0, 6]], dtype=float)
    tab = build_tables(1.0, [ring], [0.5])
    assert _mu(tab, 1.0, 1.0) == 0.5 and _mu(tab, 3.0, 3.0) == 1.0 and _mu(tab, 5.0, 5.0) == 0.5


def test_last_patch_wins():
    big = SQUARE * 3 - 5
    assert _mu(build_tables(1.0, [big, SQUARE], [0.2, 0.6]), 5.0, 5.0) == 0.6
    assert _mu(build_tables(1.0, [SQUARE, big], [0.6, 0.2]), 5.0, 5.0) == 0.2
    assert _mu(build_tables(1.0, [big, SQUARE], [0.2, 0.6]), -3.0, -3.0) == 0.2


@pytest.mark.parametrize(
    "name, kwargs",
    [("six_corner", {"corner_mu": VALIDATION_MU}), ("racetrack_790", {}), ("six_corner", {"mu": 0.6})],
)
def test_kernel_equals_track_friction_and_oracle(name, kwargs):
    t = load_track(name, **kwargs)
    rng = np.random.default_rng(7)
    lo, hi = t.centerline.min(0) - 15, t.centerline.max(0) + 15
    x = rng.uniform(lo[0], hi[0], 3000)
    y = rng.uniform(lo[1], hi[1], 3000)
    # bias half of the points onto the lane, where the patches are
    k = rng.integers(0, t.centerline.shape[0], 1500)
    x[:1500] = t.centerline[k, 0] + rng.uniform(-7, 7, 1500)
    y[:1500] = t.centerline[k, 1] + rng.uniform(-7, 7, 1500)
    vec = t.friction(x, y)
    loop = np.array([friction_at(a, b, *t.friction_tables) for a, b in zip(x, y)])
    np.testing.assert_array_equal(vec, loop)
    np.testing.assert_array_equal(vec, _reference(t, x, y))
    assert len(np.unique(vec)) == len({p.mu for p in t.patches} | {t.default_mu})


_VAL = load_track("six_corner", corner_mu=VALIDATION_MU)


@settings(max_examples=300, deadline=None)
@given(st.floats(-30, 220, allow_nan=False), st.floats(-30, 220, allow_nan=False))
def test_kernel_matches_oracle_property(x, y):
    got = friction_at(x, y, *_VAL.friction_tables)
    assert got == _VAL.friction(x, y)
    assert got == _reference(_VAL, np.array([x]), np.array([y]))[0]


@numba.njit
def _wheel_sum(n, default_mu, poly_xy, poly_start, poly_count, poly_mu, poly_bbox):
    """Stand-in for the simulator: 4 wheel lookups per substep along a diagonal drive."""
    acc = 0.0
    for i in range(n):
        x = 0.002 * i
        y = 0.0015 * i
        for w in range(4):
            acc += friction_at(x + w, y - w, default_mu, poly_xy, poly_start, poly_count, poly_mu, poly_bbox)
    return acc


def test_kernel_callable_from_jitted_code_and_fast():
    tab = load_track("racetrack_790").friction_tables
    _wheel_sum(10, *tab)  # compile
    n = 100_000  # 100 s of 1 ms substeps
    t0 = time.perf_counter()
    acc = _wheel_sum(n, *tab)
    dt = time.perf_counter() - t0
    assert 0.4 * 4 * n <= acc <= 4 * n
    assert dt < 0.5, f"{dt / (4 * n) * 1e9:.0f} ns per lookup"
