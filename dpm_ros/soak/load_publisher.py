"""The recorder benchmark's load: topics of odometry- and MarkerArray-sized messages at fixed rates,
from one process (``python -m dpm_ros.soak.load_publisher --spec SPEC.json``).

Publishes on a schedule (every topic's k-th slot is due at ``start + k / rate``; a late loop
catches up on the slots of the last ``MAX_CATCHUP_S`` and skips older ones, as a sensor driver
does: no artificial burst of hundreds of messages after the process was descheduled, and the
skipped slots are counted), at the contract's state QoS (reliable, keep last 100, volatile).  Starts once every topic has ``--readers``
matched subscriptions, waits up to 10 s for every reader to acknowledge at the end, then writes
what it published per topic to ``--out`` (JSON) and exits 0.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

MARKER_STRIPS = 20
MAX_CATCHUP_S = 0.05      # [s] slots later than this are skipped, not published in a burst


def odometry():
    from nav_msgs.msg import Odometry

    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = "map", "base_link"
    msg.pose.pose.position.x, msg.pose.pose.orientation.w = 1.0, 1.0
    msg.pose.covariance = [0.01] * 36
    msg.twist.covariance = [0.01] * 36
    return msg


def marker_array(points: int):
    """A MarkerArray like the controller's rollouts: ``MARKER_STRIPS`` LINE_STRIPs, ``points`` in all."""
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker, MarkerArray

    arr = MarkerArray()
    per = max(1, points // MARKER_STRIPS)
    for i in range(MARKER_STRIPS):
        m = Marker()
        m.header.frame_id, m.ns, m.id, m.type = "map", "rollouts", i, Marker.LINE_STRIP
        m.scale.x, m.color.a, m.color.g = 0.05, 0.5, 1.0
        m.points = [Point(x=0.1 * k, y=0.01 * i * k, z=0.0) for k in range(per)]
        arr.markers.append(m)
    return arr


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--spec", type=Path, required=True,
                    help='JSON list of {"topic", "kind": "odometry"|"markers", "rate_hz"}')
    ap.add_argument("--seconds", type=float, required=True)
    ap.add_argument("--marker-points", type=int, default=600)
    ap.add_argument("--readers", type=int, default=1)
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args(argv)
    import rclpy
    from rclpy.node import Node

    from dpm_ros.nodes.topics import STATE_QOS

    spec = json.loads(a.spec.read_text())
    rclpy.init()
    node = Node("dpm_ros_load_publisher")
    pubs, msgs = [], []
    for s in spec:
        msg = odometry() if s["kind"] == "odometry" else marker_array(a.marker_points)
        pubs.append(node.create_publisher(type(msg), s["topic"], STATE_QOS))
        msgs.append(msg)
    deadline = time.monotonic() + 120.0
    while any(p.get_subscription_count() < a.readers for p in pubs):
        if time.monotonic() > deadline:
            print("load_publisher: the readers did not match within 120 s", file=sys.stderr)
            return 2
        time.sleep(0.05)
    time.sleep(0.5)
    periods = [1.0 / float(s["rate_hz"]) for s in spec]
    counts = [0] * len(spec)
    slots = [0] * len(spec)          # next slot index per topic (published + skipped)
    skipped = [0] * len(spec)
    start = time.monotonic()
    end = start + a.seconds
    started_wall = time.time_ns()
    late_max = 0.0
    while True:
        now = time.monotonic()
        if now >= end:
            break
        nxt = end
        for i, (pub, msg, period) in enumerate(zip(pubs, msgs, periods)):
            # due messages of this topic (scheduled before `end`); catch up when the loop was late
            while (due := start + slots[i] * period) <= now and due < end:
                slots[i] += 1
                if now - due > MAX_CATCHUP_S:
                    skipped[i] += 1
                    continue
                late_max = max(late_max, now - due)
                ns = time.time_ns()
                if hasattr(msg, "header"):
                    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
                pub.publish(msg)
                counts[i] += 1
            nxt = min(nxt, start + slots[i] * period)
        time.sleep(max(0.0, min(nxt, end) - time.monotonic()))
    stopped_wall = time.time_ns()
    acked = all(p.wait_for_all_acked(rclpy.duration.Duration(seconds=10.0)) for p in pubs)
    out = {"started_ns": started_wall, "stopped_ns": stopped_wall, "seconds": a.seconds, "all_acked": acked,
           "max_late_s": round(late_max, 4), "topics": {}}
    for s, pub, msg, n, k in zip(spec, pubs, msgs, counts, skipped):
        from rclpy.serialization import serialize_message

        out["topics"][s["topic"]] = {"kind": s["kind"], "rate_hz": s["rate_hz"], "published": n, "skipped_slots": k,
                                     "target": math.ceil(a.seconds * float(s["rate_hz"]) - 1e-9),
                                     "bytes": len(serialize_message(msg))}
    a.out.write_text(json.dumps(out, indent=1))
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
