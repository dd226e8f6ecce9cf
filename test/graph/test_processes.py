"""dpm_ros.graph.processes / env without a ROS graph: argv building, environments, stopping."""

from __future__ import annotations

import math
import os
import signal
import sys

import pytest

from dpm_ros.graph import env as graph_env
from dpm_ros.graph.processes import NodeGraph, executable_command, format_param_value, node_command


@pytest.mark.parametrize(
    ("value", "text"),
    [
        (True, "true"), (3, "3"), (8.0, "8.0"), (0.1, "0.1"), (math.nan, ".nan"), (-math.inf, "-.inf"),
        ("flat_ground", "flat_ground"), ("/tmp/a b.yaml", "/tmp/a b.yaml"), ("10", "'10'"), ("true", "'true'"),
        ("", "''"), ("a:b", "'a:b'"), ([0.5, 1], "[0.5, 1]"), (["steering", "pedals"], "[steering, pedals]"),
    ],
)
def test_format_param_value(value, text):
    assert format_param_value(value) == text


def test_format_param_value_refuses_empty_list_and_objects():
    with pytest.raises(ValueError, match="empty lists"):
        format_param_value([])
    with pytest.raises(TypeError):
        format_param_value(object())


def test_node_command_layout(tmp_path):
    f = tmp_path / "p.yaml"
    cmd = node_command("pi_controller", name="pi2", namespace="/car", params_files=[f],
                       params={"kp": 0.5, "trigger": "odom"}, remaps={"vehicle/odom": "/other/odom"})
    assert cmd[:len(executable_command("pi_controller"))] == executable_command("pi_controller")
    tail = cmd[cmd.index("--ros-args"):]
    assert tail == ["--ros-args", "-r", "__node:=pi2", "-r", "__ns:=/car", "--params-file", str(f),
                    "-p", "kp:=0.5", "-p", "trigger:=odom", "-r", "vehicle/odom:=/other/odom"]


def test_executable_falls_back_to_module():
    assert executable_command("no_such_node") == [sys.executable, "-m", "dpm_ros.nodes.no_such_node"]


def test_isolated_env_stays_on_localhost():
    env = graph_env.isolated_ros_env(domain_id=123, base={"ROS_LOCALHOST_ONLY": "0", "ROS_STATIC_PEERS": "10.0.0.1"})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["ROS_DOMAIN_ID"] == "123"
    assert env["AMENT_PREFIX_PATH"] == sys.prefix
    assert "ROS_STATIC_PEERS" not in env and "ROS_LOCALHOST_ONLY" not in env


def test_session_env_is_the_conftest_domain():
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert graph_env.session_env()["ROS_DOMAIN_ID"] == os.environ["ROS_DOMAIN_ID"]
    assert NodeGraph(log_dir=None).env["ROS_DOMAIN_ID"] == os.environ["ROS_DOMAIN_ID"]


def test_pick_domain_id_in_range():
    for seed in (0, 7, 10_000):
        d = graph_env.pick_domain_id(seed=seed)
        assert graph_env.DOMAIN_RANGE[0] <= d <= graph_env.DOMAIN_RANGE[1]


def test_graph_stops_process_groups(tmp_path, monkeypatch):
    """A child that ignores SIGINT is SIGKILLed after the timeout; a normal one exits on SIGINT."""
    import dpm_ros.graph.processes as processes

    codes = {
        "stubborn": "import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n"
                    "print('up', flush=True)\ntime.sleep(60)",
        "polite": "import time\nprint('up', flush=True)\n"
                  "try:\n    time.sleep(60)\nexcept KeyboardInterrupt:\n    pass",
    }

    def fake_cmd(executable):
        return [sys.executable, "-c", codes[executable]]

    monkeypatch.setattr(processes, "executable_command", fake_cmd)
    with NodeGraph(log_dir=tmp_path) as graph:
        stubborn = graph.start("stubborn")
        polite = graph.start("polite")
        graph.start("polite")
        assert [p.label for p in graph.processes] == ["stubborn", "polite", "polite_2"]
        for p in graph.processes:  # wait until each child is inside its sleep
            while "up" not in p.log():
                assert p.wait(0.05) is None, p.log()
        rcs = graph.stop_all(timeout=3.0)   # generous: a loaded machine may take a while to deliver SIGINT
    assert rcs == {"stubborn": -signal.SIGKILL, "polite": 0, "polite_2": 0}
    assert not stubborn.running() and not polite.running()
    assert (tmp_path / "polite.log").read_text().strip() == "up"


def test_stop_all_stops_the_recorder_after_the_others(tmp_path, monkeypatch):
    """The recorder gets SIGINT only once every other node has exited (their last messages reach it)."""
    import dpm_ros.graph.processes as processes

    marker = tmp_path / "sim_exited"
    codes = {
        # the "simulator" takes a moment to exit and leaves a mark when it does
        "vehicle_simulator": "import time, pathlib\nprint('up', flush=True)\ntry:\n    time.sleep(60)\n"
                             f"except KeyboardInterrupt:\n    time.sleep(0.5)\n    pathlib.Path({str(marker)!r}).touch()",
        # the "recorder" reports whether the simulator was already gone when its SIGINT came
        "bag_recorder": "import time, pathlib\nprint('up', flush=True)\ntry:\n    time.sleep(60)\n"
                        f"except KeyboardInterrupt:\n    print('sim gone' if pathlib.Path({str(marker)!r}).exists() else 'sim running')",
    }
    monkeypatch.setattr(processes, "executable_command", lambda executable: [sys.executable, "-c", codes[executable]])
    with NodeGraph(log_dir=tmp_path) as graph:
        rec = graph.start("bag_recorder")      # started first: the order of start does not decide
        graph.start("vehicle_simulator")
        for p in graph.processes:
            while "up" not in p.log():
                assert p.wait(0.05) is None, p.log()
        rcs = graph.stop_all(timeout=10.0)
    assert rcs == {"bag_recorder": 0, "vehicle_simulator": 0}
    assert rec.log().split() == ["up", "sim", "gone"]
