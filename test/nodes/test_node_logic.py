"""Stamp pairing, duplicates and staleness of pi_controller / profile_driver, driven by direct callbacks.

The nodes are built in a private rclpy context and never spun: the tests call the subscription
callbacks with hand-made messages and record what the nodes publish, so the order of arrival is
exactly the one written in each test.
"""

from __future__ import annotations

import math

import pytest
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter

from dpm_ros.control.pi import PISpeedController
from dpm_ros.control.profile import load_profile
from dpm_ros.nodes.messages import (
    ns_to_stamp,
    pedal_cmd_msg,
    pedals_from_msg,
    stamp_to_ns,
    steering_cmd_msg,
    steering_from_msg,
    v_des_from_msg,
    v_des_msg,
)
from dpm_ros.nodes.pi_controller import PIControllerNode
from dpm_ros.nodes.profile_driver import ProfileDriverNode

MS100 = 100_000_000


class Recorder:
    def __init__(self):
        self.msgs = []

    def publish(self, msg):
        self.msgs.append(msg)


def odom(k: int, vx: float) -> Odometry:
    msg = Odometry()
    msg.header.stamp = ns_to_stamp(k * MS100)
    msg.twist.twist.linear.x = vx
    return msg


def v_des(k: int, v: float):
    return v_des_msg(k * MS100, v)


def pedals(rec: Recorder) -> list[tuple[int, float, float]]:
    return [(stamp_to_ns(m.header.stamp) // MS100, *pedals_from_msg(m)) for m in rec.msgs]


@pytest.fixture()
def pi(context):
    def build(**overrides):
        node = PIControllerNode(context=context,
                                parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
        node.pub = Recorder()
        built.append(node)
        return node

    built = []
    yield build
    for n in built:
        n.destroy_node()


def test_pi_pairs_v_des_with_same_stamp_odometry_in_either_order(pi):
    node = pi()
    ref = PISpeedController(node.controller.gains)
    node._on_odom(odom(0, 0.0))
    assert node.pub.msgs == []  # waits for v_des(0)
    node._on_v_des(v_des(0, 8.0))
    node._on_v_des(v_des(1, 8.0))  # v_des first this time: buffered
    assert len(node.pub.msgs) == 1
    node._on_odom(odom(1, 0.5))
    expect = [(0, *ref.update(8.0, 0.0, 0.1)), (1, *ref.update(8.0, 0.5, 0.1))]
    assert pedals(node.pub) == expect


def test_pi_dt_comes_from_stamp_differences(pi):
    node = pi()
    ref = PISpeedController(node.controller.gains)
    for k, dt in ((0, 0.1), (3, 0.3), (4, 0.1)):  # stamps 0, 0.3, 0.4 s
        node._on_odom(odom(k, 2.0))
        node._on_v_des(v_des(k, 5.0))
        assert pedals(node.pub)[-1] == (k, *ref.update(5.0, 2.0, dt))


def test_pi_never_integrates_a_stamp_twice(pi):
    node = pi()
    node._on_odom(odom(0, 0.0))
    node._on_v_des(v_des(0, 8.0))
    integral = node.controller.integral
    node._on_odom(odom(0, 0.0))  # lockstep resend: answered again, unchanged
    node._on_v_des(v_des(0, 8.0))
    assert node.controller.integral == integral
    assert pedals(node.pub) == [pedals(node.pub)[0]] * 3
    node._on_odom(odom(2, 1.0))
    node._on_v_des(v_des(2, 8.0))
    n = len(node.pub.msgs)
    node._on_v_des(v_des(1, 8.0))  # older than the last answer: ignored
    node._on_odom(odom(1, 1.0))
    assert len(node.pub.msgs) == n


def test_pi_brakes_when_v_des_is_stale_and_resumes(pi, caplog):
    """Stale v_des: the safe stop through the PI (speed target falling at stale_decel, no throttle)."""
    from dpm_ros.control.safe_stop import SafeStop, SafeStopConfig, pi_stop_pedals

    node = pi(v_des_timeout=0.5, stale_decel=2.0, stale_jerk=4.0)
    ref_stop, ref_pi = SafeStop(SafeStopConfig(decel=2.0, jerk=4.0)), PISpeedController(node.controller.gains)
    node._on_odom(odom(0, 5.0))
    node._on_v_des(v_des(0, 5.0))
    for k in range(1, 6):  # 0.1 .. 0.5 s: within the timeout, waiting for v_des
        node._on_odom(odom(k, 5.0))
    assert len(node.pub.msgs) == 1 and not node.stale
    node._on_odom(odom(6, 5.0))  # 0.6 s after the last v_des
    node._on_odom(odom(7, 4.5))
    assert node.stale
    ref_stop.start(5.0, 0.0, 0.0, 0.0)
    want = [(6, *pi_stop_pedals(ref_stop, ref_pi, 5.0, 0.0, 0.0, 0.1)),
            (7, *pi_stop_pedals(ref_stop, ref_pi, 4.5, 0.0, 0.0, 0.1))]
    assert pedals(node.pub)[1:] == want
    node._on_v_des(v_des(8, 5.0))
    assert node.stale              # fresh again, but back only once fresh for v_des_timeout (no flapping)
    for k in range(8, 12):
        node._on_odom(odom(k, 4.0))
        node._on_v_des(v_des(k + 1, 5.0))
        want.append((k, *pi_stop_pedals(ref_stop, ref_pi, 4.0, 0.0, 0.0, 0.1)))
    assert node.stale and pedals(node.pub)[1:] == want and all(t == 0.0 for _, t, _ in want)
    node._on_odom(odom(12, 4.0))   # fresh since odometry 7: 0.5 s
    assert not node.stale
    last = pedals(node.pub)[-1]
    ref = PISpeedController(node.controller.gains)
    assert last == (12, *ref.update(5.0, 4.0, 0.1))  # integrator restarted, first-step dt


def test_pi_stale_from_start_without_any_v_des(pi):
    """At standstill the stop's speed target is 0: the PI's own hold brake holds the car."""
    node = pi(v_des_timeout=0.25, hold_brake=0.6)
    for k in range(4):
        node._on_odom(odom(k, 0.0))
    assert pedals(node.pub) == [(3, 0.0, 0.6)]


def test_pi_odom_trigger_uses_latest_v_des(pi):
    node = pi(trigger="odom")
    ref = PISpeedController(node.controller.gains)
    node._on_odom(odom(0, 0.0))
    assert node.pub.msgs == []  # no v_des yet
    node._on_v_des(v_des(0, 6.0))
    assert node.pub.msgs == []  # computes on odometry only
    node._on_odom(odom(1, 0.2))
    node._on_odom(odom(2, 0.4))
    assert pedals(node.pub) == [(1, *ref.update(6.0, 0.2, 0.1)), (2, *ref.update(6.0, 0.4, 0.1))]


def test_pi_rejects_non_finite_v_des(pi):
    node = pi()
    node._on_odom(odom(0, 0.0))
    node._on_v_des(v_des(0, math.nan))
    assert node.pub.msgs == []


# ---- profile_driver -------------------------------------------------------------------------
def test_profile_driver_answers_each_stamp_relative_to_the_first(context, tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("name: p\npoints: [[0, 0.0, 0.0], [1, 0.1, 4.0], [2, -0.1, 8.0]]\n")
    node = ProfileDriverNode(context=context, parameter_overrides=[
        Parameter("profile", value=str(f)), Parameter("exit_when_done", value=True)])
    try:
        node.pub_steer, node.pub_vdes = Recorder(), Recorder()
        prof = load_profile(f)
        for k in (30, 35, 35, 40, 50, 51):  # starts at 3.0 s; 3.5 s repeated
            node._on_odom(odom(k, 0.0))
        taus = [0.0, 0.5, 0.5, 1.0, 2.0]
        assert [stamp_to_ns(m.header.stamp) // MS100 for m in node.pub_steer.msgs] == [30, 35, 35, 40, 50]
        assert [steering_from_msg(m) for m in node.pub_steer.msgs] == [prof(t)[0] for t in taus]
        assert [v_des_from_msg(m) for m in node.pub_vdes.msgs] == [prof(t)[1] for t in taus]
        assert node.finished.done()  # exit_when_done: stops after the answer at the end
    finally:
        node.destroy_node()


def test_simulator_ignores_out_of_order_commands(context):
    """A late command with an older stamp than the one held never replaces it."""
    from dpm_ros.nodes.vehicle_simulator import VehicleSimulatorNode

    node = VehicleSimulatorNode(context=context, parameter_overrides=[Parameter("mode", value="lockstep")])
    try:
        node._offset_ns = 10 * MS100  # sim time 1.0 s: the commands below answer published states
        node._on_steering(steering_cmd_msg(5 * MS100, 0.1))
        node._on_steering(steering_cmd_msg(3 * MS100, -0.2))  # late
        assert node.steer == pytest.approx(0.1) and node.cmd_stamp["steering"] == 5 * MS100
        node._on_pedals(pedal_cmd_msg(5 * MS100, 0.4, 0.0))
        node._on_pedals(pedal_cmd_msg(4 * MS100, 0.0, 1.0))  # late
        assert (node.throttle, node.brake) == (pytest.approx(0.4), 0.0)
        node._on_steering(steering_cmd_msg(6 * MS100, float("nan")))  # bad value: rejected too
        assert node.steer == pytest.approx(0.1)
    finally:
        node.destroy_node()
