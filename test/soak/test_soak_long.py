"""The 2-minute soak (``dpm-ros bench soak --minutes 2``) and a short recorder benchmark, run as a user
runs them.  Long tests (minutes of processes): ``make test-long``.

What they check is what the tools report being right, not the machine's speed: the message
accounting is exact (nothing lost, every count adds up), every node was sampled, the figures and
the plot are there.  The pass lines on memory growth and cycle-time drift are the committed
benchmark's (a loaded test machine may miss them); the recorder's throughput figures too.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.long

QUICK = ["--set", "smppi_controller.samples=32", "--set", "smppi_controller.horizon=10",
         "--set", "smppi_controller.compile=false"]


def dpm_ros(*args: str, timeout: float) -> subprocess.CompletedProcess:
    exe = Path(sys.prefix) / "bin" / "dpm-ros"
    return subprocess.run([str(exe), *args], check=False, capture_output=True, text=True, timeout=timeout)


def test_two_minute_soak(tmp_path) -> None:
    out = tmp_path / "soak.json"
    r = dpm_ros("bench", "soak", "--minutes", "2", "--sample-s", "10", *QUICK, "--out", str(tmp_path / "run"),
                "--json", str(out), timeout=1500)
    assert out.is_file(), r.stdout + r.stderr
    res = json.loads(out.read_text())
    assert res["pass"]["ran"], (res["up_exit"], res["early_exit"], res["respawned"])
    assert r.returncode == (0 if res["pass"]["all"] else 1)
    nodes = {"bag_recorder", "pi_controller", "dpm_estimator", "smppi_controller", "vehicle_simulator", "up"}
    assert nodes <= set(res["rss"]), res["rss"]
    assert len(res["samples"]) >= 12
    last = res["samples"][-1]["nodes"]
    for label in nodes:
        assert last[label]["rss_mb"] > 10 and last[label]["threads"] >= 1 and last[label]["fds"] >= 3
        assert last[label]["cpu_pct"] is not None
    assert res["windows"]["warmup_s"] == 30.0 and res["windows"]["drift_window_s"] == pytest.approx(20.0, rel=0.01)
    assert res["cycle_all"]["p99_ms"] > 0 and res["cycle_drift"]["first_n"] > 0
    msgs = res["messages"]
    assert msgs["pass"], {t: v for t, v in msgs["topics"].items() if not v["pass"]}
    odom = msgs["topics"]["/vehicle/odom"]
    assert odom["in_bag"] > 50 and odom["lost"] == 0
    assert odom["in_bag"] + odom["after_stop"] == odom["published"]
    assert odom["recorder"]["received"] == odom["recorder"]["written"] == odom["in_bag"]
    assert res["samples"][-1]["laps"] > 0
    assert out.with_suffix(".png").stat().st_size > 10_000


def test_short_recorder_benchmark(tmp_path) -> None:
    out = tmp_path / "rec.json"
    r = dpm_ros("bench", "recorder", "--seconds", "3", "--steps", "2", "--step-seconds", "2", "--out",
                str(tmp_path / "run"), "--json", str(out), timeout=900)
    assert out.is_file(), r.stdout + r.stderr
    res = json.loads(out.read_text())
    assert len(res["runs"]) == 2
    stated = res["runs"][0]
    assert len(stated["topics"]) == 11
    for topic, row in stated["topics"].items():
        assert row["received"] == row["written"] == row["in_bag"], topic      # nothing dropped in the node
        assert row["published"] >= row["in_bag"] > 0
        assert row["max_write_ms"] is not None and row["bytes"] > (10_000 if row["kind"] == "markers" else 500)
    assert stated["published"] == stated["in_bag"] + stated["lost"]
    assert sum(stated["lost_where"].values()) == stated["lost"]
    assert stated["recorder_cpu_pct"] > 0
    assert stated["readers"]["rosbags"]["ok"] and stated["readers"]["mcap_ros2"]["ok"], stated["readers"]
    assert res["limit"]["why"]
    assert r.returncode == (0 if res["pass"] else 1)
