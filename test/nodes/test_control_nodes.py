"""dpm_estimator and smppi_controller: parameters, subscriptions (never ground truth), bad input.

Built in-process in a private rclpy context; ``compile`` off and a small K keep them fast.
"""

from __future__ import annotations

import math
import time

import pytest
from rclpy.parameter import Parameter

from dpm_ros.nodes.dpm_estimator import DpmEstimatorNode
from dpm_ros.nodes.errors import NodeConfigError
from dpm_ros.nodes.smppi_controller import SmppiControllerNode

FAST = {"samples": 16, "horizon": 5, "compile": False}


def subscribed_topics(node) -> set[str]:
    return {s.topic_name for s in node.subscriptions}


@pytest.mark.parametrize("risk", [False, True])
def test_controller_never_subscribes_to_ground_truth(make, risk):
    node = make(SmppiControllerNode, risk_aware=risk, **FAST)
    topics = subscribed_topics(node)
    assert "/vehicle/odom" in topics
    assert ("/estimator/cornering_stiffness" in topics) == risk
    assert not [t for t in topics if t.startswith("/ground_truth")], topics


def test_estimator_never_subscribes_to_ground_truth(make):
    node = make(DpmEstimatorNode)
    topics = subscribed_topics(node)
    assert topics >= {"/vehicle/odom", "/vehicle/steering_cmd", "/vehicle/v_des"}
    assert not [t for t in topics if t.startswith("/ground_truth")], topics


def test_controller_parameters_validated_at_run_time(make):
    node = make(SmppiControllerNode, **FAST)
    for name, bad in (("temperature", -1.0), ("temperature", math.inf), ("noise_steer_rate", 0.0),
                      ("risk_w1", -2.0), ("samples", 64), ("model", "ffnn"), ("v_ref", 100.0)):
        (res,) = node.set_parameters([Parameter(name, value=bad)])
        assert not res.successful and res.reason, (name, bad)
    cost_map = node.core.smppi.costs.by_name("track").cost_map
    (res,) = node.set_parameters([Parameter("temperature", value=5.0)])
    assert res.successful, res.reason
    assert node.core.smppi.config.temperature == 5.0
    (res,) = node.set_parameters([Parameter("weight_slip", value=2.0)])
    assert res.successful, res.reason
    assert node.core.smppi.costs.by_name("slip").weight == 2.0
    assert node.core.smppi.costs.by_name("track").cost_map is cost_map      # read-only inputs: not rebuilt
    (res,) = node.set_parameters([Parameter("risk_v_min", value=20.0)])   # above v_ref: refused by the law
    assert not res.successful and "v_min" in res.reason


def test_bad_model_files_refuse_to_start(make, tmp_path):
    bad = tmp_path / "evil.pt"
    bad.write_bytes(b"not a model")
    for cls in (SmppiControllerNode, DpmEstimatorNode):
        with pytest.raises(NodeConfigError, match="model"):
            make(cls, model=str(bad), **(FAST if cls is SmppiControllerNode else {}))
    with pytest.raises(NodeConfigError, match="DPM"):
        make(DpmEstimatorNode, model="ffnn")


def test_controller_answers_repeats_from_cache_ignores_old_and_stops_on_nan(make):
    from nav_msgs.msg import Odometry

    from dpm_ros.nodes.messages import ns_to_stamp, stamp_to_ns, yaw_to_quaternion

    node = make(SmppiControllerNode, **FAST)
    sent = []
    node.pub_steer.publish = lambda m: sent.append(("steer", stamp_to_ns(m.header.stamp), m.position[0]))
    node.pub_vdes.publish = lambda m: sent.append(("v", stamp_to_ns(m.header.stamp), m.twist.linear.x))

    def odom(ns, vx=5.0):
        m = Odometry()
        m.header.stamp = ns_to_stamp(ns)
        m.pose.pose.position.x = 20.0
        m.pose.pose.orientation = yaw_to_quaternion(math.pi / 2)
        m.twist.twist.linear.x = vx
        return m

    node._on_odom(odom(100_000_000))
    first = list(sent)
    assert len(first) == 2 and first[0][1] == 100_000_000
    node._on_odom(odom(100_000_000))                       # a lockstep resend: same answer
    assert sent[2:] == first
    node._on_odom(odom(0))                                 # older: ignored
    assert len(sent) == 4
    node._on_odom(odom(200_000_000, vx=math.nan))          # non-finite: steering held, v_des one step down
    held, v = first[0][2], first[1][2]
    assert sent[-2][:2] == ("steer", 200_000_000) and sent[-2][2] == pytest.approx(held)
    assert sent[-1][:2] == ("v", 200_000_000) and sent[-1][2] == pytest.approx(max(0.0, v - 3.0 * 0.1))


def test_controller_predicts_the_path_only_for_a_subscriber(make):
    """The path is a rollout of its own (≈ 9 ms at T = 30): without a subscriber it is not made."""
    from nav_msgs.msg import Odometry, Path

    from dpm_ros.nodes.messages import ns_to_stamp, yaw_to_quaternion

    node = make(SmppiControllerNode, **FAST)
    paths, made = [], []
    node.pub_path.publish = paths.append
    predict = node.core.smppi._predictor

    def counting(*args):
        inner = predict(*args)
        return lambda: made.append(1) or inner()

    node.core.smppi._predictor = counting

    def odom(ns):
        m = Odometry()
        m.header.stamp = ns_to_stamp(ns)
        m.pose.pose.position.x = 20.0
        m.pose.pose.orientation = yaw_to_quaternion(math.pi / 2)
        m.twist.twist.linear.x = 5.0
        return m

    node._on_odom(odom(100_000_000))
    assert paths == [] and made == []
    sub = node.create_subscription(Path, node.pub_path.topic_name, lambda m: None, 10)
    deadline = time.monotonic() + 10.0
    while node.pub_path.get_subscription_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.01)                                   # waits on the match count, not a guess
    assert node.pub_path.get_subscription_count() == 1
    node._on_odom(odom(200_000_000))
    assert len(paths) == 1 and made == [1] and len(paths[0].poses) == FAST["horizon"]
    node.destroy_subscription(sub)
