"""Centre-line construction and projection: analytic lengths, continuity, exact nearest points."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from dpm_ros.track.geometry import PolylineProjector, circle_path, filleted_polygon, strip_polygon


def _square(side: float = 100.0) -> np.ndarray:
    return np.array([[0.0, 0.0], [side, 0.0], [side, side], [0.0, side]])


def _brute_project(pts: np.ndarray, s: np.ndarray, length: float, x: np.ndarray, y: np.ndarray):
    """Reference closed-polyline projection: distance to every segment, numpy only."""
    a = pts
    b = np.roll(pts, -1, axis=0)
    sb = np.append(s[1:], length)
    ab = b - a
    p = np.column_stack([x, y])[:, None, :]
    t = np.clip(((p - a) * ab).sum(-1) / (ab * ab).sum(-1), 0.0, 1.0)
    q = a + t[..., None] * ab
    d = np.hypot(*(p - q).transpose(2, 0, 1))
    k = d.argmin(axis=1)
    i = np.arange(x.size)
    return d[i, k], s[k] + t[i, k] * (sb[k] - s[k])


def test_filleted_square_length_is_analytic():
    side, r = 100.0, 10.0
    fp = filleted_polygon(_square(side), np.full(4, r))
    expected = 4 * (side - 2 * r) + 2 * math.pi * r
    assert fp.path.length == pytest.approx(expected, abs=1e-9)
    np.testing.assert_allclose(fp.corner_ranges[:, 1] - fp.corner_ranges[:, 0], r * math.pi / 2)
    np.testing.assert_allclose(fp.turn_angles, math.pi / 2)
    xy, _ = fp.path.sample(0.5)
    poly_len = np.hypot(*(np.roll(xy, -1, axis=0) - xy).T).sum()
    assert poly_len == pytest.approx(expected, abs=0.01)  # chords are barely shorter than arcs


def test_fillet_touches_edges_and_stays_inside_corner():
    fp = filleted_polygon(_square(), np.full(4, 10.0))
    x, y, h, k = fp.path.pose_at(fp.corner_ranges[0])  # entry/exit of corner 0 at vertex (0, 0)
    np.testing.assert_allclose(x, [0.0, 10.0], atol=1e-9)
    np.testing.assert_allclose(y, [10.0, 0.0], atol=1e-9)
    xm, ym, _, km = fp.path.pose_at(fp.corner_ranges[0].mean())
    assert km == pytest.approx(0.1)
    assert math.hypot(xm - 10.0, ym - 10.0) == pytest.approx(10.0)  # on the fillet circle


@pytest.mark.parametrize("spacing", [0.5, 0.2])
def test_centerline_is_closed_and_continuous(spacing):
    verts = np.array([[0, 0], [120, 0], [150, 60], [90, 40], [40, 110], [-20, 60]], dtype=float)
    radii = np.array([8.0, 12.0, 10.0, 9.0, 15.0, 11.0])
    fp = filleted_polygon(verts, radii)
    xy, s = fp.path.sample(spacing)
    steps = np.hypot(*(np.roll(xy, -1, axis=0) - xy).T)  # includes the closing step
    assert steps.max() <= spacing + 1e-9
    assert steps.min() >= 0.99 * spacing  # uniform in arc length
    seg = np.roll(xy, -1, axis=0) - xy
    heading = np.arctan2(seg[:, 1], seg[:, 0])
    dh = np.abs(np.mod(np.diff(np.append(heading, heading[0])) + math.pi, 2 * math.pi) - math.pi)
    assert dh.max() <= spacing / radii.min() + 1e-6  # no kinks sharper than the tightest arc
    # piece boundaries: positions and headings agree from both sides
    s0 = fp.path.s0[1:]
    xa, ya, ha, _ = fp.path.pose_at(s0 - 1e-7)
    xb, yb, hb, _ = fp.path.pose_at(s0 + 1e-7)
    np.testing.assert_allclose(np.hypot(xb - xa, yb - ya), 0.0, atol=1e-6)
    np.testing.assert_allclose(np.mod(hb - ha + math.pi, 2 * math.pi) - math.pi, 0.0, atol=1e-6)
    # closure: the end of the last piece is the start of the first
    xe, ye, _, _ = fp.path.pose_at(np.array([fp.path.length - 1e-9]))
    assert math.hypot(xe[0] - xy[0, 0], ye[0] - xy[0, 1]) < 1e-6
    # the concave vertex (3) turns right
    assert fp.turn_angles[3] < 0 and np.sum(fp.turn_angles) == pytest.approx(2 * math.pi)


def test_fillet_too_large_and_degenerate_vertices_raise():
    with pytest.raises(ValueError, match="radius 0 .* too large"):
        filleted_polygon(_square(20.0), np.array([16.0, 5.0, 5.0, 5.0]))
    with pytest.raises(ValueError, match="collinear"):
        filleted_polygon(np.array([[0, 0], [50, 0], [100, 0], [50, 50.0]]), np.full(4, 5.0))
    with pytest.raises(ValueError, match="coincide"):
        filleted_polygon(np.array([[0, 0], [0, 0], [100, 0], [50, 50.0]]), np.full(4, 5.0))


def test_circle_path_samples_lie_on_circle():
    p = circle_path(20.0)
    xy, s = p.sample(0.5)
    np.testing.assert_allclose(np.hypot(xy[:, 0], xy[:, 1]), 20.0)
    np.testing.assert_allclose(np.arctan2(xy[:, 1], xy[:, 0]) % (2 * math.pi), s / 20.0, atol=1e-12)
    assert p.length == pytest.approx(40 * math.pi)


def test_projector_matches_brute_force():
    fp = filleted_polygon(np.array([[0, 0], [120, 0], [150, 60], [90, 40], [40, 110], [-20, 60.0]]), np.full(6, 10.0))
    xy, s = fp.path.sample(0.5)
    proj = PolylineProjector(xy, s, True, fp.path.length)
    rng = np.random.default_rng(1)
    x = rng.uniform(-60, 190, 3000)
    y = rng.uniform(-40, 150, 3000)
    s_got, off = proj.project(x, y)
    d_ref, s_ref = _brute_project(xy, s, fp.path.length, x, y)
    np.testing.assert_allclose(np.abs(off), d_ref, atol=1e-9)
    ds = np.abs(s_got - s_ref)
    ds = np.minimum(ds, fp.path.length - ds)
    assert np.mean(ds < 1e-6) > 0.995  # rare ties between equally near far-apart segments
    assert np.all((s_got >= 0) & (s_got < fp.path.length))


def test_projector_recovers_offset_points():
    """Points built as centre line + offset * left normal project back to (s, offset)."""
    fp = filleted_polygon(np.array([[0, 0], [120, 0], [150, 60], [90, 40], [40, 110], [-20, 60.0]]), np.full(6, 10.0))
    xy, s = fp.path.sample(0.25)
    proj = PolylineProjector(xy, s, True, fp.path.length)
    rng = np.random.default_rng(2)
    s_true = rng.uniform(0, fp.path.length, 2000)
    off_true = rng.uniform(-6, 6, 2000)
    px, py, h, _ = fp.path.pose_at(s_true)
    s_got, off = proj.project(px - off_true * np.sin(h), py + off_true * np.cos(h))
    np.testing.assert_allclose(off, off_true, atol=2e-3)  # chord sagitta at 0.25 m on r = 10 m
    ds = np.abs(s_got - s_true)
    # outside a convex polyline vertex the nearest point is the vertex itself: s snaps to it,
    # an error of at most |offset| * (turn per segment) / 2 = 6 * 0.025 / 2 m
    np.testing.assert_allclose(np.minimum(ds, fp.path.length - ds), 0.0, atol=0.08)


def test_open_polyline_clamps_at_ends():
    pts = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]])
    proj = PolylineProjector(pts, np.array([0.0, 10.0, 20.0]), False, 20.0)
    s, off = proj.project(np.array([-5.0, 5.0, 25.0]), np.array([0.0, -3.0, 4.0]))
    np.testing.assert_allclose(s, [0.0, 5.0, 20.0])
    np.testing.assert_allclose(off, [5.0, -3.0, math.hypot(5, 4)])


def test_strip_polygon_covers_lane_and_caps_inner_side():
    fp = filleted_polygon(_square(), np.full(4, 6.0))
    a, b = fp.corner_ranges[1]
    poly = strip_polygon(fp.path, a, b, 7.0, 7.0)
    # inner (left) offset is capped at 0.9 r = 5.4 m: no vertex closer than 0.6 m to the fillet centre
    centre = np.array([100.0 - 6.0, 6.0])
    assert np.hypot(*(poly - centre).T).min() == pytest.approx(0.6, abs=1e-6)
    assert np.hypot(*(poly - centre).T).max() == pytest.approx(13.0, abs=1e-6)


def test_projection_is_fast_for_1e5_points():
    fp = filleted_polygon(np.array([[0, 0], [200, 0], [200, 200], [0, 200.0]]), np.full(4, 12.0))
    xy, s = fp.path.sample(0.5)
    proj = PolylineProjector(xy, s, True, fp.path.length)
    proj.project(np.zeros(3), np.zeros(3))  # compile / load cache
    rng = np.random.default_rng(3)
    x, y = rng.uniform(-20, 220, (2, 100_000))
    t0 = time.perf_counter()
    proj.project(x, y)
    assert time.perf_counter() - t0 < 0.5
