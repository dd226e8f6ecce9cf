"""The data campaigns of the paper (Sec. IV-C) as deterministic episode lists.

Training: ``minutes`` (70) of driving at 10 Hz, the four maneuvers × seven friction levels
μ ∈ {0.4, 0.5, ..., 1.0} in equal shares, zig-zag and high-speed on ``six_corner``, sliding and
random motion on ``flat_ground``, cut into episodes of at most ``max_episode`` seconds (90).
Validation: ``six_corner`` with corner μ [0.45, 0.55, 0.65, 0.75, 0.85, 0.95] (the rest 1.0), high-speed
and zig-zag driving.

Durations are whole control periods (integer ``ticks`` of 0.1 s), so the plan totals exactly
``round(minutes * 600)`` ticks.  Seeds come from ``numpy.random.SeedSequence(seed)``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dpm_ros.driving.maneuvers import MANEUVERS, TRACK_MANEUVERS, V_MAX

MU_LEVELS = (0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
VALIDATION_CORNER_MU = (0.45, 0.55, 0.65, 0.75, 0.85, 0.95)
TRACK = "six_corner"
FLAT = "flat_ground"
CONTROL_DT = 0.1
SURFACE_RE = re.compile(r"[A-Za-z0-9_.-]{1,32}")
TICKS_PER_S = 10


@dataclass(frozen=True)
class Episode:
    """One drive: a maneuver on a track at one friction setting, from the track's start pose."""

    index: int
    maneuver: str
    track: str
    mu: float | None  # μ everywhere (None: the track file's values)
    ticks: int  # duration in control periods (0.1 s)
    seed: int
    corner_mu: tuple[float, ...] | None = None  # per-corner μ applied after ``mu``
    v_max: float = V_MAX
    surface: str | None = None  # your label of the road (external episodes: friction is not ours to set)

    @property
    def duration(self) -> float:
        """[s]"""
        return self.ticks / TICKS_PER_S

    @property
    def name(self) -> str:
        if self.surface:
            return f"{self.index:03d}_{self.maneuver}_{self.surface}"
        mu = "val" if self.corner_mu else f"mu{self.mu:.2f}" if self.mu is not None else "mu_track"
        return f"{self.index:03d}_{self.maneuver}_{mu}"

    def load_track(self):
        from dpm_ros.track import load_track

        return load_track(self.track, mu=self.mu, corner_mu=self.corner_mu)


def _split(total: int, parts: int) -> list[int]:
    """``total`` split into ``parts`` integers differing by at most one (larger first)."""
    base, extra = divmod(total, parts)
    return [base + (1 if i < extra else 0) for i in range(parts)]


def _seeds(seed: int, n: int) -> list[int]:
    return [int(v) for v in np.random.SeedSequence(int(seed)).generate_state(n, dtype=np.uint32)]


def track_for(maneuver: str) -> str:
    return TRACK if maneuver in TRACK_MANEUVERS else FLAT


def training_campaign(minutes: float = 70.0, seed: int = 0, mu_levels: Sequence[float] = MU_LEVELS,
                      maneuvers: Sequence[str] = MANEUVERS, max_episode: float = 90.0,
                      v_max: float = V_MAX) -> list[Episode]:
    """The training plan: every (μ, maneuver) cell gets an equal share of ``minutes``.

    Each cell's share is cut into the fewest episodes of at most ``max_episode`` seconds (equal
    lengths ±0.1 s); with the defaults that is 28 cells of 150 s, two 75 s episodes each.  Episodes
    are ordered by μ, then maneuver.  Raises ValueError on an empty or impossible plan.
    """
    if not (math.isfinite(minutes) and minutes > 0):
        raise ValueError(f"minutes must be > 0, got {minutes}")
    if not (math.isfinite(max_episode) and max_episode >= CONTROL_DT):
        raise ValueError(f"max_episode must be >= {CONTROL_DT} s, got {max_episode}")
    unknown = [m for m in maneuvers if m not in MANEUVERS]
    if unknown or not maneuvers:
        raise ValueError(f"maneuvers must be a non-empty subset of {MANEUVERS}, got {list(maneuvers)}")
    if not mu_levels or not all(0.0 < float(m) <= 2.0 for m in mu_levels):
        raise ValueError(f"mu_levels must be a non-empty list of values in (0, 2], got {list(mu_levels)}")
    cells = [(float(mu), m) for mu in mu_levels for m in maneuvers]
    total = round(minutes * 60 * TICKS_PER_S)
    if total < len(cells):
        raise ValueError(f"{minutes} min is less than one control period per (μ, maneuver) cell")
    max_ticks = int(math.floor(max_episode * TICKS_PER_S + 1e-9))
    plan: list[tuple[float, str, int]] = []
    for (mu, man), cell_ticks in zip(cells, _split(total, len(cells))):
        n = max(1, math.ceil(cell_ticks / max_ticks))
        plan += [(mu, man, ticks) for ticks in _split(cell_ticks, n)]
    seeds = _seeds(seed, len(plan))
    return [Episode(i, man, track_for(man), mu, ticks, s, None, float(v_max))
            for i, ((mu, man, ticks), s) in enumerate(zip(plan, seeds))]


def validation_campaign(minutes: float = 4.0, seed: int = 1, maneuvers: Sequence[str] = ("high_speed", "zigzag"),
                        corner_mu: Sequence[float] = VALIDATION_CORNER_MU, max_episode: float = 120.0,
                        v_max: float = V_MAX) -> list[Episode]:
    """The validation plan: ``six_corner`` with one μ per corner (rest 1.0), equal shares per maneuver."""
    if not (math.isfinite(minutes) and minutes > 0):
        raise ValueError(f"minutes must be > 0, got {minutes}")
    bad = [m for m in maneuvers if m not in TRACK_MANEUVERS]
    if bad or not maneuvers:
        raise ValueError(f"validation maneuvers must be track maneuvers {TRACK_MANEUVERS}, got {list(maneuvers)}")
    total = round(minutes * 60 * TICKS_PER_S)
    max_ticks = int(math.floor(max_episode * TICKS_PER_S + 1e-9))
    plan: list[tuple[str, int]] = []
    for man, cell_ticks in zip(maneuvers, _split(total, len(maneuvers))):
        n = max(1, math.ceil(cell_ticks / max_ticks))
        plan += [(man, ticks) for ticks in _split(cell_ticks, n) if ticks > 0]
    seeds = _seeds(seed, len(plan))
    cm = tuple(float(v) for v in corner_mu)
    return [Episode(i, man, TRACK, None, ticks, s, cm, float(v_max))
            for i, ((man, ticks), s) in enumerate(zip(plan, seeds))]


def plan_summary(episodes: Sequence[Episode]) -> dict[str, float]:
    """Seconds per maneuver and per μ level (``corner_mu`` episodes count under "validation", external
    ones under "surface=<label>": their μ is None, whatever the user's road is)."""
    out: dict[str, float] = {}
    for ep in episodes:
        out[ep.maneuver] = out.get(ep.maneuver, 0.0) + ep.duration
        key = ("validation" if ep.corner_mu else f"mu={ep.mu:g}" if ep.mu is not None
               else f"surface={ep.surface or 'track'}")
        out[key] = out.get(key, 0.0) + ep.duration
    out["total"] = sum(ep.ticks for ep in episodes) / TICKS_PER_S
    return out


def external_campaign(minutes: float = 20.0, seed: int = 0, maneuvers: Sequence[str] = ("slide", "random"),
                      max_episode: float = 90.0, v_max: float = V_MAX, surface: str = "ext") -> list[Episode]:
    """A plan for *your* simulator (``dpm-ros collect --external``): friction is not ours to set.

    Equal shares of ``minutes`` per maneuver, cut like :func:`training_campaign`; ``mu`` is None
    (whatever your simulator's road is — run the command once per surface you want covered);
    ``surface`` labels the episodes (names ``000_slide_<surface>``), so recordings of several roads
    can be read as one data set without name clashes.
    The default maneuvers need only open flat ground; zigzag / high_speed follow ``six_corner``'s
    centre line and so need that track in your simulator's ``map`` frame.
    """
    plan = training_campaign(minutes, seed, mu_levels=(1.0,), maneuvers=maneuvers, max_episode=max_episode,
                             v_max=v_max)
    if not SURFACE_RE.fullmatch(surface or ""):
        raise ValueError(f"surface must be a short label of letters, digits, '_', '.' or '-', got {surface!r}")
    return [Episode(ep.index, ep.maneuver, ep.track, None, ep.ticks, ep.seed, None, ep.v_max, surface)
            for ep in plan]
