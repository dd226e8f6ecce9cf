"""Node graph tests: vehicle_simulator, pi_controller and profile_driver as SEPARATE processes.

Every process runs in the session's isolated, localhost-only domain (see conftest.py) and is
started and stopped through :mod:`dpm_ros.graph.processes`; the test process records the topics
with :class:`dpm_ros.graph.monitor.GraphMonitor` and synchronises on match counts and recorded
stamps, never on fixed sleeps.  Lockstep runs go as fast as the CPU allows; the realtime run uses
``speed_factor`` > 1.
"""

from __future__ import annotations

import signal
from pathlib import Path

import pytest

from dpm_ros.graph.monitor import GraphMonitor, unique_by_stamp
from dpm_ros.graph.processes import NodeGraph
from dpm_ros.paths import config_dir

START_TIMEOUT = 30.0  # [s wall] a node shows up in the graph within this
RUN_TIMEOUT = 60.0  # [s wall] a lockstep run of <= 20 s sim time finishes within this
DT_NS = 100_000_000  # 10 Hz

# PI speed-step acceptance (test_pi_tracks_speed_step)
STEP_V = 8.0  # [m/s] v_des step from standstill at t = 0
STEP_BAND = 0.3  # [m/s] settled: |vx - v_des| within this from the settling time on
STEP_SETTLE_MAX = 8.0  # [s] settling time limit
STEP_OVERSHOOT_MAX = 0.6  # [m/s] max(vx) - v_des limit


def config(name: str) -> Path:
    return config_dir() / name


def write_profile(folder: Path, name: str, points: list[list[float]]) -> Path:
    path = folder / f"{name}.yaml"
    rows = "\n".join(f"  - [{t}, {s}, {v}]" for t, s, v in points)
    path.write_text(f"name: {name}\npoints:\n{rows}\n", encoding="utf-8")
    return path


def assert_clean_logs(graph: NodeGraph) -> None:
    for label, text in graph.logs().items():
        assert "Traceback" not in text, f"{label} log:\n{text}"


def run_lockstep(tmp_path: Path, profile: Path, duration: float, topics: tuple[str, ...]) -> dict:
    """One lockstep run of ``duration`` sim seconds; returns the unique-by-stamp records per topic."""
    logs = tmp_path / f"logs_{profile.stem}_{len(list(tmp_path.glob('logs_*')))}"
    with GraphMonitor(topics=topics) as mon, NodeGraph(log_dir=logs) as graph:
        sim = graph.start("vehicle_simulator", params_files=[config("vehicle_simulator.yaml")],
                          params={"mode": "lockstep", "track": "flat_ground", "max_duration": duration,
                                  # start only once this monitor and both controllers listen, and
                                  # re-publish t_0 then: no message of the run can be missed
                                  "wait_for_subscribers": 3 if "odom" in topics else 2,
                                  "wait_for_all_outputs": False,
                                  # a loaded machine must not turn a slow step into a held command
                                  "lockstep_timeout": 30.0})
        # the simulator waits for the controllers; make sure its topics reach us before they start
        assert not {"pedal_cmd", "steering_cmd", "v_des"} & set(topics), "record simulator topics only"
        assert mon.wait_for_publishers(topics, timeout=START_TIMEOUT), sim.log()
        # a gated start publishes nothing until every reader (this monitor and both controllers) is
        # matched; then t_0 goes out, so no message of the run can be missed (checked below)
        mon.spin_until(lambda: bool(mon.odom), timeout=1.0)
        assert not mon.odom, "the gated simulator published before its gate opened"
        graph.start("pi_controller", params_files=[config("pi_controller.yaml")])
        graph.start("profile_driver", params_files=[config("profile_driver.yaml")],
                    params={"profile": str(profile)})
        end_ns = round(duration * 1e9)
        done = mon.spin_until(lambda: sim.returncode is not None, timeout=RUN_TIMEOUT)
        assert done, f"lockstep run did not finish:\n{sim.log()}"
        assert sim.returncode == 0, sim.log()  # max_duration: stops by itself with 0
        mon.spin_until(lambda: bool(mon.odom) and mon.odom[-1].t_ns >= end_ns, timeout=5.0)
        rcs = graph.stop_all()
        assert all(rc == 0 for rc in rcs.values()), (rcs, graph.logs())
        assert_clean_logs(graph)
        assert "stepping with the held command" not in sim.log(), sim.log()
        out = {key: unique_by_stamp(mon.records[key]) for key in topics}
    for key, records in out.items():
        stamps = [r.t_ns for r in records]
        assert stamps == list(range(0, end_ns + 1, DT_NS)), f"{key}: stamps missing or out of order"
    return out


def test_pi_tracks_speed_step(tmp_path):
    """PI step response 0 -> 8 m/s on flat ground (mu = 1), lockstep at 10 Hz.

    Acceptance: vx settles to within ±0.3 m/s of 8 m/s in ≤ 8 s and overshoots by ≤ 0.6 m/s.
    Measured with the default PIGains (kp 0.35, ki 0.05, kff 0.012) and the XC90 simulator:
    full throttle to 8 m/s at 1.3 s, peak 8.37 m/s (overshoot 0.37 m/s) at 1.6 s, within the band
    from 2.0 s on, 7.99 m/s at 15 s.  The graph run must also equal, float for float, the same loop
    run in-process (VehicleSimulator + PISpeedController): the ROS shell changes nothing.
    """
    profile = write_profile(tmp_path, "step8", [[0.0, 0.0, STEP_V], [15.0, 0.0, STEP_V]])
    rec = run_lockstep(tmp_path, profile, 15.0, ("odom",))
    odom = rec["odom"]
    outside = [r.t_ns for r in odom if abs(r.vx - STEP_V) > STEP_BAND]
    settle = (outside[-1] + DT_NS) * 1e-9 if outside else 0.0
    overshoot = max(r.vx for r in odom) - STEP_V
    print(f"PI step 0->{STEP_V} m/s: settling {settle:.1f} s (±{STEP_BAND}), overshoot {overshoot:.3f} m/s")
    assert settle <= STEP_SETTLE_MAX, f"settling time {settle:.1f} s"
    assert overshoot <= STEP_OVERSHOOT_MAX, f"overshoot {overshoot:.3f} m/s"
    assert [r.vx for r in odom] == in_process_step_response(STEP_V, len(odom))


def in_process_step_response(v_des: float, n: int) -> list[float]:
    """vx of the same closed loop without ROS (same dt rule as pi_controller: stamp differences)."""
    from dpm_ros.control.pi import PISpeedController, load_pi_gains
    from dpm_ros.track import load_track
    from dpm_ros.vehicle import VehicleSimulator

    sim = VehicleSimulator(None, load_track("flat_ground"), control_dt=0.1, substep=0.001)
    obs = sim.reset()
    pi = PISpeedController(load_pi_gains(config("pi_controller.yaml")))
    out = []
    for k in range(n):
        out.append(obs.vx)
        dt = 0.1 if k == 0 else DT_NS * 1e-9
        obs = sim.step(0.0, *pi.update(v_des, obs.vx, dt))
    return out


def test_lockstep_runs_are_bit_for_bit_repeatable(tmp_path):
    """The same profile twice in lockstep for 20 s sim time gives identical odometry floats."""
    profile = write_profile(tmp_path, "weave", [
        [0.0, 0.0, 0.0], [1.0, 0.0, 8.0], [6.0, 0.06, 8.0], [9.0, -0.06, 10.0], [13.0, 0.08, 10.0],
        [16.0, 0.0, 6.0], [20.0, -0.04, 6.0],
    ])
    # Everything recorded comes from the simulator: the monitor may discover the controllers' own
    # publishers only after a fast lockstep run has begun (the applied pedals are in actuators).
    topics = ("odom", "actuators", "slip_angles")
    first = run_lockstep(tmp_path, profile, 20.0, topics)
    second = run_lockstep(tmp_path, profile, 20.0, topics)
    for key in topics:
        a = [rec[:-1] for rec in first[key]]  # everything but the wall-clock reception time
        b = [rec[:-1] for rec in second[key]]
        assert a == b, f"{key} differs between two lockstep runs"
    assert max(abs(r.y) for r in first["odom"]) > 1.0  # the profile really steered


def test_killed_pi_makes_simulator_brake_after_command_timeout(tmp_path):
    """Realtime (4x): SIGKILL the PI; the sim holds its last pedals ≤ command_timeout, then brakes.

    t_last = stamp of the PI's last pedal command (the sim got it at most one step later).  Checks:
    from t_last + 0.1 s + command_timeout + 1 s (actuator lags) on, applied throttle ≤ 0.01 and the
    brake on while moving; the car decelerates at failsafe_decel (±30 %, measured on odometry) and
    comes to a stop; the sim warns once.
    """
    timeout, decel = 0.5, 3.0
    profile = write_profile(tmp_path, "cruise", [[0.0, 0.0, 10.0], [60.0, 0.0, 10.0]])
    topics = ("odom", "actuators", "pedal_cmd")
    with GraphMonitor(topics=topics) as mon, NodeGraph(log_dir=tmp_path / "logs") as graph:
        sim = graph.start("vehicle_simulator", params_files=[config("vehicle_simulator.yaml")],
                          params={"mode": "realtime", "speed_factor": 4.0, "track": "flat_ground",
                                  "command_timeout": timeout, "failsafe_decel": decel})
        pi = graph.start("pi_controller", params_files=[config("pi_controller.yaml")])
        graph.start("profile_driver", params_files=[config("profile_driver.yaml")],
                    params={"profile": str(profile)})
        assert mon.wait_for_publishers(topics, timeout=START_TIMEOUT), graph.logs()
        fast = mon.spin_until(lambda: bool(mon.pedal_cmd) and bool(mon.odom) and mon.odom[-1].vx > 6.0,
                              timeout=RUN_TIMEOUT)
        assert fast, graph.logs()
        pi.kill()  # SIGKILL: no goodbye, the pedal commands just stop
        v_kill = mon.odom[-1].vx
        stopped = mon.spin_until(lambda: mon.odom[-1].vx < 0.3, timeout=RUN_TIMEOUT)
        assert stopped, f"car did not stop: vx={mon.odom[-1].vx:.2f} m/s\n{sim.log()}"
        t_last = max(r.t_ns for r in mon.pedal_cmd)
        after = t_last + DT_NS + round((timeout + 1.0) * 1e9)
        end = max(after, mon.odom[-1].t_ns) + 5 * DT_NS
        assert mon.spin_until(lambda: mon.actuators[-1].t_ns >= end, timeout=RUN_TIMEOUT), sim.log()
        rcs = graph.stop_all()
        assert rcs["vehicle_simulator"] == 0 and rcs["profile_driver"] == 0, (rcs, graph.logs())
        assert sim.log().count("stale pedal commands") == 1, sim.log()
        late = [a for a in mon.actuators if a.t_ns >= after]
        assert len(late) >= 5 and all(a.throttle <= 0.01 for a in late), late[:5]
        braking = [o for o in mon.odom if o.t_ns >= after and o.vx > 1.0]
        assert len(braking) >= 5, braking
        measured = (braking[0].vx - braking[-1].vx) / ((braking[-1].t_ns - braking[0].t_ns) * 1e-9)
        assert 0.7 * decel <= measured <= 1.3 * decel, measured
        assert min(r.vx for r in mon.odom if r.t_ns > t_last) < min(0.3, v_kill - 5.0)
        assert_clean_logs(graph)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_nodes_exit_0_on_signal(tmp_path, sig):
    """All three nodes, running and exchanging messages, exit 0 without a traceback on SIGINT/SIGTERM."""
    with GraphMonitor(topics=("odom", "pedal_cmd", "steering_cmd", "v_des")) as mon, \
            NodeGraph(log_dir=tmp_path / "logs") as graph:
        graph.start("vehicle_simulator", params_files=[config("vehicle_simulator.yaml")],
                    params={"speed_factor": 2.0})
        graph.start("pi_controller", params_files=[config("pi_controller.yaml")])
        graph.start("profile_driver", params_files=[config("profile_driver.yaml")])
        assert mon.wait_for_publishers(timeout=START_TIMEOUT), graph.logs()
        assert mon.spin_until(lambda: len(mon.pedal_cmd) >= 3 and len(mon.steering_cmd) >= 3,
                              timeout=START_TIMEOUT), graph.logs()
        if sig == signal.SIGINT:
            check_reset_service(mon)
        rcs = graph.stop_all(sig=sig)
        assert rcs == {"vehicle_simulator": 0, "pi_controller": 0, "profile_driver": 0}, (rcs, graph.logs())
        assert_clean_logs(graph)


def check_reset_service(mon: GraphMonitor) -> None:
    """~/reset puts the car back at the track start and the episode's time back at 0 (a new timeline
    for every node, msg_docs/reset_service.md)."""
    from std_srvs.srv import Trigger

    client = mon.create_client(Trigger, "/vehicle_simulator/reset")
    assert mon.spin_until(client.service_is_ready, timeout=START_TIMEOUT)
    # longer than the nodes' stamp_window (1 s): a sooner reset is refused (it would look like a late message)
    assert mon.spin_until(lambda: bool(mon.odom) and mon.odom[-1].x > 0.5 and mon.odom[-1].t_ns > 1.5e9,
                          timeout=RUN_TIMEOUT)
    before = mon.odom[-1].t_ns
    n_before = len(mon.odom)
    # re-sent like collect_external's reset: Fast DDS may match the request channel before the
    # reply channel, and then the first answer is lost ("failed to send response"); reset is idempotent
    for _ in range(3):
        future = client.call_async(Trigger.Request())
        if mon.spin_until(future.done, timeout=5.0):
            break
        client.remove_pending_request(future)
    assert future.done(), "reset service did not answer in 3 tries"
    assert future.result().success, future.result().message
    assert mon.spin_until(lambda: mon.odom[-1].t_ns < before and mon.odom[-1].x < 0.5, timeout=10.0)
    new = [r.t_ns for r in unique_by_stamp(mon.odom[n_before:]) if r.t_ns < before]
    assert new[0] < 10**9 and new == sorted(new), new[:10]      # the new episode from (about) t = 0, in order
    mon.destroy_client(client)
