"""The realtime-load benchmark (issue [J] item 2): its window figures from synthetic statuses
(counter differences, samples distribution with late plans, latency, PI stale episodes), the
hog's bounds, and (long) the whole command with tiny settings."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest

from dpm_ros.experiments.realtime_load import Hog, Samples, counter_delta, latencies, window_figures


def ctl_status(wall, ticks, misses, overruns, at_64, at_32, plan=True):
    v = {"ticks": str(ticks), "deadline_misses": str(misses), "overruns": str(overruns),
         "plans_at_64": str(at_64), "plans_at_32": str(at_32), "last_cycle_ms": "50", "samples_steps_down": "0"}
    if plan:
        v.update(plan_ms="40", cycle_ms="45", samples="64")
    return (wall, v, 0, "ok")


def test_window_figures_are_differences_over_the_window():
    s = Samples()
    s.controller = [ctl_status(0.5, 5, 1, 0, 5, 0), ctl_status(1.5, 15, 1, 0, 15, 0),
                    ctl_status(2.5, 25, 3, 2, 15, 8, plan=False), ctl_status(3.5, 35, 3, 2, 15, 18)]
    s.pi = [(0.4, {"stale_episodes": "0"}, 0, "ok"), (2.6, {"stale_episodes": "2"}, 1, "v_des stale"),
            (3.4, {"stale_episodes": "2"}, 0, "ok")]
    s.odom = [(100, 1.10, 0.0, 0.0, 5.0), (200, 2.10, 0.0, 0.0, 5.0), (300, 3.10, 0.0, 0.0, 5.0)]
    s.commands = [(100, 1.13), (100, 1.20), (200, 2.30), (300, 3.11)]
    w = window_figures(s, 1.0, 4.0)
    assert (w["ticks"], w["deadline_misses"], w["overruns"], w["missed"]) == (30, 2, 2, 4)
    assert w["missed_pct"] == pytest.approx(100 * 4 / 30, abs=0.01)
    assert w["samples_used"] == {"64": 10, "32": 18}           # the late plans (no plan_ms) counted too
    assert w["plans_on_time"] == 2 and w["pi_stale_v_des_episodes"] == 2 and w["pi_stale_warn_statuses"] == 1
    assert w["state_to_command_n"] == 3
    assert w["state_to_command_ms_p50"] == pytest.approx(30.0)  # first command per stamp: 30, 200, 10 ms
    before = window_figures(s, 0.0, 1.0)
    assert before["ticks"] == 5 and before["samples_used"] == {"64": 5, "32": 0}


def test_counter_delta_without_statuses_is_none_and_latency_skips_commands_before_odometry():
    assert counter_delta([], "ticks", 0.0, 1.0) is None
    assert latencies([(1, 2.0, 0, 0, 0)], [(1, 1.5)], 0.0, 3.0) == []


def test_hog_busy_processes_end_by_their_hard_limit_and_stop_kills_them():
    with Hog(1, 0.5) as hog:
        hog.start()
        p = hog.procs[0]
        assert p.wait(timeout=20) == 0                         # ended by itself after its limit
    with Hog(1, 60.0) as hog:
        hog.start()
        pid = hog.procs[0].pid
    with pytest.raises(ProcessLookupError):                   # killed on leaving the block
        os.kill(pid, 0)


@pytest.mark.long
def test_bench_realtime_load_command_with_tiny_settings(tmp_path):
    """The whole command: a tiny eager controller, a few seconds per window, no laps; the JSON has
    every figure for both windows and the checks."""
    out = tmp_path / "rt.json"
    cmd = [sys.executable, "-m", "dpm_ros.cli.main", "bench", "realtime-load", "--seconds", "4", "--settle", "2",
           "--laps", "0", "--hog-max-seconds", "6", "--hog-procs", "1", "--log-dir", str(tmp_path / "logs"),
           "--set", "smppi_controller.compile=false", "--set", "smppi_controller.samples=32",
           "--set", "smppi_controller.samples_min=8", "--set", "smppi_controller.horizon=10", "--json", str(out)]
    t0 = time.monotonic()
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    res = json.loads(out.read_text())
    for name in ("quiet", "hog"):
        w = res[name]
        assert w["ticks"] and w["ticks"] > 10 and w["missed"] is not None
        assert set(w["samples_used"]) == {"32", "16", "8"} and w["state_to_command_n"] > 0
        assert w["pi_stale_v_des_episodes"] is not None and "drive" in w
    assert res["hog_procs"] == 1 and res["controller_ready"]["k_ladder"] == "32,16,8"
    assert set(res["checks"]) >= {"hog_missed_le_1pct", "hog_no_stale_v_des", "quiet_k_stays_at_samples"}
    assert time.monotonic() - t0 < 600


def test_precompile_compiles_the_timer_mode_ladder_with_the_runs_settings(monkeypatch):
    from dpm_ros.experiments.realtime_load import controller_overrides, precompile_ladder
    from dpm_ros.mppi.controller import DrivingController

    over = controller_overrides(["smppi_controller.samples=64", "smppi_controller.samples_min=16",
                                 "smppi_controller.horizon=5", "pi_controller.kp=1.0"])
    assert over == {"samples": 64, "samples_min": 16, "horizon": 5}
    seen = []
    monkeypatch.setattr(DrivingController, "enable_compile", lambda self: seen.append(self.k_ladder()) or True)
    precompile_ladder(over)
    assert seen == [(64, 32, 16)]
    assert precompile_ladder({**over, "compile": False}) == 0.0 and len(seen) == 1
