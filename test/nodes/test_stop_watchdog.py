"""A node whose stop hangs after SIGINT still leaves (the run_node watchdog), with exit 0 and a line
on stderr; one whose stop is quick leaves at once, without that line."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from dpm_ros.graph.env import isolated_ros_env

NODE = """
import sys, time
from rclpy.node import Node
from dpm_ros.nodes.lifecycle import run_node

class Stubborn(Node):
    def __init__(self):
        super().__init__("stubborn_stop")
        self.get_logger().info("ready")

    def destroy_node(self):
        if {hang}:
            time.sleep(600)            # a teardown that never returns
        super().destroy_node()

sys.exit(run_node(Stubborn, [], hard_stop_s=1.0))
"""


@pytest.mark.parametrize("hang", [True, False], ids=["hangs", "quick"])
def test_stop_watchdog(tmp_path, node_process, hang):
    node = node_process(["-c", NODE.format(hang=hang)], tmp_path / "err.txt", "ready", timeout=60.0)
    t0 = time.monotonic()
    rc = node.interrupt(timeout=30.0)
    took = time.monotonic() - t0
    text = node.text()
    assert rc == 0, text[-2000:]
    assert ("did not stop within 1 s" in text) == hang, text[-2000:]
    if hang:
        assert took >= 1.0                  # it waited for the stop before giving up on it


DONE_NODE = """
import os, signal, sys, time
import rclpy
from rclpy.node import Node
from dpm_ros.nodes.lifecycle import run_node

class Done(Node):
    def __init__(self):
        super().__init__("done_by_itself")
        self.finished = rclpy.task.Future()
        self.finished.set_result(True)

assert run_node(Done, [], hard_stop_s=1.0) == 0
signal.signal(signal.SIGINT, lambda *a: None)
os.kill(os.getpid(), signal.SIGINT)       # after run_node: the watchdog is disarmed, this must not exit
time.sleep(2.0)
print("alive")
sys.exit(3)
"""


def test_watchdog_is_disarmed_when_run_node_returns():
    res = subprocess.run([sys.executable, "-c", DONE_NODE], env=isolated_ros_env(), capture_output=True, text=True,
                         timeout=60.0)
    assert res.returncode == 3 and "alive" in res.stdout, res.stderr[-2000:]
