"""The maneuver_driver node: stamp handling (direct callbacks in a private rclpy context), parameters,
its executable, and a lockstep graph run that equals the in-process run float for float."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import time

import pytest
import yaml
from nav_msgs.msg import Odometry
from rclpy.exceptions import InvalidParameterValueException
from rclpy.parameter import Parameter

from dpm_ros.control.pi import load_pi_gains
from dpm_ros.driving import make_driver
from dpm_ros.experiments.drive_log import compare_logs
from dpm_ros.experiments.graph_drive import GraphDriveConfig, run_graph_drive
from dpm_ros.experiments.maneuver_drive import ManeuverDriveConfig, run_maneuver_drive
from dpm_ros.graph.processes import executable_command
from dpm_ros.nodes import maneuver_driver
from dpm_ros.nodes.errors import NodeConfigError
from dpm_ros.nodes.maneuver_driver import ManeuverDriverNode
from dpm_ros.nodes.messages import odometry_msg, stamp_to_ns, state_from_odometry, steering_from_msg, v_des_from_msg
from dpm_ros.paths import config_file
from dpm_ros.track import load_track

MS100 = 100_000_000


class Recorder:
    def __init__(self):
        self.msgs = []

    def publish(self, msg):
        self.msgs.append(msg)


@pytest.fixture()
def node(context):
    built = []

    def build(**overrides):
        n = ManeuverDriverNode(context=context,
                               parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
        n.pub_steer, n.pub_vdes = Recorder(), Recorder()
        built.append(n)
        return n

    yield build
    for n in built:
        n.destroy_node()


def state_at(k: int, track=None) -> tuple[float, ...]:
    """A plausible odometry state for step k (on the track's centre line when given)."""
    if track is not None:
        x, y, yaw = (float(v) for v in track.pose_at(10.0 + 0.8 * k))
    else:
        x, y, yaw = 0.8 * k, 0.1 * k, 0.02 * k
    return x, y, yaw, 8.0 + 0.01 * k, 0.05 * math.sin(k), 0.1 * math.cos(k)


def odom(k: int, state) -> Odometry:
    x, y, yaw, vx, vy, r = state
    obs = type("Obs", (), {"x": x, "y": y, "yaw": yaw, "vx": vx, "vy": vy, "r": r})
    return odometry_msg(obs, k * MS100)


def answers(n) -> list[tuple[int, float, float]]:
    assert [m.header.stamp for m in n.pub_steer.msgs] == [m.header.stamp for m in n.pub_vdes.msgs]
    return [(stamp_to_ns(s.header.stamp) // MS100, steering_from_msg(s), v_des_from_msg(v))
            for s, v in zip(n.pub_steer.msgs, n.pub_vdes.msgs)]


@pytest.mark.parametrize("maneuver", ["random", "high_speed"])
def test_repeated_stamps_are_answered_identically_without_advancing(node, maneuver):
    track = load_track("six_corner") if maneuver == "high_speed" else None
    n = node(maneuver=maneuver, seed=11)
    ref = make_driver(maneuver, track, seed=11)
    states = {k: state_at(k, track) for k in range(30, 36)}
    for k in (30, 31, 31, 31, 32, 30, 33, 32, 34, 35, 35):  # starts at 3.0 s; resends; older stamps
        n._on_odom(odom(k, states[k]))
    got = answers(n)
    assert [k for k, _, _ in got] == [30, 31, 31, 31, 32, 33, 34, 35, 35]
    expect = {}
    for k in range(30, 36):  # the driver sees each stamp once, at t - t_start, with the odometry's yaw
        x, y, yaw, vx, vy, r = state_from_odometry(odom(k, states[k]))[1:]
        expect[k] = ref.command((k - 30) * MS100 * 1e-9, (x, y, yaw, vx, vy, r))
    assert got == [(k, *expect[k]) for k, _, _ in got]


def test_node_refuses_bad_parameters(context):
    with pytest.raises(InvalidParameterValueException):
        ManeuverDriverNode(context=context, parameter_overrides=[Parameter("maneuver", value="drift")])
    with pytest.raises(InvalidParameterValueException):
        ManeuverDriverNode(context=context, parameter_overrides=[Parameter("v_max", value=50.0)])
    with pytest.raises(NodeConfigError, match="centre line"):
        ManeuverDriverNode(context=context, parameter_overrides=[Parameter("track", value="flat_ground")])
    with pytest.raises(NodeConfigError, match="unknown track"):
        ManeuverDriverNode(context=context, parameter_overrides=[Parameter("track", value="no_such_track")])


def test_params_file_matches_the_declared_defaults():
    doc = yaml.safe_load(config_file("maneuver_driver.yaml").read_text(encoding="utf-8"))
    assert list(doc) == ["maneuver_driver"]
    params = doc["maneuver_driver"]["ros__parameters"]
    assert params.pop("use_sim_time") is True
    specs = {s.name: s for s in maneuver_driver.SPECS}
    assert set(params) == set(specs)
    for name, value in params.items():
        assert specs[name].check(value) == (specs[name].default, None), name


def test_executable_help_and_sigint():
    exe = executable_command("maneuver_driver")
    out = subprocess.run([*exe, "--help"], env=dict(os.environ), capture_output=True, text=True, timeout=30)
    assert out.returncode == 0 and out.stdout.startswith("usage: maneuver_driver")
    bad = subprocess.run([*exe, "--ros-args", "-p", "maneuver:=drift"], env=dict(os.environ), capture_output=True,
                         text=True, timeout=30)
    assert bad.returncode == 2 and "must be one of zigzag, high_speed, slide, random" in bad.stderr
    assert "Traceback" not in bad.stderr
    proc = subprocess.Popen([*exe, "--ros-args", "-p", "maneuver:=high_speed"], env=dict(os.environ),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 30.0
        line = ""
        while time.monotonic() < deadline and "maneuver high_speed on six_corner" not in line:
            line = proc.stdout.readline()
            if not line and proc.poll() is not None:
                break
        assert "maneuver high_speed on six_corner" in line, line
        os.killpg(proc.pid, signal.SIGINT)
        assert proc.wait(timeout=10) == 0
        assert "Traceback" not in proc.stdout.read()
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=5)


# ---- the graph: simulator, PI and maneuver driver as processes, lockstep --------------------------
@pytest.mark.parametrize(("maneuver", "track", "mu"), [("high_speed", "circle", 0.6),
                                                       ("random", "flat_ground", 0.5)])
def test_graph_run_equals_in_process_run(tmp_path, maneuver, track, mu):
    duration = 12.0
    graph = run_graph_drive(GraphDriveConfig(track=track, profile=None, duration=duration, mu=mu,
                                             driver="maneuver_driver", log_dir=tmp_path / "logs",
                                             driver_params={"maneuver": maneuver, "track": track, "seed": 5},
                                             # a loaded 2-core machine may stall a step past the default
                                             # 1 s; stepping with held commands would break equality
                                             sim_params={"lockstep_timeout": 30.0}))
    ref = run_maneuver_drive(ManeuverDriveConfig(track=load_track(track, mu=mu), maneuver=maneuver,
                                                 duration=duration, seed=5, gains=load_pi_gains()))
    assert len(ref) == round(duration / 0.1)
    same, why = compare_logs(ref, graph.log)
    assert same, why
    assert ref.column("vx").max() > 5.0 and abs(ref.column("r")).max() > 0.1  # it drove and turned


def test_graph_drive_wants_a_profile_only_for_profile_driver():
    with pytest.raises(ValueError, match="profile"):
        run_graph_drive(GraphDriveConfig(track="flat_ground", profile=None, duration=1.0))
