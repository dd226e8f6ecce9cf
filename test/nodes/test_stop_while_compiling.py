"""SIGINT while the controller is still compiling its model step: exit 0, not a C++ abort.

Interpreter teardown under inductor's compile threads aborted ("terminate called without an
active exception", exit -6) when the signal landed a few seconds into the compile (CI).
"""

from __future__ import annotations

import time


def test_sigint_mid_compile_exits_0(tmp_path, node_process, monkeypatch):
    # an empty compile cache (dpm_ros.compile_cache): a real first-start compile, not a load
    monkeypatch.setenv("DPM_ROS_CACHE_DIR", str(tmp_path / "compile_cache"))
    node = node_process(["-m", "dpm_ros.nodes.smppi_controller"], tmp_path / "err.txt", "compiling the model step")
    time.sleep(4.0)            # into inductor's code generation, where the abort was seen
    assert node.proc.poll() is None, node.text()
    rc = node.interrupt(timeout=60.0)
    assert rc == 0, node.text()[-3000:]
