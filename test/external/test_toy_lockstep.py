"""The toy simulator's synchronous (lockstep) mode over a real graph: it steps only once both
commands answer the odometry it published, resends that odometry while it waits, and after
``lockstep_timeout`` steps anyway (counted, with its stale-command braking later on)."""

from __future__ import annotations

import time
from pathlib import Path

from geometry_msgs.msg import TwistStamped
from sensor_msgs.msg import JointState

from dpm_ros.graph.env import apply_isolated_env
from dpm_ros.nodes.topics import STATE_QOS

ROS_ENV = apply_isolated_env()
TOY = str(Path(__file__).resolve().parent / "toy_simulator.py")


def test_lockstep_steps_only_on_the_answer_resends_meanwhile_and_times_out(tmp_path):
    from dpm_ros.graph.monitor import GraphMonitor
    from dpm_ros.graph.processes import NodeGraph

    with GraphMonitor(topics=("odom", "clock")) as mon, NodeGraph(env=ROS_ENV, log_dir=tmp_path / "logs") as graph:
        steer = mon.create_publisher(JointState, "/vehicle/steering_cmd", STATE_QOS)
        speed = mon.create_publisher(TwistStamped, "/vehicle/v_des", STATE_QOS)
        answered: dict[int, float] = {}       # stamp -> wall time of our answer

        def answer(t_ns: int) -> None:
            st = JointState(name=["steering"], position=[0.02])
            vd = TwistStamped()
            vd.twist.linear.x = 6.0
            for m in (st, vd):
                m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
            steer.publish(st)
            speed.publish(vd)
            answered.setdefault(t_ns, time.monotonic())

        graph.start(TOY, label="toy_simulator",
                    params={"time_mode": "lockstep", "time_factor": 0.0, "speed_input": "v_des",
                            "lockstep_timeout": 0.6, "lockstep_resend": 0.1, "wait_for_subscribers": 1})
        assert mon.wait_for_publishers(("odom",), timeout=30.0), graph.logs()
        assert mon.wait_for_subscribers(steer, timeout=30.0) and mon.wait_for_subscribers(speed, timeout=30.0)

        def stamps() -> list[int]:
            return sorted({r.t_ns for r in mon.records["odom"]})

        # 1. prompt answers: the toy runs as fast as we answer, one 0.1 s step per answer
        end = time.monotonic() + 20.0
        while time.monotonic() < end:
            mon.spin_once(0.01)
            s = stamps()
            if len(s) >= 30:
                break                                      # the newest stamp stays unanswered
            if s:
                answer(s[-1])
        fast = stamps()
        assert len(fast) >= 30, graph.logs()
        assert all(b - a == 100_000_000 for a, b in zip(fast, fast[1:]))
        wall_span = answered[fast[-2]] - answered[fast[0]]
        assert wall_span < 0.1 * (len(fast) - 2)          # faster than real time: it never waits for a clock
        # 2. no answer: it holds t_k, resends odom(t_k) every 0.1 s, and steps after 0.6 s with a warning
        held = fast[-1]
        n_before = sum(r.t_ns == held for r in mon.records["odom"])
        mon.spin_for(0.45)
        assert stamps()[-1] == held                        # did not step without the answer
        assert sum(r.t_ns == held for r in mon.records["odom"]) >= n_before + 3   # resends
        assert mon.spin_until(lambda: stamps()[-1] > held, 2.0)
        first_new = min(r.wall for r in mon.records["odom"] if r.t_ns > held)
        first_held = min(r.wall for r in mon.records["odom"] if r.t_ns == held)
        assert first_new - first_held >= 0.55              # the timeout, not earlier
        clocks = [r.t_ns for r in mon.records["clock"]]
        assert clocks and max(clocks) == stamps()[-1]      # /clock goes with the odometry
        logs = graph.logs()
    assert "lockstep: no answer to" in logs["toy_simulator"]
