"""A double parameter given an integer is stored as a double — at start (``-p kp:=1``) and at run time
through the SetParameters service, as ``ros2 param set /pi_controller kp 1`` sends it (issue [G])."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter

from dpm_ros.nodes.pi_controller import PIControllerNode
from dpm_ros.nodes.vehicle_simulator import VehicleSimulatorNode


def test_integer_overrides_and_sets_become_doubles_in_process(make):
    node = make(PIControllerNode, kp=1, ki=0.1)
    assert node.get_parameter("kp").type_ == Parameter.Type.DOUBLE and node.get_parameter("kp").value == 1.0
    (res,) = node.set_parameters([Parameter("kff", Parameter.Type.INTEGER, 0)])
    assert res.successful, res.reason
    assert node.get_parameter("kff").type_ == Parameter.Type.DOUBLE
    sim = make(VehicleSimulatorNode, mode="lockstep", track="six_corner", corner_mu=[1, 1, 1, 1, 1, 1])
    assert sim.get_parameter("corner_mu").type_ == Parameter.Type.DOUBLE_ARRAY
    assert list(sim.get_parameter("corner_mu").value) == [1.0] * 6
    (res,) = node.set_parameters([Parameter("kp", Parameter.Type.STRING, "1")])   # still no str -> number
    assert not res.successful
    sim = make(VehicleSimulatorNode, mode="lockstep", wait_for_subscribers=2.0)      # a whole double for an int
    assert sim.get_parameter("wait_for_subscribers").type_ == Parameter.Type.INTEGER
    (res,) = sim.set_parameters([Parameter("wait_for_subscribers", Parameter.Type.DOUBLE, 1.5)])
    assert not res.successful


def test_ros2_param_set_on_a_running_node_stores_a_double():
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter_client import AsyncParameterClient

    from dpm_ros.graph.env import session_env

    proc = subprocess.Popen([sys.executable, "-m", "dpm_ros.nodes.pi_controller", "--ros-args", "-p", "kp:=1"],
                            env=session_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL, start_new_session=True)
    ctx = Context()
    rclpy.init(args=[], context=ctx, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    try:
        probe = rclpy.create_node("param_probe", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(probe)
        client = AsyncParameterClient(probe, "pi_controller")
        assert client.wait_for_services(timeout_sec=60.0), "pi_controller's parameter services never came up"

        def call(future):
            deadline = time.monotonic() + 20.0
            while not future.done() and time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.05)
            assert future.done()
            return future.result()

        (kp,) = call(client.get_parameters(["kp"])).values
        assert (kp.type, kp.double_value) == (ParameterType.PARAMETER_DOUBLE, 1.0)
        (res,) = call(client.set_parameters([Parameter("ki", Parameter.Type.INTEGER, 1)])).results
        assert res.successful, res.reason
        (ki,) = call(client.get_parameters(["ki"])).values
        assert (ki.type, ki.double_value) == (ParameterType.PARAMETER_DOUBLE, 1.0)
    finally:
        rclpy.try_shutdown(context=ctx)
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 0, proc.stderr.read()[-2000:]
