"""The message builders and parsers of dpm_ros.nodes.messages (no ROS graph needed)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from dpm_ros.nodes.errors import CommandError
from dpm_ros.nodes.messages import (
    GROUND_TRUTH_TYPES,
    PEDAL_CLIP_TOLERANCE,
    Actuators,
    actuators_from_msg,
    actuators_msg,
    ground_truth_msgs,
    ns_to_stamp,
    odometry_msg,
    pedal_cmd_msg,
    pedals_from_msg,
    quaternion_to_yaw,
    sec_to_ns,
    stamp_to_ns,
    state_from_odometry,
    status_dict,
    steering_cmd_msg,
    steering_from_msg,
    v_des_from_msg,
    v_des_msg,
    yaw_to_quaternion,
)
from dpm_ros.nodes.topics import (
    TOPIC_GT_FRONT_WRENCH,
    TOPIC_GT_REAR_WRENCH,
    TOPIC_GT_SLIP,
    TOPIC_GT_STATUS,
    TOPIC_GT_WHEELS,
)
from dpm_ros.vehicle import VehicleObservation


def make_obs(**over) -> VehicleObservation:
    base = dict(
        t=1.2, x=3.0, y=-4.0, yaw=2.5, vx=7.0, vy=-0.3, r=0.2, ax=0.5, ay=1.5, steer=0.05,
        throttle=0.4, brake=0.0, gear=3, shifting=True, engine_rpm=2100.0,
        wheel_speed=np.array([19.0, 19.1, 19.2, 19.3]), wheel_torque=np.array([100.0, 101.0, 102.0, 103.0]),
        mu=np.array([1.0, 0.9, 0.8, 0.7]), fx=np.array([1.0, 2.0, 3.0, 4.0]),
        fy=np.array([5.0, 6.0, 7.0, 8.0]), fz=np.array([5000.0, 5100.0, 4000.0, 4100.0]),
        slip_angle=np.array([0.01, 0.02, 0.03, 0.04]), slip_ratio=np.array([0.1, 0.2, 0.3, 0.4]),
        fx_front=3.0, fy_front=11.0, fz_front=10100.0, fx_rear=7.0, fy_rear=15.0, fz_rear=8100.0,
        alpha_front=-0.02, alpha_rear=-0.01, beta=-0.04,
    )
    base.update(over)
    return VehicleObservation(**base)


def joints(names, positions, ns=0) -> JointState:
    msg = JointState(name=list(names), position=[float(p) for p in positions])
    msg.header.stamp = ns_to_stamp(ns)
    return msg


# ---- stamps and orientation -----------------------------------------------------------------
@pytest.mark.parametrize("t", [0.0, 0.1, 1.7, 12345.6789, 3600.0 + 0.1 * 7])
def test_stamp_round_trip_is_exact_in_ns(t):
    ns = sec_to_ns(t)
    assert stamp_to_ns(ns_to_stamp(ns)) == ns
    assert abs(ns * 1e-9 - t) < 1e-9


def test_stamp_rejects_negative():
    with pytest.raises(ValueError, match=">= 0"):
        ns_to_stamp(-1)


def test_sim_steps_map_to_distinct_integer_stamps():
    assert [sec_to_ns(round(k * 0.1, 9)) for k in range(4)] == [0, 100_000_000, 200_000_000, 300_000_000]


@pytest.mark.parametrize("yaw", [0.0, 0.5, -1.2, 3.0, -3.1, math.pi / 2])
def test_yaw_quaternion_round_trip(yaw):
    q = yaw_to_quaternion(yaw)
    assert math.isclose(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2, 1.0)
    assert math.isclose(quaternion_to_yaw(q), yaw, abs_tol=1e-12)


# ---- observation -> messages ----------------------------------------------------------------
def test_odometry_from_observation_follows_contract():
    obs = make_obs()
    msg = odometry_msg(obs, sec_to_ns(obs.t))
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1, 200_000_000)
    assert msg.header.frame_id == "map" and msg.child_frame_id == "base_link"
    assert (msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z) == (3.0, -4.0, 0.0)
    assert (msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.angular.z) == (7.0, -0.3, 0.2)
    st = state_from_odometry(msg)
    assert st.t_ns == 1_200_000_000 and math.isclose(st.t, 1.2)
    assert (st.x, st.y, st.vx, st.vy, st.r) == (3.0, -4.0, 7.0, -0.3, 0.2)
    assert math.isclose(st.yaw, 2.5, abs_tol=1e-12)


def test_actuators_carry_applied_values_and_gear():
    msg = actuators_msg(make_obs(), 5)
    assert list(msg.name) == ["steering", "throttle", "brake", "gear"]
    assert list(msg.position) == [0.05, 0.4, 0.0, 3.0]
    a = actuators_from_msg(msg)
    assert a == Actuators(5, 0.05, 0.4, 0.0, 3)


def test_ground_truth_messages():
    obs = make_obs()
    out = ground_truth_msgs(obs, 7, "six_corner")
    assert set(out) == set(GROUND_TRUTH_TYPES)
    for topic, msg in out.items():
        assert isinstance(msg, GROUND_TRUTH_TYPES[topic])
        assert stamp_to_ns(msg.header.stamp) == 7
    front, rear = out[TOPIC_GT_FRONT_WRENCH], out[TOPIC_GT_REAR_WRENCH]
    assert front.header.frame_id == "front_axle" and rear.header.frame_id == "rear_axle"
    assert (front.wrench.force.x, front.wrench.force.y, front.wrench.force.z) == (3.0, 11.0, 10100.0)
    assert (rear.wrench.force.x, rear.wrench.force.y, rear.wrench.force.z) == (7.0, 15.0, 8100.0)
    slip = out[TOPIC_GT_SLIP].vector
    assert (slip.x, slip.y, slip.z) == (-0.02, -0.01, -0.04)
    wheels = out[TOPIC_GT_WHEELS]
    assert list(wheels.name) == ["wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr"]
    assert list(wheels.velocity) == [19.0, 19.1, 19.2, 19.3]
    assert list(wheels.effort) == [100.0, 101.0, 102.0, 103.0]
    assert len(wheels.position) == 0
    status = status_dict(out[TOPIC_GT_STATUS])
    assert status["track"] == "six_corner"
    assert float(status["gear"]) == 3.0 and float(status["shifting"]) == 1.0
    assert float(status["mu_rr"]) == 0.7 and float(status["slip_ratio_fr"]) == 0.2
    assert float(status["slip_angle_rl"]) == 0.03 and float(status["fz_fl"]) == 5000.0
    assert float(status["fx_rr"]) == 4.0 and float(status["fy_fl"]) == 5.0
    assert float(status["ax"]) == 0.5 and float(status["ay"]) == 1.5
    assert float(status["engine_rpm"]) == 2100.0
    for k, v in status.items():  # numbers are repr(float): they parse back exactly
        if k != "track":
            assert repr(float(v)) == v


# ---- commands -> floats ---------------------------------------------------------------------
def test_command_round_trips():
    assert steering_from_msg(steering_cmd_msg(3, -0.2)) == -0.2
    assert pedals_from_msg(pedal_cmd_msg(3, 0.3, 0.0)) == (0.3, 0.0)
    msg = v_des_msg(3, 8.5)
    assert msg.header.frame_id == "base_link" and v_des_from_msg(msg) == 8.5


def test_pedals_looked_up_by_name_in_any_order():
    assert pedals_from_msg(joints(["brake", "extra", "throttle"], [0.7, 5.0, 0.1])) == (0.1, 0.7)


@pytest.mark.parametrize(
    ("names", "positions", "match"),
    [
        (["throttle"], [0.5], "'brake' missing"),
        (["throttle", "brake"], [math.nan, 0.0], "nan"),
        (["throttle", "brake"], [0.5, 1.5], "brake 1.5 outside"),
        (["throttle", "brake"], [-0.2, 0.0], "throttle -0.2 outside"),
        (["throttle", "brake"], [0.5], "2 joint names but 1 positions"),
    ],
)
def test_bad_pedal_commands_are_refused_with_reason(names, positions, match):
    with pytest.raises(CommandError, match=match):
        pedals_from_msg(joints(names, positions))


def test_slightly_out_of_range_pedals_are_clipped():
    tol = PEDAL_CLIP_TOLERANCE
    assert pedals_from_msg(joints(["throttle", "brake"], [1.0 + tol / 2, -tol / 2])) == (1.0, 0.0)


def test_bad_steering_and_v_des_refused():
    with pytest.raises(CommandError, match="'steering' missing"):
        steering_from_msg(joints(["wheel"], [0.0]))
    with pytest.raises(CommandError, match="inf"):
        steering_from_msg(joints(["steering"], [math.inf]))
    with pytest.raises(CommandError, match="nan"):
        v_des_from_msg(v_des_msg(0, math.nan))
