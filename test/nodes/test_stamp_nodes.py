"""Every node follows the one stamp protocol (dpm_ros.stamps): future stamps refused and never held,
a backward time jump restarts the node instead of freezing it.  Callbacks driven directly."""

from __future__ import annotations

import math

import pytest
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter

from dpm_ros.control.pi import PISpeedController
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

DT = 100_000_000
FAR = 10**6 * 10**9
FAST = {"samples": 16, "horizon": 5, "compile": False, "track": "flat_ground", "publish_track": False}


class Recorder:
    def __init__(self):
        self.msgs = []

    def publish(self, msg):
        self.msgs.append(msg)

    def stamps(self):
        return [stamp_to_ns(m.header.stamp) for m in self.msgs]


def odom(ns: int, vx: float = 2.0, x: float = 0.0) -> Odometry:
    m = Odometry()
    m.header.stamp = ns_to_stamp(ns)
    m.pose.pose.position.x = x
    m.pose.pose.orientation.w = 1.0
    m.twist.twist.linear.x = vx
    return m


def build(context, cls, **overrides):
    return cls(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])


@pytest.fixture()
def nodes(context):
    made = []

    def make(cls, **overrides):
        n = build(context, cls, **overrides)
        made.append(n)
        return n

    yield make
    for n in made:
        n.destroy_node()


# ---- pi_controller ---------------------------------------------------------------------------
def test_pi_refuses_a_future_odometry_and_keeps_answering(nodes):
    from dpm_ros.nodes.pi_controller import PIControllerNode

    node = nodes(PIControllerNode)
    node.pub = Recorder()
    for k in range(3):
        node._on_odom(odom(k * DT))
        node._on_v_des(v_des_msg(k * DT, 5.0))
    node._on_odom(odom(2 * DT + FAR))
    node._on_v_des(v_des_msg(2 * DT + FAR, 5.0))
    for k in range(3, 6):
        node._on_odom(odom(k * DT))
        node._on_v_des(v_des_msg(k * DT, 5.0))
    assert node.pub.stamps() == [k * DT for k in range(6)]
    assert node.odom_in.gate.refused == 1


def test_pi_restarts_on_a_backward_jump(nodes):
    from dpm_ros.nodes.pi_controller import PIControllerNode

    node = nodes(PIControllerNode)
    node.pub = Recorder()
    for k in range(40):                               # 4 s of a first run
        node._on_odom(odom(k * DT, vx=1.0))
        node._on_v_des(v_des_msg(k * DT, 5.0))
    n_before = len(node.pub.msgs)
    ref = PISpeedController(node.controller.gains)    # fresh integrator, first dt = 1/rate_hz
    for k in range(3):                                # the simulator restarted at 0
        node._on_odom(odom(k * DT, vx=1.0))
        node._on_v_des(v_des_msg(k * DT, 5.0))
    new = [pedals_from_msg(m) for m in node.pub.msgs[n_before:]]
    assert node.pub.stamps()[n_before:] == [0, DT, 2 * DT]
    assert new == [ref.update(5.0, 1.0, 0.1) for _ in range(3)]


# ---- vehicle_simulator -----------------------------------------------------------------------
def test_simulator_refuses_commands_stamped_ahead_of_its_time(nodes):
    from dpm_ros.nodes.vehicle_simulator import VehicleSimulatorNode

    node = nodes(VehicleSimulatorNode, mode="lockstep")
    node._offset_ns = 50 * DT                          # sim time 5.0 s
    node._on_steering(steering_cmd_msg(50 * DT, 0.1))
    node._on_steering(steering_cmd_msg(50 * DT + FAR, 0.3))    # answers no published state
    assert node.steer == pytest.approx(0.1) and node.cmd_stamp["steering"] == 50 * DT
    node._on_pedals(pedal_cmd_msg(50 * DT + FAR, 1.0, 0.0))
    assert node.cmd_stamp["pedals"] == -1
    node._offset_ns = 51 * DT
    node._on_steering(steering_cmd_msg(51 * DT, -0.2))         # the next one is taken
    assert node.steer == pytest.approx(-0.2) and node.cmd_stamp["steering"] == 51 * DT


# ---- drivers ---------------------------------------------------------------------------------
def test_profile_driver_refuses_future_odometry_and_restarts_on_a_jump_back(nodes, tmp_path):
    from dpm_ros.control.profile import load_profile
    from dpm_ros.nodes.profile_driver import ProfileDriverNode

    f = tmp_path / "p.yaml"
    f.write_text("name: p\npoints: [[0, 0.0, 0.0], [1, 0.1, 4.0], [9, -0.1, 8.0]]\n")
    node = nodes(ProfileDriverNode, profile=str(f))
    node.pub_steer, node.pub_vdes = Recorder(), Recorder()
    for k in (0, 10, 20, 30):
        node._on_odom(odom(k * DT))
    node._on_odom(odom(30 * DT + FAR))                 # refused: no answer
    node._on_odom(odom(0))                             # time went back: the profile starts again
    node._on_odom(odom(5 * DT))
    assert node.pub_vdes.stamps() == [0, 10 * DT, 20 * DT, 30 * DT, 0, 5 * DT]
    prof = load_profile(f)
    assert [v_des_from_msg(m) for m in node.pub_vdes.msgs[-2:]] == [prof(0.0)[1], prof(0.5)[1]]


def test_maneuver_driver_restarts_on_a_jump_back(nodes):
    from dpm_ros.nodes.maneuver_driver import ManeuverDriverNode

    node = nodes(ManeuverDriverNode, maneuver="slide", seed=3)
    node.pub_steer, node.pub_vdes = Recorder(), Recorder()
    for k in range(30):
        node._on_odom(odom(k * DT))
    first = [steering_from_msg(m) for m in node.pub_steer.msgs[:5]]
    node._on_odom(odom(30 * DT + FAR))
    assert len(node.pub_steer.msgs) == 30
    for k in range(5):                                # a restarted run: the same maneuver again
        node._on_odom(odom(k * DT))
    assert node.pub_steer.stamps()[30:] == [k * DT for k in range(5)]
    assert [steering_from_msg(m) for m in node.pub_steer.msgs[30:]] == first


# ---- estimator and controller ----------------------------------------------------------------
def test_estimator_restarts_its_history_on_a_jump_back(nodes):
    from dpm_ros.nodes.dpm_estimator import DpmEstimatorNode

    node = nodes(DpmEstimatorNode, wait_for_commands=False)
    node.pub_front = node.pub_rear = node.pub_slip = Recorder()
    node.pub_stiff = Recorder()
    for k in range(20):
        node._on_odom(odom(k * DT))
    node._on_odom(odom(19 * DT + FAR))
    restarts = node.core.history.restarts
    node._on_odom(odom(0))
    node._on_odom(odom(DT))
    assert node.pub_stiff.stamps() == [k * DT for k in range(20)] + [0, DT]
    assert node.core.history.restarts > restarts


def test_controller_refuses_future_odometry_and_restarts_on_a_jump_back(nodes):
    from dpm_ros.nodes.smppi_controller import SmppiControllerNode

    node = nodes(SmppiControllerNode, **FAST)
    node.pub_steer, node.pub_vdes, node.pub_diag = Recorder(), Recorder(), Recorder()
    for k in range(12):
        node._on_odom(odom(k * DT, vx=5.0, x=0.5 * k))
    node._on_odom(odom(11 * DT + FAR, vx=5.0))
    assert len(node.pub_steer.msgs) == 12
    node._on_odom(odom(0, vx=5.0))
    node._on_odom(odom(DT, vx=5.0, x=0.5))
    assert node.pub_steer.stamps()[12:] == [0, DT]
    assert all(math.isfinite(steering_from_msg(m)) for m in node.pub_steer.msgs)
    counts = {kv.key: kv.value for kv in node.pub_diag.msgs[-1].status[0].values}
    assert (counts["refused_stamps"], counts["time_jumps"], counts["skipped_odometry"]) == ("1", "1", "0")


def test_controller_timer_trigger_refuses_future_and_follows_a_jump_back(nodes):
    """trigger timer (realtime): the loop's newest state never becomes a far-future stamp and
    takes the new timeline after time went back (it kept the old newest stamp for good before)."""
    from dpm_ros.nodes.smppi_controller import SmppiControllerNode

    node = nodes(SmppiControllerNode, **FAST, trigger="timer")
    for k in range(20):
        node._on_odom(odom(k * DT, vx=5.0))
    node._on_odom(odom(19 * DT + FAR, vx=5.0))
    assert node.loop._latest[0] == 19 * DT
    node._on_odom(odom(0, vx=5.0))
    assert node.loop._latest[0] == 0
