"""The soak's pass lines (dpm_ros.soak.verdict) and the process sampler (dpm_ros.soak.procstat)."""

from __future__ import annotations

import os
import subprocess
import sys
import time

from dpm_ros.soak import procstat
from dpm_ros.soak.verdict import p99_drift, rss_growth, scaled_windows


def test_windows_scale_below_an_hour() -> None:
    assert scaled_windows(3600.0) == (300.0, 600.0)
    assert scaled_windows(7200.0) == (300.0, 600.0)
    assert scaled_windows(120.0) == (30.0, 20.0)          # the warm-up is at least 30 s
    assert scaled_windows(40.0)[0] == 20.0                  # ... and at most half the run


def test_rss_growth_counts_from_the_warm_up() -> None:
    samples = [(0.0, 50.0), (300.0, 100.0), (1800.0, 102.0), (3600.0, 106.0)]
    g = rss_growth(samples, 300.0)
    assert g["from_mb"] == 100.0 and g["to_mb"] == 106.0 and g["growth_pct"] == 6.0
    assert rss_growth([(0.0, 1.0)], 300.0)["growth_pct"] is None


def test_p99_drift_compares_first_and_last_windows() -> None:
    flat = [(t * 0.1, 20.0 + (t % 10)) for t in range(36000)]
    assert abs(p99_drift(flat, 3600.0, 600.0)["drift_pct"]) < 1.0
    rising = [(t, 20.0 * (1 + t / 3600.0)) for t, _ in flat]
    assert p99_drift(rising, 3600.0, 600.0)["drift_pct"] > 50.0
    assert p99_drift(flat[:5], 3600.0, 600.0)["drift_pct"] is None


def test_sample_of_a_live_and_a_gone_process() -> None:
    s = procstat.sample(os.getpid())
    assert s is not None and s.rss_mb > 1.0 and s.threads >= 1 and s.fds >= 3
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    assert procstat.sample(p.pid) is None


def test_cpu_share_of_a_busy_child() -> None:
    p = subprocess.Popen([sys.executable, "-c", "import time\nt=time.time()\nwhile time.time()-t<3: pass"])
    try:
        time.sleep(0.3)
        a = procstat.sample(p.pid)
        time.sleep(1.0)
        b = procstat.sample(p.pid)
        assert a is not None and b is not None
        assert procstat.cpu_share(a, b) > 5.0          # a spinning loop, even on a loaded machine
    finally:
        p.kill()
        p.wait()


def test_machine_busy_share_between_two_readings() -> None:
    a, b = procstat.cpu_times(), None
    t = time.time()
    while time.time() - t < 0.3:        # keep one CPU busy between the readings
        pass
    b = procstat.cpu_times()
    assert a is not None and b is not None and b[1] > a[1]
    busy = procstat.busy_pct(a, b)
    assert busy is not None and 0.0 < busy <= 100.0
    assert procstat.busy_pct(b, a) is None and procstat.busy_pct(None, b) is None
    assert procstat.busy_pct((10.0, 100.0), (60.0, 200.0)) == 50.0


def test_an_open_mcap_files_index_grows_with_its_chunks() -> None:
    # why the recorder's RSS grows over a soak: one ChunkIndex per flushed chunk until the file closes
    from dpm_ros.soak.index_growth import index_bytes

    small, large = index_bytes(20, 100), index_bytes(20, 400)
    assert large > 3 * small > 0                       # linear in the chunks written
    assert 500 < large / 400 < 5000                    # ~1.5 kB per chunk of 20 channels
