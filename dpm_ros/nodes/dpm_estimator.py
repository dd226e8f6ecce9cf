"""dpm_estimator: the ROS shell of :class:`dpm_ros.models.latent_estimator.LatentEstimator`.

For every odometry message (stamp t_k) it runs one DPM forward pass over the H-step history of
odometry and the commands that answered it (``vehicle/steering_cmd`` + ``vehicle/v_des``, same
stamps) and publishes, stamped t_k: the latent lateral axle forces, the slip angles, the rear
cornering-stiffness estimate and ΔCα (paper eq. 10).  It never reads ground truth.  Works live, in
lockstep and on a replayed bag (odometry and commands from the bag, ``use_sim_time`` with /clock).

Ordering: the estimate at t_k needs the commands that answered t_{k−1}, which travel on other
topics than the odometry and may arrive after odometry t_k.  With ``wait_for_commands`` (default)
the estimate for t_k waits for them; it is computed without them (history restarted) only if
odometry t_{k+1} arrives first (the commander is gone or lost a message).

Stamps follow :mod:`dpm_ros.stamps`: repeated odometry is answered again from a cache, late
odometry is ignored, one more than ``stamp_window`` ahead of the clock is refused, and time going
back (a restarted simulator, a bag loop) restarts the history and the pairing buffers; a gap in the
stamps restarts the history (missing rows filled with the current state).
Non-finite odometry is not published on; the history restarts.
Health goes to ``/diagnostics`` (``dpm_estimator/latent``): OK about once a second with the
estimate count and latency, WARN at once with the reason and its counter on a non-finite odometry.
"""

from __future__ import annotations

import math
import time
from typing import Any

from geometry_msgs.msg import TwistStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import JointState

from dpm_ros.nodes import diagnostics
from dpm_ros.nodes.errors import NodeConfigError
from dpm_ros.nodes.lifecycle import run_node
from dpm_ros.nodes.messages import OdomState, ns_to_stamp, parse_or_warn, stamp_to_ns, steering_from_msg, v_des_from_msg
from dpm_ros.nodes.node_interface import NodeInterface, interface_spec
from dpm_ros.nodes.params import INT, NodeParams, ParamSpec
from dpm_ros.nodes.stamp_shell import StampedInput, stamp_window_spec
from dpm_ros.stamps import StampBuffer, Verdict

NODE_NAME = "dpm_estimator"
BUFFER = 64

USAGE = """\
usage: dpm_estimator [--ros-args --params-file config/dpm_estimator.yaml -p name:=value ...]

DPM latent read-out per odometry message: estimator/front_axle_force, estimator/rear_axle_force
(WrenchStamped, force.y = Fy [N]), estimator/slip_angles (Vector3Stamped x = α_f, y = α_r [rad]),
estimator/cornering_stiffness (Vector3Stamped x = Cα,r [N/rad], y = ΔCα [N/rad], z = Cα,th).
Parameters: model ('dpm' = the shipped model, or a model file), c_alpha_threshold [N/rad],
stiffness_filter_tau [s].
"""

SPECS = (
    ParamSpec("model", "dpm", "'dpm' (the model shipped in the package) or the path of a DPM model file",
              dynamic=False),
    ParamSpec("threads", 1, "torch intra-op threads (1: the same floats as an in-process run)", kind=INT, lo=1,
              hi=256, dynamic=False),
    ParamSpec("wait_for_commands", True, "hold the estimate for t_k until the commands answering t_{k-1} are in",
              dynamic=False),
    ParamSpec("c_alpha_threshold", float("nan"), "C_α,th of ΔCα = max(0, C_α,th − Cα,r) (paper eq. 10); NaN = the "
              "model's <model>.calibration.yaml (dpm-ros calibrate), else the model file's value", lo=0.0,
              lo_open=True, hi=1e8, unit="N/rad", allow_nan=True),
    ParamSpec("stiffness_filter_tau", 0.0, "low-pass time constant on Cα,r before ΔCα (noisy odometry: less noise, "
              "about this much delay; msg_docs/sensing.md); 0 = off", lo=0.0, hi=60.0, unit="s", dynamic=False),
    stamp_window_spec(),
    interface_spec(),
)


class DpmEstimatorNode(Node):
    """See the module docstring."""

    NODE_NAME = NODE_NAME

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = NodeParams(self, SPECS, on_change=self._on_change)
        import torch

        from dpm_ros.models.defaults import resolve_model
        from dpm_ros.models.io import ModelFileError
        from dpm_ros.models.latent_estimator import LatentEstimator

        torch.set_num_threads(int(self.params["threads"]))

        from dpm_ros.models.calibration import resolve_threshold

        try:
            model, _, where = resolve_model(self.params["model"])
            self._model = model
            th, self.threshold_source = resolve_threshold(self.params["model"], model, self.params["c_alpha_threshold"])
            self.core = LatentEstimator(model, th, stiffness_filter_tau=self.params["stiffness_filter_tau"])
        except (ModelFileError, ValueError) as err:
            raise NodeConfigError(f"model {self.params['model']!r}: {err}") from None
        # one forward pass before subscribing: torch's first call is slow (over 1 s on a loaded CPU), and
        # a realtime DPM-R controller waits for the first estimate before its first plan (risk_first_wait)
        with torch.inference_mode():
            model.latent(torch.as_tensor(self.core.history.window(0, (5.0, 0.0, 0.0)),
                                         dtype=next(model.parameters()).dtype)[None])
        self._odom: StampBuffer[OdomState] = StampBuffer(BUFFER)
        self._steer: StampBuffer[float] = StampBuffer(BUFFER)
        self._vdes: StampBuffer[float] = StampBuffer(BUFFER)
        self.odom_in = StampedInput(self, "odometry", self.params["stamp_window"])
        self._prev_odom_ns: int | None = None      # stamp of the last odometry estimated on
        self._recorded: set[int] = set()           # stamps whose commands are in the history
        self._pending: OdomState | None = None   # odometry waiting for the previous commands
        self.wait_for_commands = bool(self.params["wait_for_commands"])
        self.latency_s = 0.0
        self.io = io = NodeInterface(self, self.params["interface"])
        self.pub_front = io.pub(WrenchStamped, "front_axle_force")
        self.pub_rear = io.pub(WrenchStamped, "rear_axle_force")
        self.pub_slip = io.pub(Vector3Stamped, "estimator_slip_angles")
        self.pub_stiff = io.pub(Vector3Stamped, "cornering_stiffness")
        self.pub_diag_all = diagnostics.aggregate_publisher(self)
        self.estimates = 0
        self.non_finite_odometry = 0
        self._diag_wall = -math.inf                # monotonic s of the last OK report
        io.sub(Odometry, "odom", self._on_odom)
        io.sub(JointState, "steering_cmd", self._on_steering)
        io.sub(TwistStamped, "v_des", self._on_v_des)
        self.get_logger().info(f"DPM estimator: {where}; C_α,th {self.core.c_alpha_threshold:g} N/rad "
                               f"(from {self.threshold_source})")

    def _on_change(self, names: set[str]) -> None:
        if "c_alpha_threshold" in names:
            from dpm_ros.models.calibration import resolve_threshold

            th, self.threshold_source = resolve_threshold(self.params["model"], self._model,
                                                          self.params["c_alpha_threshold"])
            self.core.c_alpha_threshold = th

    def _restart(self) -> None:
        """Time went back (a new timeline): the history and every pairing buffer start over."""
        self.core.history.reset()
        for buf in (self._odom, self._steer, self._vdes):
            buf.clear()
        self._recorded.clear()
        self._pending = None
        self._prev_odom_ns = None

    # ---- commands: pair (steering, v_des) with the odometry they answered -> history ----------
    def _try_record(self, ns: int) -> None:
        if ns in self._recorded:                 # resent commands: already in the history
            self._steer.pop(ns, None)
            self._vdes.pop(ns, None)
            return
        if ns in self._odom and ns in self._steer and ns in self._vdes:
            s = self._odom[ns]
            self.core.record_command(ns, (s.vx, s.vy, s.r), (self._steer.pop(ns), self._vdes.pop(ns)))
            self._recorded.add(ns)
            while len(self._recorded) > BUFFER:
                self._recorded.discard(min(self._recorded))
            if self._pending is not None and self._prev_odom_ns == ns:
                pending, self._pending = self._pending, None
                self._estimate(pending)

    def _on_steering(self, msg: JointState) -> None:
        steer = parse_or_warn(self, steering_from_msg, msg, "steering")
        if steer is None:
            return
        ns = stamp_to_ns(msg.header.stamp)
        self._steer.put(ns, steer)
        self._try_record(ns)

    def _on_v_des(self, msg: TwistStamped) -> None:
        v = parse_or_warn(self, v_des_from_msg, msg, "v_des")
        if v is None:
            return
        ns = stamp_to_ns(msg.header.stamp)
        self._vdes.put(ns, v)
        self._try_record(ns)

    # ---- odometry -> latent read-out ----------------------------------------------------------
    def _on_odom(self, msg: Odometry) -> None:
        state = self.io.odom_state(msg)
        if state is None:
            return
        ns = state.t_ns
        verdict = self.odom_in.check(ns)
        if verdict is Verdict.REPEAT:                # a resend: the cached estimate, if made already
            for pub, m in zip((self.pub_front, self.pub_rear, self.pub_slip, self.pub_stiff),
                              self.odom_in.gate.cached(ns) or ()):
                pub.publish(m)
            return
        if not verdict.admitted:
            return
        if verdict is Verdict.JUMP:
            self._restart()
        if not all(math.isfinite(v) for v in (state.vx, state.vy, state.r)):
            self.get_logger().warning("non-finite odometry: no estimate, history restarted",
                                      throttle_duration_sec=5.0)
            self.core.history.reset()
            self.non_finite_odometry += 1
            self._publish_diag(ns, diagnostics.DiagnosticStatus.WARN, "non-finite odometry: no estimate, history "
                               f"restarted ({self.non_finite_odometry} so far)")
            return
        if self._pending is not None:            # the commands for the one before never came
            pending, self._pending = self._pending, None
            self._estimate(pending)
        self._odom.put(ns, state)
        if (self.wait_for_commands and self._prev_odom_ns is not None and self._prev_odom_ns not in self._recorded
                and ns > self._prev_odom_ns):
            self._pending = state
            return
        self._estimate(state)

    def _estimate(self, state: OdomState) -> None:
        ns = state.t_ns
        self._prev_odom_ns = ns
        t0 = time.perf_counter()
        est = self.core.update(ns, (state.vx, state.vy, state.r))
        self.latency_s = time.perf_counter() - t0
        stamp = ns_to_stamp(ns)
        front, rear = WrenchStamped(), WrenchStamped()
        for m, frame, fy in ((front, self.io.frame("front_axle"), est.fy_front),
                             (rear, self.io.frame("rear_axle"), est.fy_rear)):
            m.header.stamp, m.header.frame_id = stamp, frame
            m.wrench.force.y = fy
        slip, stiff = Vector3Stamped(), Vector3Stamped()
        for m in (slip, stiff):
            m.header.stamp, m.header.frame_id = stamp, self.io.frame("base_link")
        slip.vector.x, slip.vector.y = est.alpha_front, est.alpha_rear
        stiff.vector.x, stiff.vector.y, stiff.vector.z = est.c_alpha_rear, est.delta_c_alpha, self.core.c_alpha_threshold
        msgs = (front, rear, slip, stiff)
        self.odom_in.gate.answer(ns, msgs)
        for pub, m in zip((self.pub_front, self.pub_rear, self.pub_slip, self.pub_stiff), msgs):
            pub.publish(m)
        self.estimates += 1
        if time.monotonic() - self._diag_wall >= 1.0:
            self._diag_wall = time.monotonic()
            self._publish_diag(ns, diagnostics.DiagnosticStatus.OK, "ok")
        self._try_record(ns)

    def _publish_diag(self, ns: int, level: int, message: str) -> None:
        self.pub_diag_all.publish(diagnostics.status_array(ns, f"{NODE_NAME}/latent", level, message, (
            ("estimates", self.estimates), ("latency_ms", 1000.0 * self.latency_s),
            ("non_finite_odometry", self.non_finite_odometry))))


def main(args: list[str] | None = None) -> int:
    return run_node(DpmEstimatorNode, args, usage=USAGE)


if __name__ == "__main__":
    raise SystemExit(main())
