"""Resident memory, CPU time, open file descriptors and threads of a process: psutil when it is
installed, else Linux ``/proc`` (no ROS)."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

try:  # optional
    import psutil  # type: ignore[import-not-found]
except ImportError:  # pragma: no cover - depends on the environment
    psutil = None

_TICKS = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096


@dataclass(frozen=True)
class ProcSample:
    """One look at a process: ``wall`` [s, monotonic], ``rss_mb``, ``cpu_s`` (user + system), fds, threads."""

    wall: float
    rss_mb: float
    cpu_s: float
    fds: int
    threads: int


def sample(pid: int) -> ProcSample | None:
    """The process ``pid`` now; None when it is gone (or a zombie)."""
    wall = time.monotonic()
    if psutil is not None:
        try:
            p = psutil.Process(pid)
            with p.oneshot():
                if p.status() == psutil.STATUS_ZOMBIE:
                    return None
                cpu = p.cpu_times()
                return ProcSample(wall, p.memory_info().rss / 2**20, cpu.user + cpu.system, p.num_fds(),
                                  p.num_threads())
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            return None
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        if fields[0] == "Z":
            return None
        cpu_s = (int(fields[11]) + int(fields[12])) / _TICKS       # utime, stime (fields 14, 15)
        threads = int(fields[17])                                   # num_threads (field 20)
        with open(f"/proc/{pid}/statm") as f:
            rss_mb = int(f.read().split()[1]) * _PAGE / 2**20
        fds = len(os.listdir(f"/proc/{pid}/fd"))
    except (OSError, IndexError, ValueError):
        return None
    return ProcSample(wall, rss_mb, cpu_s, fds, threads)


def cpu_share(a: ProcSample, b: ProcSample) -> float:
    """CPU used between two samples of one process, in % of one core."""
    dt = b.wall - a.wall
    return 100.0 * (b.cpu_s - a.cpu_s) / dt if dt > 0 else 0.0


def source() -> str:
    return "psutil" if psutil is not None else "/proc"


def machine() -> dict[str, object]:
    """CPUs and the 1/5/15-minute load averages now: a benchmark's numbers mean little without them."""
    try:
        load = [round(v, 2) for v in os.getloadavg()]
    except OSError:
        load = []
    return {"cpus": os.cpu_count(), "load_avg_1_5_15": load}


def cpu_times() -> tuple[float, float] | None:
    """(busy, total) jiffies of all CPUs since boot, from ``/proc/stat``; None where unreadable."""
    try:
        with open("/proc/stat") as f:
            vals = [float(v) for v in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    if len(vals) < 4:
        return None
    idle = vals[3] + (vals[4] if len(vals) > 4 else 0.0)          # idle + iowait
    total = sum(vals[:8])                                          # guest time is already in user
    return total - idle, total


def busy_pct(a: tuple[float, float] | None, b: tuple[float, float] | None) -> float | None:
    """The machine's CPU busy share between two :func:`cpu_times` readings, in % of all CPUs."""
    if a is None or b is None or b[1] <= a[1]:
        return None
    return round(100.0 * (b[0] - a[0]) / (b[1] - a[1]), 1)
