"""The soak and recorder benchmark start ROS processes: each test session in a domain of its own."""

from dpm_ros.graph.env import apply_isolated_env

ROS_ENV = apply_isolated_env()
