"""Which ΔCα a DPM-R plan that cannot wait for its estimate uses (realtime): fresh, held, or missing.

The risk law (:mod:`dpm_ros.mppi.risk`) turns a missing ΔCα into v_min, and v_ref climbs back from
there at ``risk_v_ref_rise`` only (0.2 m/s²: 20 s from 3 to 7 m/s) — right when the estimator has
died while the car drives on, wrong across a short outage of the planner's inputs.  Two cases:

* **odometry flows, no newer estimate** (the estimator lags or died): the newest estimate counts
  while it is at most ``timeout_ns`` older than the state planned on, then it is missing — as before.
* **no odometry either** (a lost link, the planner host stalled): nothing new is known about the
  road, and the car, cut off from its planner, ran the vehicle's safe stop.  When odometry returns,
  the estimator first works through the backlog reliable QoS delivers (up to 10 s of queued states,
  answered in order: over a second on a loaded CPU, measured) while the controller answers only the
  newest; meanwhile the newest estimate is **held** — if it was fresh when the gap began — while it
  is at most ``hold_ns`` older than the state planned on.  An outage longer than ``hold_ns``, or an
  estimator that does not catch up within it, ends in v_min, the cautious fallback.

The first plan of a timeline waits (:meth:`may_plan`) for a fresh estimate, at most ``first_wait_ns``.
A gap is odometry stamps more than ``timeout_ns`` apart.  No ROS import; the node feeds it
(``smppi_controller``, parameters ``risk_timeout`` and ``risk_hold``; msg_docs/smppi_controller.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

FRESH, HELD, MISSING = "fresh", "held", "missing"


@dataclass
class RiskHold:
    timeout_ns: int
    hold_ns: int
    first_wait_ns: int = 2_000_000_000

    def __post_init__(self) -> None:
        self.set_limits(self.timeout_ns, self.hold_ns, self.first_wait_ns)
        self.reset()

    def set_limits(self, timeout_ns: int, hold_ns: int, first_wait_ns: int) -> None:
        """The three limits, validated (at construction and when the node's parameters change)."""
        if timeout_ns <= 0 or hold_ns < 0 or first_wait_ns < 0:
            raise ValueError(f"need timeout > 0, hold >= 0 and first wait >= 0, got {timeout_ns} ns, "
                             f"{hold_ns} ns, {first_wait_ns} ns")
        self.timeout_ns, self.hold_ns, self.first_wait_ns = int(timeout_ns), int(hold_ns), int(first_wait_ns)

    def reset(self) -> None:
        """A new timeline: nothing known."""
        self.estimate: tuple[int, float] | None = None     # (stamp, ΔCα) of the newest estimate
        self._odom_ns: int | None = None                    # newest odometry stamp seen
        self._gap: tuple[int, int] | None = None            # (last stamp before, first stamp after) the newest gap
        self._first_ns: int | None = None                   # first odometry stamp of this timeline
        self.held = 0                                       # plans that used a held estimate
        self.started = False                                # may_plan said yes once: the first plan is made

    def on_estimate(self, ns: int, delta_c_alpha: float) -> None:
        if self.estimate is None or ns >= self.estimate[0]:
            self.estimate = (int(ns), float(delta_c_alpha))

    def on_odometry(self, ns: int) -> None:
        """A state the controller received (call it before :meth:`value` for that state)."""
        ns = int(ns)
        if self._first_ns is None:
            self._first_ns = ns
        if self._odom_ns is not None and ns - self._odom_ns > self.timeout_ns:
            self._gap = (self._odom_ns, ns)
        if self._odom_ns is None or ns > self._odom_ns:
            self._odom_ns = ns

    def may_plan(self, ns: int) -> bool:
        """Before the first plan: wait for a fresh ΔCα from the estimator (it answers the same odometry, but
        its first answer comes after its own discovery of the simulator and first forward pass: over
        1 s wall at a load of 10 on 2 cores, measured), at most ``first_wait_ns`` from the first state;
        then plan (v_min if still none).  A first plan at v_min holds v_ref down for
        (v_ref − v_min) / rise seconds.  Once it said yes it says yes until :meth:`reset`."""
        if not self.started:
            self.started = (self.classify(ns) != MISSING or self._first_ns is None
                            or int(ns) - self._first_ns > self.first_wait_ns)
        return self.started

    def classify(self, ns: int) -> str:
        """FRESH, HELD or MISSING for a plan on the state at ``ns``."""
        if self.estimate is None:
            return MISSING
        est_ns = self.estimate[0]
        if ns - est_ns <= self.timeout_ns:
            return FRESH
        gap = self._gap
        if gap is not None and gap[0] - est_ns <= self.timeout_ns and ns - est_ns <= self.hold_ns:
            return HELD                         # fresh when the gap began (or made during it), not too old
        return MISSING

    def value(self, ns: int) -> float:
        """ΔCα [N/rad] for a plan on the state at ``ns``; ``inf`` when missing (the law's v_min)."""
        kind = self.classify(ns)
        if kind == MISSING:
            return math.inf
        if kind == HELD:
            self.held += 1
        return self.estimate[1]
