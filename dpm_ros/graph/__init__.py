"""Run dpm_ros node graphs without ros2cli/launch: isolated environments, processes, a recorder.

* :func:`isolated_ros_env` – an environment whose DDS traffic stays on this machine, in its own domain.
* :class:`NodeGraph` – start nodes as separate processes (own process group, log file each) and stop
  them all (SIGINT, then SIGKILL) in a context manager.
* :class:`GraphMonitor` (``dpm_ros.graph.monitor``, imports rclpy) – records the topics for tests.
"""

from __future__ import annotations

from dpm_ros.graph.env import apply_isolated_env, isolated_ros_env, pick_domain_id, session_env
from dpm_ros.graph.processes import NodeGraph, NodeProcess, node_command

__all__ = [
    "NodeGraph",
    "NodeProcess",
    "apply_isolated_env",
    "isolated_ros_env",
    "node_command",
    "pick_domain_id",
    "session_env",
]
