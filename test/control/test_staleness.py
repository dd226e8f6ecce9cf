"""The PI's v_des staleness latch: stale at once, back only after a fresh hold, reports throttled and counted."""

from __future__ import annotations

import pytest

from dpm_ros.control.staleness import BACK, STALE, StaleLatch

MS = 1_000_000


def test_stale_at_once_and_back_after_the_hold():
    latch = StaleLatch(timeout_ns=500 * MS)
    assert latch.update(400 * MS, 0) is None and not latch.stale
    assert latch.update(600 * MS, 0) == STALE and latch.stale and latch.episodes == 1
    assert latch.update(700 * MS, 650 * MS) is None and latch.stale          # fresh, but not for the hold yet
    assert latch.update(1100 * MS, 1050 * MS) is None
    assert latch.update(1200 * MS, 1150 * MS) == BACK and not latch.stale    # fresh since 700 ms: 500 ms


def test_a_lag_jittering_around_the_timeout_does_not_flap():
    """The controller's answers lag 0.45 / 0.55 s alternately (a loaded realtime run): one episode, no 'back'."""
    latch = StaleLatch(timeout_ns=500 * MS)
    transitions = []
    for k in range(1, 3000):                                                 # 5 minutes at 10 Hz
        now = k * 100 * MS
        lag = (450 if k % 2 else 550) * MS
        t = latch.update(now, now - lag)
        if t:
            transitions.append(t)
    assert transitions == [STALE]
    assert latch.episodes == 1


def test_the_old_rule_would_have_flapped_every_period():
    """The same jitter with no hold (back on the first fresh v_des) is one stale and one back per 0.2 s."""
    latch = StaleLatch(timeout_ns=500 * MS, hold_ns=0)
    n = sum(1 for k in range(1, 3000) if latch.update(k * 100 * MS, k * 100 * MS - (450 if k % 2 else 550) * MS))
    assert n > 2000


def test_reports_are_throttled_and_count_what_they_left_out():
    latch = StaleLatch(timeout_ns=500 * MS, hold_ns=0, report_every_ns=5000 * MS)
    lines = []
    for k in range(1, 3000):
        now = k * 100 * MS
        t = latch.update(now, now - (450 if k % 2 else 550) * MS)
        text = latch.report(t, now)
        if text:
            lines.append((t, text))
    assert len(lines) <= 300 // 5 + 1                                       # one per 5 s at most
    assert lines[0] == (STALE, "episode 1")
    assert "changes not logged since the last report" in lines[1][1]


def test_bad_settings_are_refused():
    with pytest.raises(ValueError):
        StaleLatch(timeout_ns=0)
    with pytest.raises(ValueError):
        StaleLatch(timeout_ns=MS, hold_ns=-1)

