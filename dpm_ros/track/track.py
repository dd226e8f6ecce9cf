"""Tracks as data: lane geometry plus friction patches, loaded from YAML.

The simulator needs μ under each wheel (:attr:`Track.friction_tables` for the numba kernel) and the
controller needs the paper's cost map M (:meth:`Track.is_outside`) and the centre-line offset, so a
track is a small immutable object built once from a YAML file.

YAML schema (``config/tracks/<name>.yaml``, or any file passed to :func:`load_track` by path)::

    name: six_corner          # optional, defaults to the file stem
    kind: polygon             # circle | polygon | flat
    width: 10.0               # lane width [m] (circle, polygon); flat ground has none (unbounded)
    default_mu: 1.0           # μ outside all patches, in (0, 2]
    spacing: 0.5              # optional centre-line sample spacing [m] (default 0.5)
    radius: 20.0              # circle only: centre-line radius [m], centre (0, 0), counter-clockwise
    vertices: [[x, y], ...]   # polygon only: closed loop in driving order (counter-clockwise)
    corner_radius: [r0, ...]  # polygon only: fillet radius per vertex [m] (or one number for all)
    patch_margin: 2.0         # optional: centre-line patches reach this far beyond the lane edges [m]
    start: {x: 0, y: 0, yaw: 0}   # optional start pose, or {s: 12.0} (on the centre line at s);
                                  # default: centre line at s = 0, heading along the driving direction
    patches:                  # friction patches; later ones override earlier ones
      - {polygon: [[x, y], ...], mu: 0.4}
      - {corner: 0, mu: 0.4, margin_before: 5.0, margin_after: 5.0}   # fillet i's arc-length range
      - {s_start: 100.0, s_end: 150.0, mu: 0.4}                       # any arc-length range
      # centre-line patches (corner, s range) may also set lateral_margin and label

Polygon tracks start (s = 0) at the beginning of the straight leading into corner 0.  Flat ground
has no centre line: :meth:`Track.project` and :meth:`Track.distance_to_centerline` return NaN there
and :meth:`Track.is_outside` is always False.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path as FsPath
from typing import Any, Sequence

import numpy as np
import yaml

from dpm_ros.track import geometry
from dpm_ros.track.errors import TrackError
from dpm_ros.track.friction_kernel import FrictionTables, build_tables, friction_many

KINDS = ("circle", "polygon", "flat")
_COMMON_KEYS = {"name", "kind", "default_mu", "start", "patches", "description"}
_KIND_KEYS = {
    "circle": {"radius", "width", "spacing", "patch_margin"},
    "polygon": {"vertices", "corner_radius", "width", "spacing", "patch_margin"},
    "flat": {"width"},
}
_PATCH_KEYS = {
    "polygon", "corner", "s_start", "s_end", "mu", "margin_before", "margin_after", "lateral_margin", "label"
}
_PATCH_SPACING = 1.0  # [m] along the centre line; arc knots are always included


@dataclass(frozen=True, eq=False)
class FrictionPatch:
    """A region of constant μ; ``corner`` is the fillet index for corner patches, else None."""

    polygon: np.ndarray
    mu: float
    corner: int | None = None
    label: str = ""


def _scalar(a: np.ndarray) -> Any:
    """Return numpy scalars for 0-d results so scalar inputs give scalar-like outputs."""
    return a[()] if a.ndim == 0 else a


def _check_mu(mu: Any, where: str) -> float:
    try:
        val = float(mu)
    except (TypeError, ValueError):
        raise TrackError(f"{where}: μ must be a number, got {mu!r}") from None
    if not (0.0 < val <= 2.0):
        raise TrackError(f"{where}: μ must be in (0, 2], got {val:g}")
    return val


@dataclass(frozen=True, eq=False)
class Track:
    """Lane geometry and friction of one track (immutable; use :meth:`with_mu` for variants).

    ``centerline`` is ``(N, 2)``; closed tracks do not repeat the first point.  Offsets are signed,
    + = left of the driving direction.
    """

    name: str
    kind: str
    width: float | None
    centerline: np.ndarray
    closed: bool
    length: float
    default_mu: float
    start_pose: tuple[float, float, float]
    patches: tuple[FrictionPatch, ...] = ()
    corner_count: int = 0
    corner_ranges: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    path: geometry.Path | None = None
    radius: float | None = None
    centerline_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    source: str = ""

    # ---- geometry -------------------------------------------------------------------------
    @cached_property
    def _projector(self) -> geometry.PolylineProjector:
        return geometry.PolylineProjector(self.centerline, self.centerline_s, self.closed, self.length)

    def project(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        """Arc length ``s`` in ``[0, length)`` and signed lateral offset of points (NaN on flat ground).

        Args:
            x, y: coordinates [m], any broadcastable shapes (scalars give 0-d results).

        Returns:
            ``(s, offset)``; the circle is exact, polygon tracks use the dense centre-line polyline.
        """
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        if self.kind == "flat":
            nan = np.full(np.broadcast_shapes(x.shape, y.shape), np.nan)
            return _scalar(nan), _scalar(nan.copy())
        if self.kind == "circle":
            x, y = np.broadcast_arrays(x, y)
            s = self.radius * np.mod(np.arctan2(y, x), 2.0 * math.pi)
            s = np.where(s >= self.length, 0.0, s)
            return _scalar(s), _scalar(self.radius - np.hypot(x, y))
        s, off = self._projector.project(x, y)
        return _scalar(s), _scalar(off)

    def distance_to_centerline(self, x: Any, y: Any) -> np.ndarray:
        """Signed lateral offset [m] from the centre line, + = left (NaN on flat ground)."""
        return self.project(x, y)[1]

    def is_outside(self, x: Any, y: Any, margin: float = 0.0) -> np.ndarray:
        """The paper's cost map M: True where ``|lateral offset| > width / 2 − margin`` (never on flat ground).

        ``margin`` > 0 shrinks the lane on both sides (a planner's keep-out band along the edges).
        """
        if self.width is None:
            shape = np.broadcast_shapes(np.shape(x), np.shape(y))
            return _scalar(np.zeros(shape, dtype=bool))
        if not (0.0 <= margin < 0.5 * self.width):
            raise TrackError(f"{self.name}: edge margin must be in [0, {0.5 * self.width:g}) m, got {margin!r}")
        return _scalar(np.abs(np.asarray(self.distance_to_centerline(x, y))) > 0.5 * self.width - margin)

    def pose_at(self, s: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Centre-line point and heading ``(x, y, yaw)`` at arc length ``s`` (wraps on closed tracks)."""
        if self.path is None:
            raise TrackError(f"{self.name}: flat ground has no centre line")
        px, py, h, _ = self.path.pose_at(s)
        return _scalar(px), _scalar(py), _scalar(np.mod(h + math.pi, 2 * math.pi) - math.pi)

    # ---- friction -------------------------------------------------------------------------
    @cached_property
    def friction_tables(self) -> FrictionTables:
        """Patches packed for :func:`dpm_ros.track.friction_kernel.friction_at`."""
        return build_tables(self.default_mu, [p.polygon for p in self.patches], [p.mu for p in self.patches])

    def friction(self, x: Any, y: Any) -> np.ndarray:
        """μ at points (same kernel as the simulator: last matching patch wins, else default)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
        xf = np.ascontiguousarray(x.ravel())
        yf = np.ascontiguousarray(y.ravel())
        return _scalar(friction_many(xf, yf, *self.friction_tables).reshape(x.shape))

    def with_mu(self, mu: float) -> Track:
        """Copy with the default μ and every patch's μ set to ``mu`` (one friction level everywhere)."""
        val = _check_mu(mu, f"{self.name}: mu")
        return replace(self, default_mu=val, patches=tuple(replace(p, mu=val) for p in self.patches))

    def with_corner_mu(self, values: Sequence[float]) -> Track:
        """Copy with every patch of corner ``i`` set to ``values[i]`` (one value per corner)."""
        values = list(values)
        if len(values) != self.corner_count:
            raise TrackError(
                f"{self.name}: corner_mu needs {self.corner_count} values (one per corner), got {len(values)}"
            )
        mus = [_check_mu(v, f"{self.name}: corner_mu[{i}]") for i, v in enumerate(values)]
        have = {p.corner for p in self.patches}
        missing = [i for i in range(self.corner_count) if i not in have]
        if missing:
            raise TrackError(f"{self.name}: corner_mu: corner(s) {missing} have no friction patch")
        patches = tuple(p if p.corner is None else replace(p, mu=mus[p.corner]) for p in self.patches)
        return replace(self, patches=patches)


# ---- loading ------------------------------------------------------------------------------
def tracks_dir() -> FsPath:
    """Directory of the shipped track files (``config/tracks``)."""
    from dpm_ros.paths import config_dir

    try:
        return config_dir() / "tracks"
    except FileNotFoundError:  # config/ without vehicle.yaml yet: fall back to the source tree
        return FsPath(__file__).resolve().parents[2] / "config" / "tracks"


def available_tracks() -> list[str]:
    """Names accepted by :func:`load_track` (stems of ``config/tracks/*.yaml``)."""
    d = tracks_dir()
    return sorted(p.stem for p in d.glob("*.yaml")) if d.is_dir() else []


def _resolve(name_or_path: str | os.PathLike[str]) -> FsPath:
    text = os.fspath(name_or_path)
    looks_like_path = (
        isinstance(name_or_path, os.PathLike) or text.endswith((".yaml", ".yml")) or os.sep in text or "/" in text
    )
    if looks_like_path:
        p = FsPath(text).expanduser()
        if not p.is_file():
            raise TrackError(f"track file not found: {p}")
        return p
    p = tracks_dir() / f"{text}.yaml"
    if not p.is_file():
        raise TrackError(f"unknown track {text!r}; available: {', '.join(available_tracks()) or '(none)'}")
    return p


class _Reader:
    """Typed access to one YAML mapping, raising TrackError messages that name file and key."""

    def __init__(self, file: str, data: dict[str, Any], prefix: str = "") -> None:
        self.file, self.data, self.prefix = file, data, prefix

    def error(self, key: str, msg: str) -> TrackError:
        return TrackError(f"{self.file}: '{self.prefix}{key}': {msg}")

    def has(self, key: str) -> bool:
        return self.data.get(key) is not None

    def get(self, key: str, default: Any = ...) -> Any:
        if not self.has(key):
            if default is ...:
                raise self.error(key, "missing required key")
            return default
        return self.data[key]

    def number(self, key: str, default: Any = ..., *, positive: bool = False, nonneg: bool = False) -> float:
        raw = self.get(key, default)
        try:
            val = float(raw)
        except (TypeError, ValueError):
            raise self.error(key, f"must be a number, got {raw!r}") from None
        if not math.isfinite(val):
            raise self.error(key, f"must be finite, got {raw!r}")
        if positive and val <= 0:
            raise self.error(key, f"must be > 0, got {val:g}")
        if nonneg and val < 0:
            raise self.error(key, f"must be >= 0, got {val:g}")
        return val

    def mu(self, key: str, default: Any = ...) -> float:
        val = self.number(key, default)
        if not (0.0 < val <= 2.0):
            raise self.error(key, f"μ must be in (0, 2], got {val:g}")
        return val

    def points(self, key: str, min_count: int) -> np.ndarray:
        raw = self.get(key)
        try:
            pts = np.asarray(raw, dtype=np.float64)
        except (TypeError, ValueError):
            raise self.error(key, "must be a list of [x, y] pairs") from None
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < min_count:
            raise self.error(key, f"must be a list of at least {min_count} [x, y] pairs")
        if not np.all(np.isfinite(pts)):
            raise self.error(key, "coordinates must be finite")
        return pts

    def check_keys(self, allowed: set[str]) -> None:
        unknown = sorted(set(self.data) - allowed)
        if unknown:
            raise self.error(unknown[0], f"unknown key (allowed: {', '.join(sorted(allowed))})")


def _build_patch(
    r: _Reader, path: geometry.Path | None, width: float | None, ranges: np.ndarray, lateral_default: float
) -> FrictionPatch:
    r.check_keys(_PATCH_KEYS)
    mu = r.mu("mu")
    label = str(r.get("label", ""))
    forms = [k for k in ("polygon", "corner", "s_start") if r.has(k)]
    if len(forms) != 1:
        raise r.error("polygon", "give exactly one of 'polygon', 'corner' or 's_start'/'s_end'")
    if forms[0] == "polygon":
        extra = [k for k in ("margin_before", "margin_after", "lateral_margin", "s_end") if r.has(k)]
        if extra:
            raise r.error(extra[0], "only valid for corner or arc-length patches")
        return FrictionPatch(r.points("polygon", 3), mu, None, label)
    if path is None or width is None:
        raise r.error(forms[0], "flat ground has no centre line; use a 'polygon' patch")
    corner = None
    if forms[0] == "corner":
        raw = r.get("corner")
        n = ranges.shape[0]
        if isinstance(raw, bool) or not isinstance(raw, int) or not (0 <= raw < n):
            raise r.error("corner", f"must be an integer corner index in [0, {n}), got {raw!r}")
        corner = raw
        if r.has("s_end"):
            raise r.error("s_end", "not valid with 'corner'")
        a = ranges[corner, 0] - r.number("margin_before", 0.0, nonneg=True)
        b = ranges[corner, 1] + r.number("margin_after", 0.0, nonneg=True)
    else:
        for k in ("margin_before", "margin_after"):
            if r.has(k):
                raise r.error(k, "only valid for corner patches")
        a = r.number("s_start")
        b = r.number("s_end")
        if b <= a:
            raise r.error("s_end", f"must be greater than s_start ({a:g}), got {b:g}")
        if not path.closed and (a < 0 or b > path.length):
            raise r.error("s_end", f"range must lie within [0, {path.length:.2f}]")
    if b - a > path.length:
        raise r.error("margin_after" if corner is not None else "s_end", "patch is longer than the whole track")
    half = 0.5 * width + r.number("lateral_margin", lateral_default, nonneg=True)
    return FrictionPatch(geometry.strip_polygon(path, a, b, half, half, _PATCH_SPACING), mu, corner, label)


def _parse(file: FsPath, data: Any) -> Track:
    fname = str(file)
    if not isinstance(data, dict):
        raise TrackError(f"{fname}: top level must be a mapping of keys, got {type(data).__name__}")
    r = _Reader(fname, data)
    kind = r.get("kind")
    if kind not in KINDS:
        raise r.error("kind", f"must be one of {', '.join(KINDS)}, got {kind!r}")
    r.check_keys(_COMMON_KEYS | _KIND_KEYS[kind])
    name = str(r.get("name", file.stem))
    default_mu = r.mu("default_mu")

    path = None
    width = None
    ranges = np.zeros((0, 2))
    radius = None
    if kind == "flat":
        if r.has("width"):
            raise r.error("width", "flat ground is unbounded; remove 'width'")
    else:
        width = r.number("width", positive=True)
        if kind == "circle":
            radius = r.number("radius", positive=True)
            if width / 2 >= radius:
                raise r.error("width", f"half width ({width / 2:g} m) must be less than the radius ({radius:g} m)")
            path = geometry.circle_path(radius)
        else:
            verts = r.points("vertices", 3)
            raw_r = r.get("corner_radius")
            try:
                radii = np.broadcast_to(np.asarray(raw_r, dtype=np.float64), (verts.shape[0],)).copy()
            except (TypeError, ValueError):
                n = verts.shape[0]
                raise r.error("corner_radius", f"need one number per vertex ({n}) or one for all") from None
            for i, rad in enumerate(radii):
                if not (math.isfinite(rad) and rad > 0):
                    raise r.error(f"corner_radius[{i}]", f"must be > 0, got {rad:g}")
                if rad <= width / 2:
                    raise r.error(
                        f"corner_radius[{i}]", f"must exceed half the lane width ({width / 2:g} m), got {rad:g}"
                    )
            try:
                poly = geometry.filleted_polygon(verts, radii)
            except ValueError as exc:
                raise r.error("corner_radius" if "radius" in str(exc) else "vertices", str(exc)) from None
            path, ranges = poly.path, poly.corner_ranges
    spacing = r.number("spacing", 0.5, positive=True) if path is not None else 0.5
    lateral = r.number("patch_margin", 2.0, nonneg=True) if path is not None else 0.0

    raw_patches = r.get("patches", [])
    if not isinstance(raw_patches, list):
        raise r.error("patches", "must be a list")
    patches = []
    for j, raw in enumerate(raw_patches):
        if not isinstance(raw, dict):
            raise r.error(f"patches[{j}]", "must be a mapping")
        patches.append(_build_patch(_Reader(fname, raw, f"patches[{j}]."), path, width, ranges, lateral))

    if path is not None:
        centerline, cs = path.sample(spacing)
        length = path.length
    else:
        centerline, cs, length = np.zeros((0, 2)), np.zeros(0), 0.0
    track = Track(
        name=name,
        kind=kind,
        width=width,
        centerline=centerline,
        closed=path is not None,
        length=float(length),
        default_mu=default_mu,
        start_pose=(0.0, 0.0, 0.0),
        patches=tuple(patches),
        corner_count=int(ranges.shape[0]),
        corner_ranges=ranges,
        path=path,
        radius=radius,
        centerline_s=cs,
        source=fname,
    )
    return replace(track, start_pose=_start_pose(r, track))


def _start_pose(r: _Reader, track: Track) -> tuple[float, float, float]:
    raw = r.get("start", None)
    if raw is None:
        if track.path is None:
            return (0.0, 0.0, 0.0)
        raw = {"s": 0.0}
    if not isinstance(raw, dict):
        raise r.error("start", "must be a mapping {x, y, yaw} or {s}")
    sr = _Reader(r.file, raw, "start.")
    if sr.has("s"):
        sr.check_keys({"s"})
        if track.path is None:
            raise sr.error("s", "flat ground has no centre line; give x, y, yaw")
        x, y, yaw = track.pose_at(sr.number("s"))
        return (float(x), float(y), float(yaw))
    sr.check_keys({"x", "y", "yaw"})
    pose = (sr.number("x"), sr.number("y"), sr.number("yaw"))
    if bool(track.is_outside(pose[0], pose[1])):
        raise sr.error("x", f"start position ({pose[0]:g}, {pose[1]:g}) is outside the track")
    return pose


def load_track(
    name_or_path: str | os.PathLike[str], mu: float | None = None, corner_mu: Sequence[float] | None = None
) -> Track:
    """Load a shipped track by name (``config/tracks/<name>.yaml``) or any track YAML by path.

    Args:
        name_or_path: track name (see :func:`available_tracks`) or path to a YAML file.
        mu: if given, set μ everywhere (default and all patches), e.g. training at one level.
        corner_mu: if given, one μ per corner patch (applied after ``mu``), e.g. the paper's
            validation drive ``[0.45, 0.55, 0.65, 0.75, 0.85, 0.95]`` on ``six_corner``.

    Returns:
        The track.

    Raises:
        TrackError: unknown name, missing file, invalid YAML or invalid values.
    """
    file = _resolve(name_or_path)
    try:
        data = yaml.safe_load(file.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        what = getattr(exc, "problem", None) or type(exc).__name__
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        raise TrackError(f"{file}: invalid YAML: {what}{where}") from None
    except OSError as exc:
        raise TrackError(f"{file}: cannot read: {exc.strerror}") from None
    track = _parse(file, data)
    if mu is not None:
        track = track.with_mu(mu)
    if corner_mu is not None:
        track = track.with_corner_mu(corner_mu)
    return track
