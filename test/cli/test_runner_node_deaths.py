"""The graph runners notice a node that dies, as a user runs them (issue [F]): ``dpm-ros demo`` with a
bad controller parameter, ``dpm-ros profile-drive`` with a node SIGKILLed mid-run.

Before, both waited out their timeouts (the demo 180 s for "the controller graph did not come up";
profile-drive stepped with the held command every ``lockstep_timeout`` for up to 20 min) and then
named the wrong cause.  Now: one error line naming the node and how it ended, every other node
stopped, a non-zero exit — within seconds.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

pytestmark = pytest.mark.long          # each starts a whole graph as a user would (tens of seconds here)

DPM_ROS = str(Path(sys.prefix) / "bin" / "dpm-ros")


def marked_processes(mark: str) -> dict[int, str]:
    """pid -> argv of this user's processes whose environment holds ``DPM_F_RUN=<mark>`` (the nodes)."""
    out = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            if f"DPM_F_RUN={mark}".encode() not in (entry / "environ").read_bytes().split(b"\0"):
                continue
            out[int(entry.name)] = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
    return out


def start(args: list[str], cwd: Path) -> tuple[subprocess.Popen, str]:
    mark = uuid.uuid4().hex
    proc = subprocess.Popen([DPM_ROS, *args], cwd=cwd, env={**os.environ, "DPM_F_RUN": mark},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    return proc, mark


def finish(proc: subprocess.Popen, timeout: float) -> tuple[int, str, str]:
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=60)
        pytest.fail(f"still running after {timeout:.0f} s (the old behaviour: waiting out its timeout)\n{out}\n{err}")
    return proc.returncode, out, err


def assert_nothing_left(mark: str) -> None:
    end = time.monotonic() + 10.0
    while (left := marked_processes(mark)) and time.monotonic() < end:
        time.sleep(0.2)
    assert not left, f"left running: {left}"


def test_demo_names_the_node_that_refuses_its_parameter(tmp_path):
    """``--samples 70000`` is above smppi_controller's bound (65536): the node exits 2 at start."""
    t0 = time.monotonic()
    proc, mark = start(["demo", "--laps", "1", "--samples", "70000", "--out", str(tmp_path / "demo")], tmp_path)
    rc, out, err = finish(proc, timeout=150.0)       # the old wait alone was 180 s
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2, (rc, out, err)
    assert len(lines) == 1 and "Traceback" not in err, err
    assert re.match(r"dpm-ros demo: error: node smppi_controller \(pid \d+\) died: exit code 2; the run stops; "
                    r"log \S+smppi_controller\.log; last log line: .*samples", lines[0]), lines[0]
    assert_nothing_left(mark)
    print(f"demo refused in {time.monotonic() - t0:.1f} s: {lines[0]}")


def test_profile_drive_names_the_node_killed_mid_run(tmp_path):
    """SIGKILL to pi_controller while the lockstep drive runs: the run ends at once, naming it."""
    proc, mark = start(["profile-drive", "--profile", "demo", "--duration", "120", "--no-compare",
                        "--out", str(tmp_path / "profile")], tmp_path)
    sim_log = tmp_path / "profile" / "logs" / "vehicle_simulator.log"
    end = time.monotonic() + 120.0
    pi = None
    while time.monotonic() < end and proc.poll() is None:   # mid-run: the simulator has stepped for a while
        nodes = marked_processes(mark)
        pi = next((pid for pid, argv in nodes.items() if "pi_controller" in argv.split(" --ros-args")[0]), None)
        if pi is not None and sim_log.is_file() and sim_log.stat().st_size > 0 and \
                any("vehicle_simulator" in a.split(" --ros-args")[0] for a in nodes.values()):
            time.sleep(3.0)
            break
        time.sleep(0.2)
    assert pi is not None and proc.poll() is None, finish(proc, 30.0)
    os.kill(pi, signal.SIGKILL)
    t_kill = time.monotonic()
    rc, out, err = finish(proc, timeout=60.0)
    took = time.monotonic() - t_kill
    lines = [ln for ln in err.splitlines() if ln.strip() and "error:" in ln]
    assert rc == 2, (rc, out, err)
    assert len(lines) == 1 and "Traceback" not in err, err
    assert re.match(rf"dpm-ros profile-drive: error: node pi_controller \(pid {pi}\) died: killed by SIGKILL; "
                    r"the run stops; log \S+pi_controller\.log", lines[0]), lines[0]
    assert took < 30.0, f"noticed after {took:.1f} s"
    assert_nothing_left(mark)
