"""The graph split over two hosts (two network namespaces joined by a veth pair), issue [H].

Needs root and iproute2 (CI runs as root); skipped with the reason otherwise.  Every namespace a
test makes is removed at the end, also when the test fails.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from dpm_ros.graph.netns import HostPair, NetnsUnavailable, list_namespaces, unavailable_reason

WHY = unavailable_reason()
pytestmark = pytest.mark.skipif(WHY is not None, reason=f"two hosts need network namespaces: {WHY}")
SMALL = {"model": "dpm", "samples": 32, "horizon": 10, "risk_aware": True, "compile": False}
SHIPPED = {"model": "dpm", "risk_aware": True}     # config/smppi_controller.yaml: compiled, K ladder 1024..256


def _ping_py(host, address: str) -> int:
    """A UDP datagram from ``host`` to ``address`` (no ping binary needed): 0 sent, else errno."""
    code = textwrap.dedent(f"""
        import socket, sys
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            s.sendto(b'x', ({address!r}, 9))
        except OSError as e:
            sys.exit(e.errno or 1)
    """)
    return host.run(sys.executable, "-c", code).returncode


def test_two_hosts_are_joined_only_to_each_other_and_removed():
    with HostPair.create() as hosts:
        names = (hosts.a.namespace, hosts.b.namespace)
        assert set(names) <= set(list_namespaces())
        assert all(n.startswith(f"dpmros-{os.getpid()}-") for n in names)
        for h, other in ((hosts.a, hosts.b), (hosts.b, hosts.a)):
            routes = h.routes()
            assert routes and all("default" not in r for r in routes), routes     # no way out
            assert len(routes) == 1 and routes[0].startswith(h.address.rsplit(".", 1)[0]), routes
            assert _ping_py(h, other.address) == 0
            assert _ping_py(h, "8.8.8.8") != 0                    # ENETUNREACH: nothing leaves
        hosts.link_down()
        assert _ping_py(hosts.a, hosts.b.address) != 0            # the cut: no route to the other side
        hosts.link_up()
        assert _ping_py(hosts.a, hosts.b.address) == 0
    assert not set(names) & set(list_namespaces())


def test_namespaces_are_removed_when_the_block_fails():
    with pytest.raises(RuntimeError, match="boom"):
        with HostPair.create() as hosts:
            names = (hosts.a.namespace, hosts.b.namespace)
            sleeper = subprocess.Popen([*hosts.a.prefix, "sleep", "60"])
            raise RuntimeError("boom")
    assert sleeper.wait(timeout=10) != 0                          # what ran inside was killed
    assert not set(names) & set(list_namespaces())


def test_not_root_is_a_one_line_refusal(monkeypatch):
    monkeypatch.setattr(os, "geteuid", lambda: 1000)
    with pytest.raises(NetnsUnavailable, match="needs root"):
        HostPair.create()


DISCOVERY = textwrap.dedent("""
    import sys, time, rclpy
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node(sys.argv[1])
    got = []
    if sys.argv[1] == "talker":
        pub = node.create_publisher(String, "chatter", 10)
    else:
        node.create_subscription(String, "chatter", lambda m: got.append(m), 10)
    t0 = time.monotonic()
    while time.monotonic() - t0 < float(sys.argv[2]) and not got:
        if sys.argv[1] == "talker":
            pub.publish(String(data="hi"))
        rclpy.spin_once(node, timeout_sec=0.1)
    print("received" if got else "nothing")
""")


@pytest.mark.parametrize("rng,peers,expect", [
    ("LOCALHOST", True, "received"),
    pytest.param("OFF", True, "nothing", marks=pytest.mark.long),          # waits its whole 8 s
    pytest.param("LOCALHOST", False, "nothing", marks=pytest.mark.long)])
def test_discovery_across_the_link_is_by_static_peers(rng, peers, expect, tmp_path):
    """What Jazzy's rmw_fastrtps does: LOCALHOST + static peers reaches the other host (the ROS docs'
    table), OFF reaches nobody, LOCALHOST without peers stays on its host."""
    script = tmp_path / "disc.py"
    script.write_text(DISCOVERY)
    from dpm_ros.experiments.multihost import dds_env

    domain = int(os.environ["ROS_DOMAIN_ID"])
    with HostPair.create() as hosts:
        def env(peer):
            e = dds_env(domain, peer if peers else None)
            e["ROS_AUTOMATIC_DISCOVERY_RANGE"] = rng
            return e

        talker = subprocess.Popen([*hosts.a.prefix, sys.executable, str(script), "talker", "12"],
                                  env=env(hosts.b.address), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            out = subprocess.run([*hosts.b.prefix, sys.executable, str(script), "listener", "8"],
                                 env=env(hosts.a.address), capture_output=True, text=True, timeout=60)
        finally:
            talker.kill()
            talker.wait()
    assert out.stdout.strip().splitlines()[-1] == expect, out.stderr[-2000:]


@pytest.mark.long
def test_lockstep_on_two_hosts_equals_one_host(tmp_path):
    """Simulator + PI on one host, estimator + controller on the other: the same drive, step for step."""
    from dpm_ros.experiments.multihost import SplitRun, run_one_host, run_two_hosts

    run = SplitRun(mode="lockstep", max_time=3.0, controller=SMALL)
    domain = int(os.environ["ROS_DOMAIN_ID"])
    one, one_csv = run_one_host(run, domain, tmp_path / "one")
    with HostPair.create() as hosts:
        two = run_two_hosts(run, hosts, domain, tmp_path / "two")
        names = (hosts.a.namespace, hosts.b.namespace)
    assert not set(names) & set(list_namespaces())
    s = two["summary"]
    assert (s["laps"], s["rmse_m"], s["steps"]) == (one["laps"], one["rmse_m"], one["steps"])
    assert one["steps"] == 30
    assert Path(two["csv"]).read_text() == Path(one_csv).read_text()     # every state and command
    # the planner really ran on the other host: its nodes' logs are there and they saw the link's peer
    job = (tmp_path / "two" / "job.json").read_text()
    assert names[0] in job and (tmp_path / "two" / "smppi_controller.log").is_file()


@pytest.mark.long
def test_a_lost_link_stops_the_car_safely_and_the_loop_resumes(tmp_path):
    """Link down 2 s sim mid-run (realtime): no command crosses, the PI and the simulator run the safe
    stop, the planner commands nothing for the outage, fresh commands flow after it, and the car
    drives on in the lane with DPM-R's v_ref from the held ΔCα."""
    from dpm_ros.experiments.multihost import SplitRun, run_two_hosts

    # the shipped controller (compiled; its AOT packages come from the compile cache after a first start):
    # an eager K=32, T=10 plan drifted wide on a loaded CPU and the failsafe's held curvature left the lane
    run = SplitRun(mode="realtime", laps=100, max_time=22.0, cut_at=8.0, cut_s=2.0, controller=SHIPPED)
    with HostPair.create() as hosts:
        res = run_two_hosts(run, hosts, int(os.environ["ROS_DOMAIN_ID"]), tmp_path / "cut")
    cut = res["link_cut"]
    assert cut["cut"] and 1.9 < cut["down_s"] < 3.0, cut
    assert cut["commands_received_during_cut"] == 0, cut
    assert cut["commands_stamped_inside_cut"] == 0, cut         # the planner, cut off its /clock, sent none
    assert cut["pi_safe_stop_after_s"] is not None and cut["pi_safe_stop_after_s"] < 1.5, cut   # v_des_timeout 0.5 s
    assert cut["sim_failsafe_after_s"] is not None and cut["sim_failsafe_after_s"] < 1.5, cut   # command_timeout 0.5 s
    assert cut["first_fresh_command_after_up_s"] is not None and cut["first_fresh_command_after_up_s"] < 6.0, cut
    assert cut["fresh_commands_after_up"] >= 20, cut             # the loop runs again
    assert cut["pi_back_ok_after_s"] is not None, cut
    # the recovery: DPM-R kept the ΔCα from before the cut (not the v_min of a missing estimate) and
    # the car drove on in the lane to the end of the run
    assert not cut["left_track"] and cut["sim_s_after_up"] >= 8.0, cut
    assert cut["v_ref_min_after_up"] > 3.0 + 0.5, cut           # risk_v_min 3 m/s
    # the first plan waited for the estimator's first ΔCα (a missing one is planned as 1e12)
    assert 0.0 <= res["summary"]["first_plan_delta_c_alpha"] < 1e11, res["summary"]
