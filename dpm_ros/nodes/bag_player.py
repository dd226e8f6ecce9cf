"""bag_player: publishes a recorded bag with its original timing.

The ROS shell of :class:`dpm_ros.bag.BagReader`.  Messages are published as the raw CDR bytes of
the bag (no deserialization) in log-time order, each at ``start + (log_time - t0) / rate`` of wall
time.  Publishers offer the QoS the original publishers offered (``offered_qos_profiles``; history
becomes keep last ``qos_depth``); where the recorded publishers disagreed, reliable + volatile,
which matches reliable and best-effort subscribers alike.

* ``topics`` / ``exclude`` pick topics; ``remap`` (``from:=to``) renames them (the usual
  ``--ros-args -r /from:=/to`` works as well).
* ``start_offset`` skips the first seconds of the bag; ``loop`` starts over at the end.
* ``publish_clock``: publishes ``/clock`` with the bag's time (the log time the playback has
  reached) ``clock_rate`` times per wall second and right before each message, so nodes with
  ``use_sim_time`` run as if live; the bag's own ``/clock`` topic is then not replayed.
* ``wait_for_subscribers``: before starting, waits until every publisher has this many matched
  subscribers (``wait_timeout`` seconds at most, 0: no limit).
* Without ``bag`` the node idles until the parameter is set (``ros2 param set /bag_player bag
  DIR``); a bag that cannot be played is refused with the reason, and the bag cannot change once
  loaded.

Playback runs in its own thread; the executor keeps serving parameters.  At the end it waits (up to
``ack_timeout``) until reliable subscribers acknowledged everything, then the process exits with 0
(never, with ``loop``).  A damaged bag (truncated file, missing ``metadata.yaml``) is refused with
the reason: ``dpm-ros bag repair DIR`` first.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock

from dpm_ros.bag import BagError, BagReader
from dpm_ros.bag import qos as bag_qos
from dpm_ros.nodes.bag_recorder import excluded, message_class, rclpy_profile
from dpm_ros.nodes.errors import NodeConfigError
from dpm_ros.nodes.lifecycle import run_node
from dpm_ros.nodes.messages import clock_msg, sec_to_ns
from dpm_ros.nodes.params import STR_ARRAY, NodeParams, ParamSpec
from dpm_ros.nodes.topics import CLOCK_QOS, TOPIC_CLOCK

NODE_NAME = "bag_player"
WAIT_LOG_PERIOD_S = 5.0

USAGE = """\
usage: bag_player [--ros-args -p bag:=DIR --params-file config/bag_player.yaml -p name:=value ...]

Publishes a bag (rosbag2 MCAP directory or .mcap file) with its original timing.
Parameters: bag, rate, start_offset [s], loop, topics, exclude, remap (from:=to), publish_clock,
clock_rate [Hz], wait_for_subscribers (count), wait_timeout [s], qos_depth, ack_timeout [s].
Exits 0 at the end of the bag (unless loop).
"""

SPECS = (
    ParamSpec("bag", "", "bag directory (or .mcap file) to play; empty: wait until it is set (once)"),
    ParamSpec("rate", 1.0, "playback speed factor (2: twice as fast)", lo=0.0, hi=1e6, lo_open=True,
              dynamic=False),
    ParamSpec("start_offset", 0.0, "skip this much of the bag's start", lo=0.0, hi=1e9, unit="s",
              dynamic=False),
    ParamSpec("loop", False, "start over at the end (runs until stopped)", dynamic=False),
    ParamSpec("topics", [], "topics to play (empty: all)", kind=STR_ARRAY, dynamic=False),
    ParamSpec("exclude", [], "topics not to play: exact names or glob patterns", kind=STR_ARRAY,
              dynamic=False),
    ParamSpec("remap", [], "topic renames, each from:=to (absolute names)", kind=STR_ARRAY, dynamic=False),
    ParamSpec("publish_clock", False, "publish /clock from the bag's time (instead of its /clock topic)",
              dynamic=False),
    ParamSpec("clock_rate", 40.0, "/clock messages per wall second with publish_clock", lo=0.0, hi=10000.0,
              lo_open=True, unit="Hz", dynamic=False),
    ParamSpec("wait_for_subscribers", 0, "start once every publisher has this many subscribers", lo=0,
              hi=1000, dynamic=False),
    ParamSpec("wait_timeout", 0.0, "give up waiting for subscribers after this long and play anyway "
              "(0: wait forever)", lo=0.0, hi=1e6, unit="s", dynamic=False),
    ParamSpec("qos_depth", 100, "history depth of the publishers", lo=1, hi=1_000_000, dynamic=False),
    ParamSpec("ack_timeout", 5.0, "at the end, wait up to this long until reliable subscribers "
              "acknowledged every message (Fast DDS acknowledges on its 3 s heartbeat; 0: exit at once)",
              lo=0.0, hi=3600.0, unit="s", dynamic=False),
)


def parse_remaps(rules: list[str]) -> dict[str, str]:
    """``["/a:=/b", ...]`` -> ``{"/a": "/b"}``; NodeConfigError on a malformed rule."""
    out = {}
    for rule in rules:
        src, sep, dst = rule.partition(":=")
        if not sep or not src.strip() or not dst.strip():
            raise NodeConfigError(f"remap rule {rule!r} is not of the form from:=to")
        out[src.strip()] = dst.strip()
    return out


class BagPlayer(Node):
    """See the module docstring."""

    NODE_NAME = NODE_NAME

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._ready = False
        self.bag: BagReader | None = None
        self.pubs: dict[str, Any] = {}
        self.clock_pub: Any = None
        self.params = NodeParams(self, SPECS, extra_check=self._check_param)
        p = self.params
        self.rate = p["rate"]
        self.loop = p["loop"]
        self.publish_clock = p["publish_clock"]
        self.clock_period = 1.0 / p["clock_rate"]
        self.wait_count = p["wait_for_subscribers"]
        self.wait_timeout = p["wait_timeout"]
        self.ack_timeout = p["ack_timeout"]
        self.remaps = parse_remaps(p["remap"])
        self.finished = Future()
        self.exit_code = 0
        self.published = 0
        self.loops = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._start_timer: Any = None
        if p["bag"]:
            self._load(p["bag"])
        else:
            self.get_logger().info("no bag given: waiting for one (-p bag:=DIR, or "
                                   f"`ros2 param set {self.get_fully_qualified_name()} bag DIR`)")
        self._ready = True

    def _check_param(self, name: str, value: Any) -> str | None:
        """A bag set at run time is loaded here, so a bad one is refused with the reason."""
        if name != "bag" or not self._ready:
            return None
        if self.bag is not None:
            return f"bag cannot change once {self.bag.path} is loaded"
        if not isinstance(value, str) or not value:
            return "bag must be a bag directory or .mcap file"
        try:
            self._load(value)
        except NodeConfigError as err:
            return str(err)
        return None

    def _load(self, path: str) -> None:
        try:
            bag = BagReader(path).open()
        except BagError as err:
            raise NodeConfigError(str(err)) from None
        self.bag = bag
        try:
            self._setup(self.params, self.remaps)
        except BaseException:
            for pub in [*self.pubs.values(), *([self.clock_pub] if self.clock_pub is not None else [])]:
                self.destroy_publisher(pub)
            self.pubs, self.clock_pub = {}, None
            self.bag = None
            bag.close()
            raise
        self._wait_start = time.monotonic()
        self._last_wait_log = self._wait_start
        self._start_timer = self.create_timer(0.02, self._maybe_start)

    def _setup(self, p: NodeParams, remaps: dict[str, str]) -> None:
        bag = self.bag
        assert bag is not None
        if bag.problems:
            raise NodeConfigError(f"cannot play {bag.path}: {bag.problems[0]}")
        topics = bag.topics()
        wanted = list(p["topics"])
        unknown = [t for t in wanted if t not in topics]
        if unknown:
            raise NodeConfigError(f"topic {unknown[0]} is not in {bag.path} (it has: {', '.join(sorted(topics))})")
        names = [t for t in topics if (not wanted or t in wanted) and not excluded(t, p["exclude"])]
        if self.publish_clock and TOPIC_CLOCK in names:
            names.remove(TOPIC_CLOCK)
            self.get_logger().info("publish_clock: /clock comes from the bag's time, its /clock topic is not played")
        skipped = []
        for name in names:
            info = topics[name]
            if info.message_count == 0:
                continue
            try:
                cls = message_class(info.type)
            except NodeConfigError as err:
                skipped.append(f"{name}: {err}")
                continue
            offer = bag_qos.playback_offer(info.offered_qos_profiles, p["qos_depth"])
            target = remaps.get(name, name)
            self.pubs[name] = self.create_publisher(cls, target, rclpy_profile(offer))
        for line in skipped:
            self.get_logger().warning(f"not playing {line}")
        if not self.pubs:
            reason = skipped[0] if skipped else "no messages on the selected topics"
            raise NodeConfigError(f"nothing to play in {bag.path}: {reason}")
        self.clock_pub = (self.create_publisher(Clock, TOPIC_CLOCK, CLOCK_QOS) if self.publish_clock else None)
        readable = bag.readable
        self.t0_ns = readable.starting_time_ns + sec_to_ns(p["start_offset"])
        self.end_ns = readable.starting_time_ns + readable.duration_ns
        if self.t0_ns > self.end_ns:
            raise NodeConfigError(f"start_offset {p['start_offset']} s is past the end of the bag "
                                  f"({readable.duration_ns * 1e-9:.3f} s long)")
        self.get_logger().info(
            f"playing {bag.path}: {len(self.pubs)} topics, {readable.duration_ns * 1e-9:.3f} s at rate {self.rate:g}"
            + (f", from +{p['start_offset']:g} s" if p["start_offset"] else "") + (", loop" if self.loop else ""))

    # ---- start ---------------------------------------------------------------------------------
    def _subscribers_ready(self) -> bool:
        return all(pub.get_subscription_count() >= self.wait_count for pub in self.pubs.values())

    def _maybe_start(self) -> None:
        if self._thread is not None:
            return
        now = time.monotonic()
        if self.wait_count and not self._subscribers_ready():
            if self.wait_timeout and now - self._wait_start >= self.wait_timeout:
                self.get_logger().warning(f"no {self.wait_count} subscribers on every topic after "
                                          f"{self.wait_timeout:g} s; playing anyway")
            else:
                if now - self._last_wait_log >= WAIT_LOG_PERIOD_S:
                    self._last_wait_log = now
                    missing = [n for n, pub in self.pubs.items() if pub.get_subscription_count() < self.wait_count]
                    self.get_logger().info(f"waiting for {self.wait_count} subscribers on {', '.join(missing)}")
                return
        self._start_timer.cancel()
        if self.wait_count:
            self.get_logger().info(f"subscribers matched after {now - self._wait_start:.2f} s; playing")
        self._thread = threading.Thread(target=self._play, name="bag_player", daemon=True)
        self._thread.start()

    # ---- playback ------------------------------------------------------------------------------
    def _publish_clock(self, bag_ns: int) -> None:
        if self.clock_pub is not None:
            self.clock_pub.publish(clock_msg(max(0, int(bag_ns))))

    def _play_once(self) -> bool:
        """One pass over the bag; False when stopped."""
        t0_wall = time.monotonic()
        scale = 1e-9 / self.rate
        next_clock = t0_wall
        last_clock_ns = -1

        def bag_now(wall: float) -> int:
            return self.t0_ns + int((wall - t0_wall) * self.rate * 1e9)

        for msg in self.bag.messages(list(self.pubs), start_ns=self.t0_ns):
            due = t0_wall + (msg.log_time_ns - self.t0_ns) * scale
            while True:
                now = time.monotonic()
                if self.clock_pub is not None and now >= next_clock:
                    last_clock_ns = min(bag_now(now), msg.log_time_ns)
                    self._publish_clock(last_clock_ns)
                    next_clock = max(next_clock + self.clock_period, now)
                if now >= due:
                    break
                wait = due - now
                if self.clock_pub is not None:
                    wait = min(wait, max(0.0, next_clock - now))
                if self._stop.wait(wait):
                    return False
            if self._stop.is_set():
                return False
            if self.clock_pub is not None and msg.log_time_ns > last_clock_ns:
                last_clock_ns = msg.log_time_ns
                self._publish_clock(last_clock_ns)
            self.pubs[msg.topic].publish(msg.data)
            self.published += 1
        return not self._stop.is_set()

    def _play(self) -> None:
        try:
            while True:
                if not self._play_once():
                    return
                self.loops += 1
                if not self.loop:
                    break
            self._wait_acked()
            self.get_logger().info(f"played {self.published} messages; done")
        except BagError as err:
            self.get_logger().error(f"playback stopped: {err}")
            self.exit_code = 2
        except Exception as err:  # noqa: BLE001 - a failure in the thread must still end the process
            if not self._stop.is_set():
                self.get_logger().error(f"playback failed: {type(err).__name__}: {err}")
                self.exit_code = 1
        finally:
            if not self.finished.done():
                self.finished.set_result(self.exit_code)

    def _wait_acked(self) -> None:
        if self.ack_timeout <= 0:
            return
        deadline = time.monotonic() + self.ack_timeout
        for name, pub in self.pubs.items():
            left = deadline - time.monotonic()
            if left <= 0 or self._stop.is_set():
                return
            if not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                self.get_logger().warning(f"{name}: not every subscriber acknowledged within {self.ack_timeout:g} s")

    # ---- shutdown ------------------------------------------------------------------------------
    def destroy_node(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        if self.bag is not None:
            self.bag.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(BagPlayer, args, usage=USAGE)


if __name__ == "__main__":
    raise SystemExit(main())
