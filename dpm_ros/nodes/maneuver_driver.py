"""maneuver_driver: the training-data driver — answers each odometry message with (δ, v_des).

For odometry stamped t it publishes ``vehicle/steering_cmd`` and ``vehicle/v_des`` stamped t, with
the values of a :mod:`dpm_ros.driving` maneuver (``zigzag``, ``high_speed``, ``slide`` or
``random``) for ``(t − t_start, odometry)`` (t_start = the first odometry stamp).  The same
commands the SMPPI controller will publish, so recorded data has the closed-loop input structure.
It reads odometry only — never ground truth or friction; ``track`` gives the track maneuvers the
centre line.  Stamps follow :mod:`dpm_ros.stamps`: repeated stamps (the lockstep simulator's
resends) are answered again with the cached values without advancing the driver, late ones are
ignored, one more than ``stamp_window`` ahead of the clock is refused; time going back (a restarted
simulator, our simulator's ``~/reset``, a bag loop) starts the maneuver again (same seed) at that stamp.
"""

from __future__ import annotations

import math
from typing import Any

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import JointState

from dpm_ros.driving.maneuvers import MANEUVERS, TRACK_MANEUVERS, V_MAX, make_driver
from dpm_ros.nodes.errors import NodeConfigError
from dpm_ros.nodes.lifecycle import run_node
from dpm_ros.nodes.messages import OdomState, steering_cmd_msg, v_des_msg
from dpm_ros.nodes.node_interface import NodeInterface, interface_spec
from dpm_ros.nodes.params import INT, NodeParams, ParamSpec
from dpm_ros.nodes.stamp_shell import StampedInput, stamp_window_spec
from dpm_ros.stamps import Verdict

NODE_NAME = "maneuver_driver"

USAGE = """\
usage: maneuver_driver [--ros-args --params-file config/maneuver_driver.yaml -p name:=value ...]

Answers vehicle/odom with vehicle/steering_cmd and vehicle/v_des from a training maneuver.
Parameters: maneuver (zigzag | high_speed | slide | random), track (centre line for zigzag and
high_speed; name in config/tracks or YAML path), seed (integer >= 0), v_max [m/s, default 40 km/h],
vehicle_config (vehicle YAML for steering limit and wheelbase; '' = config/vehicle.yaml).
"""

SPECS = (
    ParamSpec("maneuver", "zigzag", "training maneuver", choices=MANEUVERS, dynamic=False),
    ParamSpec("track", "six_corner", "track whose centre line zigzag/high_speed follow (config/tracks name or "
              "YAML path; slide/random ignore it); must match the simulator's track", dynamic=False),
    ParamSpec("seed", 0, "seed of the maneuver's random generator", kind=INT, lo=0, hi=2**32 - 1,
              dynamic=False),
    ParamSpec("v_max", V_MAX, "highest v_des", lo=0.0, hi=40.0, lo_open=True, dynamic=False, unit="m/s"),
    ParamSpec("vehicle_config", "", "vehicle YAML (chassis + steering blocks: steering limit, wheelbase); "
              "'' = config/vehicle.yaml",
              dynamic=False),
    stamp_window_spec(),
    interface_spec(),
)


class ManeuverDriverNode(Node):
    """See the module docstring."""

    NODE_NAME = NODE_NAME

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = NodeParams(self, SPECS)
        p = self.params
        from dpm_ros.track import TrackError, load_track
        from dpm_ros.vehicle.chassis import load_chassis

        cfg = p["vehicle_config"] or None
        try:
            vehicle = load_chassis(cfg)
        except (ValueError, OSError) as err:
            raise NodeConfigError(f"vehicle_config {cfg or '(default)'}: {err}") from None
        maneuver = p["maneuver"]
        track = None
        if maneuver in TRACK_MANEUVERS:
            try:
                track = load_track(p["track"])
            except TrackError as err:
                raise NodeConfigError(str(err)) from None
        self._make = lambda: make_driver(maneuver, track, p["seed"], p["v_max"], vehicle)
        try:
            self.driver = self._make()
        except (TrackError, ValueError) as err:
            raise NodeConfigError(str(err)) from None
        self.t_start_ns: int | None = None
        self.odom_in = StampedInput(self, "odometry", p["stamp_window"])
        self.io = NodeInterface(self, p["interface"])
        self.pub_steer = self.io.pub(JointState, "steering_cmd")
        self.pub_vdes = self.io.pub(TwistStamped, "v_des")
        self.io.sub(Odometry, "odom", self._on_odom)
        where = f" on {track.name}" if track is not None else ""
        self.get_logger().info(f"maneuver {maneuver}{where}, seed {p['seed']}, v_max {p['v_max']:g} m/s")

    def answer(self, ns: int, state: OdomState) -> tuple[float, float] | None:
        """(steer, v_des) for odometry stamped ``ns``: new stamps advance the driver, the last
        stamp again gives the cached answer, late or refused stamps None; a jump back restarts it."""
        verdict = self.odom_in.check(ns)
        if verdict is Verdict.REPEAT:
            return self.odom_in.gate.cached(ns)
        if not verdict.admitted:
            return None
        if verdict is Verdict.JUMP:
            self.driver, self.t_start_ns = self._make(), None
        if self.t_start_ns is None:
            self.t_start_ns = ns
        steer, v_des = self.driver.command((ns - self.t_start_ns) * 1e-9,
                                           (state.x, state.y, state.yaw, state.vx, state.vy, state.r))
        self.odom_in.gate.answer(ns, (steer, v_des))
        return steer, v_des

    def _on_odom(self, msg: Odometry) -> None:
        state = self.io.odom_state(msg)
        if state is None:
            return
        if not all(math.isfinite(v) for v in state[1:]):
            self.get_logger().warning("non-finite odometry: answered with steer 0, v_des 0",
                                      throttle_duration_sec=5.0)
        out = self.answer(state.t_ns, state)
        if out is None:
            return
        base = self.io.frame("base_link")
        self.pub_steer.publish(steering_cmd_msg(state.t_ns, out[0], base))
        self.pub_vdes.publish(v_des_msg(state.t_ns, out[1], base))


def main(args: list[str] | None = None) -> int:
    return run_node(ManeuverDriverNode, args, usage=USAGE)


if __name__ == "__main__":
    raise SystemExit(main())
