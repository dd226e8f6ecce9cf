"""Several cars on one DDS domain: two ``dpm-ros up --namespace`` graphs, /car1 and /car2 (issue [H]).

Each car drives its own lap in lockstep on its own clock (``/carN/clock``: two simulators on one
``/clock`` would interleave two sim times).  Checked by graph introspection while both run: no node
of a car publishes or subscribes outside its namespace except ROS's global topics (``/rosout``,
``/parameter_events``, and ``/diagnostics`` by convention), nobody uses ``/clock``, and each car's
commands have exactly its controller as publisher and its own nodes (simulator first) as readers.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

GLOBAL = {"/rosout", "/parameter_events", "/diagnostics"}
CARS = {"/car1": 0.5, "/car2": 0.9}
NODES = {"vehicle_simulator", "pi_controller", "dpm_estimator", "smppi_controller"}
# K=32, T=10 leaves the lane on a lap at mu 0.5 (measured: 0.54 laps, RMSE 6.5 m); the bench's K=128, T=20 drives it
SMALL = ("smppi_controller.compile=false", "smppi_controller.samples=128", "smppi_controller.horizon=20")


def test_a_namespace_scopes_names_clock_and_parameter_files(tmp_path):
    import yaml

    from dpm_ros.graph.stack import StackSettings, check_namespaced, placement, recorded_topics, scoped_files
    from dpm_ros.interface import Interface, parse_interface
    from dpm_ros.paths import config_file

    car = StackSettings(namespace="/car1/")
    assert car.namespace == "/car1" and StackSettings(namespace="/").namespace == ""
    assert placement(car) == {"namespace": "/car1", "remaps": {"/clock": "/car1/clock"}}
    assert placement(StackSettings()) == {}
    (f,) = scoped_files(car, [config_file("pi_controller.yaml")], tmp_path)
    doc = yaml.safe_load(f.read_text())
    assert list(doc) == ["/car1/pi_controller"] and doc["/car1/pi_controller"]["ros__parameters"]["use_sim_time"] is True
    assert scoped_files(StackSettings(), [config_file("pi_controller.yaml")], tmp_path) == [config_file("pi_controller.yaml")]
    assert "/car1/vehicle/odom" in recorded_topics(Interface(), "car1") and "/car1/clock" in recorded_topics(Interface(), "car1")
    with pytest.raises(ValueError, match="every car would share"):
        check_namespaced(car, parse_interface({"topics": {"odom": "/sim/odom"}}))
    with pytest.raises(ValueError, match="namespace"):
        StackSettings(namespace="car 1")


def test_up_refuses_a_bad_namespace_and_absolute_names_in_one_line(tmp_path):
    iface = tmp_path / "abs.yaml"
    iface.write_text("topics:\n  odom: /sim/odom\n")
    for extra, why in ((["--namespace", "car 1"], "each part must start with a letter"),
                       (["--namespace", "car1", "--interface", str(iface)], "every car would share")):
        out = subprocess.run([sys.executable, "-m", "dpm_ros.cli.main", "up", "--duration", "1",
                              "--log-dir", str(tmp_path / "logs"), *extra], capture_output=True, text=True, timeout=120)
        assert out.returncode == 2 and why in out.stderr and "Traceback" not in out.stderr, out.stderr[-2000:]


def _up(ns: str, mu: float, tmp_path) -> subprocess.Popen:
    argv = [sys.executable, "-m", "dpm_ros.cli.main", "up", "--namespace", ns.strip("/"), "--mode", "lockstep",
            "--duration", "22", "--mu", str(mu), "--no-respawn", "--log-dir", str(tmp_path / ns.strip("/")),
            "--report", str(tmp_path / f"{ns.strip('/')}.json")]
    for s in SMALL:
        argv += ["--set", s]
    return subprocess.Popen(argv, stdout=open(tmp_path / f"{ns.strip('/')}.out", "wb"), stderr=subprocess.STDOUT,
                            start_new_session=True)


def _graph_snapshot(node, timeout: float = 300.0) -> dict:
    """{(ns, name): (publishers, subscriptions)} once every car's four nodes are matched on odometry."""

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        time.sleep(0.2)
        names = set(node.get_node_names_and_namespaces())
        if all((n, ns) in names for ns in CARS for n in NODES) and all(
                node.count_subscribers(f"{ns}/vehicle/odom") >= 3 and node.count_publishers(f"{ns}/vehicle/steering_cmd") >= 1
                for ns in CARS):
            time.sleep(1.0)
            time.sleep(0.2)
            snap = {}
            for name, ns in node.get_node_names_and_namespaces():
                if ns in CARS:
                    snap[(ns, name)] = ({t for t, _ in node.get_publisher_names_and_types_by_node(name, ns)},
                                        {t for t, _ in node.get_subscriber_names_and_types_by_node(name, ns)})
            return snap
    raise AssertionError(f"the two cars' graphs did not come up within {timeout:.0f} s")


@pytest.mark.long
def test_two_cars_on_one_domain_do_not_cross_talk(tmp_path):
    import rclpy
    from rclpy.context import Context

    procs = {ns: _up(ns, mu, tmp_path) for ns, mu in CARS.items()}
    ctx = Context()
    rclpy.init(args=[], context=ctx, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node("cars_inspector", context=ctx)
    try:
        snap = _graph_snapshot(node)
        readers = {ns: {(i.node_namespace, i.node_name) for i in node.get_subscriptions_info_by_topic(f"{ns}/vehicle/steering_cmd")}
                   for ns in CARS}
        writers = {ns: {(i.node_namespace, i.node_name) for i in node.get_publishers_info_by_topic(f"{ns}/vehicle/steering_cmd")}
                   for ns in CARS}
        clock_users = node.count_publishers("/clock") + node.count_subscribers("/clock")
        car_clock = {ns: {(i.node_namespace, i.node_name) for i in node.get_publishers_info_by_topic(f"{ns}/clock")}
                     for ns in CARS}
        rc = {ns: p.wait(timeout=900) for ns, p in procs.items()}
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        for p in procs.values():
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
                p.wait(timeout=60)
    outs = {ns: (tmp_path / f"{ns.strip('/')}.out").read_text(errors="replace") for ns in CARS}
    assert rc == {ns: 0 for ns in CARS}, outs
    assert {ns for ns, _ in snap} == set(CARS)
    for (ns, name), (pubs, subs) in snap.items():
        outside = {t for t in pubs | subs if not t.startswith(ns + "/") and t not in GLOBAL}
        assert not outside, f"{ns}/{name} uses {outside}"
    for ns in CARS:
        assert writers[ns] == {(ns, "smppi_controller")}, writers
        assert {n for s, n in readers[ns]} >= {"vehicle_simulator"} and {s for s, _ in readers[ns]} == {ns}, readers
        assert car_clock[ns] == {(ns, "vehicle_simulator")}, car_clock
        assert (ns, "vehicle_simulator") in snap and f"{ns}/clock" in snap[(ns, "smppi_controller")][1]
    assert clock_users == 0                                    # no shared /clock: each car has its own
    reports = {ns: json.loads((tmp_path / f"{ns.strip('/')}.json").read_text()) for ns in CARS}
    for ns, rep in reports.items():
        assert rep["laps"] >= 1.0, (ns, rep)                   # each drove its own lap
    assert reports["/car1"]["run"]["mu"] == 0.5 and reports["/car2"]["run"]["mu"] == 0.9
