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
        samples.append(s)
    return {"config": {"mode": mode, "minutes": 6}, "duration_s": 360.0, "samples": samples,
            "windows": {"warmup_s": 30.0, "drift_window_s": 60.0}, "machine_start": {"cpus": 2},
            "rss": {"up": {"growth_pct": 10.0}}, "cycle_drift": {"first_p99_ms": 60.0, "last_p99_ms": 66.0,
                                                             "drift_pct": 10.0},
            "pass": {"rss": False, "cycle_p99": True, "messages": True, "ran": True, "all": False}}


def _soak_plot(*args: str) -> subprocess.CompletedProcess:
    exe = Path(sys.prefix) / "bin" / "dpm-ros"
    return subprocess.run([str(exe), "bench", "soak-plot", *args], check=False, capture_output=True, text=True, timeout=120)


def test_soak_plot_of_two_results(tmp_path) -> None:
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps(_result("lockstep", True)))
    b.write_text(json.dumps(_result("realtime", False)))          # an older result without the load
    out = tmp_path / "soaks.png"
    r = _soak_plot(str(a), str(b), "--out", str(out))
    assert r.returncode == 0, r.stdout + r.stderr
    assert out.stat().st_size > 20_000


def test_soak_plot_refuses_other_json(tmp_path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"runs": []}))
    r = _soak_plot(str(bad), "--out", str(tmp_path / "x.png"))
    assert r.returncode == 2 and "not a soak result" in r.stdout
    assert not (tmp_path / "x.png").exists()
    r = _soak_plot(str(tmp_path / "missing.json"), "--out", str(tmp_path / "x.png"))
    assert r.returncode == 2 and "cannot read" in r.stdout
