"""Over the real graph: the interface file renames every topic and frame; the timer-driven
controller keeps its 10 Hz output with a plan far slower than the period and reports overruns."""

from __future__ import annotations

import math
from pathlib import Path

import yaml
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry

from dpm_ros.graph.env import apply_isolated_env
from dpm_ros.nodes.topics import STATE_QOS, TOPIC_CTRL_DIAG, qos_profile

ROS_ENV = apply_isolated_env()
TOY = str(Path(__file__).resolve().parent / "toy_simulator.py")


def test_every_node_follows_the_interface_file(tmp_path):
    from dpm_ros.graph.monitor import GraphMonitor
    from dpm_ros.graph.processes import NodeGraph
    from dpm_ros.interface import load_interface
    from dpm_ros.paths import config_file

    f = tmp_path / "renamed.yaml"
    f.write_text(yaml.safe_dump({
        "topics": {"odom": {"name": "/car/odom", "reliability": "best_effort", "depth": 20},
                   "steering_cmd": "/car/steer", "v_des": "car/speed", "pedal_cmd": "/car/pedals",
                   "actuators": "/car/applied"},
        "frames": {"map": "odom_world", "base_link": "car_base"}}))
    iface = load_interface(f)
    common = {"interface": str(f)}
    with GraphMonitor(topics=("odom", "steering_cmd", "v_des", "pedal_cmd", "actuators"), interface=iface) as mon, \
            NodeGraph(env=ROS_ENV, log_dir=tmp_path / "logs") as graph:
        frames = []
        mon.create_subscription(Odometry, "/car/odom", lambda m: frames.append((m.header.frame_id, m.child_frame_id)),
                                qos_profile(iface.topics["odom"]))
        graph.start("pi_controller", params_files=[config_file("pi_controller.yaml")], params=common)
        graph.start("profile_driver", params_files=[config_file("profile_driver.yaml")], params=common)
        assert mon.wait_for_publishers(("steering_cmd", "v_des", "pedal_cmd"), timeout=30.0), graph.logs()
        sim = graph.start("vehicle_simulator", params_files=[config_file("vehicle_simulator.yaml")],
                          params={**common, "mode": "lockstep", "max_duration": 3.0, "wait_for_subscribers": 3,
                                  "publish_ground_truth": False})
        assert mon.spin_until(lambda: not sim.running(), 60.0), graph.logs()
        mon.spin_for(0.3)
        assert sim.returncode == 0, sim.log()
        names = {n for n, _ in mon.get_topic_names_and_types()}
        logs = graph.logs()
    odom = {r.t_ns for r in mon.records["odom"]}
    assert len(odom) >= 30, logs                            # 3 s at 10 Hz, every step answered in lockstep
    assert {r.t_ns for r in mon.records["pedal_cmd"]} >= set(sorted(odom)[:-1])
    assert len(mon.records["actuators"]) >= 30
    assert set(frames) == {("odom_world", "car_base")}
    assert {"/car/odom", "/car/steer", "/car/speed", "/car/pedals", "/car/applied"} <= names
    assert not names & {"/vehicle/odom", "/vehicle/steering_cmd", "/vehicle/v_des", "/vehicle/pedal_cmd"}


def test_timer_controller_keeps_10_hz_with_a_slow_plan_and_counts_overruns(tmp_path):
    """K = 16384 uncompiled takes far longer than 0.1 s here: the shifted previous plan goes out on time."""
    from dpm_ros.graph.monitor import GraphMonitor
    from dpm_ros.graph.processes import NodeGraph
    from dpm_ros.paths import config_file

    with GraphMonitor(topics=("steering_cmd", "v_des", "odom")) as mon, \
            NodeGraph(env=ROS_ENV, log_dir=tmp_path / "logs") as graph:
        diags = []
        mon.create_subscription(DiagnosticArray, TOPIC_CTRL_DIAG, diags.append, STATE_QOS)
        graph.start("smppi_controller", params_files=[config_file("smppi_controller.yaml")],
                    params={"trigger": "timer", "use_sim_time": False, "samples": 16384, "compile": False,
                            "model": "dpm", "risk_aware": False, "track": "flat_ground", "weight_circle": 0.0})
        assert mon.wait_for_publishers(("steering_cmd", "v_des"), timeout=60.0), graph.logs()
        graph.start(TOY, label="toy_simulator", params={"time_mode": "wall", "speed_input": "v_des", "v0": 5.0})
        assert mon.spin_until(lambda: len(mon.records["odom"]) >= 5, 30.0), graph.logs()
        mon.clear()
        mon.spin_for(4.0)
        cmds = list(mon.records["steering_cmd"])
        logs = graph.logs()
    assert cmds, logs
    wall = [r.wall for r in cmds]
    rate = (len(cmds) - 1) / (wall[-1] - wall[0])
    assert 8.0 <= rate <= 12.0, (rate, logs.get("smppi_controller", "")[-2000:])
    gaps = [b - a for a, b in zip(wall, wall[1:])]
    assert max(gaps) < 0.35, max(gaps)                       # never a silent stretch while planning
    values = [{kv.key: kv.value for kv in d.status[0].values} for d in diags if d.status]
    overruns = max(float(v.get("overruns", 0)) for v in values)
    assert overruns >= 10, values[-1:]
    assert any(d.status[0].message == "fallback" for d in diags)
    assert all(math.isfinite(r.steer) for r in cmds)


def test_up_external_drives_the_toy_on_its_sim_clock(tmp_path):
    """``dpm-ros up --external``: no simulator of ours, the controller's timer on the toy's /clock."""
    import threading

    from dpm_ros.cli.main import main as cli
    from dpm_ros.graph.monitor import GraphMonitor
    from dpm_ros.graph.processes import NodeGraph
    from dpm_ros.interface import load_interface

    iface_file = tmp_path / "toy.yaml"
    iface_file.write_text(yaml.safe_dump({"external": {"speed_command": "v_des", "use_sim_time": True,
                                                       "controller_trigger": "timer"}}))
    up_cfg = tmp_path / "up.yaml"
    up_cfg.write_text(yaml.safe_dump({"controller": "dpm", "track": "flat_ground",
                                      "controller_params": {"compile": False, "samples": 64, "weight_circle": 0.0}}))
    result = {}
    with GraphMonitor(topics=("odom", "steering_cmd", "v_des", "clock"), interface=load_interface(iface_file)) as mon, \
            NodeGraph(env=ROS_ENV, log_dir=tmp_path / "logs") as graph:
        up = threading.Thread(target=lambda: result.setdefault("rc", cli(
            ["up", "--config", str(up_cfg), "--external", "--interface", str(iface_file), "--duration", "12",
             "--log-dir", str(tmp_path / "up_logs")])))
        up.start()
        assert mon.wait_for_publishers(("steering_cmd", "v_des"), timeout=60.0)
        # the toy at half real time: an eager plan at 10 Hz of *sim* time then has 0.2 s of wall time, so
        # the test checks the sim-clock wiring, not whether this machine is free enough for a realtime plan
        graph.start(TOY, label="toy_simulator", params={"time_mode": "sim", "time_factor": 0.5, "speed_input": "v_des",
                                                        "wait_for_subscribers": 2})
        assert mon.spin_until(lambda: len(mon.records["odom"]) > 20, 30.0), graph.logs()
        mon.clear()
        mon.spin_for(6.0)
        odom, cmds, clock = list(mon.records["odom"]), list(mon.records["v_des"]), list(mon.records["clock"])
        up.join(timeout=90.0)
    assert result.get("rc") == 0, sorted((tmp_path / "up_logs").glob("*.log"))
    sim_s = (clock[-1].t_ns - clock[0].t_ns) * 1e-9
    assert sim_s > 2.5                                           # the toy ran (half real-time rate)
    assert 0.8 * sim_s * 10 <= len(cmds) <= 1.2 * sim_s * 10 + 2  # 10 commands per second of *sim* time
    moved = math.hypot(odom[-1].x - odom[0].x, odom[-1].y - odom[0].y)
    assert moved > 2.0 and min(r.v_des for r in cmds[5:]) > 0.5    # and they drive the car
