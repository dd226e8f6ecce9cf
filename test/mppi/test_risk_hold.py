"""The realtime DPM-R estimate rule (dpm_ros.mppi.risk_hold): fresh, held across an outage, missing."""

from __future__ import annotations

import math

import pytest

from dpm_ros.mppi.risk_hold import FRESH, HELD, MISSING, RiskHold

S = 1_000_000_000
DT = S // 10


def _drive(hold: RiskHold, t0: int, t1: int, estimates: bool = True) -> None:
    """Odometry every 0.1 s from t0 to t1 (ns), each answered by an estimate of ΔCα 2000 when ``estimates``."""
    for ns in range(t0, t1 + 1, DT):
        hold.on_odometry(ns)
        if estimates:
            hold.on_estimate(ns, 2000.0)


def test_odometry_without_estimates_goes_missing_after_the_timeout():
    """The estimator died while the car drives on: the last estimate counts risk_timeout, then v_min."""
    h = RiskHold(timeout_ns=S // 2, hold_ns=5 * S)
    _drive(h, 0, 2 * S)
    _drive(h, 2 * S + DT, 4 * S, estimates=False)
    assert h.classify(2 * S + 5 * DT) == FRESH
    assert h.classify(2 * S + 6 * DT) == MISSING
    assert h.value(4 * S) == math.inf


def test_a_short_outage_holds_the_last_estimate_until_the_estimator_answers_again():
    """Link down 2 s (no odometry, no estimate): the plans on the first states after it keep the
    last estimate (not v_min); a new estimate replaces it."""
    h = RiskHold(timeout_ns=S // 2, hold_ns=5 * S)
    _drive(h, 0, 10 * S)
    h.on_odometry(12 * S)                          # the link is back: a state, its estimate not yet in
    assert h.classify(12 * S) == HELD and h.value(12 * S) == 2000.0
    h.on_odometry(12 * S + DT)
    assert h.value(12 * S + DT) == 2000.0 and h.held == 2
    h.on_estimate(9 * S, 900.0)                             # an older one, late: ignored
    assert h.value(12 * S + DT) == 2000.0
    h.on_estimate(11 * S, 700.0)          # the estimator works through the backlog of the outage
    assert h.classify(12 * S + DT) == HELD and h.value(12 * S + DT) == 700.0
    h.on_estimate(12 * S + DT, 500.0)
    assert h.classify(12 * S + DT) == FRESH and h.value(12 * S + DT) == 500.0


def test_the_hold_is_bounded_by_the_estimates_age():
    h = RiskHold(timeout_ns=S // 2, hold_ns=5 * S)
    _drive(h, 0, 10 * S)
    _drive(h, 12 * S, 15 * S, estimates=False)             # back, but the estimator stays silent
    assert h.classify(15 * S) == HELD                       # 5 s after the last estimate
    h.on_odometry(15 * S + DT)
    assert h.classify(15 * S + DT) == MISSING               # risk_hold from its stamp: v_min
    long = RiskHold(timeout_ns=S // 2, hold_ns=5 * S)
    _drive(long, 0, 10 * S)
    long.on_odometry(16 * S)                                # a 6 s outage > risk_hold: cautious
    assert long.classify(16 * S) == MISSING
    off = RiskHold(timeout_ns=S // 2, hold_ns=0)           # risk_hold 0: the old rule
    _drive(off, 0, 10 * S)
    off.on_odometry(12 * S)
    assert off.classify(12 * S) == MISSING


def test_an_estimate_already_stale_when_the_gap_began_is_not_held():
    h = RiskHold(timeout_ns=S // 2, hold_ns=5 * S)
    _drive(h, 0, 9 * S)
    _drive(h, 9 * S + DT, 10 * S, estimates=False)          # the estimator stopped 1 s before the cut
    h.on_odometry(12 * S)
    assert h.classify(12 * S) == MISSING


def test_the_first_plan_waits_for_the_first_estimate_at_most_first_wait():
    h = RiskHold(timeout_ns=S // 2, hold_ns=5 * S, first_wait_ns=S // 2)
    h.on_odometry(0)
    assert not h.may_plan(0)
    h.on_estimate(0, 100.0)
    assert h.may_plan(0) and h.value(0) == 100.0
    lagging = RiskHold(timeout_ns=S // 2, hold_ns=5 * S, first_wait_ns=2 * S)
    lagging.on_estimate(0, 100.0)                            # one early estimate, then none
    for ns in range(0, 10 * DT, DT):
        lagging.on_odometry(ns)
    assert not lagging.may_plan(9 * DT)                     # it is stale: still waiting for a fresh one
    lagging.on_estimate(8 * DT, 50.0)
    assert lagging.may_plan(9 * DT) and lagging.value(9 * DT) == 50.0
    for ns in range(10 * DT, 21 * DT, DT):                   # later the estimator lags: the loop plans on
        lagging.on_odometry(ns)
    assert lagging.may_plan(20 * DT) and lagging.value(20 * DT) == math.inf
    silent = RiskHold(timeout_ns=S // 2, hold_ns=5 * S, first_wait_ns=S // 2)
    for ns in range(0, 6 * DT, DT):
        silent.on_odometry(ns)
        assert not silent.may_plan(ns)
    silent.on_odometry(6 * DT)
    assert silent.may_plan(6 * DT) and silent.value(6 * DT) == math.inf
    silent.reset()                                           # a new timeline waits again
    silent.on_odometry(0)
    assert not silent.may_plan(0)


def test_bad_bounds_are_refused():
    with pytest.raises(ValueError):
        RiskHold(timeout_ns=0, hold_ns=S)
    with pytest.raises(ValueError):
        RiskHold(timeout_ns=S, hold_ns=-1)
    with pytest.raises(ValueError):
        RiskHold(timeout_ns=S, hold_ns=S, first_wait_ns=-1)
