"""Every ROS process of this test session stays on this machine, in a domain of its own.

Applied at import, before any test initialises rclpy; child processes inherit the environment.
Also: helpers that make exact CDR payloads without rclpy (rclpy's ``serialize_message`` can append
stray bytes, which ``rosbags`` then rejects as a size mismatch).
"""

from __future__ import annotations

import numpy as np
import pytest

from dpm_ros.graph.env import apply_isolated_env

ROS_ENV = apply_isolated_env()


@pytest.fixture(scope="session")
def typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


class Cdr:
    """Builds CDR payloads of a few common_interfaces types with rosbags' typestore."""

    def __init__(self, ts) -> None:
        self.ts = ts
        self.T = ts.types

    def header(self, sec: int, frame: str = "map"):
        return self.T["std_msgs/msg/Header"](stamp=self.T["builtin_interfaces/msg/Time"](sec=sec, nanosec=7),
                                             frame_id=frame)

    def odom(self, i: int) -> bytes:
        T = self.T
        pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=float(i), y=-0.5 * i, z=0.0),
                                           orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
        twist = T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=1.0 + i, y=0.0, z=0.0),
                                             angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.1))
        msg = T["nav_msgs/msg/Odometry"](
            header=self.header(i), child_frame_id="base_link",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))
        return bytes(self.ts.serialize_cdr(msg, "nav_msgs/msg/Odometry"))

    def joints(self, i: int) -> bytes:
        msg = self.T["sensor_msgs/msg/JointState"](header=self.header(i, "base_link"), name=["steering", "gear"],
                                                   position=np.array([0.01 * i, 3.0]), velocity=np.zeros(0),
                                                   effort=np.zeros(0))
        return bytes(self.ts.serialize_cdr(msg, "sensor_msgs/msg/JointState"))

    def diag(self, i: int) -> bytes:
        T = self.T
        status = T["diagnostic_msgs/msg/DiagnosticStatus"](
            level=0, name="vehicle", message=f"step {i}", hardware_id="sim",
            values=[T["diagnostic_msgs/msg/KeyValue"](key="i", value=str(i))])
        msg = T["diagnostic_msgs/msg/DiagnosticArray"](header=self.header(i), status=[status])
        return bytes(self.ts.serialize_cdr(msg, "diagnostic_msgs/msg/DiagnosticArray"))


@pytest.fixture(scope="session")
def cdr(typestore) -> Cdr:
    return Cdr(typestore)
