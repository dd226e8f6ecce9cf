"""Deadline keeping for realtime runs: plan with fewer samples when a plan would overrun its budget.

Why: on a busy CPU (a car computer also runs perception and logging) a plan at the full K took
longer than the 100 ms period, the realtime loop then sent shifted old plans, and the PI braked and
released.  An answer with fewer samples on time is better than a full answer late.

The law (:class:`AnytimePolicy`), per finished plan with its measured cycle ``c`` at K = k:

* the plan time is modelled as proportional to K (``c · k' / k`` at another rung k'): pessimistic
  for a step up (a fixed per-step cost does not grow with K), optimistic for a step down, which
  simply repeats on the next plan when it was not enough;
* **down at once** when ``c > headroom · budget`` (the next plan would likely overrun: load rises
  before it misses): to the largest rung whose estimate fits ``headroom · budget``, at least one rung;
* **up one rung** after ``recover_plans`` plans in a row whose estimate at the next rung up fits
  ``up_share · budget`` (``up_share`` < ``headroom``: the hysteresis, so K does not flap at a
  boundary).

K comes from a small fixed ladder (``samples``, ``samples``/2, … down to ``samples_min``), because
the model step is compiled with static shapes: every distinct K is a compiled graph, so the
controller warms up exactly these at start (:meth:`DrivingController.k_ladder`).  Only realtime
runs use it (``trigger: timer``): lockstep stays deterministic, always K = ``samples``.
No ROS, no wall clock inside: the caller passes measured seconds (tests pass a fake clock).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

#: a plan above this share of the budget steps K down, to a rung whose estimate fits it (room for jitter)
HEADROOM = 0.8
#: a step up needs the next rung's estimate within this share of the budget (hysteresis: < HEADROOM)
UP_SHARE = 0.6
#: plans in a row that must fit UP_SHARE at the next rung before stepping up (≈ 1 s at 10 Hz)
RECOVER_PLANS = 10


def k_ladder(samples: int, samples_min: int) -> tuple[int, ...]:
    """The rungs, largest first: ``samples`` halved while at least ``samples_min`` (so the bottom
    is the smallest halving ≥ ``samples_min``; ``samples_min`` = ``samples``: one rung, no policy)."""
    samples, samples_min = int(samples), int(samples_min)
    if samples < 1 or samples_min < 1:
        raise ValueError(f"samples and samples_min must be >= 1, got {samples}, {samples_min}")
    if samples_min > samples:
        raise ValueError(f"samples_min ({samples_min}) must not exceed samples ({samples})")
    rungs = [samples]
    while rungs[-1] % 2 == 0 and rungs[-1] // 2 >= samples_min:
        rungs.append(rungs[-1] // 2)
    return tuple(rungs)


@dataclass
class AnytimePolicy:
    """K for the next plan from the measured cycles (see the module docstring).

    ``budget_s``: the time a plan may take (the realtime loop's deadline after its tick).
    """

    samples: int
    samples_min: int
    budget_s: float
    headroom: float = HEADROOM
    up_share: float = UP_SHARE
    recover_plans: int = RECOVER_PLANS
    ladder: tuple[int, ...] = field(init=False)
    rung: int = field(init=False, default=0)            # index into ladder; 0 = samples
    steps_down: int = field(init=False, default=0)
    steps_up: int = field(init=False, default=0)
    over_budget: int = field(init=False, default=0)      # plans whose cycle exceeded budget_s
    plans: int = field(init=False, default=0)
    used: Counter = field(init=False, default_factory=Counter)   # K -> plans made with it
    last_cycle_s: float = field(init=False, default=0.0)
    _fits: int = field(init=False, default=0, repr=False)

    def __post_init__(self) -> None:
        self.ladder = k_ladder(self.samples, self.samples_min)
        if not (math.isfinite(self.budget_s) and self.budget_s > 0):
            raise ValueError(f"budget must be a positive number of seconds, got {self.budget_s!r}")
        if not (0 < self.up_share < self.headroom <= 1):
            raise ValueError(f"need 0 < up_share < headroom <= 1, got {self.up_share}, {self.headroom}")
        if self.recover_plans < 1:
            raise ValueError("recover_plans must be >= 1")

    @property
    def k(self) -> int:
        """K for the next plan."""
        return self.ladder[self.rung]

    def update(self, cycle_s: float, k: int | None = None) -> int:
        """Take one finished plan's cycle ``cycle_s`` [s] made with ``k`` samples (default: the
        current rung); returns K for the next plan.  A non-finite or negative time is ignored."""
        k = self.k if k is None else int(k)
        if not (math.isfinite(cycle_s) and cycle_s >= 0):
            return self.k
        self.plans += 1
        self.used[k] += 1
        self.last_cycle_s = float(cycle_s)
        per_sample = cycle_s / max(k, 1)
        if cycle_s > self.budget_s:
            self.over_budget += 1
        if cycle_s > self.headroom * self.budget_s:
            self._fits = 0
            target = self.rung + 1
            while target < len(self.ladder) - 1 and per_sample * self.ladder[target] > self.headroom * self.budget_s:
                target += 1
            target = min(target, len(self.ladder) - 1)
            if target > self.rung:
                self.steps_down += 1
                self.rung = target
            return self.k
        if self.rung == 0:
            return self.k
        if per_sample * self.ladder[self.rung - 1] <= self.up_share * self.budget_s:
            self._fits += 1
            if self._fits >= self.recover_plans:
                self._fits = 0
                self.rung -= 1
                self.steps_up += 1
        else:
            self._fits = 0
        return self.k

    def counters(self) -> tuple[tuple[str, object], ...]:
        """Key/values for the controller's diagnostics (msg_docs/diagnostics.md)."""
        return (("samples_max", self.samples), ("samples_min", self.ladder[-1]), ("samples_next", self.k),
                ("samples_steps_down", self.steps_down), ("samples_steps_up", self.steps_up),
                ("over_budget_plans", self.over_budget), ("cycle_budget_ms", 1000.0 * self.budget_s),
                ("last_cycle_ms", 1000.0 * self.last_cycle_s),
                *((f"plans_at_{k}", self.used[k]) for k in self.ladder))   # every plan, late ones too
