"""The failure paths as the nodes show them (issue [F] part 4, [G] /diagnostics).

Controller: a non-finite odometry is answered with the core's fallback (steering held, v_des one
step down at 3 m/s²) and a status at ERROR; an infeasible iteration with one at WARN; both carry
the reason and a counter, on ``controller/diagnostics`` and ``/diagnostics``.  Estimator: WARN on
``/diagnostics`` for a non-finite odometry.  Also over a controller started as a process.
"""

from __future__ import annotations

import math
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry

from dpm_ros.nodes.dpm_estimator import DpmEstimatorNode
from dpm_ros.nodes.messages import ns_to_stamp, pedal_cmd_msg, steering_cmd_msg, v_des_msg, yaw_to_quaternion
from dpm_ros.nodes.smppi_controller import SmppiControllerNode

FAST = {"samples": 16, "horizon": 5, "compile": False}


def odom(ns: int, vx: float = 8.0) -> Odometry:
    m = Odometry()
    m.header.stamp = ns_to_stamp(ns)
    m.header.frame_id, m.child_frame_id = "map", "base_link"
    m.pose.pose.position.x = 20.0
    m.pose.pose.orientation = yaw_to_quaternion(math.pi / 2)
    m.twist.twist.linear.x = vx
    m.twist.twist.angular.z = 0.4
    return m


def values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


class Infeasible:
    def __call__(self, traj, ctx):
        import torch

        return torch.full((traj.px.shape[0],), math.inf, dtype=traj.px.dtype)


def capture(node):
    """(commands, statuses on controller/diagnostics, statuses on /diagnostics) as published."""
    cmds, own, agg = [], [], []
    node.pub_steer.publish = lambda m: cmds.append(("steer", m.position[0]))
    node.pub_vdes.publish = lambda m: cmds.append(("v", m.twist.linear.x))
    node.pub_diag.publish = lambda m: own.extend(m.status)
    node.pub_diag_all.publish = lambda m: agg.extend(m.status)
    return cmds, own, agg


def test_controller_non_finite_odometry_is_error_with_reason_and_counter(make):
    node = make(SmppiControllerNode, **FAST)
    assert node.pub_diag_all.topic_name == "/diagnostics"
    cmds, own, agg = capture(node)
    node._on_odom(odom(100_000_000))
    assert own[-1].level == DiagnosticStatus.OK and own[-1].message == "ok"
    steer, v = cmds[0][1], cmds[1][1]
    for k, bad in enumerate((math.nan, math.inf), start=2):
        node._on_odom(odom(k * 100_000_000, vx=bad))
        st = own[-1]
        assert st.level == DiagnosticStatus.ERROR and "non-finite odometry" in st.message
        assert f"({k - 1} so far)" in st.message and values(st)["fallback_non_finite_input"] == str(k - 1)
        assert cmds[-2][1] == pytest.approx(steer) and all(math.isfinite(x) for _, x in cmds)
    assert cmds[-1][1] == pytest.approx(max(0.0, v - 2 * 3.0 * 0.1))      # two periods of the ramp
    assert [(s.level, s.message) for s in agg] == [(s.level, s.message) for s in own]   # the same on /diagnostics
    node._on_odom(odom(400_000_000))                                       # back: a plan, OK again
    assert own[-1].level == DiagnosticStatus.OK and values(own[-1])["fallback_non_finite_input"] == "2"


def test_controller_infeasible_iteration_is_warn_and_commands_stay_finite(make):
    node = make(SmppiControllerNode, **FAST)
    cmds, own, agg = capture(node)
    node._on_odom(odom(100_000_000))
    node.core.smppi.costs = Infeasible()
    node._on_odom(odom(200_000_000))
    st = agg[-1]
    assert st.level == DiagnosticStatus.WARN and st.message.startswith("infeasible")
    assert values(st)["fallback_infeasible"] == "1" and "(1 so far)" in st.message
    assert all(math.isfinite(x) for _, x in cmds)


def test_estimator_non_finite_odometry_is_warn_on_diagnostics(make):
    node = make(DpmEstimatorNode, wait_for_commands=False)
    agg = []
    node.pub_diag_all.publish = lambda m: agg.extend(m.status)
    node._on_odom(odom(100_000_000))
    assert agg[-1].level == DiagnosticStatus.OK and values(agg[-1])["estimates"] == "1"
    node._on_odom(odom(200_000_000, vx=math.nan))
    assert agg[-1].level == DiagnosticStatus.WARN and "non-finite" in agg[-1].message
    assert values(agg[-1])["non_finite_odometry"] == "1"


def test_controller_process_reports_the_fallback_on_diagnostics(context, tmp_path, node_process):
    """smppi_controller as a process: odometry in, an ERROR status with the counter on /diagnostics."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile

    from dpm_ros.interface import DEFAULT_TOPICS

    args = ["-m", "dpm_ros.nodes.smppi_controller", "--ros-args", "-p", "use_sim_time:=false",
            *(a for k, v in FAST.items() for a in ("-p", f"{k}:={str(v).lower()}"))]
    proc = node_process(args, tmp_path / "ctrl.err", ready="SMPPI K=16")
    node = rclpy.create_node("failsafe_probe", context=context)
    try:
        got: list[DiagnosticStatus] = []
        node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: got.extend(m.status), QoSProfile(depth=50))
        pub = node.create_publisher(Odometry, DEFAULT_TOPICS["odom"].absolute, QoSProfile(depth=100))
        ex = SingleThreadedExecutor(context=context)
        ex.add_node(node)
        deadline = time.monotonic() + 30
        while (pub.get_subscription_count() == 0 or node.count_publishers("/diagnostics") == 0) \
                and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        k = 1
        while time.monotonic() < deadline and not any(s.level == DiagnosticStatus.ERROR for s in got):
            pub.publish(odom(k * 100_000_000, vx=8.0 if k % 2 else math.nan))
            k += 1
            end = time.monotonic() + 0.3
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
        errors = [s for s in got if s.level == DiagnosticStatus.ERROR]
        assert errors, (got, proc.text()[-2000:])
        assert "non-finite odometry" in errors[0].message and values(errors[0])["fallback_non_finite_input"] == "1"
        assert any(s.level == DiagnosticStatus.OK for s in got)
    finally:
        node.destroy_node()
        assert proc.interrupt(timeout=20) == 0


def test_simulator_node_failsafe_stops_mid_corner_stable_and_in_lane(make):
    """vehicle_simulator (in-process, stepped by hand): pure pursuit + PI at the circle's limit speed at
    μ 0.4 over the node's command callbacks, then the commands stop: its failsafe block steers and
    brakes (msg_docs/failsafe.md) — |β| < 10° while moving, inside the lane, stopped, both stale lines."""
    from dpm_ros.control import PISpeedController
    from dpm_ros.driving.path_following import PurePursuit
    from dpm_ros.nodes.vehicle_simulator import VehicleSimulatorNode

    v = math.sqrt(0.4 * 9.81 * 20.0)
    node = make(VehicleSimulatorNode, track="circle", mu=0.4, start_v=v, publish_ground_truth=False)
    warnings = []
    log = node.get_logger()
    log.warning = lambda msg, **kw: warnings.append(msg)
    pp, pi = PurePursuit(node.track, node.vehicle_params.wheelbase), PISpeedController()
    for _ in range(80):
        o = node.sim.observation
        ns = node.now_ns
        node._on_steering(steering_cmd_msg(ns, max(-0.5, min(0.5, pp(o.x, o.y, o.yaw, o.vx).steer))))
        node._on_pedals(pedal_cmd_msg(ns, *pi.update(v, o.vx, 0.1)))
        node._step()
    assert node.sim.observation.vx > 0.97 * v and not node.failsafe.active
    moving, off = [], []
    for _ in range(150):                                  # 15 s without commands
        node._step()
        o = node.sim.observation
        if o.speed > 0.1:
            moving.append(abs(o.beta))
        off.append(abs(float(node.track.distance_to_centerline(o.x, o.y))))
    assert node.failsafe.active and max(moving) < math.radians(10.0) and max(off) < 8.0
    assert node.sim.observation.speed < 0.1 and node.sim.observation.brake > 0.4   # held at standstill
    assert sum("stale pedal commands" in w and "failsafe stop at 3 m/s²" in w for w in warnings) == 1
    assert sum("stale steering commands" in w and "failsafe steering" in w for w in warnings) == 1


def test_controller_node_answers_any_non_finite_odometry_with_the_fallback(make):
    """Property (hypothesis, derandomized): NaN/±inf in any of x, y, yaw, vx, vy, r after any number
    of good states -> the documented fallback (last steering, v_des one ramp step lower), ERROR."""
    from hypothesis import Phase, given, settings
    from hypothesis import strategies as st

    node = make(SmppiControllerNode, **FAST)
    cmds, own, _ = capture(node)
    clock = {"k": 0}

    def send(**fields):
        clock["k"] += 1
        m = odom(clock["k"] * 100_000_000, vx=fields.get("vx", 8.0))
        m.pose.pose.position.x = fields.get("x", 20.0)
        m.pose.pose.position.y = fields.get("y", 0.0)
        m.twist.twist.linear.y = fields.get("vy", 0.0)
        m.twist.twist.angular.z = fields.get("r", 0.4)
        if "yaw" in fields:
            m.pose.pose.orientation.z = fields["yaw"]
        node._on_odom(m)

    @settings(max_examples=20, deadline=None, derandomize=True, database=None, phases=(Phase.explicit, Phase.generate))
    @given(field=st.sampled_from(["x", "y", "yaw", "vx", "vy", "r"]), bad=st.sampled_from([math.nan, math.inf, -math.inf]),
           good=st.integers(0, 2))
    def check(field, bad, good):
        for _ in range(good):
            send()
        steer, v = node.core.history.last_action
        n0 = node.core.fallbacks["non_finite_input"]
        send(**{field: bad})
        assert own[-1].level == DiagnosticStatus.ERROR and node.core.fallbacks["non_finite_input"] == n0 + 1
        cfg = node.core.smppi.config
        assert cmds[-2][1] == pytest.approx(min(max(steer, -cfg.steer_limit), cfg.steer_limit))
        assert cmds[-1][1] == pytest.approx(max(cfg.speed_min, v - 3.0 * cfg.dt))
        assert all(math.isfinite(x) for _, x in cmds)

    check()


def test_controller_timer_mode_reports_non_finite_odometry_as_error(make):
    node = make(SmppiControllerNode, **FAST, trigger="timer")
    own, agg = [], []
    node.pub_diag.publish = lambda m: own.extend(m.status)
    node.pub_diag_all.publish = lambda m: agg.extend(m.status)
    try:
        node._on_odom(odom(100_000_000, vx=math.nan))
        assert agg and agg[-1].level == DiagnosticStatus.ERROR and "(1 so far)" in agg[-1].message
        assert values(agg[-1])["fallback_non_finite_input"] == "1" and own[-1].message == agg[-1].message
    finally:
        node.loop.close(wait=True)


def test_pi_and_simulator_report_their_failsafe_on_diagnostics(make):
    """The PI's safe stop (v_des stale) and the simulator's failsafe show as WARN on /diagnostics;
    OK again when commands are back (a change is sent at once, an unchanged status at most 1 Hz)."""
    from dpm_ros.nodes.pi_controller import PIControllerNode
    from dpm_ros.nodes.vehicle_simulator import VehicleSimulatorNode

    pi = make(PIControllerNode, v_des_timeout=0.5)
    got = []
    pi.health.pub.publish = lambda m: got.extend(m.status)
    pi.pub.publish = lambda m: None
    pi._on_odom(odom(0, vx=5.0))
    pi._on_v_des(v_des_msg(0, 5.0))
    for k in range(1, 8):
        pi._on_odom(odom(k * 100_000_000, vx=5.0))
    assert got[0].level == DiagnosticStatus.OK and pi.health.pub.topic_name == "/diagnostics"
    assert got[-1].level == DiagnosticStatus.WARN and got[-1].message == "v_des stale: safe stop at 3 m/s²"
    assert got[-1].name == "pi_controller/speed"

    sim = make(VehicleSimulatorNode, start_v=5.0, publish_ground_truth=False)
    seen = []
    sim.health.pub.publish = lambda m: seen.extend(m.status)
    sim._on_steering(steering_cmd_msg(sim.now_ns, 0.0))
    sim._on_pedals(pedal_cmd_msg(sim.now_ns, 0.1, 0.0))
    sim._step()
    assert seen[-1].level == DiagnosticStatus.OK
    for _ in range(7):                                    # no commands for 0.7 s (command_timeout 0.5)
        sim._step()
    assert seen[-1].level == DiagnosticStatus.WARN and seen[-1].message == "failsafe: stale pedals and steering"
    assert values(seen[-1]) == {"stale_pedals": "1", "stale_steering": "1"}
    sim._on_steering(steering_cmd_msg(sim.now_ns, 0.0))
    sim._on_pedals(pedal_cmd_msg(sim.now_ns, 0.0, 0.2))
    sim._step()
    assert seen[-1].level == DiagnosticStatus.OK


def test_controller_fallback_decel_is_a_parameter(make):
    from rclpy.parameter import Parameter

    node = make(SmppiControllerNode, **FAST, fallback_decel=2.0)
    cmds, _, _ = capture(node)
    node._on_odom(odom(100_000_000))
    v = cmds[-1][1]
    node._on_odom(odom(200_000_000, vx=math.nan))
    assert cmds[-1][1] == pytest.approx(max(0.0, v - 2.0 * 0.1))
    assert node.set_parameters([Parameter("fallback_decel", value=1.0)])[0].successful
    node._on_odom(odom(300_000_000, vx=math.nan))
    assert cmds[-1][1] == pytest.approx(max(0.0, v - 0.3))
    assert not node.set_parameters([Parameter("fallback_decel", value=0.0)])[0].successful
