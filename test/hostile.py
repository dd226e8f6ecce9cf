"""Hostile bags and model files for the reader tests (built by :mod:`dpm_ros.faults.hostile`, which
the fault report uses too), and a capped runner for the real CLI.

:func:`run_cli` runs the installed ``dpm-ros`` console script in a
subprocess under a wall-clock timeout and an address-space cap, the way a user meets the failure.
"""

from __future__ import annotations

import os
import resource
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from dpm_ros.faults.hostile import (  # noqa: F401 - the builders, for the tests
    CHUNK,
    GIB,
    chunk_bomb_bag,
    chunks,
    copy_bag,
    corrupt_chunk_bag,
    declared_size_bag,
    fifo_bag,
    long_record_bag,
    records,
    rewrite_config,
    sample_bag,
    shipped_model,
    truncated_model,
    urandom_link_bag,
    yaml_alias_bag,
    zstd_bag,
    zstd_zeros,
)

ROOT = Path(__file__).resolve().parents[1]
SAMPLE_BAG = sample_bag()
#: address-space cap of every hostile run: torch needs ~1 GB of it; the hostile files ask for 8+ GB
MEMORY_CAP = 3 * GIB
#: wall clock of every hostile run: the old code hung for minutes; a refusal is the start-up time
#: (about 10 s with torch imported on a loaded 2-core machine) plus milliseconds
TIMEOUT_S = 180


# ---- the CLI as a user runs it ----------------------------------------------------------------------
@dataclass
class Outcome:
    returncode: int
    stdout: str
    stderr: str
    seconds: float


def dpm_ros() -> str:
    exe = Path(sys.executable).parent / "dpm-ros"
    return str(exe) if exe.exists() else shutil.which("dpm-ros") or "dpm-ros"


def _cap() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))


def run_cli(*args: str, timeout_s: float = TIMEOUT_S, cwd: Path | None = None) -> Outcome:
    """``dpm-ros ARGS`` in a subprocess with the memory cap; a timeout is an assertion failure."""
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}   # the session's own isolated domain
    env.pop("DPM_ROS_TRACEBACK", None)
    t0 = time.monotonic()
    try:
        p = subprocess.run([dpm_ros(), *args], capture_output=True, text=True, timeout=timeout_s, env=env,
                           preexec_fn=_cap, cwd=cwd, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"dpm-ros {' '.join(args)} still ran after {timeout_s} s (a hang)") from None
    return Outcome(p.returncode, p.stdout, p.stderr, time.monotonic() - t0)


def assert_one_line_error(out: Outcome, command: str, *parts: str) -> str:
    """Exit status 2 and stderr exactly ``dpm-ros <command>: error: ...`` naming ``parts``, no traceback."""
    err = out.stderr.strip()
    assert out.returncode == 2, (out.returncode, err[-2000:])
    assert "Traceback" not in err, err[-2000:]
    assert len(err.splitlines()) == 1, err[-2000:]
    assert err.startswith(f"dpm-ros {command}: error: "), err
    for p in parts:
        assert p in err, (p, err)
    return err
