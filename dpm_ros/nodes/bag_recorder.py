"""bag_recorder: records topics of the ROS graph into a rosbag2-compatible MCAP bag.

The ROS shell of :class:`dpm_ros.bag.BagWriter`.  It records the listed ``topics`` (or, when the
list is empty, every topic of the graph) minus ``exclude``; a scan of the graph every
``discovery_period`` seconds picks up topics that appear later.  For each topic the type, the
publishers' offered QoS and the type hash come from ``get_publishers_info_by_topic()``, and the
message definition from the installed ``.msg`` files.  Messages are taken as raw CDR
(``raw=True``): no deserialization, the bytes in the bag are the bytes on the wire.

Subscriptions are keep-last ``queue_depth`` (default 1000), reliable when every publisher offers
reliable (a reliable reader never matches a best-effort writer), else best effort, and
transient-local when every publisher offers it (latched messages are recorded too).

Times: ``log_time`` is the reception time -- the DDS reception stamp (system clock) or, with
``use_sim_time``, the node's clock (``/clock``) when the message is taken; ``publish_time`` is the
sender's source timestamp.  (rosbag2 does the same.)

Each callback drains every message queued on its subscription (``take_message`` until empty), so a
burst costs one executor wake-up, not one per message; MessageInfo needs rclpy's classic executor
(the EventsExecutor of rclpy 7.1 cannot deliver it), which :func:`main` selects.

Every message's DDS publication sequence number goes into the MCAP record's ``sequence`` field
(the MCAP spec's "counter assigned by the publisher"): a gap in it is a message DDS lost before the
recorder got it, logged at once (:mod:`dpm_ros.bag.sequence`).  At the stop the per-topic
accounting -- received, written, subscription time, sequence runs and gaps, the largest write
time and the largest delay from reception to write -- goes into ``metadata.yaml``'s
``custom_data`` under ``dpm_ros.recorder`` (JSON), for ``dpm-ros bench soak|recorder``.

SIGINT/SIGTERM: the queues are drained once more -- and again until nothing new arrived for 0.1 s
(at most 0.5 s: the messages other nodes published just before the same signal are in flight) --,
the MCAP file and ``metadata.yaml`` are finalized, and "received vs written" is logged per topic.
SIGKILL: every completed chunk is on
disk (chunks are written unbuffered as they fill, and every ``flush_period`` seconds);
``dpm-ros bag repair DIR`` restores the summary and ``metadata.yaml``.
"""

from __future__ import annotations

import datetime as dt
import fnmatch
import importlib
import json
import os
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

from dpm_ros.bag import BagError, BagWriter
from dpm_ros.bag import qos as bag_qos
from dpm_ros.bag.schema import full_type_name, message_definition
from dpm_ros.bag.sequence import SequenceTracker
from dpm_ros.bag.writer import COMPRESSIONS, DEFAULT_CHUNK_SIZE
from dpm_ros.nodes.errors import NodeConfigError
from dpm_ros.nodes.lifecycle import run_node
from dpm_ros.nodes.messages import sec_to_ns
from dpm_ros.nodes.params import STR_ARRAY, NodeParams, ParamSpec

NODE_NAME = "bag_recorder"
ERROR_LOG_EVERY = 1000  # a failing write is logged the first time and then every this many
STOP_DRAIN_S = 0.5     # [s] at the stop, keep taking messages in flight until this long, or ...
STOP_QUIET_S = 0.1     # ... until nothing arrived for this long (the others stop at the same signal)
STATS_KEY = "dpm_ros.recorder"  # custom_data key of the recorder's accounting (JSON), see the docstring

USAGE = """\
usage: bag_recorder [--ros-args --params-file config/bag_recorder.yaml -p name:=value ...]

Records topics into a rosbag2 MCAP bag directory (metadata.yaml v9 + <dir>_<n>.mcap).
Parameters: output (bag directory, must not exist or be empty; default rosbag2_<date>-<time>),
topics (names; empty: all), exclude (names or glob patterns), include_hidden, compression
(none|zstd|lz4), chunk_size [bytes], max_bag_size [bytes, 0: no split], max_bag_duration
[s, 0: no split], discovery_period [s], flush_period [s], queue_depth, use_sim_time.
SIGINT/SIGTERM finalize the bag; after SIGKILL run `dpm-ros bag repair DIR`.
"""

SPECS = (
    ParamSpec("output", "", "bag directory to create (empty: rosbag2_<date>-<time> in the working "
              "directory); an existing non-empty directory is refused", dynamic=False),
    ParamSpec("topics", [], "topics to record (relative names resolve in the node's namespace); "
              "empty: every topic of the graph", kind=STR_ARRAY, dynamic=False),
    ParamSpec("exclude", [], "topics not to record: exact names or glob patterns (/ground_truth/*)",
              kind=STR_ARRAY, dynamic=False),
    ParamSpec("include_hidden", False, "with topics empty, also record hidden topics (a name part "
              "starting with _)", dynamic=False),
    ParamSpec("compression", "none", "MCAP chunk compression", choices=tuple(COMPRESSIONS), dynamic=False),
    ParamSpec("chunk_size", DEFAULT_CHUNK_SIZE, "uncompressed bytes per MCAP chunk", lo=1, hi=2**31,
              unit="bytes", dynamic=False),
    ParamSpec("max_bag_size", 0, "start a new file after this many bytes (0: never)", lo=0, hi=2**62,
              unit="bytes", dynamic=False),
    ParamSpec("max_bag_duration", 0.0, "start a new file after this much log time (0: never)", lo=0.0,
              hi=1e9, unit="s", dynamic=False),
    ParamSpec("discovery_period", 0.5, "period of the graph scan that picks up new topics", lo=0.01,
              hi=3600.0, unit="s", dynamic=False),
    ParamSpec("flush_period", 1.0, "write the chunk in progress at least this often, bounding what a "
              "SIGKILL loses (0: only when chunks fill)", lo=0.0, hi=3600.0, unit="s", dynamic=False),
    ParamSpec("queue_depth", 1000, "history depth of each subscription", lo=1, hi=1_000_000, dynamic=False),
)


# ---- rclpy <-> dpm_ros.bag.qos ---------------------------------------------------------------------
def _policy_name(policy: Any) -> str:
    return str(getattr(policy, "name", policy)).lower()


def profile_from_rclpy(q: QoSProfile) -> bag_qos.QosProfile:
    """An offered rclpy QoS profile (e.g. ``TopicEndpointInfo.qos_profile``) as a bag profile."""
    return bag_qos.QosProfile(
        history=_policy_name(q.history),
        depth=int(q.depth),
        reliability=_policy_name(q.reliability),
        durability=_policy_name(q.durability),
        deadline_ns=int(q.deadline.nanoseconds),
        lifespan_ns=int(q.lifespan.nanoseconds),
        liveliness=_policy_name(q.liveliness),
        liveliness_lease_duration_ns=int(q.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions),
    )


def rclpy_profile(p: bag_qos.QosProfile) -> QoSProfile:
    """A bag profile as an rclpy QoSProfile (for creating publishers and subscriptions)."""
    history = HistoryPolicy[p.history.upper()]
    if history == HistoryPolicy.UNKNOWN:
        history = HistoryPolicy.KEEP_LAST
    liveliness = p.liveliness.upper()
    if liveliness == "MANUAL_BY_NODE":  # deprecated in rmw, absent from rclpy
        liveliness = "AUTOMATIC"
    return QoSProfile(
        history=history,
        depth=max(1, int(p.depth)),
        reliability=ReliabilityPolicy[p.reliability.upper()],
        durability=DurabilityPolicy[p.durability.upper()],
        deadline=Duration(nanoseconds=p.deadline_ns),
        lifespan=Duration(nanoseconds=p.lifespan_ns),
        liveliness=LivelinessPolicy[liveliness],
        liveliness_lease_duration=Duration(nanoseconds=p.liveliness_lease_duration_ns),
        avoid_ros_namespace_conventions=p.avoid_ros_namespace_conventions,
    )


def message_class(type_name: str) -> type:
    """The Python class of ``pkg/msg/Type``; NodeConfigError when it is not installed."""
    full = full_type_name(type_name)
    pkg, _, name = full.split("/")
    try:
        module = importlib.import_module(f"{pkg}.msg")
        return getattr(module, name)
    except (ImportError, AttributeError):
        raise NodeConfigError(f"message type {full} is not installed (no Python module {pkg}.msg."
                              f"{name})") from None


def type_hash_text(info: Any) -> str:
    h = getattr(info, "topic_type_hash", None)
    if h is None or getattr(h, "version", 0) < 1:
        return ""
    return str(h)


# ---- topic selection (pure) -------------------------------------------------------------------------
def is_hidden(topic: str) -> bool:
    return any(part.startswith("_") for part in topic.split("/") if part)


def excluded(topic: str, patterns: Iterable[str]) -> bool:
    return any(topic == p or fnmatch.fnmatchcase(topic, p) for p in patterns)


def select_topics(graph: Iterable[tuple[str, Sequence[str]]], wanted: Sequence[str], exclude: Sequence[str],
                  include_hidden: bool = False) -> dict[str, list[str]]:
    """Topics of ``graph`` (name, types) to record: ``wanted`` (all when empty) minus ``exclude``."""
    out: dict[str, list[str]] = {}
    want = set(wanted)
    for name, types in graph:
        if want and name not in want:
            continue
        if not want and not include_hidden and is_hidden(name):
            continue
        if excluded(name, exclude):
            continue
        out[name] = list(types)
    return out


def default_output(now: dt.datetime | None = None) -> str:
    """rosbag2's default bag name: ``rosbag2_YYYY_MM_DD-HH_MM_SS``."""
    return (now or dt.datetime.now()).strftime("rosbag2_%Y_%m_%d-%H_%M_%S")


class BagRecorder(Node):
    """See the module docstring."""

    NODE_NAME = NODE_NAME

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = NodeParams(self, SPECS)
        p = self.params
        self.use_sim_time = bool(self.get_parameter("use_sim_time").value)
        self.wanted = [self.resolve_topic_name(t) for t in p["topics"]]
        self.exclude = [t if any(ch in t for ch in "*?[") else self.resolve_topic_name(t) for t in p["exclude"]]
        self.include_hidden = p["include_hidden"]
        self.queue_depth = p["queue_depth"]
        output = Path(p["output"] or default_output()).expanduser()
        try:
            self.writer = BagWriter(output, compression=p["compression"], chunk_size=p["chunk_size"],
                                    max_bag_size=p["max_bag_size"],
                                    max_bag_duration_ns=sec_to_ns(p["max_bag_duration"])).open()
        except BagError as err:
            raise NodeConfigError(str(err)) from None
        self.output = output
        self.received: dict[str, int] = {}
        self.written: dict[str, int] = {}
        self.sequences: dict[str, SequenceTracker] = {}
        self.lost: dict[str, int] = {}               # sequence gaps: lost before they reached the recorder
        self.subscribed_ns: dict[str, int] = {}      # [ns, system clock] when each subscription was made
        self.max_write_ns: dict[str, int] = {}       # longest BagWriter.write of one message
        self.max_delay_ns: dict[str, int] = {}       # longest DDS reception -> written (queueing in the node)
        self.stop_requested_ns = 0                  # [ns, system clock] the stop began (SIGINT seen)
        self.stopped_ns = 0
        self._subs: dict[str, Any] = {}
        self._skipped: dict[str, str] = {}  # topic -> reason, logged once
        self._write_errors = 0
        self._warned_no_clock = False
        self._closed = False
        self._timers = [self.create_timer(p["discovery_period"], self.discover)]
        if p["flush_period"] > 0:
            self._timers.append(self.create_timer(p["flush_period"], self._flush))
        what = ", ".join(self.wanted) if self.wanted else "all topics"
        if self.exclude:
            what += f" except {', '.join(self.exclude)}"
        self.get_logger().info(f"recording {what} to {output} (compression {p['compression']}, "
                               f"log time: {'sim time' if self.use_sim_time else 'reception time'})")
        self.discover()

    # ---- discovery ----------------------------------------------------------------------------
    def discover(self) -> None:
        """Subscribe to every selected topic that has publishers and is not recorded yet."""
        if self._closed:
            return
        graph = self.get_topic_names_and_types()
        for name, types in select_topics(graph, self.wanted, self.exclude, self.include_hidden).items():
            if name in self._subs or name in self._skipped:
                continue
            pubs = self.get_publishers_info_by_topic(name)
            if not pubs:
                continue  # only subscribers so far: the offered QoS is unknown, wait for a publisher
            kinds = sorted({i.topic_type for i in pubs} | set(types))
            if len(kinds) != 1:
                self._skip(name, f"it has several types ({', '.join(kinds)})")
                continue
            try:
                self._subscribe(name, kinds[0], pubs)
            except (NodeConfigError, BagError) as err:
                self._skip(name, str(err))

    def _skip(self, name: str, reason: str) -> None:
        self._skipped[name] = reason
        self.get_logger().warning(f"not recording {name}: {reason}")

    def _subscribe(self, name: str, type_name: str, pubs: Sequence[Any]) -> None:
        msg_cls = message_class(type_name)
        offers = [profile_from_rclpy(i.qos_profile) for i in pubs]
        type_hash = next((h for h in (type_hash_text(i) for i in pubs) if h), "")
        self.writer.add_topic(name, type_name, offers, type_hash, message_definition(type_name))
        request = bag_qos.recording_request(offers, self.queue_depth)
        self.received[name] = 0
        self.written[name] = 0
        self.sequences[name] = SequenceTracker()
        self.lost[name] = 0
        self.max_write_ns[name] = 0
        self.max_delay_ns[name] = 0
        self.subscribed_ns[name] = time.time_ns()
        holder: list[Any] = []

        def callback(data: bytes, info: dict[str, Any]) -> None:
            self._record(name, data, info)
            self._drain(name, holder[0])

        sub = self.create_subscription(msg_cls, name, callback, rclpy_profile(request), raw=True)
        holder.append(sub)
        self._subs[name] = sub
        self.get_logger().info(f"subscribed to {name} ({full_type_name(type_name)}, {request.reliability}, "
                               f"{request.durability}, {len(pubs)} publisher{'s' if len(pubs) != 1 else ''})")

    # ---- recording ----------------------------------------------------------------------------
    def _record(self, topic: str, data: bytes, info: dict[str, Any] | None) -> None:
        self.received[topic] += 1
        info = info or {}
        received = int(info.get("received_timestamp") or 0)
        log_ns = self.get_clock().now().nanoseconds if self.use_sim_time or not received else received
        if not log_ns and not self._warned_no_clock:
            self._warned_no_clock = True
            self.get_logger().warning("use_sim_time and no /clock yet: messages are logged at time 0")
        pub_ns = int(info.get("source_timestamp") or 0) or log_ns
        seq = info.get("publication_sequence_number")
        if seq is not None:
            skipped = self.sequences[topic].add(seq)
            if skipped:
                self.lost[topic] += skipped
                self.get_logger().error(f"{topic}: {skipped} message{'s' if skipped != 1 else ''} lost before "
                                        f"reaching the recorder (publication sequence {seq - skipped - 1} -> {seq}; "
                                        f"{self.lost[topic]} so far)", throttle_duration_sec=5.0)
        t0 = time.perf_counter_ns()
        try:
            self.writer.write(topic, data, log_ns, pub_ns, sequence=seq)
        except (BagError, OSError) as err:
            self._write_errors += 1
            if self._write_errors % ERROR_LOG_EVERY == 1:
                self.get_logger().error(f"cannot write a message of {topic} ({self._write_errors} failed "
                                        f"so far): {err}")
            return
        done = time.perf_counter_ns()
        self.max_write_ns[topic] = max(self.max_write_ns[topic], done - t0)
        if received:
            self.max_delay_ns[topic] = max(self.max_delay_ns[topic], time.time_ns() - received)
        self.written[topic] += 1

    def _drain(self, topic: str, sub: Any) -> None:
        """Take and record everything still queued on ``sub``."""
        with sub.handle:
            while True:
                taken = sub.handle.take_message(sub.msg_type, True)
                if taken is None:
                    return
                self._record(topic, taken[0], taken[1])

    def _drain_all(self) -> int:
        """Drain every subscription; returns how many messages that took."""
        before = sum(self.received.values())
        for topic, sub in list(self._subs.items()):
            try:
                self._drain(topic, sub)
            except Exception:  # noqa: BLE001 - shutting down: the context may be gone already
                continue
        return sum(self.received.values()) - before

    def _drain_in_flight(self) -> None:
        """At the stop: drain, then keep draining what is still in flight (messages the other nodes
        published just before the same SIGINT) until ``STOP_QUIET_S`` pass with nothing new, at most
        ``STOP_DRAIN_S``."""
        self._drain_all()
        t0 = quiet_since = time.monotonic()
        while (now := time.monotonic()) - t0 < STOP_DRAIN_S and now - quiet_since < STOP_QUIET_S:
            time.sleep(0.01)
            if self._drain_all():
                quiet_since = time.monotonic()

    def _flush(self) -> None:
        if self._closed:
            return
        try:
            self.writer.flush()
        except (BagError, OSError) as err:
            self.get_logger().error(f"cannot flush {self.writer.current_file}: {err}")

    # ---- shutdown -----------------------------------------------------------------------------
    def close_bag(self) -> None:
        """Drain the queues, finalize the bag and log received vs written per topic (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self.stop_requested_ns = time.time_ns()
        for t in self._timers:
            t.cancel()
        self._drain_in_flight()
        self.stopped_ns = time.time_ns()
        log = self.get_logger()
        self.writer.custom_data[STATS_KEY] = json.dumps(self.stats())
        try:
            self.writer.close()
        except (BagError, OSError) as err:
            log.error(f"cannot finalize {self.output}: {err}; run `dpm-ros bag repair {self.output}`")
        total_r = sum(self.received.values())
        total_w = sum(self.written.values())
        for topic in sorted(self.received):
            r, w = self.received[topic], self.written[topic]
            line = f"{topic}: received {r}, written {w}" + (f", {self.lost[topic]} LOST before reception "
                                                             "(sequence gaps)" if self.lost[topic] else "")
            # two call sites: rclpy refuses one call site logging at two severities (ValueError)
            if r == w and not self.lost[topic]:
                log.info(line)
            else:
                log.error(line + ("" if r == w else f" ({r - w} NOT written)"))
        for topic in self.wanted:
            if topic not in self.received:
                reason = self._skipped.get(topic, "no publisher appeared")
                log.warning(f"{topic}: nothing recorded ({reason})")
        files = len(self.writer.metadata().files)
        summary = (f"recorded {total_w} messages on {len(self.received)} topics to {self.output} "
                   f"({files} file{'s' if files != 1 else ''})")
        if total_r == total_w:
            log.info(summary + "; every received message was written")
        else:
            log.error(summary + f"; {total_r - total_w} received messages were NOT written")

    def stats(self) -> dict[str, Any]:
        """The accounting stored in ``custom_data[STATS_KEY]``: per topic and the stop time [ns]."""
        return {"stop_requested_ns": self.stop_requested_ns, "stopped_ns": self.stopped_ns, "topics": {t: {
            "received": self.received[t], "written": self.written[t], "lost": self.lost[t],
            "subscribed_ns": self.subscribed_ns[t], "max_write_ms": self.max_write_ns[t] * 1e-6,
            "max_delay_ms": self.max_delay_ns[t] * 1e-6, "sequence": self.sequences[t].to_dict()}
            for t in sorted(self.received)}}

    def destroy_node(self) -> None:
        self.close_bag()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    # MessageInfo (reception and source stamps) needs rclpy's classic executor, see the docstring
    os.environ["DPM_ROS_EXECUTOR"] = "single"
    # no stop watchdog: the stop finalizes the bag (summary, metadata) and must not be cut short
    return run_node(BagRecorder, args, usage=USAGE, hard_stop_s=None)


if __name__ == "__main__":
    raise SystemExit(main())
