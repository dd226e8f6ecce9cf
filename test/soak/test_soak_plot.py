"""``dpm-ros bench soak-plot``: committed soak JSONs re-plotted side by side (no ROS, no run)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path


def _result(mode: str, with_load: bool) -> dict:
    samples = []
    for i in range(7):
        s = {"t_s": 60.0 * i, "nodes": {"up": {"rss_mb": 50.0 + i}, "smppi_controller": {"rss_mb": 400.0}},
             "cycle_p50_ms": 40.0, "cycle_p99_ms": 60.0 + i}
        if with_load:
            s["load_avg_1_5_15"] = [3.0 + i, 3.0, 3.0]
            s["machine_busy_pct"] = None if i < 2 else 50.0
        samples.append(s)
    return {"config": {"mode": mode, "minutes": 6}, "duration_s": 360.0, "samples": samples,
            "windows": {"warmup_s": 30.0, "drift_window_s": 60.0}, "machine_start": {"cpus": 2},
            "rss": {"up": {"from_mb": 50.0, "to_mb": 55.0, "growth_pct": 10.0},
                    "smppi_controller": {"from_mb": 400.0, "to_mb": 400.0, "growth_pct": 0.0}}, "cycle_drift": {"first_p99_ms": 60.0, "last_p99_ms": 66.0,
                                                             "drift_pct": 10.0},
            "pass": {"rss": False, "cycle_p99": True, "messages": True, "ran": True, "all": False},
            "cycle_all": {"p50_ms": 40.0, "p99_ms": 63.0}, "deadline_misses": 0, "overruns": 1, "up_exit": 0,
            "messages": {"total": {"published": 10, "in_bag": 9, "after_stop": 1, "lost": 0}}}


def _soak_plot(*args: str) -> subprocess.CompletedProcess:
    exe = Path(sys.prefix) / "bin" / "dpm-ros"
    return subprocess.run([str(exe), "bench", "soak-plot", *args], check=False, capture_output=True, text=True, timeout=120)


def test_soak_plot_of_two_results(tmp_path) -> None:
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps(_result("lockstep", True)))
    b.write_text(json.dumps(_result("realtime", False)))          # an older result without the load
    out = tmp_path / "soaks.png"
    table = tmp_path / "soaks.md"
    r = _soak_plot(str(a), str(b), "--out", str(out), "--table", str(table))
    assert r.returncode == 0, r.stdout + r.stderr
    assert out.stat().st_size > 20_000
    text = table.read_text()
    assert "| | lockstep | realtime |" in text and "| smppi_controller | 400.0 → 400.0 (0.0 %) |" in text
    assert "**FAIL**: 10.0 %" in text        # the worst node's growth, failing


def test_window_load_means_the_samples_inside_each_window() -> None:
    from dpm_ros.soak.report import controller_ms_per_cycle, window_load

    ld = window_load(_result("lockstep", True))      # window 60 s of 360 s: samples at t = 60 and t = 360
    assert ld["first"] == {"load_avg_1min": 4.0, "busy_pct": None, "controller_cpu_ms_per_cycle": None, "samples": 1}
    assert ld["last"]["load_avg_1min"] == 9.0 and ld["last"]["samples"] == 1
    assert window_load(_result("realtime", False))["first"]["load_avg_1min"] is None
    # 20 % of a core over 60 s and 120 cycles: 100 ms of CPU per cycle
    samples = [{"t_s": 0.0, "nodes": {}}, {"t_s": 60.0, "cycles": 120, "nodes": {"smppi_controller": {"cpu_pct": 20.0}}}]
    assert controller_ms_per_cycle(samples) == [(60.0, 100.0)]


def test_soak_plot_refuses_other_json(tmp_path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"runs": []}))
    r = _soak_plot(str(bad), "--out", str(tmp_path / "x.png"))
    assert r.returncode == 2 and "not a soak result" in r.stdout
    assert not (tmp_path / "x.png").exists()
    r = _soak_plot(str(tmp_path / "missing.json"), "--out", str(tmp_path / "x.png"))
    assert r.returncode == 2 and "cannot read" in r.stdout
