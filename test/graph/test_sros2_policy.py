"""The SROS2 policy in config/sros2/ (issue [H]): the generator's output, valid sros2 structure, and
exactly the endpoints each node of the drive graph has when it runs."""

from __future__ import annotations

import time
import xml.etree.ElementTree as ET

import pytest

from dpm_ros.paths import config_file
from dpm_ros.sros2_policy import NODE_ENDPOINTS, node_services, node_topics, policy_xml

POLICY = config_file("sros2/dpm_ros.policy.xml")


def test_committed_policy_is_the_generators_output():
    assert POLICY.read_text() == policy_xml(), "regenerate: python -m dpm_ros.sros2_policy -o config/sros2/dpm_ros.policy.xml"


def test_policy_has_one_enclave_per_node_with_its_topics():
    root = ET.fromstring(POLICY.read_bytes())
    assert root.tag == "policy" and root.get("version") == "0.2.0"
    enclaves = root.findall("./enclaves/enclave")
    assert [e.get("path") for e in enclaves] == [f"/dpm_ros/{n}" for n in NODE_ENDPOINTS]
    for enc in enclaves:
        (prof,) = enc.findall("./profiles/profile")
        node = prof.get("node")
        want = node_topics(node)
        for role in ("publish", "subscribe"):
            got = sorted(t.text for block in prof.findall(f"./topics[@{role}='ALLOW']") for t in block)
            assert got == want[role], (node, role)
    sim = node_topics("vehicle_simulator")
    assert "/vehicle/steering_cmd" in sim["subscribe"] and "/vehicle/steering_cmd" not in sim["publish"]
    assert "/vehicle/steering_cmd" in node_topics("smppi_controller")["publish"]


def test_a_namespaced_car_gets_its_names_and_its_own_clock():
    t = node_topics("pi_controller", namespace="car1")
    assert t["subscribe"] == ["/car1/clock", "/car1/vehicle/odom", "/car1/vehicle/v_des"]
    assert t["publish"] == ["/diagnostics", "/car1/vehicle/pedal_cmd", "/parameter_events", "/rosout"] or \
        set(t["publish"]) == {"/diagnostics", "/car1/vehicle/pedal_cmd", "/parameter_events", "/rosout"}
    assert 'ns="/car1"' in policy_xml(namespace="car1")


@pytest.mark.long
def test_policy_matches_every_nodes_endpoints_when_started(tmp_path):
    """Start the five drive-graph nodes (as `dpm-ros up --record` does) and read each one's publishers,
    subscriptions and services from the ROS graph: they must be the policy's, no more, no less."""
    import rclpy
    from rclpy.context import Context

    from dpm_ros.graph.processes import NodeGraph
    from dpm_ros.graph.stack import recorded_topics
    from dpm_ros.interface import Interface

    params = {"vehicle_simulator": {"mode": "lockstep"}, "pi_controller": {}, "dpm_estimator": {},
              "smppi_controller": {"compile": False, "samples": 16, "horizon": 5, "risk_aware": True},
              "bag_recorder": {"output": str(tmp_path / "bag"), "topics": recorded_topics(Interface())}}
    assert set(params) == set(NODE_ENDPOINTS)
    ctx = Context()
    rclpy.init(args=[], context=ctx, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    probe = rclpy.create_node("policy_probe", context=ctx)

    def actual(n):
        return {"publish": sorted(t for t, _ in probe.get_publisher_names_and_types_by_node(n, "/")),
                "subscribe": sorted(t for t, _ in probe.get_subscriber_names_and_types_by_node(n, "/")),
                "services": sorted(t for t, _ in probe.get_service_names_and_types_by_node(n, "/"))}

    want = {n: {**node_topics(n), "services": node_services(n)} for n in NODE_ENDPOINTS}
    try:
        with NodeGraph(log_dir=tmp_path / "logs") as graph:
            for n, p in params.items():
                graph.start(n, params_files=[config_file(f"{n}.yaml")], params=p)
            deadline = time.monotonic() + 240
            got = {}
            while time.monotonic() < deadline:
                time.sleep(1.0)
                names = {nm for nm, ns in probe.get_node_names_and_namespaces() if ns == "/"}
                if set(NODE_ENDPOINTS) <= names:
                    got = {n: actual(n) for n in NODE_ENDPOINTS}
                    if got == want:
                        break
    finally:
        probe.destroy_node()
        rclpy.try_shutdown(context=ctx)
    for n in NODE_ENDPOINTS:
        assert got.get(n) == want[n], (n, got.get(n))
