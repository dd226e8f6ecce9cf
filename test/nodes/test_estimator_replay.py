"""dpm_estimator on a replayed bag: from recorded odometry and commands it publishes the same
estimates the live run published (bag_player with /clock from the bag, the estimator on sim time)."""

from __future__ import annotations

import pytest

from dpm_ros.experiments.graph_closed_loop import GraphLoopConfig, run_graph_closed_loop
from dpm_ros.graph.env import environment, isolated_ros_env
from dpm_ros.graph.monitor import GraphMonitor, unique_by_stamp
from dpm_ros.graph.processes import NodeGraph
from dpm_ros.paths import config_file


@pytest.fixture(scope="module")
def live_bag(tmp_path_factory):
    out = tmp_path_factory.mktemp("live")
    ctrl = {"model": "dpm", "risk_aware": True, "samples": 16, "horizon": 5, "compile": False}
    run_graph_closed_loop(GraphLoopConfig(track="circle", laps=1, max_time=3.0, mu=0.5, controller=ctrl,
                                          estimator={}, bag=out / "bag", log_dir=out / "logs"))
    return out / "bag"


def recorded_estimates(bag):
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.serialization import deserialize_message

    from dpm_ros.bag.reader import BagReader
    from dpm_ros.nodes.messages import stamp_to_ns

    out = {}
    with BagReader(bag) as reader:
        for m in reader.messages(["/estimator/cornering_stiffness"]):
            msg = deserialize_message(m.data, Vector3Stamped)
            out.setdefault(stamp_to_ns(msg.header.stamp), (msg.vector.x, msg.vector.y))
    return out


def test_estimator_on_a_replayed_bag_reproduces_the_live_estimates(live_bag, tmp_path):
    live = recorded_estimates(live_bag)
    assert len(live) >= 25
    env = isolated_ros_env()
    with environment(env), GraphMonitor(topics=("cornering_stiffness",)) as mon, \
            NodeGraph(env=env, log_dir=tmp_path / "logs") as graph:
        graph.start("dpm_estimator", params_files=[config_file("dpm_estimator.yaml")])
        assert mon.wait_for_publishers(timeout=60.0)
        player = graph.start("bag_player", params_files=[config_file("bag_player.yaml")],
                             params={"bag": str(live_bag), "publish_clock": True, "wait_for_subscribers": 1,
                                     "wait_timeout": 30.0,
                                     "topics": ["/vehicle/odom", "/vehicle/steering_cmd", "/vehicle/v_des"]})
        assert mon.spin_until(lambda: not player.running(), 120.0)
        mon.spin_until(lambda: len(unique_by_stamp(mon.records["cornering_stiffness"])) >= len(live), 10.0)
    replayed = {r.t_ns: (r.c_alpha_rear, r.delta_c_alpha) for r in unique_by_stamp(mon.records["cornering_stiffness"])}
    common = sorted(set(live) & set(replayed))
    assert len(common) >= len(live) - 1, (len(common), len(live))
    for ns in common:
        assert replayed[ns] == live[ns], ns
