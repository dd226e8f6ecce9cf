"""dpm_ros.graph.supervisor and the user's DDS settings (graph.env) without a ROS graph."""

from __future__ import annotations

import os
import signal
import sys
import time

import pytest

from dpm_ros.graph import env as graph_env
from dpm_ros.graph.supervisor import GraphStopped, RespawnPolicy, StopSignals, Supervisor, describe_exit


class FakeProc:
    def __init__(self, label: str, pid: int, rc: int | None = None) -> None:
        self.label, self.pid, self.returncode, self.log_path = label, pid, rc, f"/logs/{label}.log"


class FakeGraph:
    def __init__(self, *procs: FakeProc) -> None:
        self.processes = list(procs)
        self.next_pid = 1000

    def respawn(self, label: str) -> FakeProc:
        i = next(i for i, p in enumerate(self.processes) if p.label == label)
        self.next_pid += 1
        self.processes[i] = FakeProc(label, self.next_pid)
        return self.processes[i]


def test_describe_exit():
    assert describe_exit(-9) == "killed by SIGKILL"
    assert describe_exit(-15) == "killed by SIGTERM"
    assert describe_exit(2) == "exit code 2"
    assert describe_exit(0) == "exited cleanly (0)"
    assert describe_exit(None) == "still running"


def test_supervisor_reports_waits_respawns_and_stops_at_the_limit():
    t = [0.0]
    said: list[str] = []
    ctrl = FakeProc("smppi_controller", 10)
    graph = FakeGraph(FakeProc("pi_controller", 11), ctrl)
    sup = Supervisor(graph, RespawnPolicy(max_restarts=1, delay=2.0), say=said.append, clock=lambda: t[0])
    assert sup.poll() is None and not said
    ctrl.returncode = -9
    assert sup.poll() is None
    assert "smppi_controller (pid 10) died: killed by SIGKILL" in said[0] and "respawn 1/1 in 2 s" in said[0]
    t[0] = 1.0
    assert sup.poll() is None and graph.processes[1] is ctrl           # not before the delay
    t[0] = 2.5
    assert sup.poll() is None
    new = graph.processes[1]
    assert new is not ctrl and "respawned (pid 1001)" in said[-1] and sup.respawned == [("smppi_controller", 2.5)]
    new.returncode = 1
    why = sup.poll()
    assert why is not None and "smppi_controller (pid 1001) died: exit code 1" in why and "limit 1" in why


def test_supervisor_does_not_respawn_the_simulator_and_a_finisher_ends_cleanly():
    sim = FakeProc("vehicle_simulator", 5)
    sup = Supervisor(FakeGraph(sim), RespawnPolicy(), say=lambda s: None, finishers=("vehicle_simulator",))
    sim.returncode = 0
    assert sup.poll() is None and sup.finished == "vehicle_simulator"
    sim2 = FakeProc("vehicle_simulator", 6, rc=-11)
    why = Supervisor(FakeGraph(sim2), RespawnPolicy(), say=lambda s: None, finishers=("vehicle_simulator",)).poll()
    assert "vehicle_simulator (pid 6) died: killed by SIGSEGV; not respawned" in why


def test_respawn_policy_from_config():
    assert RespawnPolicy.from_config(None) == RespawnPolicy()
    assert RespawnPolicy.from_config(False).nodes == ()
    assert RespawnPolicy.from_config({"enabled": False}).describe() == "respawn off"
    p = RespawnPolicy.from_config({"nodes": ["pi_controller"], "max_restarts": 5, "delay": 0.5})
    assert (p.nodes, p.max_restarts, p.delay) == (("pi_controller",), 5, 0.5)
    for bad in ({"max_restarts": -1}, {"max_restarts": 1.5}, {"delay": -1}, {"delay": "x"}, {"nodes": "pi"},
                {"respawn_delay": 1}, [1]):
        with pytest.raises(ValueError):
            RespawnPolicy.from_config(bad)


def test_stop_signals_raise_once_even_when_sigint_was_ignored():
    saved = signal.signal(signal.SIGINT, signal.SIG_IGN)          # as a shell's `cmd &` starts it
    saved_hup = signal.signal(signal.SIGHUP, signal.SIG_DFL)      # not under nohup: that case is its own test
    try:
        stops = StopSignals().install()
        try:
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
                assert signal.getsignal(sig) is stops
            with pytest.raises(GraphStopped) as err:
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(1.0)                                      # the handler runs here at the latest
            assert err.value.signum == signal.SIGTERM and err.value.exit_status == 143
            os.kill(os.getpid(), signal.SIGHUP)                      # during the stop: counted, not raised
            assert stops.received == [signal.SIGTERM, signal.SIGHUP]
        finally:
            stops.restore()
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, saved)
        signal.signal(signal.SIGHUP, saved_hup)


def test_a_stop_signal_whose_raise_was_lost_still_stops():
    """rclpy's pybind11 turns a raise inside its C++ call into an unrelated RuntimeError ('Unable to
    convert call argument'): the received signal is still the stop, and ``check`` raises it again."""
    from dpm_ros.graph.supervisor import DeathWatch

    stops = StopSignals().install()
    try:
        assert stops.stop() is None
        stops.check()                                              # nothing received: no raise
        try:                                                       # as a C++ frame converting the raise
            try:
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(1.0)
            except BaseException as err:
                raise RuntimeError("Unable to convert call argument '0' to Python object") from err
        except RuntimeError:
            pass
        assert isinstance(stops.stop(), GraphStopped) and stops.stop().signum == signal.SIGTERM
        with pytest.raises(GraphStopped):
            stops.check()
        graph = FakeGraph(FakeProc("pi_controller", 1))
        graph.check_stopped = stops.check
        with pytest.raises(GraphStopped):                          # the graph runners' spin guard
            DeathWatch(graph).check()
    finally:
        stops.restore()


def test_stop_signals_leave_an_ignored_sighup_alone():
    """``nohup dpm-ros up &``: hanging up the terminal must not stop the graph."""
    saved = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        stops = StopSignals().install()
        try:
            assert signal.getsignal(signal.SIGHUP) == signal.SIG_IGN
            assert signal.getsignal(signal.SIGTERM) is stops
        finally:
            stops.restore()
    finally:
        signal.signal(signal.SIGHUP, saved)


def test_user_env_keeps_exported_dds_settings():
    base = {"ROS_DOMAIN_ID": "61", "ROS_STATIC_PEERS": "192.168.1.7", "PATH": "/bin"}
    env = graph_env.user_ros_env(base)
    assert env["ROS_DOMAIN_ID"] == "61" and env["ROS_STATIC_PEERS"] == "192.168.1.7"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"          # never widened by us
    assert env["AMENT_PREFIX_PATH"].split(os.pathsep)[0] == sys.prefix
    assert "ROS_DOMAIN_ID=61 (exported)" in graph_env.describe_dds(env, base)
    assert "ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (default)" in graph_env.describe_dds(env, base)
    subnet = graph_env.user_ros_env({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"})
    assert subnet["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET" and subnet["ROS_DOMAIN_ID"] == "0"


def test_user_env_isolates_when_nothing_is_exported():
    env = graph_env.user_ros_env({"PATH": "/bin", "ROS_DOMAIN_ID": ""})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert graph_env.DOMAIN_RANGE[0] <= int(env["ROS_DOMAIN_ID"]) <= graph_env.DOMAIN_RANGE[1]
    assert "(isolated, picked)" in graph_env.describe_dds(env, {"PATH": "/bin"})


@pytest.mark.parametrize("base", [{"ROS_DOMAIN_ID": "abc"}, {"ROS_DOMAIN_ID": "300"},
                                  {"ROS_AUTOMATIC_DISCOVERY_RANGE": "EVERYWHERE"}])
def test_user_env_refuses_bad_values(base):
    with pytest.raises(ValueError, match="ROS_"):
        graph_env.user_ros_env(base)


def test_session_env_outside_a_test_session_honours_the_exported_domain(monkeypatch):
    monkeypatch.delenv(graph_env._MARKER, raising=False)
    monkeypatch.setenv("ROS_DOMAIN_ID", "61")
    monkeypatch.setenv("ROS_STATIC_PEERS", "10.0.0.9")
    env = graph_env.session_env()
    assert env["ROS_DOMAIN_ID"] == "61" and env["ROS_STATIC_PEERS"] == "10.0.0.9"


@pytest.mark.parametrize(("env", "args", "line"), [
    ({"ROS_DOMAIN_ID": "abc"}, (), "ROS_DOMAIN_ID='abc' is not a DDS domain id"),
    ({}, ("--respawn-delay", "nan"), "respawn delay must be in [0, 3600] s"),
    ({}, ("--respawn-max", "-1"), "respawn max_restarts must be an integer"),
])
def test_up_refuses_bad_dds_and_respawn_settings_in_one_line(tmp_path, env, args, line):
    import subprocess

    full = {k: v for k, v in os.environ.items() if k != graph_env._MARKER}
    full.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", **env)
    res = subprocess.run([sys.executable, "-m", "dpm_ros.cli.main", "up", "--log-dir", str(tmp_path / "logs"), *args],
                         env=full, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2, res.stderr
    assert res.stderr.strip().splitlines() == [f"dpm-ros up: error: {res.stderr.split('error: ', 1)[1].strip()}"]
    assert line in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "logs").exists()          # nothing started


def test_death_watch_names_the_dead_node_and_ignores_planned_ends(tmp_path):
    """The graph runners' watch (demo, experiment, collect, profile-drive): a dead node raises
    NodeDied with its name, exit and last ERROR line; the simulator's clean end and a node stopped
    on purpose do not."""
    from dpm_ros.graph.supervisor import DeathWatch, NodeDied

    log = tmp_path / "smppi_controller.log"
    log.write_text("[INFO] starting\n[ERROR] [1.0] [smppi_controller]: cannot start: samples out of range\n")
    pi, ctrl, sim = FakeProc("pi_controller", 11), FakeProc("smppi_controller", 12), FakeProc("vehicle_simulator", 13)
    ctrl.log_path = str(log)
    watch = DeathWatch(FakeGraph(pi, ctrl, sim))
    watch.check()                                            # all alive
    pi.returncode, pi.stopped = -2, True                     # stopped by the runner itself
    sim.returncode = 0                                       # the normal end (max_duration)
    assert watch.until(lambda: True)() is True
    sim.returncode = None
    ctrl.returncode = 2
    with pytest.raises(NodeDied, match=r"node smppi_controller \(pid 12\) died: exit code 2; the run stops; "
                                       r"log .*; last log line: \[ERROR\].*samples out of range"):
        watch.until(lambda: True)()
