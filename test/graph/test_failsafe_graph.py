"""The safe stop over the real graph: the commander dies mid-corner (issue [F] part 3).

Realtime (4x) simulator, PI and a profile driver holding a corner at 10 m/s as processes; the
driver is SIGKILLed.  The PI's v_des goes stale (it then tracks the stop's falling speed, throttle
closed) and the simulator's steering goes stale (its failsafe steering law): the car decelerates
at stale_decel (±30 %, from odometry), keeps |β| < 10° and stops; both nodes warn once.
"""

from __future__ import annotations

import math
from pathlib import Path

from dpm_ros.graph.monitor import GraphMonitor
from dpm_ros.graph.processes import NodeGraph
from dpm_ros.paths import config_dir

START_TIMEOUT, RUN_TIMEOUT = 30.0, 60.0     # [s wall], as test_graph.py
DT_NS = 100_000_000


def config(name: str) -> Path:
    return config_dir() / name


def write_profile(folder: Path, name: str, points: list[list[float]]) -> Path:
    path = folder / f"{name}.yaml"
    path.write_text(f"name: {name}\npoints:\n" + "\n".join(f"  - [{t}, {s}, {v}]" for t, s, v in points) + "\n",
                    encoding="utf-8")
    return path


def test_killed_commander_mid_corner_stops_through_the_pi(tmp_path):
    decel = 3.0
    profile = write_profile(tmp_path, "corner", [[0.0, 0.08, 10.0], [60.0, 0.08, 10.0]])
    topics = ("odom", "pedal_cmd")
    with GraphMonitor(topics=topics) as mon, NodeGraph(log_dir=tmp_path / "logs") as graph:
        sim = graph.start("vehicle_simulator", params_files=[config("vehicle_simulator.yaml")],
                          params={"mode": "realtime", "speed_factor": 4.0, "track": "flat_ground"})
        pi = graph.start("pi_controller", params_files=[config("pi_controller.yaml")],
                         params={"stale_decel": decel})
        driver = graph.start("profile_driver", params_files=[config("profile_driver.yaml")],
                             params={"profile": str(profile)})
        assert mon.wait_for_publishers(topics, timeout=START_TIMEOUT), graph.logs()
        assert mon.spin_until(lambda: bool(mon.odom) and mon.odom[-1].vx > 9.0, timeout=RUN_TIMEOUT), graph.logs()
        assert mon.spin_until(lambda: mon.odom[-1].t_ns > mon.odom[0].t_ns + 6 * 10 * DT_NS, timeout=RUN_TIMEOUT)
        driver.kill()                                   # SIGKILL: steering and v_des just stop
        t_kill = mon.odom[-1].t_ns
        assert mon.spin_until(lambda: mon.odom[-1].vx < 0.1, timeout=RUN_TIMEOUT), sim.log()
        rcs = graph.stop_all()
        assert rcs["vehicle_simulator"] == 0 and rcs["pi_controller"] == 0, (rcs, graph.logs())
        after = t_kill + round(2.0 * 1e9)               # timeouts (0.5 s) + the jerk ramp (0.5 s) + lags
        late = [p for p in mon.pedal_cmd if p.t_ns >= after]
        assert late and all(p.throttle == 0.0 for p in late), late[:5]
        braking = [o for o in mon.odom if o.t_ns >= after and o.vx > 1.0]
        assert len(braking) >= 5, braking
        measured = (braking[0].vx - braking[-1].vx) / ((braking[-1].t_ns - braking[0].t_ns) * 1e-9)
        assert 0.7 * decel <= measured <= 1.3 * decel, measured
        moving = [o for o in mon.odom if o.t_ns >= t_kill and math.hypot(o.vx, o.vy) > 0.1]
        assert max(abs(math.atan2(o.vy, o.vx)) for o in moving) < math.radians(10.0)
        # both said so (the braking itself is checked above from odometry and pedals; how many episodes
        # they log is not: realtime at 4x on a loaded machine may add a short one before the kill, and the
        # staleness reports are rate-limited, control/staleness.py)
        assert "stale steering commands" in sim.log(), sim.log()
        assert "v_des stale" in pi.log(), pi.log()
        for label, text in graph.logs().items():
            assert "Traceback" not in text, f"{label} log:\n{text}"
