"""Parameter declaration and validation of the nodes: bad values are refused with a reason.

The nodes are built in-process in a private rclpy context (never spun); the session's conftest has
already put this process in an isolated, localhost-only domain.
"""

from __future__ import annotations

import math

import pytest
from rclpy.exceptions import InvalidParameterValueException
from rclpy.parameter import Parameter

from dpm_ros.control.pi import PIGains
from dpm_ros.nodes.errors import NodeConfigError, ParameterError
from dpm_ros.nodes.pi_controller import PIControllerNode
from dpm_ros.nodes.profile_driver import ProfileDriverNode
from dpm_ros.nodes.vehicle_simulator import VehicleSimulatorNode


def refused(node, name, value) -> str:
    (result,) = node.set_parameters([Parameter(name, value=value)])
    assert not result.successful, f"{name}={value!r} was accepted"
    assert result.reason
    return result.reason


def accepted(node, name, value) -> None:
    (result,) = node.set_parameters([Parameter(name, value=value)])
    assert result.successful, result.reason


# ---- pi_controller --------------------------------------------------------------------------
def test_pi_parameters_default_to_pigains(make):
    node = make(PIControllerNode)
    assert node.controller.gains == PIGains()
    assert node.get_parameter("trigger").value == "v_des"


def test_pi_refuses_bad_gains_with_reason(make):
    node = make(PIControllerNode)
    assert "kp: must be >= 0.0" in refused(node, "kp", -0.1)
    reason = refused(node, "throttle_max", 1.5)  # rclpy's own range check answers first for floats
    assert "throttle_max" in reason and "1.0" in reason
    assert "expected a number" in refused(node, "ki", "big")
    assert "must exceed one control period" in refused(node, "v_des_timeout", 0.05)
    assert "read-only" in refused(node, "trigger", "odom").lower()
    reason = refused(node, "hold_brake", 2)  # an integer is the double 2.0: the same range check answers
    assert "hold_brake" in reason and "Max: 1.0" in reason
    assert "stale_decel" in refused(node, "stale_decel", 0.0)      # a stop must decelerate
    assert node.controller.gains == PIGains()


def test_pi_gains_change_at_run_time(make):
    node = make(PIControllerNode)
    accepted(node, "kp", 0.5)
    accepted(node, "ki", 1)  # integers are fine for floats, and stored as doubles (ROS has no int -> double)
    assert node.controller.gains.kp == 0.5 and node.controller.gains.ki == 1.0
    assert node.get_parameter("ki").type_ == Parameter.Type.DOUBLE and node.get_parameter("ki").value == 1.0


def test_pi_refuses_to_start_with_bad_override(make):
    with pytest.raises(InvalidParameterValueException, match="kp: must be >= 0.0"):
        make(PIControllerNode, kp=-1.0)
    with pytest.raises(InvalidParameterValueException, match="one of v_des, odom"):
        make(PIControllerNode, trigger="sometimes")


# ---- vehicle_simulator ----------------------------------------------------------------------
def test_simulator_refuses_bad_values_with_reason(make):
    node = make(VehicleSimulatorNode, mode="lockstep")
    assert "read-only" in refused(node, "rate_hz", 20.0).lower()
    assert "read-only" in refused(node, "mode", "realtime").lower()
    assert "mu: must be <= 2.0" in refused(node, "mu", 3.0)
    assert "corner_mu: element 1 must be > 0.0" in refused(node, "corner_mu", [0.5, -1.0])
    assert "lockstep_inputs: element 0 must be one of steering, pedals" in refused(node, "lockstep_inputs", ["wheel"])
    assert "speed_factor: must be > 0.0" in refused(node, "speed_factor", 0.0)
    assert "clock source" in refused(node, "use_sim_time", True)
    accepted(node, "mu", math.nan)
    accepted(node, "corner_mu", [0.45, 0.55, 0.65, 0.75, 0.85, 0.95])
    accepted(node, "command_timeout", 2)
    assert node.command_timeout_ns == 2_000_000_000


def test_simulator_refuses_inconsistent_start_parameters(make):
    with pytest.raises(ParameterError, match="must not exceed the control period"):
        make(VehicleSimulatorNode, rate_hz=200.0, substep=0.01)
    with pytest.raises(InvalidParameterValueException, match="realtime, lockstep"):
        make(VehicleSimulatorNode, mode="fast")
    with pytest.raises(NodeConfigError, match="unknown track"):
        make(VehicleSimulatorNode, track="no_such_track")


def test_simulator_starts_at_track_pose_and_time_zero(make):
    node = make(VehicleSimulatorNode, start_x=5.0, start_v=3.0)
    obs = node.sim.observation
    assert node.now_ns == 0
    assert obs.x == 5.0 and obs.y == node.track.start_pose[1] and math.isclose(obs.vx, 3.0)


# ---- profile_driver -------------------------------------------------------------------------
def test_profile_driver_refuses_unknown_profile(make, tmp_path):
    with pytest.raises(NodeConfigError, match="cannot read profile"):
        make(ProfileDriverNode, profile=str(tmp_path / "missing.yaml"))
    node = make(ProfileDriverNode)
    assert "read-only" in refused(node, "profile", "other").lower()
    assert "BOOL" in refused(node, "exit_when_done", 1)  # typed: rclpy refuses the integer
