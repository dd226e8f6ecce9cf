"""The stamp protocol on a node: :mod:`dpm_ros.stamps`' rules with the node's clock, log lines and counts.

The rules themselves (repeats, late and far-future stamps, time jumps, backlogs) are ROS-free in
``dpm_ros/stamps.py`` and ``msg_docs/stamps.md``; this shell feeds them the node's sim clock and says
what it refused.
"""

from __future__ import annotations

from typing import Any

from dpm_ros.nodes.messages import sec_to_ns
from dpm_ros.nodes.params import ParamSpec
from dpm_ros.stamps import StampGate, Verdict


def stamp_window_spec() -> Any:
    """The ``stamp_window`` parameter of every node that answers stamps."""
    return ParamSpec("stamp_window", 1.0, "stamps more than this ahead of the node's clock are refused; one more than "
                     "this behind the newest is a time jump back (histories restart)", lo=0.0, hi=3600.0,
                     unit="s (sim)", dynamic=False)


def node_clock_ns(node: Any) -> int | None:
    """The node's sim time [ns] when it runs on ``/clock`` and has one, else None (bound by the stamps)."""
    try:
        if not node.get_parameter("use_sim_time").value:
            return None
        clock = node.get_clock()
    except Exception:  # noqa: BLE001 - a node without the parameter has no sim clock
        return None
    if not getattr(clock, "ros_time_is_active", False):
        return None
    ns = clock.now().nanoseconds
    return ns if ns > 0 else None


class StampedInput:
    """One input topic of a node under the stamp protocol: a :class:`StampGate`, the node's clock, the log lines."""

    def __init__(self, node: Any, what: str, window_s: float) -> None:
        self.node, self.what = node, what
        self.gate = StampGate(sec_to_ns(window_s))

    def check(self, ns: int, clock_ns: Any = "node", future_ns: int | None = None) -> Verdict:
        """The gate's verdict on ``ns`` against the node's clock (or ``clock_ns``); refusals and jumps logged."""
        clock = node_clock_ns(self.node) if clock_ns == "node" else clock_ns
        prev = self.gate.newest
        verdict = self.gate.check(ns, clock, future_ns=future_ns)
        log = self.node.get_logger()
        if verdict is Verdict.FUTURE:
            ref, what = (clock, "the clock") if clock is not None else (prev, "the newest stamp")
            bound = self.gate.window_ns if future_ns is None else future_ns
            log.warning(f"refused {self.what} stamped {ns * 1e-9:.3f} s: {(ns - ref) * 1e-9:.3f} s ahead of {what} "
                        f"({ref * 1e-9:.3f} s, bound {bound * 1e-9:g} s); {self.gate.refused} refused so far",
                        throttle_duration_sec=2.0)
        elif verdict is Verdict.JUMP:
            how = "went back" if prev is not None and ns < prev else "jumped ahead"
            log.warning(f"time {how}: {self.what} stamped {ns * 1e-9:.3f} s after {(prev or 0) * 1e-9:.3f} s; "
                        f"histories restarted ({self.gate.jumps} so far)", throttle_duration_sec=2.0)
        return verdict


def take_queued(sub: Any, limit: int = 1000) -> list[Any]:
    """The messages already waiting in ``sub``'s reader, taken now (oldest first, at most ``limit``).

    A node answering only its newest state drains its backlog this way; the executor then finds
    nothing more to deliver for them.
    """
    out: list[Any] = []
    for _ in range(limit):
        with sub.handle:
            taken = sub.handle.take_message(sub.msg_type, sub.raw)
        if taken is None:
            break
        out.append(taken[0])
    return out
