"""``dpm-ros up`` as a user runs it: a subprocess that is signalled, whose nodes are SIGKILLed.

It must own its graph: every stop signal (SIGINT also when started with SIGINT ignored, as
``dpm-ros up &`` does; SIGTERM; SIGHUP) stops every node and leaves no process; a node that dies is
reported by name and signal, respawned, and the loop resumes; the simulator starts only once the
controller itself reports ready; and an exported ROS_DOMAIN_ID is the domain the graph runs on.
Lockstep, the controller eager with a small K, so that a run is quick.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest

from dpm_ros.faults.up_process import (
    START_TIMEOUT,
    STOP_TIMEOUT,
    UpProcess,
    alive,
    dpm_ros_argv,
)
from dpm_ros.faults.up_process import write_up_config as write_config
from dpm_ros.graph.env import environment, pick_domain_id

#: `dpm-ros up` started, signalled and killed as a subprocess seven times: minutes; `make test-long`
pytestmark = pytest.mark.long


class Up(UpProcess):
    """``dpm-ros up`` as the fault report runs it; a line that does not come is a test failure."""

    def wait_for(self, pattern: str, timeout: float = START_TIMEOUT, after: int = 0) -> re.Match:
        m = super().wait_for(pattern, timeout, after)
        assert m is not None, \
            f"no {pattern!r} within {timeout:.0f} s (up exit {self.proc.poll()}):\n{self.text()[-4000:]}"
        return m


def assert_nothing_left(up: Up) -> None:
    pids = up.all_pids()
    assert len(pids) >= 4, up.text()
    left = {p for p in pids if alive(p)}
    assert not left, f"still running after up exited: {left}\n{up.text()[-3000:]}"


@pytest.fixture()
def run_up(tmp_path):
    started: list[Up] = []

    def start(*a, **kw) -> Up:
        started.append(Up(tmp_path, *a, **kw))
        return started[-1]

    yield start
    for up in started:
        up.cleanup()


def wait_for_steps(mon, n: int, timeout: float = START_TIMEOUT) -> None:
    from dpm_ros.graph.monitor import unique_by_stamp

    assert mon.spin_until(lambda: len(unique_by_stamp(mon.odom)) >= n, timeout), f"{len(mon.odom)} odometry"


def test_sigkilled_estimator_controller_and_pi_are_reported_respawned_and_the_loop_resumes(tmp_path, run_up):
    from dpm_ros.graph.monitor import GraphMonitor

    up = run_up(write_config(tmp_path, respawn={"max_restarts": 2, "delay": 0.5}), ignore_sigint=True)
    with GraphMonitor(topics=("odom", "steering_cmd")) as mon:
        up.wait_for(r"started vehicle_simulator \(pid \d+\)")
        wait_for_steps(mon, 10)
        pos = 0
        for label in ("dpm_estimator", "smppi_controller", "pi_controller"):
            pid = up.pids()[label]
            os.kill(pid, signal.SIGKILL)
            m = up.wait_for(rf"node {label} \(pid {pid}\) died: killed by SIGKILL", 60.0, pos)
            m = up.wait_for(rf"{label} respawned \(pid (\d+)\)", 60.0, m.end())
            t_respawn = time.monotonic()
            m = up.wait_for(rf"loop resumed \([^)]*after the {label} respawn\)", START_TIMEOUT, m.end())
            pos = m.end()
            # commands flow again, seen by this process too
            assert mon.spin_until(lambda: mon.steering_cmd and mon.steering_cmd[-1].wall > t_respawn, 60.0)
        assert up.proc.poll() is None, up.text()
        os.kill(up.proc.pid, signal.SIGINT)               # ignored at start, as with `&`: must still stop up
        rc = up.proc.wait(STOP_TIMEOUT)
    assert rc == 0, up.text()
    assert "SIGINT received; stopping every node" in up.text()
    assert_nothing_left(up)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_stop_signal_stops_every_node_on_the_exported_domain(tmp_path, run_up, sig):
    """The exported ROS_DOMAIN_ID (no test-session marker: as a user's shell) is the graph's domain."""
    from dpm_ros.graph.monitor import GraphMonitor

    domain = pick_domain_id(lo=70, hi=79)
    env = {k: v for k, v in os.environ.items() if k != "DPM_ROS_ISOLATED_DOMAIN"}
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    up = run_up(write_config(tmp_path), env=env)
    with environment(env), GraphMonitor(topics=("odom",)) as mon:
        up.wait_for(r"started vehicle_simulator")
        assert f"ROS_DOMAIN_ID={domain} (exported)" in up.text()
        wait_for_steps(mon, 5)
        names = set(mon.get_node_names())
        assert {"vehicle_simulator", "pi_controller", "dpm_estimator", "smppi_controller"} <= names, names
    os.kill(up.proc.pid, sig)
    rc = up.proc.wait(STOP_TIMEOUT)
    assert rc == 0, up.text()
    assert f"{signal.Signals(sig).name} received" in up.text()
    assert_nothing_left(up)


def test_simulator_waits_for_the_controllers_own_ready_report(tmp_path, run_up):
    """Another publisher on the command topics is not the controller: a controller that never gets
    ready (refused parameter) is reported by name, and no simulator is started."""
    from geometry_msgs.msg import TwistStamped
    from sensor_msgs.msg import JointState

    from dpm_ros.graph.monitor import GraphMonitor
    from dpm_ros.nodes.topics import STATE_QOS, TOPIC_STEERING, TOPIC_V_DES

    cfg = write_config(tmp_path, controller_params={"samples": 0, "compile": False})
    with GraphMonitor(topics=()) as mon:
        pubs = [mon.create_publisher(JointState, TOPIC_STEERING, STATE_QOS),
                mon.create_publisher(TwistStamped, TOPIC_V_DES, STATE_QOS)]
        up = run_up(cfg)
        deadline = time.monotonic() + START_TIMEOUT
        while up.proc.poll() is None and time.monotonic() < deadline:
            mon.spin_once(0.1)
        assert pubs and up.proc.poll() is not None, up.text()
    assert up.proc.returncode != 0
    assert re.search(r"node smppi_controller \(pid \d+\) died during start-up: exit code 2", up.text()), up.text()
    assert "vehicle_simulator" not in up.text()
    assert not (up.logs / "vehicle_simulator.log").exists()
    assert_nothing_left_of(up, ("pi_controller", "dpm_estimator", "smppi_controller"))


def assert_nothing_left_of(up: Up, labels) -> None:
    pids = up.pids()
    assert set(labels) <= set(pids), up.text()
    assert not {p for p in pids.values() if alive(p)}, up.text()


def test_sigkill_of_up_itself_stops_its_nodes(tmp_path, run_up):
    """Nothing can run in ``up`` after SIGKILL: each node gets SIGTERM from the kernel (PDEATHSIG)."""
    up = run_up(write_config(tmp_path))
    up.wait_for(r"started vehicle_simulator \(pid \d+\)")
    os.kill(up.proc.pid, signal.SIGKILL)
    up.proc.wait(10)
    pids = up.all_pids()
    deadline = time.monotonic() + 30.0          # the nodes' own stop watchdog is 8 s
    while {p for p in pids if alive(p)} and time.monotonic() < deadline:
        time.sleep(0.2)
    assert_nothing_left(up)


def test_a_death_past_the_respawn_limit_stops_the_graph_with_the_reason(tmp_path, run_up):
    up = run_up(write_config(tmp_path), args=("--respawn-max", "0"))
    up.wait_for(r"started vehicle_simulator \(pid \d+\)")
    pid = up.pids()["pi_controller"]
    os.kill(pid, signal.SIGKILL)
    rc = up.proc.wait(STOP_TIMEOUT + START_TIMEOUT)
    assert rc == 1, up.text()
    assert f"node pi_controller (pid {pid}) died: killed by SIGKILL; respawn limit 0 reached" in up.text()
    assert_nothing_left(up)


def children(pid: int) -> set[int]:
    """pids whose parent is ``pid`` (from /proc)."""
    out = set()
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    out.add(int(d.name))
            except (OSError, IndexError, ValueError):
                pass
    return out


def test_collect_in_the_background_stops_every_node_on_sigterm(tmp_path):
    """Not only ``up``: a graph runner (``dpm-ros collect``) started as ``cmd &`` does (SIGINT ignored)."""
    with open(tmp_path / "collect.out", "w") as out:
        proc = subprocess.Popen([*dpm_ros_argv(), "collect", "--out", str(tmp_path / "bags"), "--minutes", "5",
                                 "--max-episodes", "1"], stdout=out, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    nodes: set[int] = set()
    try:
        deadline = time.monotonic() + START_TIMEOUT
        while len(nodes) < 4 and time.monotonic() < deadline and proc.poll() is None:
            nodes |= children(proc.pid)
            time.sleep(0.2)
        assert len(nodes) >= 4, (nodes, (tmp_path / "collect.out").read_text())
        os.kill(proc.pid, signal.SIGTERM)
        proc.wait(STOP_TIMEOUT)
        assert not {p for p in nodes if alive(p)}, (tmp_path / "collect.out").read_text()
    finally:
        for pid in {proc.pid, *nodes}:
            try:
                os.killpg(pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        proc.wait(10)
