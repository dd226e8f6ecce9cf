"""Every ROS process of this test session stays on this machine, in a domain of its own.

Applied at import, before any test initialises rclpy; child processes inherit the environment.
"""

from dpm_ros.graph.env import apply_isolated_env

ROS_ENV = apply_isolated_env()


import pytest  # noqa: E402


@pytest.fixture()
def make(context):
    """Build nodes in the private context with parameter overrides; destroyed after the test."""
    from rclpy.parameter import Parameter

    nodes = []

    def build(cls, **overrides):
        node = cls(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
        nodes.append(node)
        return node

    yield build
    for n in nodes:
        n.destroy_node()
