"""A node's ``interface`` parameter and what it gives the node: its topics, QoS and frames by role.

The node code names topics by key ("odom"); the user's interface YAML (``config/interface.yaml``,
``dpm_ros.interface``) renames them all at once.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.qos import QoSProfile

from dpm_ros.nodes.errors import NodeConfigError
from dpm_ros.nodes.messages import OdomState, state_from_odometry
from dpm_ros.nodes.params import ParamSpec
from dpm_ros.nodes.topics import qos_profile


class NodeInterface:
    """A node's view of the topic contract (``interface`` parameter): names, QoS and frames by key.

    ``pub``/``sub`` create endpoints on the configured name with the configured QoS, so the node
    code names topics by role ("odom") and a user's interface YAML renames them all at once.
    """

    def __init__(self, node: Any, path: str) -> None:
        from dpm_ros.interface import load_interface

        try:
            self.config = load_interface(path or None)
        except ValueError as err:
            raise NodeConfigError(str(err)) from None
        self.node = node

    def name(self, key: str) -> str:
        return self.config.name(key)

    def qos(self, key: str) -> QoSProfile:
        return qos_profile(self.config.topics[key])

    def frame(self, key: str) -> str:
        return self.config.frame(key)

    def pub(self, msg_type: type, key: str) -> Any:
        return self.node.create_publisher(msg_type, self.name(key), self.qos(key))

    def sub(self, msg_type: type, key: str, callback: Callable[[Any], None]) -> Any:
        return self.node.create_subscription(msg_type, self.name(key), callback, self.qos(key))

    def odom_state(self, msg: Any) -> OdomState | None:
        """The state of an odometry message, or None (throttled warning) when its frames are not the contract's."""
        reason = self.odom_frames_error(msg)
        if reason:
            self.node.get_logger().warning(f"rejected odometry: {reason}", throttle_duration_sec=5.0)
            return None
        return state_from_odometry(msg)

    def odom_frames_error(self, msg: Any) -> str | None:
        """Why an odometry message's frames contradict the contract (None: they match or are left empty)."""
        want = (self.frame("map"), self.frame("base_link"))
        got = (msg.header.frame_id, msg.child_frame_id)
        if any(g and g != w for g, w in zip(got, want)):   # an empty frame id says nothing: accepted
            return (f"odometry in frames {got[0]!r} -> {got[1]!r}, expected {want[0]!r} -> {want[1]!r} "
                    "(set frames in the interface file)")
        return None


def interface_spec() -> Any:
    """The ``interface`` parameter every node declares (read-only)."""
    return ParamSpec("interface", "", "topic contract YAML: topic names, QoS, frames ('' = the built-in defaults, "
                     "as in config/interface.yaml)", dynamic=False)
