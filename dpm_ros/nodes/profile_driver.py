"""profile_driver: answers each odometry message with a scripted steering angle and desired speed.

For odometry stamped t it publishes ``vehicle/steering_cmd`` and ``vehicle/v_des`` stamped t, with
the values of :func:`dpm_ros.control.profile.load_profile` at t − t_start (t_start = the first
odometry stamp).  After the profile ends the last values are held; with ``exit_when_done`` the node
exits 0 once it has answered an odometry at or past the end.  Stamps follow :mod:`dpm_ros.stamps`:
repeated stamps (the lockstep simulator's resends) are answered again with the same values, late
ones are ignored, one more than ``stamp_window`` ahead of the clock is refused, and time going back
(a restarted simulator, a bag loop) starts the profile again at that stamp.
"""

from __future__ import annotations

from typing import Any

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import JointState

from dpm_ros.control.profile import load_profile
from dpm_ros.nodes.errors import NodeConfigError
from dpm_ros.nodes.lifecycle import run_node
from dpm_ros.nodes.messages import stamp_to_ns, steering_cmd_msg, v_des_msg
from dpm_ros.nodes.node_interface import NodeInterface, interface_spec
from dpm_ros.nodes.params import BOOL, NodeParams, ParamSpec
from dpm_ros.nodes.stamp_shell import StampedInput, stamp_window_spec
from dpm_ros.stamps import Verdict

NODE_NAME = "profile_driver"

USAGE = """\
usage: profile_driver [--ros-args --params-file config/profile_driver.yaml -p name:=value ...]

Answers vehicle/odom with vehicle/steering_cmd and vehicle/v_des from a scripted profile.
Parameters: profile (name in config/profiles or YAML path), exit_when_done (bool).
"""

SPECS = (
    ParamSpec("profile", "demo", "profile name (config/profiles/<name>.yaml) or YAML path", dynamic=False),
    ParamSpec("exit_when_done", False, "exit 0 after answering the first odometry past the profile's end",
              kind=BOOL),
    stamp_window_spec(),
    interface_spec(),
)


class ProfileDriverNode(Node):
    """See the module docstring."""

    NODE_NAME = NODE_NAME

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = NodeParams(self, SPECS)
        try:
            self.profile = load_profile(self.params["profile"])
        except ValueError as err:
            raise NodeConfigError(str(err)) from None
        self.t_start_ns: int | None = None
        self.odom_in = StampedInput(self, "odometry", self.params["stamp_window"])
        self.finished = Future()
        self.exit_code = 0
        self.io = NodeInterface(self, self.params["interface"])
        self.pub_steer = self.io.pub(JointState, "steering_cmd")
        self.pub_vdes = self.io.pub(TwistStamped, "v_des")
        self.io.sub(Odometry, "odom", self._on_odom)
        self.get_logger().info(f"profile {self.profile.name!r}, {self.profile.duration:g} s")

    def _on_odom(self, msg: Odometry) -> None:
        if self.finished.done() or self.io.odom_state(msg) is None:
            return
        ns = stamp_to_ns(msg.header.stamp)
        verdict = self.odom_in.check(ns)
        if verdict not in (Verdict.NEW, Verdict.JUMP, Verdict.REPEAT):
            return
        if self.t_start_ns is None or verdict is Verdict.JUMP:
            self.t_start_ns = ns
        tau = (ns - self.t_start_ns) * 1e-9
        steer, v_des = self.profile(tau)
        base = self.io.frame("base_link")
        self.pub_steer.publish(steering_cmd_msg(ns, steer, base))
        self.pub_vdes.publish(v_des_msg(ns, v_des, base))
        if self.params["exit_when_done"] and tau >= self.profile.duration:
            self.get_logger().info(f"profile done at t={tau:.3f} s")
            self.finished.set_result(True)


def main(args: list[str] | None = None) -> int:
    return run_node(ProfileDriverNode, args, usage=USAGE)


if __name__ == "__main__":
    raise SystemExit(main())
