"""The topic contract's default names, frames and QoS as rclpy sees them, derived from one table.

Names come from :data:`dpm_ros.interface.DEFAULT_TOPICS`, frames from
:data:`dpm_ros.interface.DEFAULT_FRAMES` (the ROS-free topic table, ``config/interface.yaml``), so
nothing here repeats them.  They are relative: they resolve under the node's namespace and can be
remapped.  A node's own names come from its ``interface`` file through
:class:`dpm_ros.nodes.node_interface.NodeInterface`; these constants are for tests and monitors.
"""

from __future__ import annotations

from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from dpm_ros.interface import DEFAULT_FRAMES, DEFAULT_TOPICS

# ---- topic names --------------------------------------------------------------------------------
TOPIC_CLOCK = "/clock"  # absolute: rclpy's TimeSource subscribes to exactly this name
TOPIC_ODOM = DEFAULT_TOPICS["odom"].name
TOPIC_STEERING = DEFAULT_TOPICS["steering_cmd"].name
TOPIC_V_DES = DEFAULT_TOPICS["v_des"].name
TOPIC_PEDALS = DEFAULT_TOPICS["pedal_cmd"].name
TOPIC_ACTUATORS = DEFAULT_TOPICS["actuators"].name
TOPIC_GT_FRONT_WRENCH = DEFAULT_TOPICS["front_axle_wrench"].name
TOPIC_GT_REAR_WRENCH = DEFAULT_TOPICS["rear_axle_wrench"].name
TOPIC_GT_SLIP = DEFAULT_TOPICS["slip_angles"].name
TOPIC_GT_WHEELS = DEFAULT_TOPICS["wheels"].name
TOPIC_GT_STATUS = DEFAULT_TOPICS["vehicle_status"].name
SERVICE_RESET = "~/reset"
TOPIC_EST_FRONT = DEFAULT_TOPICS["front_axle_force"].name
TOPIC_EST_REAR = DEFAULT_TOPICS["rear_axle_force"].name
TOPIC_EST_SLIP = DEFAULT_TOPICS["estimator_slip_angles"].name
TOPIC_EST_STIFFNESS = DEFAULT_TOPICS["cornering_stiffness"].name
TOPIC_CTRL_PATH = DEFAULT_TOPICS["predicted_path"].name
TOPIC_CTRL_ROLLOUTS = DEFAULT_TOPICS["rollouts"].name
TOPIC_CTRL_TRACK = DEFAULT_TOPICS["track"].name
TOPIC_CTRL_DIAG = DEFAULT_TOPICS["diagnostics"].name

FRAME_MAP = DEFAULT_FRAMES["map"]
FRAME_BASE = DEFAULT_FRAMES["base_link"]
FRAME_FRONT_AXLE = DEFAULT_FRAMES["front_axle"]
FRAME_REAR_AXLE = DEFAULT_FRAMES["rear_axle"]


# ---- QoS ----------------------------------------------------------------------------------------
def qos_profile(spec: Any) -> QoSProfile:
    """An rclpy QoSProfile from a :class:`dpm_ros.interface.TopicSpec` (keep last ``depth``)."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=int(spec.depth),
        reliability=ReliabilityPolicy.RELIABLE if spec.reliability == "reliable" else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if spec.durability == "transient_local"
                    else DurabilityPolicy.VOLATILE),
    )


#: Odometry, commands, actuators and ground truth (the topic table's default for them): reliable,
#: keep last 100, volatile.  The depth lets a recorder that falls behind for a few seconds of a fast
#: lockstep run catch up losslessly.
STATE_QOS = qos_profile(DEFAULT_TOPICS["odom"])
COMMAND_QOS = STATE_QOS
GROUND_TRUTH_QOS = STATE_QOS
#: /clock publisher.  rclpy's TimeSource subscribes best-effort, depth 1 (rclcpp's ClockQoS too);
#: a reliable writer matches both best-effort and reliable readers, a best-effort one only the former.
CLOCK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
