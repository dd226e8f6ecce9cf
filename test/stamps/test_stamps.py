"""The stamp protocol core (dpm_ros.stamps): every rule of its docstring, without ROS."""

from __future__ import annotations

import pytest

from dpm_ros.stamps import DEFAULT_WINDOW_NS, StampBuffer, StampGate, Verdict, newest_admitted

S = 1_000_000_000
DT = 100_000_000


def feed(gate: StampGate, stamps, clock=None) -> list[Verdict]:
    return [gate.check(ns, clock) for ns in stamps]


def test_in_order_stamps_are_new_and_a_resend_is_a_repeat():
    g = StampGate()
    assert feed(g, [0, DT, DT, 2 * DT]) == [Verdict.NEW, Verdict.NEW, Verdict.REPEAT, Verdict.NEW]
    assert g.newest == 2 * DT


def test_a_future_stamp_against_the_clock_is_refused_and_never_held():
    g = StampGate()
    assert feed(g, [63 * S], clock=63 * S) == [Verdict.NEW]
    assert g.check(63 * S + 10**6 * S, 63 * S) is Verdict.FUTURE
    assert g.newest == 63 * S                      # never became the held stamp
    assert g.check(63 * S + DT, 63 * S + DT) is Verdict.NEW
    assert g.refused == 1


def test_one_period_ahead_of_a_lagging_clock_is_fine():
    g = StampGate()
    assert g.check(5 * S + DT, clock_ns=5 * S) is Verdict.NEW   # odometry before its /clock
    assert g.check(5 * S + DT + DEFAULT_WINDOW_NS + 1, clock_ns=5 * S + DT) is Verdict.FUTURE


def test_the_first_stamp_is_bounded_by_the_clock_too():
    g = StampGate()
    assert g.check(10**6 * S, clock_ns=2 * S) is Verdict.FUTURE
    assert g.newest is None


def test_without_a_clock_a_single_stray_future_stamp_costs_nothing():
    g = StampGate()
    feed(g, [0, DT, 2 * DT])
    assert g.check(10**6 * S) is Verdict.FUTURE
    assert feed(g, [3 * DT, 4 * DT]) == [Verdict.NEW, Verdict.NEW]
    assert g.newest == 4 * DT


def test_without_a_clock_a_confirmed_forward_jump_is_a_new_timeline():
    g = StampGate()
    feed(g, [0, DT])
    far = 500 * S
    assert g.check(far) is Verdict.FUTURE
    assert g.check(far + DT) is Verdict.JUMP       # the second stamp confirms it
    assert g.check(far + 2 * DT) is Verdict.NEW


def test_a_resend_of_the_refused_stamp_confirms_it_without_a_clock():
    """A lockstep simulator re-sends the same stamp while it waits: that confirms the jump."""
    g = StampGate()
    feed(g, [0, DT])
    assert feed(g, [500 * S, 500 * S]) == [Verdict.FUTURE, Verdict.JUMP]


def test_a_stamp_going_back_far_is_a_jump_not_a_freeze():
    g = StampGate()
    feed(g, range(0, 30 * DT, DT))
    g.answer(29 * DT, "cmd")
    assert g.check(0) is Verdict.JUMP
    assert g.cached(29 * DT) is None               # the old timeline's answer is gone
    assert feed(g, [DT, 2 * DT]) == [Verdict.NEW, Verdict.NEW]
    assert g.jumps == 1


def test_a_little_late_stamp_is_ignored():
    g = StampGate()
    feed(g, [0, DT, 2 * DT, 3 * DT])
    assert g.check(DT) is Verdict.LATE
    assert g.newest == 3 * DT


def test_with_a_clock_an_old_stamp_is_stale_until_the_clock_goes_back_too():
    g = StampGate()
    feed(g, [60 * S], clock=60 * S)
    assert g.check(0, clock_ns=60 * S) is Verdict.LATE     # a stray old message: no reset
    assert g.check(0, clock_ns=0) is Verdict.JUMP          # the clock went back (bag loop): restart


def test_the_simulator_bound_zero_refuses_any_command_ahead_of_its_time():
    g = StampGate()
    assert g.check(5 * S, 5 * S, future_ns=0) is Verdict.NEW
    assert g.check(5 * S + 1, 5 * S, future_ns=0) is Verdict.FUTURE
    assert g.check(4 * S, 5 * S, future_ns=0) is Verdict.LATE  # never a jump: its clock only goes on


def test_cached_answer_replays_only_for_its_stamp():
    g = StampGate()
    g.check(DT)
    g.answer(DT, ("steer", 0.1))
    assert g.cached(DT) == ("steer", 0.1) and g.cached(2 * DT) is None
    g.reset()
    assert g.cached(DT) is None and g.newest is None


def test_counts_every_verdict():
    g = StampGate()
    feed(g, [0, 0, DT], clock=0)
    g.check(10 * S, 0)
    assert g.counts[Verdict.NEW] == 2 and g.counts[Verdict.REPEAT] == 1 and g.counts[Verdict.FUTURE] == 1


def test_bad_windows_and_limits_are_refused():
    with pytest.raises(ValueError):
        StampGate(-1)
    with pytest.raises(ValueError):
        StampBuffer(0)


def test_buffer_is_bounded_and_drops_answered_stamps():
    b = StampBuffer(limit=3)
    for k in range(10):
        b.put(k, k * 10)
    assert list(b) == [7, 8, 9] and len(b) == 3
    b.discard_through(8)
    assert list(b) == [9] and b.pop(9) == 90 and 9 not in b


def test_newest_admitted_answers_a_burst_once_on_its_newest_state():
    g = StampGate()
    batch = [(g.check(k * DT), k) for k in range(100)]
    skipped, answer = newest_admitted(batch)
    assert answer == (Verdict.NEW, 99) and len(skipped) == 99


def test_newest_admitted_skips_refused_and_replays_a_lone_repeat():
    g = StampGate()
    g.check(DT)
    assert newest_admitted([(g.check(DT), "a")]) == ([], (Verdict.REPEAT, "a"))
    assert newest_admitted([(g.check(2 * DT), "b"), (g.check(10**6 * S, 2 * DT), "x")]) == \
        ([], (Verdict.NEW, "b"))
    assert newest_admitted([(g.check(0), "late")]) == ([], None)
