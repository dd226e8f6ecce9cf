"""vehicle_simulator's start gate (wait_for_subscribers): nothing is published before the readers are
matched, in lockstep and in realtime, so a recorder started first has every message of the run
(``dpm-ros bench soak`` found the first t_0 copies missing from the bag by publication sequence)."""

from __future__ import annotations

import time

from nav_msgs.msg import Odometry
from rclpy.node import Node

from dpm_ros.nodes.topics import STATE_QOS
from dpm_ros.nodes.vehicle_simulator import VehicleSimulatorNode


def _hook(sim) -> list[int]:
    sent: list[int] = []
    sim.pub_odom.publish = lambda m: sent.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)
    return sent


def test_ungated_simulator_announces_t0_at_once(make):
    sim = make(VehicleSimulatorNode, mode="realtime", publish_ground_truth=False, track="flat_ground")
    assert sim._timer is not None and sim._odom_msg is not None      # t_0 built and sent in the constructor


def test_gated_realtime_waits_for_its_readers_then_starts_at_t0(make, context):
    sim = make(VehicleSimulatorNode, mode="realtime", publish_ground_truth=False, track="flat_ground",
               wait_for_subscribers=1)
    assert sim._odom_msg is None                                     # nothing published in the constructor
    sent = _hook(sim)
    sim._realtime_gate()
    assert sent == [] and sim.now_ns == 0                            # no reader yet: still waiting
    reader = Node("gate_reader", context=context)
    try:
        reader.create_subscription(Odometry, "/vehicle/odom", lambda m: None, STATE_QOS)
        deadline = time.monotonic() + 10.0
        while sim.pub_odom.get_subscription_count() < 1 and time.monotonic() < deadline:
            time.sleep(0.02)
        sim._realtime_gate()
        assert sent == [0]                                           # t_0, once the reader is matched
        assert sim._timer.callback == sim._realtime_tick             # and the clock runs from here
    finally:
        reader.destroy_node()


def test_gated_lockstep_publishes_nothing_before_the_gate(make):
    sim = make(VehicleSimulatorNode, mode="lockstep", publish_ground_truth=False, track="flat_ground",
               wait_for_subscribers=1)
    sent = _hook(sim)
    for _ in range(3):
        sim._lockstep_poll()                                         # no resends of a t_0 nobody can record
    assert sim._odom_msg is None and sent == []
