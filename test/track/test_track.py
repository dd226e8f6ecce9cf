"""Shipped tracks, the Track API, friction overrides and loader error messages."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dpm_ros.track import Track, TrackError, available_tracks, load_track

VALIDATION_MU = [0.45, 0.55, 0.65, 0.75, 0.85, 0.95]
CLOSED = ["circle", "six_corner", "racetrack_790"]


def _write(tmp_path: Path, text: str, name: str = "bad.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _lane_points(track: Track, s: np.ndarray, offset: float) -> tuple[np.ndarray, np.ndarray]:
    x, y, yaw = track.pose_at(s)
    return x - offset * np.sin(yaw), y + offset * np.cos(yaw)


def _straights(track: Track) -> np.ndarray:
    """Length of the straight leading into each corner."""
    r = track.corner_ranges
    return np.mod(r[:, 0] - np.roll(r[:, 1], 1), track.length)


def _turns_deg(track: Track) -> np.ndarray:
    _, _, h = track.pose_at(track.corner_ranges.ravel())
    h = h.reshape(-1, 2)
    return np.degrees(np.mod(h[:, 1] - h[:, 0] + math.pi, 2 * math.pi) - math.pi)


def test_available_tracks_lists_shipped_tracks():
    assert {"circle", "six_corner", "racetrack_790", "flat_ground"} <= set(available_tracks())


# ---- circle -------------------------------------------------------------------------------
def test_circle_geometry_is_exact():
    t = load_track("circle")
    assert (t.kind, t.width, t.closed, t.corner_count) == ("circle", 16.0, True, 0)
    assert t.length == pytest.approx(40 * math.pi)
    np.testing.assert_allclose(np.hypot(*t.centerline.T), 20.0)
    assert t.start_pose == pytest.approx((20.0, 0.0, math.pi / 2))
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-35, 35, (2, 5000))
    np.testing.assert_allclose(t.distance_to_centerline(x, y), 20.0 - np.hypot(x, y), atol=1e-12)
    s, off = t.project(x, y)
    np.testing.assert_allclose(s, 20.0 * np.mod(np.arctan2(y, x), 2 * math.pi), atol=1e-9)
    assert np.all((s >= 0) & (s < t.length))
    assert t.distance_to_centerline(0.0, 15.0) == pytest.approx(5.0)  # left of a CCW circle = inside


def test_circle_is_outside_on_grid():
    t = load_track("circle")
    g = np.linspace(-35, 35, 141)
    x, y = np.meshgrid(g, g)
    r = np.hypot(x, y)
    out = t.is_outside(x, y)
    assert out.shape == x.shape and out.dtype == bool
    np.testing.assert_array_equal(out, (r < 12.0) | (r > 28.0))
    assert not t.is_outside(20.0, 0.0) and t.is_outside(0.0, 0.0)
    assert np.ndim(t.is_outside(20.0, 0.0)) == 0


def test_circle_mu_override():
    t = load_track("circle", mu=0.5)
    assert t.default_mu == 0.5
    np.testing.assert_array_equal(t.friction(np.array([20.0, 0.0, 100.0]), np.array([0.0, 20.0, 3.0])), 0.5)
    assert load_track("circle").default_mu == 1.0  # the file is unchanged


# ---- polygon tracks -----------------------------------------------------------------------
def test_racetrack_790_length_and_corners():
    t = load_track("racetrack_790")
    assert t.length == pytest.approx(790.0, abs=2.0)
    assert 6 <= t.corner_count <= 8 and t.width == 10.0
    assert np.all(_straights(t) >= 20.0)
    poly_len = np.hypot(*(np.roll(t.centerline, -1, axis=0) - t.centerline).T).sum()
    assert poly_len == pytest.approx(790.0, abs=2.0)


@pytest.mark.parametrize("name, dry_ok", [("racetrack_790", True), ("racetrack_790_tight", False)])
def test_racetrack_corners_limit_speed_by_friction_only(name, dry_ok):
    """racetrack_790: every corner drivable at v_max on μ 1.0 and too fast for it on μ 0.4."""
    t = load_track(name)
    r = t.corner_ranges
    _, _, h0 = t.pose_at(r[:, 0] + 0.5)
    _, _, h1 = t.pose_at(r[:, 1] - 0.5)
    radius = (r[:, 1] - r[:, 0] - 1.0) / np.abs(np.angle(np.exp(1j * (h1 - h0))))
    v_max, g = 40 / 3.6, 9.81
    assert np.all(radius < v_max ** 2 / (0.4 * g))                  # μ 0.4: slow down in every corner
    assert np.all(radius > v_max ** 2 / g) == dry_ok                # μ 1.0: v_max fits every corner


def test_racetrack_790_low_mu_corners():
    t = load_track("racetrack_790")
    r = t.corner_ranges
    mid_corner = _lane_points(t, r.mean(axis=1), 0.0)
    np.testing.assert_array_equal(t.friction(*mid_corner), 0.4)
    mid_straight = _lane_points(t, r[:, 0] - _straights(t) / 2, 0.0)
    np.testing.assert_array_equal(t.friction(*mid_straight), 1.0)
    # the first corner's patch starts exactly at the corner entry, across the lane
    for off in (-4.9, 0.0, 4.9):
        assert t.friction(*_lane_points(t, np.array([r[0, 0] - 0.3]), off)) == 1.0
        assert t.friction(*_lane_points(t, np.array([r[0, 0] + 0.3]), off)) == 0.4
    assert t.friction(*t.start_pose[:2]) == 1.0


def test_six_corner_shape():
    t = load_track("six_corner")
    assert t.corner_count == 6 and t.width == 10.0
    assert 500.0 <= t.length <= 700.0
    assert np.all(_straights(t) >= 40.0)
    turns = np.abs(_turns_deg(t))
    assert len(np.unique(np.round(turns))) >= 4  # corners differ
    assert np.sum((turns >= 90) & (turns <= 120)) >= 2  # some are sharp
    radii = (t.corner_ranges[:, 1] - t.corner_ranges[:, 0]) / np.radians(turns)
    assert np.all((radii >= 8 - 1e-9) & (radii <= 15 + 1e-9))
    np.testing.assert_array_equal(t.friction(*t.centerline.T), 1.0)


def test_six_corner_validation_mu_lands_on_corners():
    t = load_track("six_corner", corner_mu=VALIDATION_MU)
    r = t.corner_ranges
    for off in (-4.5, 0.0, 4.5):
        np.testing.assert_array_equal(t.friction(*_lane_points(t, r.mean(axis=1), off)), VALIDATION_MU)
        np.testing.assert_array_equal(t.friction(*_lane_points(t, r[:, 0] + 0.2, off)), VALIDATION_MU)
        np.testing.assert_array_equal(t.friction(*_lane_points(t, r[:, 0] - _straights(t) / 2, off)), 1.0)
    assert t.default_mu == 1.0
    assert [p.mu for p in t.patches] == VALIDATION_MU


def test_six_corner_training_mu_everywhere():
    t = load_track("six_corner", mu=0.6)
    rng = np.random.default_rng(4)
    x, y = rng.uniform(-50, 250, (2, 2000))
    np.testing.assert_array_equal(t.friction(x, y), 0.6)
    both = load_track("six_corner", mu=0.6, corner_mu=VALIDATION_MU)
    assert both.default_mu == 0.6 and [p.mu for p in both.patches] == VALIDATION_MU


@pytest.mark.parametrize("name", CLOSED)
def test_lane_does_not_overlap_itself(name):
    """Every lane point projects back onto its own stretch of centre line."""
    t = load_track(name)
    s = np.linspace(0.0, t.length, 800, endpoint=False)
    for off in (-0.499 * t.width, -2.0, 0.0, 3.0, 0.499 * t.width):
        x, y = _lane_points(t, s, off)
        s_got, off_got = t.project(x, y)
        ds = np.abs(s_got - s)
        assert np.max(np.minimum(ds, t.length - ds)) < 0.2
        np.testing.assert_allclose(off_got, off, atol=0.01)
        assert not np.any(t.is_outside(x, y))
    x, y = _lane_points(t, s, 0.5 * t.width + 0.05)
    assert np.all(t.is_outside(x, y))
    x, y = _lane_points(t, s, -0.5 * t.width - 0.05)
    assert np.all(t.is_outside(x, y))


@pytest.mark.parametrize("name", CLOSED)
def test_start_pose_on_centerline_along_driving_direction(name):
    t = load_track(name)
    x, y, yaw = t.start_pose
    s, off = t.project(x, y)
    assert abs(off) < 1e-6
    _, _, heading = t.pose_at(s)
    assert abs(math.remainder(yaw - heading, 2 * math.pi)) < 1e-6
    # moving forward increases s
    s2, _ = t.project(x + math.cos(yaw), y + math.sin(yaw))
    assert math.remainder(s2 - s, t.length) == pytest.approx(1.0, abs=0.01)


def test_centerline_shape_and_spacing():
    for name in CLOSED:
        t = load_track(name)
        c = t.centerline
        assert c.dtype == np.float64 and c.ndim == 2 and c.shape[1] == 2
        assert np.hypot(*(c[0] - c[-1])) < 0.51  # closed loops do not repeat the first point
        assert np.hypot(*(c[0] - c[-1])) > 0.0


# ---- flat ground --------------------------------------------------------------------------
def test_flat_ground_is_unbounded():
    t = load_track("flat_ground", mu=0.7)
    assert (t.kind, t.width, t.length, t.closed, t.corner_count) == ("flat", None, 0.0, False, 0)
    assert t.centerline.shape == (0, 2)
    x, y = np.random.default_rng(5).uniform(-1e4, 1e4, (2, 100))
    assert not np.any(t.is_outside(x, y)) and t.is_outside(x, y).shape == (100,)
    assert np.all(np.isnan(t.distance_to_centerline(x, y)))
    s, off = t.project(x, y)
    assert np.all(np.isnan(s)) and np.all(np.isnan(off))
    np.testing.assert_array_equal(t.friction(x, y), 0.7)
    assert t.start_pose == (0.0, 0.0, 0.0)


# ---- overrides and custom files -----------------------------------------------------------
def test_later_patches_override_earlier(tmp_path):
    body = """
kind: flat
default_mu: 1.0
patches:
  - {{polygon: [[0, 0], [10, 0], [10, 10], [0, 10]], mu: {a}}}
  - {{polygon: [[5, 5], [15, 5], [15, 15], [5, 15]], mu: {b}}}
"""
    t = load_track(_write(tmp_path, body.format(a=0.3, b=0.8), "a.yaml"))
    got = t.friction(np.array([2.0, 7.0, 12.0, 20.0]), np.array([2.0, 7.0, 12.0, 20.0]))
    np.testing.assert_array_equal(got, [0.3, 0.8, 0.8, 1.0])
    assert t.name == "a"  # defaults to the file stem


def test_arc_length_patch_on_circle(tmp_path):
    p = _write(tmp_path, "kind: circle\nradius: 20\nwidth: 16\ndefault_mu: 1.0\n"
               "patches: [{s_start: -10.0, s_end: 10.0, mu: 0.4}]\n", "c.yaml")
    t = load_track(p)
    ang = np.radians([-40, -20, 0, 20, 40])  # s = 20 * angle; patch covers |s| <= 10 m (28.6 deg)
    for r in (12.5, 20.0, 27.5):
        np.testing.assert_array_equal(t.friction(r * np.cos(ang), r * np.sin(ang)), [1.0, 0.4, 0.4, 0.4, 1.0])


def test_with_corner_mu_needs_one_value_per_corner():
    t = load_track("six_corner")
    with pytest.raises(TrackError, match="needs 6 values"):
        t.with_corner_mu([0.5] * 5)
    with pytest.raises(TrackError, match="needs 6 values"):
        load_track("six_corner", corner_mu=[0.5] * 7)
    with pytest.raises(TrackError, match=r"corner_mu\[2\].*\(0, 2\]"):
        t.with_corner_mu([0.5, 0.5, 0.0, 0.5, 0.5, 0.5])
    with pytest.raises(TrackError, match=r"\(0, 2\]"):
        t.with_mu(2.5)
    with pytest.raises(TrackError, match="needs 0 values"):
        load_track("circle").with_corner_mu([0.5])


def test_with_mu_returns_a_copy():
    t = load_track("racetrack_790")
    u = t.with_mu(0.5)
    assert u is not t and [p.mu for p in t.patches] == [0.4] * 8 and [p.mu for p in u.patches] == [0.5] * 8
    assert t.friction_tables.poly_mu.tolist() == [0.4] * 8
    assert u.friction_tables.poly_mu.tolist() == [0.5] * 8


_POLY = """kind: polygon
width: 10
default_mu: 1.0
vertices: [[0, 0], [100, 0], [100, 100], [0, 100]]
corner_radius: [10, 10, 10, 10]
"""
_CIRCLE = "kind: circle\nradius: 20\nwidth: 16\ndefault_mu: 1.0\n"


@pytest.mark.parametrize(
    "text, match",
    [
        (_CIRCLE.replace("width: 16\n", ""), r"bad\.yaml: 'width': missing required key"),
        (_CIRCLE.replace("width: 16", "width: -4"), r"bad\.yaml: 'width': must be > 0"),
        (_CIRCLE.replace("radius: 20", "radius: -1"), r"bad\.yaml: 'radius': must be > 0"),
        (_CIRCLE.replace("radius: 20", "radius: 7"), r"'width': half width"),
        (_CIRCLE.replace("default_mu: 1.0", "default_mu: 0"), r"bad\.yaml: 'default_mu': μ must be in \(0, 2\]"),
        (_CIRCLE.replace("default_mu: 1.0", "default_mu: 2.5"), r"'default_mu': μ must be in \(0, 2\]"),
        (_CIRCLE.replace("default_mu: 1.0", "default_mu: slippery"), r"'default_mu': must be a number"),
        (_CIRCLE.replace("kind: circle", "kind: oval"), r"'kind': must be one of"),
        (_CIRCLE + "radiuss: 3\n", r"'radiuss': unknown key"),
        (_CIRCLE + "patches: [{s_start: 0, s_end: 5, mu: 3.0}]\n", r"'patches\[0\]\.mu': μ must be in"),
        (_CIRCLE + "patches: [{corner: 0, mu: 0.5}]\n", r"'patches\[0\]\.corner': must be an integer corner index"),
        (_CIRCLE + "patches: [{s_start: 5, s_end: 1, mu: 0.5}]\n", r"'patches\[0\]\.s_end': must be greater"),
        (_POLY + "patches: [{corner: 4, mu: 0.5}]\n", r"bad\.yaml: 'patches\[0\]\.corner'.*\[0, 4\)"),
        (_POLY + "patches: [{mu: 0.5}]\n", r"'patches\[0\]\.polygon': give exactly one"),
        (_POLY + "patches: [{polygon: [[0, 0], [1, 1]], mu: 0.5}]\n", r"'patches\[0\]\.polygon': must be a list"),
        (_POLY.replace("[10, 10, 10, 10]", "[10, 95, 10, 10]"), r"bad\.yaml: 'corner_radius': radius 0 .*too large"),
        (_POLY.replace("[10, 10, 10, 10]", "[10, 10, 4, 10]"), r"'corner_radius\[2\]': must exceed half the lane"),
        (_POLY.replace("[10, 10, 10, 10]", "[10, 10, 10]"), r"'corner_radius': need one number per vertex"),
        (_POLY.replace("[100, 0], [100, 100]", "[100, 0], [100, 0]"), r"'vertices': vertices 1 and 2 coincide"),
        (_POLY.replace("vertices:", "vertice:"), r"'vertice': unknown key"),
        (_POLY + "start: {x: 50, y: 50, yaw: 0}\n", r"'start\.x': start position .* outside"),
        ("kind: flat\ndefault_mu: 1.0\nwidth: 3\n", r"'width': flat ground is unbounded"),
        ("kind: flat\ndefault_mu: 1.0\npatches: [{corner: 0, mu: 0.5}]\n", r"'patches\[0\]\.corner': flat ground"),
        ("kind: circle\nradius: [20\n", r"bad\.yaml: invalid YAML"),
        ("- 1\n- 2\n", r"bad\.yaml: top level must be a mapping"),
    ],
)
def test_bad_yaml_raises_track_error(tmp_path, text, match):
    with pytest.raises(TrackError, match=match) as info:
        load_track(_write(tmp_path, text))
    assert "\n" not in str(info.value)


def test_unknown_name_lists_available_tracks():
    with pytest.raises(TrackError, match=r"unknown track 'moon'; available: .*circle.*six_corner"):
        load_track("moon")
    with pytest.raises(TrackError, match="track file not found"):
        load_track("/nonexistent/dir/track.yaml")


def test_user_track_round_trip(tmp_path):
    t = load_track(_write(tmp_path, _POLY + "name: square\npatches: [{corner: 1, mu: 0.3, margin_after: 5}]\n"))
    assert t.name == "square" and t.corner_count == 4
    assert t.length == pytest.approx(4 * 80 + 2 * math.pi * 10)
    with pytest.raises(TrackError, match=r"corner\(s\) \[0, 2, 3\] have no friction patch"):
        t.with_corner_mu([0.5] * 4)


# ---- plotting -----------------------------------------------------------------------------
def test_plot_track_writes_png(tmp_path):
    from dpm_ros.track.plot import plot_track

    for name in ("six_corner", "flat_ground"):
        ax = plot_track(load_track(name, corner_mu=VALIDATION_MU if name == "six_corner" else None))
        out = tmp_path / f"{name}.png"
        ax.figure.savefig(out, dpi=40)
        assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
