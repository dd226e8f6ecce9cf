"""One frame policy for every command topic: steering_cmd, pedal_cmd and v_des carry frames.base_link (issue [G])."""

from __future__ import annotations

import os
import time

from dpm_ros.nodes.messages import ns_to_stamp, pedal_cmd_msg, steering_cmd_msg, v_des_msg
from dpm_ros.nodes.topics import COMMAND_QOS, FRAME_BASE, STATE_QOS


def test_every_command_builder_defaults_to_base_link():
    frames = {steering_cmd_msg(1, 0.1).header.frame_id, pedal_cmd_msg(1, 0.2, 0.0).header.frame_id,
              v_des_msg(1, 3.0).header.frame_id}
    assert frames == {FRAME_BASE}


def test_nodes_stamp_all_three_commands_with_the_interface_base_link(tmp_path):
    """profile_driver (steering_cmd, v_des) and pi_controller (pedal_cmd) as processes, frames renamed."""
    import signal
    import subprocess
    import sys

    import rclpy
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from dpm_ros.graph.env import session_env

    iface = tmp_path / "iface.yaml"
    iface.write_text("frames: {map: world, base_link: chassis}\n")
    procs = [subprocess.Popen([sys.executable, "-m", f"dpm_ros.nodes.{node}", "--ros-args", "-p", f"interface:={iface}"],
                              env=session_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              stdin=subprocess.DEVNULL, start_new_session=True)
             for node in ("profile_driver", "pi_controller")]      # one environment: the same DDS domain
    ctx = Context()
    rclpy.init(args=[], context=ctx, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    try:
        probe = rclpy.create_node("frame_probe", context=ctx)
        got: dict[str, str] = {}
        for key, typ in (("steering_cmd", JointState), ("pedal_cmd", JointState), ("v_des", TwistStamped)):
            probe.create_subscription(typ, f"vehicle/{key}", lambda m, k=key: got.setdefault(k, m.header.frame_id),
                                      COMMAND_QOS)
        pub = probe.create_publisher(Odometry, "vehicle/odom", STATE_QOS)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(probe)
        deadline = time.monotonic() + 60.0
        ns = 1_000_000_000
        while len(got) < 3 and time.monotonic() < deadline:
            m = Odometry()
            m.header.stamp = ns_to_stamp(ns)
            m.header.frame_id, m.child_frame_id = "world", "chassis"
            m.pose.pose.orientation.w = 1.0
            pub.publish(m)
            ns += 100_000_000
            end = time.monotonic() + 0.1
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.02)
        assert got == {"steering_cmd": "chassis", "pedal_cmd": "chassis", "v_des": "chassis"}
    finally:
        rclpy.try_shutdown(context=ctx)
        for p in procs:
            os.killpg(p.pid, signal.SIGINT)
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
