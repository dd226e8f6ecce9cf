"""``dpm-ros up`` as a user runs it, for the fault cases and the tests: a subprocess in its own
session whose output goes to a file, the pids of its nodes read from its 'started' lines."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import yaml

START_TIMEOUT = 240.0     # [s wall] four nodes import torch/rclpy at once on a loaded 2-core machine
STOP_TIMEOUT = 60.0       # [s wall] up's own grace is 30 s per node group, all at once


def write_up_config(folder: Path, **extra) -> Path:
    """A quick lockstep DPM-R run on the circle: the controller eager with a small K."""
    cfg = folder / "up.yaml"
    doc = {"track": "circle", "mu": 0.6, "controller": "dpmr", "mode": "lockstep", "duration": 0.0,
           "controller_params": {"samples": 16, "horizon": 5, "compile": False}, **extra}
    cfg.write_text(yaml.safe_dump(doc))
    return cfg


def dpm_ros_argv() -> list[str]:
    exe = Path(sys.prefix) / "bin" / "dpm-ros"
    return [str(exe)] if exe.is_file() else [sys.executable, "-m", "dpm_ros.cli.main"]


class UpProcess:
    """``dpm-ros up --config CFG`` in its own session (SIGINT optionally ignored, as ``cmd &`` does)."""

    def __init__(self, folder: Path, cfg: Path, env: Mapping[str, str] | None = None, ignore_sigint: bool = False,
                 args: Sequence[str] = ()) -> None:
        self.out = folder / "up.out"
        self.logs = folder / "logs"

        def pre() -> None:
            if ignore_sigint:
                signal.signal(signal.SIGINT, signal.SIG_IGN)

        with open(self.out, "w") as out:
            self.proc = subprocess.Popen([*dpm_ros_argv(), "up", "--config", str(cfg), "--log-dir", str(self.logs),
                                          *args], env=dict(os.environ if env is None else env), stdout=out,
                                         stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                         start_new_session=True, preexec_fn=pre)

    def text(self) -> str:
        return self.out.read_text(errors="replace")

    def wait_for(self, pattern: str, timeout: float = START_TIMEOUT, after: int = 0) -> re.Match | None:
        """The first match of ``pattern`` in up's output after ``after``; None when up exited or time ran out."""
        deadline = time.monotonic() + timeout
        rx = re.compile(pattern)
        while True:
            m = rx.search(self.text(), after)
            if m:
                return m
            if self.proc.poll() is not None or time.monotonic() > deadline:
                return rx.search(self.text(), after)
            time.sleep(0.1)

    def pids(self) -> dict[str, int]:
        """label -> pid of every node up started (respawns included, latest last)."""
        out: dict[str, list[int]] = {}
        for label, pid in re.findall(r"(\w+) (?:\(pid |respawned \(pid )(\d+)\)", self.text()):
            out.setdefault(label, []).append(int(pid))
        return {k: v[-1] for k, v in out.items()}

    def all_pids(self) -> set[int]:
        return {int(p) for p in re.findall(r"\(pid (\d+)\)", self.text())}

    def cleanup(self) -> None:
        for pid in {self.proc.pid, *self.all_pids()}:     # process groups: each node leads its own
            try:
                os.killpg(pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        if self.proc.poll() is None:
            self.proc.wait(10)


def alive(pid: int) -> bool:
    """A process or process group ``pid`` still exists (a zombie counts as gone)."""
    try:
        os.killpg(pid, 0)
        return True
    except ProcessLookupError:
        pass
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def left_running(pids: set[int], grace_s: float = 0.0) -> set[int]:
    """Those of ``pids`` still alive after up to ``grace_s`` seconds."""
    deadline = time.monotonic() + grace_s
    while True:
        left = {p for p in pids if alive(p)}
        if not left or time.monotonic() >= deadline:
            return left
        time.sleep(0.2)
