"""The stamp protocol over real node processes (msg_docs/stamps.md): future stamps, bursts, time jumps.

Each case ran the loop into the ground before dpm_ros.stamps: a single odometry stamped 10⁶ s ahead
made the simulator hold that stamp and ignore every later command (failsafe braking); a 10x
odometry burst was answered message by message (tens of seconds behind); a stamp going back was
ignored for good.  The test process plays the injector or the simulator itself.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from nav_msgs.msg import Odometry

from dpm_ros.faults.graph_cases import StandInSimulator, odom_msg
from dpm_ros.graph.monitor import GraphMonitor, unique_by_stamp
from dpm_ros.graph.processes import NodeGraph
from dpm_ros.nodes.topics import STATE_QOS, TOPIC_ODOM
from dpm_ros.paths import config_dir

START_TIMEOUT = 60.0
RUN_TIMEOUT = 120.0
DT_NS = 100_000_000
SPEED = 8.0


def config(name: str) -> Path:
    return config_dir() / name


def write_profile(folder: Path, v: float, duration: float) -> Path:
    path = folder / "cruise.yaml"
    path.write_text(f"name: cruise\npoints:\n  - [0.0, 0.0, {v}]\n  - [{duration}, 0.0, {v}]\n", encoding="utf-8")
    return path


def test_future_stamped_odometry_does_not_stop_a_lockstep_loop(tmp_path):
    """One odometry stamped 10⁶ s ahead, injected into a running lockstep graph: the loop goes on
    with fresh commands (no failsafe, no out-of-order commands, the car holds its speed) and the
    nodes that saw it log the refusal with a count."""
    duration = 60.0
    profile = write_profile(tmp_path, SPEED, duration)
    with GraphMonitor(topics=("odom", "actuators")) as mon, NodeGraph(log_dir=tmp_path / "logs") as graph:
        inject = mon.create_publisher(Odometry, TOPIC_ODOM, STATE_QOS)
        sim = graph.start("vehicle_simulator", params_files=[config("vehicle_simulator.yaml")],
                          params={"mode": "lockstep", "track": "flat_ground", "max_duration": duration,
                                  "wait_for_subscribers": 3, "lockstep_timeout": 30.0})
        assert mon.wait_for_publishers(("odom", "actuators"), timeout=START_TIMEOUT), sim.log()
        pi = graph.start("pi_controller", params_files=[config("pi_controller.yaml")])
        drv = graph.start("profile_driver", params_files=[config("profile_driver.yaml")],
                          params={"profile": str(profile)})
        # every reader of vehicle/odom matched by the injector (PI, driver and this monitor): a count of 2
        # passed with the monitor and one node matched, and the other node never got the injection
        assert mon.wait_for_matched(inject, ("pi_controller", "profile_driver"), timeout=START_TIMEOUT), graph.logs()
        assert mon.spin_until(lambda: bool(mon.odom) and mon.odom[-1].t_ns >= 5 * 10**9, timeout=RUN_TIMEOUT), \
            graph.logs()
        t_inject = mon.odom[-1].t_ns
        assert t_inject < (duration - 10.0) * 1e9, "the run ended before the injection"
        inject.publish(odom_msg(t_inject + 10**6 * 10**9, x=40.0))
        assert mon.spin_until(lambda: sim.returncode is not None, timeout=RUN_TIMEOUT), sim.log()
        assert sim.returncode == 0, sim.log()
        mon.spin_for(0.5)
        bogus = t_inject + 10**6 * 10**9
        odom = [r for r in unique_by_stamp(mon.odom) if r.t_ns != bogus]   # our own injection
        rcs = graph.stop_all()
        assert all(rc == 0 for rc in rcs.values()), (rcs, graph.logs())
        logs = graph.logs()
    for text in logs.values():
        assert "Traceback" not in text, text
    end = round(duration * 1e9)
    assert [r.t_ns for r in odom] == list(range(0, end + 1, DT_NS)), "the simulator did not step every period"
    assert "out-of-order" not in sim.log() and "stale pedal commands" not in sim.log(), sim.log()
    assert "stepping with the held command" not in sim.log(), sim.log()
    after = [r.vx for r in odom if r.t_ns >= t_inject + 3 * 10**9]
    assert len(after) > 50 and min(after) > SPEED - 0.5, f"speed fell after the injection: {min(after):.2f} m/s"
    for node in (pi, drv):
        assert "refused odometry stamped" in node.log() and "1 refused" in node.log(), node.log()


@pytest.mark.long
def test_injector_waits_for_every_target_not_a_count(tmp_path):
    """Why the future-stamp test waits with ``wait_for_matched``: the monitor's own odometry reader
    counts as a match, so "2 subscribers" held with the PI alone up, and an injection then never
    reached the driver (the flaky CI run: no "refused odometry stamped" in one node's log)."""
    with GraphMonitor(topics=("odom",)) as mon, NodeGraph(log_dir=tmp_path / "logs") as graph:
        inject = mon.create_publisher(Odometry, TOPIC_ODOM, STATE_QOS)
        graph.start("pi_controller", params_files=[config("pi_controller.yaml")])
        assert mon.wait_for_subscribers(inject, 2, timeout=START_TIMEOUT), graph.logs()   # monitor + PI
        assert not mon.wait_for_matched(inject, ("pi_controller", "profile_driver"), timeout=1.0)
        graph.start("profile_driver", params_files=[config("profile_driver.yaml")],
                    params={"profile": str(write_profile(tmp_path, SPEED, 5.0))})
        assert mon.wait_for_matched(inject, ("pi_controller", "profile_driver"), timeout=START_TIMEOUT), graph.logs()
        assert inject.get_subscription_count() >= 3
        graph.stop_all()


def test_burst_costs_one_period_and_a_backward_jump_restarts_the_loop(tmp_path):
    """SMPPI controller + PI against the test process as simulator.  (1) lockstep for 1 s; (2) a
    burst of odometry at 10x the rate for 3 s; (3) back at 10 Hz, the first state is answered within
    a period plus one plan (the one in flight), not after the backlog; (4) the stamps go back to 0 (a restarted
    simulator): the nodes reset their histories and answer the new timeline."""
    ctrl_params = {"compile": False, "samples": 512, "track": "flat_ground", "publish_track": False}
    with GraphMonitor(topics=("steering_cmd", "pedal_cmd")) as mon, NodeGraph(log_dir=tmp_path / "logs") as graph:
        fake = StandInSimulator(mon)
        ctrl = graph.start("smppi_controller", params_files=[config("smppi_controller.yaml")], params=ctrl_params)
        pi = graph.start("pi_controller", params_files=[config("pi_controller.yaml")])
        assert mon.wait_for_publishers(("steering_cmd", "pedal_cmd"), timeout=START_TIMEOUT), graph.logs()
        assert mon.spin_until(lambda: fake.pub_odom.get_subscription_count() >= 2, timeout=START_TIMEOUT)
        ns = 0
        normal = []
        for _ in range(10):                                  # (1) lockstep
            lat = fake.step(ns, timeout=30.0)
            assert lat is not None, graph.logs()
            normal.append(lat)
            ns += DT_NS
        t_burst = time.monotonic()                           # (2) 300 states at 100 Hz
        for k in range(300):
            fake.send(ns + k * DT_NS // 10)
            mon.spin_until(lambda: False, timeout=max(0.0, t_burst + (k + 1) * 0.01 - time.monotonic()))
        ns += 300 * DT_NS // 10
        after = []
        for _ in range(5):                                   # (3) 10 Hz again
            lat = fake.step(ns, timeout=3.0)
            assert lat is not None, f"state {ns * 1e-9:.2f} s not answered within 3 s after the burst\n{ctrl.log()}"
            after.append(lat)
            ns += DT_NS
        # at most the plan still running when the burst ended + its own plan + a period (the old code
        # answered all 300 queued states first: >= 9 s here)
        budget = 2 * max(normal) + 0.2
        print(f"answer latency [s]: lockstep max {max(normal):.3f}, after the burst {', '.join(f'{a:.3f}' for a in after)}")
        assert after[0] <= budget, (after, normal)
        for k in range(10):                                  # (4) time goes back to 0
            lat = fake.step(k * DT_NS, timeout=5.0)
            assert lat is not None, f"stamp {k * 0.1:.1f} s after the jump back not answered\n{graph.logs()}"
        rcs = graph.stop_all()
        assert all(rc == 0 for rc in rcs.values()), (rcs, graph.logs())
    for node in (ctrl, pi):
        assert "time went back" in node.log(), node.log()
        assert "Traceback" not in node.log(), node.log()


@pytest.mark.long
def test_simulator_reset_restarts_the_episode_in_lockstep(tmp_path):
    """``~/reset`` of a running lockstep loop (simulator, PI, SMPPI controller): the simulator's time
    goes back to 0, every node restarts its histories ("time went back": PI integrator, controller
    history and warm start) and the loop keeps driving the new episode, stepping every period on
    the commands that answer it (no lockstep timeout, no held command).  Before, time ran on: no
    node could tell, and their histories spanned two episodes."""
    from std_srvs.srv import Trigger

    ctrl_params = {"compile": False, "samples": 256, "track": "flat_ground", "publish_track": False}
    with GraphMonitor(topics=("odom", "steering_cmd", "pedal_cmd")) as mon, \
            NodeGraph(log_dir=tmp_path / "logs") as graph:
        ctrl = graph.start("smppi_controller", params_files=[config("smppi_controller.yaml")], params=ctrl_params)
        pi = graph.start("pi_controller", params_files=[config("pi_controller.yaml")])
        assert mon.wait_for_publishers(("steering_cmd", "pedal_cmd"), timeout=START_TIMEOUT), graph.logs()
        sim = graph.start("vehicle_simulator", params_files=[config("vehicle_simulator.yaml")],
                          params={"mode": "lockstep", "track": "flat_ground", "start_v": 0.0,
                                  "wait_for_subscribers": 3, "lockstep_timeout": 30.0})
        assert mon.spin_until(lambda: bool(mon.odom) and mon.odom[-1].t_ns >= 3 * 10**9, timeout=RUN_TIMEOUT), \
            graph.logs()
        client = mon.create_client(Trigger, "/vehicle_simulator/reset")
        assert mon.spin_until(client.service_is_ready, timeout=START_TIMEOUT)
        n_before = len(mon.odom)
        future = client.call_async(Trigger.Request())
        assert mon.spin_until(future.done, timeout=30.0), sim.log()
        assert future.result().success, future.result().message
        assert "restarts at t = 0" in future.result().message
        after = lambda: [r for r in mon.odom[n_before:] if r.t_ns < 2 * 10**9]   # noqa: E731 - the new timeline
        assert mon.spin_until(lambda: any(r.t_ns >= 15 * 10**8 for r in after()), timeout=RUN_TIMEOUT), graph.logs()
        new = unique_by_stamp(after())
        rcs = graph.stop_all()
        assert all(rc == 0 for rc in rcs.values()), (rcs, graph.logs())
    stamps = [r.t_ns for r in new]
    assert stamps[:16] == list(range(0, 16 * DT_NS, DT_NS)), stamps[:20]   # every period of the new episode
    assert abs(new[0].x) < 0.1 and abs(new[0].vx) < 0.1                    # from the start pose, standing
    assert new[15].vx > new[0].vx + 0.5, [r.vx for r in new[:16]]          # and driving again
    assert "stepping with the held command" not in sim.log(), sim.log()
    steer_new = {r.t_ns for r in mon.steering_cmd[-200:]} & set(stamps[:16])
    assert len(steer_new) == 16, "the controller did not answer every state of the new episode"
    for node in (ctrl, pi):
        assert "time went back" in node.log(), node.log()
        assert "Traceback" not in node.log(), node.log()
