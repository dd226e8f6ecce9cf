"""RealtimeLoop: a command on every tick; the previous plan shifted when a plan overruns (no ROS)."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from dpm_ros.mppi.realtime import PlanOutput, RealtimeLoop


class Recorder:
    def __init__(self):
        self.sent = []
        self.lock = threading.Lock()

    def __call__(self, stamp, steer, v_des, kind, out):
        with self.lock:
            self.sent.append((stamp, steer, v_des, kind))


def plan_after(delay: float, gate: threading.Event | None = None):
    def plan(stamp, payload):
        if gate is not None:
            gate.wait(5.0)
        time.sleep(delay)
        acts = np.stack([np.full(10, payload + 0.01 * j) for j in range(2)], axis=1) + np.arange(10)[:, None]
        return PlanOutput(float(acts[0, 0]), float(acts[0, 1]), acts)
    return plan


def loop_after_plan_a(rec: Recorder, gate: threading.Event) -> RealtimeLoop:
    """A loop whose first plan (A, stamp 0, tick 1) went out; ``gate`` is cleared, so the next plan blocks."""
    loop = RealtimeLoop(plan_after(0.0, gate), rec)
    gate.set()
    loop.on_state(0, 0.0)
    loop.tick()
    loop.wait_idle(2.0)
    gate.clear()
    return loop


def test_fast_plans_publish_their_own_command_once_per_tick():
    rec = Recorder()
    loop = RealtimeLoop(plan_after(0.0), rec)
    try:
        for k in range(5):
            loop.on_state(k * 100, float(k))
            assert loop.tick() == "plan"
            assert loop.wait_idle(2.0)
        assert [s[3] for s in rec.sent] == ["plan"] * 5
        assert [s[0] for s in rec.sent] == [0, 100, 200, 300, 400]
        assert loop.stats.overruns == 0 and loop.stats.on_time == 5
    finally:
        loop.close()


def test_overrun_sends_the_previous_plan_shifted_and_the_late_plan_is_not_sent():
    rec = Recorder()
    gate = threading.Event()
    loop = loop_after_plan_a(rec, gate)
    try:
        loop.on_state(100, 1.0)
        assert loop.tick() == "plan"                  # plan B (tick 2) blocks
        loop.on_state(200, 2.0)
        assert loop.tick() == "overrun"               # tick 3: plan A shifted by 2 steps
        assert rec.sent[-1][3] == "fallback" and rec.sent[-1][1] == pytest.approx(0.0 + 2)
        assert rec.sent[-1][0] == 200                 # answers the newest odometry
        gate.set()
        loop.wait_idle(2.0)
        assert [s[3] for s in rec.sent] == ["plan", "fallback"]   # B finished late: not sent
        assert loop.stats.late == 1 and loop.stats.overruns == 1
        assert loop.tick() == "plan"                  # tick 4: a fresh plan on stamp 200
        loop.wait_idle(2.0)
        assert rec.sent[-1][3] == "plan"
    finally:
        loop.close()


def test_no_new_odometry_repeats_and_then_stops():
    rec = Recorder()
    loop = RealtimeLoop(plan_after(0.0), rec, stale_ticks=3)
    try:
        assert loop.tick() == "idle" and not rec.sent       # nothing before the first odometry
        loop.on_state(0, 5.0)
        loop.tick()
        loop.wait_idle(2.0)
        kinds = [loop.tick() for _ in range(4)]
        assert kinds == ["repeat", "repeat", "stale", "stale"]
        assert rec.sent[-1][2] == 0.0 and rec.sent[-1][3] == "stop"
        assert rec.sent[1][1] == pytest.approx(5.0 + 1)           # the plan shifted by one step
        loop.on_state(0, 9.0)                                     # an old stamp again: ignored
        assert loop.tick() == "stale"
    finally:
        loop.close()


def test_a_failing_plan_is_counted_and_the_loop_goes_on():
    rec = Recorder()
    calls = {"n": 0}

    def plan(stamp, payload):
        calls["n"] += 1
        if calls["n"] == 1:
            raise RuntimeError("boom")
        return PlanOutput(0.1, 2.0, np.zeros((5, 2)))

    loop = RealtimeLoop(plan, rec)
    try:
        loop.on_state(0, 0.0)
        loop.tick()
        loop.wait_idle(2.0)
        assert loop.stats.errors == 1 and not rec.sent
        loop.on_state(100, 0.0)
        loop.tick()
        loop.wait_idle(2.0)
        assert rec.sent == [(100, 0.1, 2.0, "plan")]
    finally:
        loop.close()


def test_stale_ticks_must_be_positive():
    with pytest.raises(ValueError):
        RealtimeLoop(plan_after(0.0), Recorder(), stale_ticks=0)


def test_a_plan_missing_its_deadline_gives_way_to_the_fallback_and_every_tick_sends_one_command():
    rec = Recorder()
    gate = threading.Event()
    loop = loop_after_plan_a(rec, gate)
    try:
        assert loop.deadline() is False               # plan A already served its tick
        loop.on_state(100, 1.0)
        assert loop.tick() == "plan"                  # plan B blocks past its deadline
        assert loop.deadline() is True                # fallback: plan A shifted one step
        assert rec.sent[-1] == (100, pytest.approx(1.0), pytest.approx(0.01 + 1), "fallback")
        assert loop.deadline() is False               # once per tick
        gate.set()
        loop.wait_idle(2.0)
        assert len(rec.sent) == 2 and loop.stats.late == 1 and loop.stats.deadline_misses == 1
    finally:
        loop.close()


def test_stale_odometry_stop_ramps_v_des_down_with_the_steering_held():
    """The "stop" is the safe stop (stop_step m/s per tick), not v_des 0 at once (a full brake)."""
    rec = Recorder()
    loop = RealtimeLoop(plan_after(0.0), rec, stale_ticks=1, stop_step=0.3)
    try:
        loop.on_state(0, 5.0)
        loop.tick()
        loop.wait_idle(2.0)
        steer, v0 = rec.sent[-1][1], rec.sent[-1][2]
        for _ in range(3):
            loop.tick()
        stops = [s for s in rec.sent if s[3] == "stop"]
        assert stops and all(s[1] == steer for s in stops)
        assert [s[2] for s in stops] == pytest.approx([max(0.0, v0 - 0.3 * k) for k in range(1, len(stops) + 1)])
    finally:
        loop.close()
    with pytest.raises(ValueError):
        RealtimeLoop(plan_after(0.0), rec, stop_step=0.0)


def test_the_stop_steers_by_the_safe_stop_law_when_given_one():
    """Timer mode, no plan yet (the first plan still running): the "stop" steers by SafeStop's law
    from the newest measured state (one law with the simulator's failsafe and the core's
    fallback), not the angle held; a plan sent afterwards ends the stop."""
    from types import SimpleNamespace

    from dpm_ros.control.safe_stop import SafeStop

    rec, gate = Recorder(), threading.Event()

    def plan(stamp, payload):
        gate.wait(5.0)
        acts = np.zeros((10, 2))
        return PlanOutput(0.0, 5.0, acts)

    stop = SafeStop()
    loop = RealtimeLoop(plan, rec, stale_ticks=50, stop_step=0.3, safe_stop=stop, dt=0.1)
    ref = SafeStop()
    try:
        loop.on_state(0, SimpleNamespace(vx=8.0, vy=0.0, r=0.4))
        assert loop.tick() == "plan"
        assert loop.deadline() is True                # plan blocked, nothing planned before: a stop
        ref.start(8.0, 0.0, 0.4, 0.0)
        want = [ref.steering(8.0, 0.0, 0.4, 0.1)]
        for k in range(1, 4):                         # the yaw rate grows beyond the cut's path
            loop.on_state(k * 100, SimpleNamespace(vx=8.0, vy=0.5, r=0.9))
            assert loop.tick() == "overrun"
            want.append(ref.steering(8.0, 0.5, 0.9, 0.1))
        stops = [s for s in rec.sent if s[3] == "stop"]
        assert [s[1] for s in stops] == pytest.approx(want) and stops[-1][1] < -0.1   # countersteered
        assert stop.active
        gate.set()
        loop.wait_idle(2.0)
        loop.on_state(1000, SimpleNamespace(vx=8.0, vy=0.0, r=0.4))
        assert loop.tick() == "plan" and loop.wait_idle(2.0)
        assert rec.sent[-1][3] == "plan" and not stop.active
    finally:
        gate.set()
        loop.close()
