"""``dpm-ros up --set / --params-file`` (per-node parameters, checked before any node starts) and the
``--report`` score (laps, tracking RMSE, mean speed, time out of lane, deadline misses) from odometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dpm_ros.graph.env import apply_isolated_env

ROS_ENV = apply_isolated_env()


def test_set_and_overlay_merge_and_are_checked(tmp_path):
    from dpm_ros.graph.overrides import check, load_overlay, merge, parse_set

    overlay = tmp_path / "my_car.yaml"
    overlay.write_text("dpm_estimator:\n  ros__parameters:\n    c_alpha_threshold: 70000\n"
                       "smppi_controller:\n  ros__parameters:\n    samples: 2048\n    compile: true\n")
    got = check(merge(load_overlay(overlay), parse_set(["smppi_controller.samples=512", "smppi_controller.v_ref=9"])))
    assert got == {"dpm_estimator": {"c_alpha_threshold": 70000.0},
                   "smppi_controller": {"samples": 512, "compile": True, "v_ref": 9.0}}
    assert math.isnan(check(parse_set(["dpm_estimator.c_alpha_threshold=nan"]))["dpm_estimator"]["c_alpha_threshold"])


@pytest.mark.parametrize("argv,match", [
    (["--set", "smppi_controller.sampels=512"], "has no parameter 'sampels'"),
    (["--set", "smppi_controller.samples=many"], "smppi_controller.samples"),
    (["--set", "dpm_estimator.c_alpha_threshold=-5"], "c_alpha_threshold"),
    (["--set", "planner.samples=5"], "unknown node 'planner'"),
    (["--set", "samples=5"], "node.param=value"),
    (["--params-file", "/nonexistent/overlay.yaml"], "does not exist"),
    (["--external", "--set", "vehicle_simulator.mu=0.3"], "do not apply with --external"),
])
def test_up_bad_overrides_are_one_line_errors_before_any_node(argv, match, dpm_ros, tmp_path):
    res = dpm_ros("up", "--log-dir", str(tmp_path / "logs"), *argv, timeout=60)
    err = res.stderr.strip()
    assert res.returncode == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert match in err, err
    assert not (tmp_path / "logs").exists() or not any((tmp_path / "logs").iterdir())


def _circle_drive(n: int, radius: float, speed: float = 5.0, dt: float = 0.1):
    from dpm_ros.track import load_track

    track = load_track("circle")
    r0 = float(np.hypot(*track.start_pose[:2]))
    ang = np.arctan2(track.start_pose[1], track.start_pose[0]) + speed * dt * np.arange(n) / r0
    return track, (np.arange(n) * int(dt * 1e9)), radius * np.cos(ang), radius * np.sin(ang), np.full(n, speed)


def test_score_counts_laps_error_speed_and_lane():
    from dpm_ros.evaluation.drive_score import score_drive

    track, t, x, y, vx = _circle_drive(400, 20.5)            # 200 m on a 20 m circle, 0.5 m off the centre line
    s = score_drive(track, t, x, y, vx)
    assert s["laps_completed"] == 1 and abs(s["laps"] - 200.0 / (2 * math.pi * 20.0)) < 0.02
    assert abs(s["tracking_rmse_m"] - 0.5) < 0.02 and abs(s["mean_speed_mps"] - 5.0) < 1e-9
    assert s["time_out_of_lane_s"] == 0.0 and not s["left_lane"] and s["deadline_misses"] is None
    track, t, x, y, vx = _circle_drive(100, 40.0)            # far outside the 16 m lane
    s = score_drive(track, t, x, y, vx)
    assert s["left_lane"] and abs(s["time_out_of_lane_s"] - 9.9) < 1e-6
    with pytest.raises(ValueError, match="no odometry"):
        score_drive(track, [], [], [], [])


def test_deadline_misses_are_unanswered_odometry_periods():
    from dpm_ros.evaluation.drive_score import deadline_misses

    odom = [(k, 0.1 * k) for k in range(10)]
    answered = [(k, 0.1 * k + 0.02) for k in range(10)]
    assert deadline_misses(odom, answered) == 0
    late = [c for c in answered if c[0] not in (4, 5)] + [(3, 0.45)]   # periods 4 and 5: only an old stamp
    assert deadline_misses(odom, late) == 2
    assert deadline_misses(odom, [(k, 0.1 * k + 0.02) for k in range(5, 10)]) == 0   # start-up is no miss
    # a lockstep resend of stamp 4 while the slow plan for 4 is computed is the same period: no miss
    lock = [(k, 0.1 * k) for k in range(5)] + [(4, 0.5), (4, 0.6)] + [(k, 0.1 * k + 0.3) for k in range(5, 10)]
    slow = [(k, w + 0.02) for k, w in lock if k != 4] + [(4, 0.65)]
    assert deadline_misses(lock, slow) == 0
    stepped = [(k, w) for k, w in lock if k != 4] + [(4, 0.4)]    # the sim stepped on without the answer to 4
    assert deadline_misses(stepped, [c for c in slow if c[0] != 4] + [(4, 0.85)]) == 1


def test_duration_on_the_simulators_clock_counts_odometry_stamps_not_wall_time():
    """up --external with use_sim_time: --duration ends after that many seconds of odometry stamps
    from the first one after 'controller ready', however slowly (lockstep) they come."""
    from types import SimpleNamespace

    from dpm_ros.cli.up import SimClockEnd

    probe = SimpleNamespace(records={"odom": [SimpleNamespace(t_ns=5 * 10**9)]})   # before ready
    end = SimClockEnd(probe, 2.0)
    end.restart()
    assert not end() and end.first is None
    for k in range(20):                                   # 1.9 s of stamps, first at 7.0 s
        probe.records["odom"].append(SimpleNamespace(t_ns=7 * 10**9 + k * 10**8))
        assert not end()
    probe.records["odom"] += [SimpleNamespace(t_ns=8_900_000_000), SimpleNamespace(t_ns=9 * 10**9)]  # resend, next
    assert end() and probe.records["odom"] == []
