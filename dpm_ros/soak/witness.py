"""A second reader of the recorded topics that outlives the recorder: the soak's count of what was
published, and the controller's cycle times.

It subscribes (raw, like ``bag_recorder``, with the QoS the recorder would request) to each listed
topic as soon as it has a publisher, and keeps per topic the runs of publication sequence numbers
(:mod:`dpm_ros.bag.sequence`) and the last ``tail`` (sequence, source stamp) pairs: enough to say,
for messages the bag lacks at its end, whether they were published before or after the recorder
stopped.  It must not change what it measures: a lockstep simulator starts once its odometry
has N matched readers, and the witness must not be one of them (it would open the gate before the
recorder matched), so the soak enables it after the gate opened, and it subscribes to a topic only
once ``after`` (the recorder) has.
Runs in its own rclpy context on a thread of its own (the classic executor: MessageInfo).
"""

from __future__ import annotations

import collections
import threading
import time
from collections.abc import Sequence
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from dpm_ros.bag import qos as bag_qos
from dpm_ros.bag.sequence import SequenceTracker
from dpm_ros.nodes.bag_recorder import message_class, profile_from_rclpy, rclpy_profile

TAIL = 4000          # (seq, source stamp) pairs kept per topic: far more than a stop leaves in flight


class Witness(Node):
    """See the module docstring.  ``cycle_topic``: the controller's diagnostics (cycle_ms etc.)."""

    def __init__(self, topics: Sequence[str], cycle_topic: str = "/controller/diagnostics",
                 name: str = "dpm_ros_soak_witness", scan_period: float = 0.2, depth: int = 10000,
                 after: str = "bag_recorder", enabled: bool = True) -> None:
        self._context = Context()
        rclpy.init(args=[], context=self._context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        super().__init__(name, context=self._context)
        self.topics = list(topics)
        self.cycle_topic = cycle_topic
        self.depth = depth
        self.after = after
        self.enabled = threading.Event()
        if enabled:
            self.enabled.set()
        self.lock = threading.Lock()
        self.sequences: dict[str, SequenceTracker] = {}
        self.tails: dict[str, collections.deque] = {}
        self.counts: dict[str, int] = {}
        self.no_sequence: set[str] = set()
        #: (wall monotonic, {key: value}) of every controller status
        self.cycles: list[tuple[float, dict[str, str]]] = []
        self._subs: dict[str, Any] = {}
        self._cycle_type: Any = None
        self.create_timer(scan_period, self.discover)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name="soak-witness", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and self._context.ok():
            self._executor.spin_once(timeout_sec=0.05)

    def enable(self) -> None:
        """Start subscribing (the soak enables it once the simulator's start gate has opened)."""
        self.enabled.set()

    def discover(self) -> None:
        if not self.enabled.is_set():
            return
        for name in self.topics:
            if name in self._subs:
                continue
            pubs = self.get_publishers_info_by_topic(name)
            if not pubs:
                continue
            if self.after and not any(i.node_name == self.after for i in self.get_subscriptions_info_by_topic(name)):
                continue        # not before the recorder: a reader count must not start a simulator early
            offers = [profile_from_rclpy(i.qos_profile) for i in pubs]
            request = bag_qos.recording_request(offers, self.depth)
            cls = message_class(pubs[0].topic_type)
            with self.lock:
                self.sequences[name] = SequenceTracker()
                self.tails[name] = collections.deque(maxlen=TAIL)
                self.counts[name] = 0
            if name == self.cycle_topic:
                self._cycle_type = cls
            self._subs[name] = self.create_subscription(cls, name, self._callback(name), rclpy_profile(request),
                                                        raw=True)

    def _callback(self, name: str):
        decode = name == self.cycle_topic

        def cb(data: bytes, info: dict[str, Any]) -> None:
            seq = info.get("publication_sequence_number")
            src = int(info.get("source_timestamp") or 0)
            with self.lock:
                self.counts[name] += 1
                if seq is None:
                    self.no_sequence.add(name)
                else:
                    self.sequences[name].add(seq)
                    self.tails[name].append((int(seq), src))
            if decode:
                msg = deserialize_message(data, self._cycle_type)
                if msg.status:
                    values = {kv.key: kv.value for kv in msg.status[0].values}
                    values["_message"] = msg.status[0].message
                    with self.lock:
                        self.cycles.append((time.monotonic(), values))
        return cb

    def count(self, topic: str) -> int:
        with self.lock:
            return self.counts.get(topic, 0)

    def subscribed(self) -> set[str]:
        return set(self._subs)

    def snapshot(self) -> dict[str, dict[str, Any]]:
        """Per topic: the sequence accounting and the tail, copied under the lock."""
        with self.lock:
            return {t: {"count": self.counts[t], "sequence": self.sequences[t].to_dict(),
                        "tail": list(self.tails[t])} for t in self.sequences}

    def cycles_since(self, start: int = 0) -> list[tuple[float, dict[str, str]]]:
        with self.lock:
            return self.cycles[start:]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self._executor.remove_node(self)
        self._executor.shutdown()
        self.destroy_node()
        rclpy.try_shutdown(context=self._context)

    def __enter__(self) -> Witness:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
