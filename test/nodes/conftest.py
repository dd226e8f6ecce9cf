"""Every ROS process of this test session stays on this machine, in a domain of its own.

Applied at import, before any test initialises rclpy; child processes inherit the environment.
"""

from dpm_ros.graph.env import apply_isolated_env

ROS_ENV = apply_isolated_env()
