"""SIGINT while the controller is still compiling its model step: exit 0, not a C++ abort.

Interpreter teardown under inductor's compile threads aborted ("terminate called without an
active exception", exit -6) when the signal landed a few seconds into the compile (CI).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from dpm_ros.graph.env import isolated_ros_env


def test_sigint_mid_compile_exits_0(tmp_path):
    err_path = tmp_path / "err.txt"
    with open(err_path, "w") as err:
        proc = subprocess.Popen([sys.executable, "-m", "dpm_ros.nodes.smppi_controller"], env=isolated_ros_env(),
                                stdout=subprocess.DEVNULL, stderr=err, stdin=subprocess.DEVNULL,
                                start_new_session=True)
    try:
        deadline = time.monotonic() + 120.0
        while "compiling the model step" not in err_path.read_text():
            assert proc.poll() is None and time.monotonic() < deadline, err_path.read_text()
            time.sleep(0.05)
        time.sleep(4.0)            # into inductor's code generation, where the abort was seen
        assert proc.poll() is None, err_path.read_text()
        os.killpg(proc.pid, signal.SIGINT)
        rc = proc.wait(timeout=60.0)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert rc == 0, err_path.read_text()[-3000:]
