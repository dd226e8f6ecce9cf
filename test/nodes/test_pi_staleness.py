"""pi_controller under a v_des stream that lags by about v_des_timeout (issue [G]: 137 stale/back lines in 5 min)."""

from __future__ import annotations

MS = 1_000_000


def test_pi_node_brakes_once_per_episode_under_a_jittering_v_des(make):
    """The PI node itself, fed odometry every 0.1 s and v_des lagging 0.45 / 0.55 s: it goes stale once and
    stays braking (old code: stale / back every other period, the integrator reset each time)."""
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry

    from dpm_ros.nodes.messages import ns_to_stamp
    from dpm_ros.nodes.pi_controller import PIControllerNode

    node = make(PIControllerNode, trigger="odom")
    sent, health = [], []
    node.pub.publish = lambda m: sent.append(m)
    node.health.pub.publish = lambda m: health.extend(m.status)
    flips, was = 0, False
    for k in range(1, 600):
        now = k * 100 * MS
        lag = (450 if k % 2 else 550) * MS
        if now - lag > 0:
            v = TwistStamped()
            v.header.stamp = ns_to_stamp(now - lag)
            v.twist.linear.x = 5.0
            node._on_v_des(v)
        odom = Odometry()
        odom.header.stamp = ns_to_stamp(now)
        odom.pose.pose.orientation.w = 1.0
        odom.twist.twist.linear.x = 5.0
        node._on_odom(odom)
        flips += node.stale != was
        was = node.stale
    assert flips == 1 and node.stale and node.latch.episodes == 1
    assert all(m.position[0] == 0.0 and m.position[1] > 0.0 for m in sent[-500:])   # the stop, never throttle again
    assert {kv.key: kv.value for kv in health[-1].values}["stale_episodes"] == "1"    # the count in its status
