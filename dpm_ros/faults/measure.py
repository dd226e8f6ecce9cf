"""Run one command under a wall-time limit and an RSS watch; report exit, output, wall and peak RSS.

The watch samples the resident set of the child's whole process group every 50 ms and kills the
group when it passes ``rss_limit_mb`` — so an unbounded allocation is observed as such (and does
not take this machine down) instead of being hidden behind an address-space rlimit that would make
the allocation fail differently from how it fails for a user.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

PAGE_KB = os.sysconf("SC_PAGE_SIZE") // 1024
_PROGRESS = re.compile(r"\d+%\|.*\|")     # a tqdm bar frame, not a message


@dataclass(frozen=True)
class CommandOutcome:
    argv: tuple[str, ...]
    returncode: int | None          # None: killed by the watch (time or memory)
    stdout: str
    stderr: str
    wall_s: float
    peak_rss_mb: float              # the largest single process of the group
    timed_out: bool
    over_memory: bool

    @property
    def error_lines(self) -> list[str]:
        """Non-empty stderr lines other than progress-bar frames (a one-line error has exactly one)."""
        return [ln for ln in re.split(r"[\r\n]", self.stderr) if ln.strip() and not _PROGRESS.search(ln)]

    @property
    def traceback(self) -> bool:
        return "Traceback (most recent call last)" in self.stderr + self.stdout


def group_pids(pgid: int) -> list[int]:
    """Live processes of process group ``pgid`` (from /proc; empty when the group is gone)."""
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", "rb") as f:
                fields = f.read().rsplit(b")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid:      # fields after ')': state ppid pgrp ...
            out.append(int(entry))
    return out


def rss_mb(pid: int) -> float:
    """Current resident set of ``pid`` in MB (0 when it is gone)."""
    try:
        with open(f"/proc/{pid}/statm", "rb") as f:
            return int(f.read().split()[1]) * PAGE_KB / 1024.0
    except (OSError, IndexError, ValueError):
        return 0.0


class RssWatch:
    """Samples the RSS of the processes ``pids()`` returns; calls ``on_limit`` once past the limit."""

    def __init__(self, pids, limit_mb: float | None = None, on_limit=None, period_s: float = 0.05) -> None:
        self._pids, self.limit_mb, self._on_limit, self.period_s = pids, limit_mb, on_limit, period_s
        self.peak_mb = 0.0
        self.tripped = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            for pid in self._pids():
                mb = rss_mb(pid)
                self.peak_mb = max(self.peak_mb, mb)
                if self.limit_mb is not None and mb > self.limit_mb and not self.tripped:
                    self.tripped = True
                    if self._on_limit is not None:
                        self._on_limit()
            self._stop.wait(self.period_s)

    def __enter__(self) -> RssWatch:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)


def run_command(argv: Sequence[str], *, timeout_s: float, rss_limit_mb: float = 2000.0,
                env: Mapping[str, str] | None = None, cwd: str | os.PathLike[str] | None = None,
                stdin: str | None = None) -> CommandOutcome:
    """Run ``argv`` in its own process group; kill the group after ``timeout_s`` or past the RSS limit."""
    t0 = time.monotonic()
    proc = subprocess.Popen(list(argv), env=None if env is None else dict(env), cwd=cwd,
                            stdin=subprocess.PIPE if stdin is not None else subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)

    def kill() -> None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass

    with RssWatch(lambda: group_pids(proc.pid), rss_limit_mb, kill) as watch:
        try:
            out, err = proc.communicate(stdin, timeout=timeout_s)
            timed_out = False
        except subprocess.TimeoutExpired:
            kill()
            out, err = proc.communicate()
            timed_out = True
    kill()  # leftovers of the group
    rc = None if (timed_out or watch.tripped) else proc.returncode
    return CommandOutcome(tuple(str(a) for a in argv), rc, out.decode(errors="replace"),
                          err.decode(errors="replace"), time.monotonic() - t0, watch.peak_mb, timed_out,
                          watch.tripped)


def console_script(name: str) -> str:
    """The console script ``name`` next to this interpreter (the venv's bin)."""
    import sys

    path = Path(sys.executable).with_name(name)
    return str(path) if path.exists() else name
