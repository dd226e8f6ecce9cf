"""Every ROS process of this test session stays on this machine, in a domain of its own.

Applied at import, before any test initialises rclpy; child processes inherit the environment.
Also puts this folder on ``sys.path`` for ``doc_commands`` (pytest runs with --import-mode=importlib).
"""

import sys
from pathlib import Path

from dpm_ros.graph.env import apply_isolated_env

ROS_ENV = apply_isolated_env()

if str(Path(__file__).resolve().parent) not in sys.path:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
