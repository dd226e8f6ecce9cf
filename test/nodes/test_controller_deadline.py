"""The controller node's deadline keeping (issue [J] item 2): trigger timer plans with the anytime
policy's K and reports it; trigger odom (lockstep) has no policy and always K = samples."""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Odometry

from dpm_ros.nodes.messages import ns_to_stamp, yaw_to_quaternion
from dpm_ros.nodes.smppi_controller import SmppiControllerNode

FAST = {"samples": 64, "samples_min": 16, "horizon": 5, "compile": False}


def odom(ns: int) -> Odometry:
    m = Odometry()
    m.header.stamp = ns_to_stamp(ns)
    m.header.frame_id, m.child_frame_id = "map", "base_link"
    m.pose.pose.position.x = 20.0
    m.pose.pose.orientation = yaw_to_quaternion(math.pi / 2)
    m.twist.twist.linear.x = 8.0
    return m


def values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def test_timer_mode_steps_k_down_over_budget_and_reports_it(make):
    # a 1 µs budget: every real plan is over it, so K falls to the bottom rung and stays there
    node = make(SmppiControllerNode, **FAST, trigger="timer", cycle_budget=1e-6)
    statuses = []
    node.pub_diag_all.publish = lambda m: statuses.extend(m.status)
    try:
        assert node.core.k_ladder() == (64, 32, 16)
        ready = values(node._ready_status().status[0])
        assert ready["k_ladder"] == "64,32,16"
        used = []
        for i in range(1, 4):
            node._on_odom(odom(i * 100_000_000))
            assert node.loop.tick() == "plan"
            assert node.loop.wait_idle(timeout=30)
            plan = [values(s) for s in statuses if "samples_steps_down" in values(s) and "plan_ms" in values(s)]
            used.append(int(plan[-1]["samples"]))
        assert used == [64, 16, 16]
        last = values(statuses[-1])
        assert last["samples_max"] == "64" and last["samples_min"] == "16" and int(last["over_budget_plans"]) == 3
        assert "deadline_misses" in last and last["samples_steps_down"] == "1"
    finally:
        node.loop.close(wait=True)


def test_lockstep_has_no_deadline_keeping(make):
    node = make(SmppiControllerNode, **FAST, cycle_budget=1e-6)     # trigger odom (the default)
    statuses = []
    node.pub_diag_all.publish = lambda m: statuses.extend(m.status)
    assert node.core.anytime is None and node.core.k_ladder() == (64,)
    for i in range(1, 4):
        node._on_odom(odom(i * 100_000_000))
    used = [values(s)["samples"] for s in statuses if "plan_ms" in values(s)]
    assert used == ["64"] * 3 and not any("samples_steps_down" in values(s) for s in statuses)


def test_samples_min_is_validated(make):
    import pytest
    from rclpy.exceptions import InvalidParameterValueException

    with pytest.raises(InvalidParameterValueException, match="samples_min out of range"):
        make(SmppiControllerNode, **{**FAST, "samples_min": 0})
