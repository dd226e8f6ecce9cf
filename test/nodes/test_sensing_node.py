"""vehicle_simulator's ``sensing`` (msg_docs/sensing.md) measured from the messages it publishes:
noise std, bias drift, drop rate and latency as configured; the stamp stays the state's time, the
ground truth stays exact; lockstep waits for commands answering the (older) published stamp and
steps at once when nothing was published; a seed reproduces the stream; a bad preset fails to start."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dpm_ros.nodes.errors import NodeConfigError
from dpm_ros.nodes.messages import pedal_cmd_msg, quaternion_to_yaw, stamp_to_ns, steering_cmd_msg
from dpm_ros.nodes.topics import TOPIC_GT_STATUS
from dpm_ros.nodes.vehicle_simulator import VehicleSimulatorNode

PRESET = """presets:
  test:
    vy: {white_std: 0.05}
    r: {bias_std: 0.01, bias_tau: 2.0}
    x: {white_std: 0.3}
    latency: 0.2
    drop_rate: 0.1
"""
STEPS = 1200


def drive(node, steps: int):
    """Step the node by hand; (published odometry [(clock ns at publication, msg)], true state by stamp)."""
    odoms, truth, gt = [], {}, []
    node.pub_odom.publish = lambda m: odoms.append((node.now_ns, m))      # the sim time it goes out at
    if TOPIC_GT_STATUS in node.pub_gt:
        node.pub_gt[TOPIC_GT_STATUS].publish = lambda m: gt.append(m)
    for _ in range(steps):
        o = node.sim.observation
        truth[node.now_ns] = o
        node._step()
    return odoms, truth, gt


@pytest.fixture()
def sensing_node(make, tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text(PRESET)

    def build(seed: int = 0, **kw):
        return make(VehicleSimulatorNode, mode="lockstep", track="flat_ground", start_v=10.0, lockstep_inputs=[],
                    sensing=f"{f}:test", sensing_seed=seed, **kw)
    return build


@pytest.mark.long      # 1200 node steps: ~10-30 s on a loaded 2-core machine
def test_published_odometry_has_the_configured_statistics(sensing_node):
    node = sensing_node()
    odoms, truth, gt = drive(node, STEPS)
    lag, e_vy, e_r, e_x, e_vx, stamps = [], [], [], [], [], []
    for clock_ns, m in odoms:
        ns = stamp_to_ns(m.header.stamp)
        if ns not in truth:
            continue                                   # t_0 measured before the drive started
        o = truth[ns]
        stamps.append(ns)
        lag.append(clock_ns - ns)
        e_vy.append(m.twist.twist.linear.y - o.vy)
        e_r.append(m.twist.twist.angular.z - o.r)
        e_x.append(m.pose.pose.position.x - o.x)
        e_vx.append(m.twist.twist.linear.x - o.vx)
    n = len(stamps)
    assert set(lag) == {200_000_000}                   # latency 0.2 s: published two steps later, stamp kept
    assert 1 - n / (STEPS - 2) == pytest.approx(0.1, abs=4 * math.sqrt(0.09 / STEPS))     # drops
    assert np.std(e_vy) == pytest.approx(0.05, rel=4 / math.sqrt(2 * n))
    assert np.std(e_x) == pytest.approx(0.3, rel=4 / math.sqrt(2 * n))
    assert max(abs(v) for v in e_vx) < 1e-9            # a channel without noise is exact
    # r: a Gauss-Markov bias, std 0.01, τ 2 s -> correlation exp(-dt/τ) between consecutive stamps
    e_r, stamps = np.array(e_r), np.array(stamps)
    nxt = np.flatnonzero(np.diff(stamps) == 100_000_000)
    assert np.corrcoef(e_r[nxt], e_r[nxt + 1])[0, 1] == pytest.approx(math.exp(-0.05), abs=0.03)
    assert np.std(e_r) == pytest.approx(0.01, rel=0.35)     # ~100 independent τ-windows in 200 s
    # the ground truth stays exact and on time
    assert len(gt) >= STEPS
    assert node.sensing.counts()["dropped"] > 0


def test_seed_reproduces_the_messages(sensing_node):
    def values(seed):
        odoms, _, _ = drive(sensing_node(seed), 60)
        return [(stamp_to_ns(m.header.stamp), m.twist.twist.linear.y, m.pose.pose.position.x,
                 quaternion_to_yaw(m.pose.pose.orientation)) for _, m in odoms]
    a, b, c = values(1), values(1), values(2)
    assert a == b and a != c


def test_lockstep_waits_for_commands_answering_the_published_stamp(make, tmp_path):
    f = tmp_path / "l.yaml"
    f.write_text("presets: {late: {latency: 0.2}}")
    node = make(VehicleSimulatorNode, mode="lockstep", track="flat_ground", sensing=f"{f}:late")
    node._started = True
    published = []
    node.pub_odom.publish = lambda m: published.append(stamp_to_ns(m.header.stamp))
    t0 = node.now_ns
    # t_0 and t_1: nothing published yet (in flight) -> no command to wait for, the step goes on at once
    assert node._lockstep_ready()
    node._step()
    assert node._lockstep_ready()
    node._step()
    assert published == [t0] and node._awaited_ns == t0 and not node._lockstep_ready()
    # commands stamped with the published (older) stamp answer it: the simulator steps
    node._on_steering(steering_cmd_msg(t0, 0.0))
    assert not node._lockstep_ready()
    node._on_pedals(pedal_cmd_msg(t0, 0.1, 0.0))
    assert node.now_ns == t0 + 300_000_000 and published == [t0, t0 + 100_000_000]


def test_ideal_is_the_old_behaviour(make):
    node = make(VehicleSimulatorNode, mode="lockstep", track="flat_ground", start_v=5.0)
    odoms, truth, _ = drive(node, 20)
    checked = 0
    for clock_ns, m in odoms:
        ns = stamp_to_ns(m.header.stamp)
        if ns not in truth:
            continue
        checked += 1
        assert ns == clock_ns and m.twist.twist.linear.y == truth[ns].vy and m.pose.pose.position.x == truth[ns].x
    assert checked >= 19


def test_bad_sensing_preset_refuses_to_start(make):
    with pytest.raises(NodeConfigError, match="unknown sensing preset 'nope'"):
        make(VehicleSimulatorNode, sensing="nope")
