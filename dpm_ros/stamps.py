"""The stamp protocol every dpm_ros node follows on its inputs — one place, no ROS.

Each node input stream (odometry, v_des, a command topic) has a :class:`StampGate`; the node asks it
what to do with each stamp (integer ns of sim time) and acts on the :class:`Verdict`.  Guarantees:

* **Future stamps never count.**  A stamp more than ``window_ns`` ahead of the node's clock is
  refused (``FUTURE``) and never becomes the newest stamp, so it cannot make later, correct
  stamps look old.  The clock is the node's own time where it has one (sim time from ``/clock``;
  the simulator's own step time); without a clock it is the newest accepted stamp, and a stamp far
  ahead of it is accepted only once a second one confirms the new time (a forward jump costs one
  message, a single stray message costs nothing).
* **Backward jumps restart, they do not freeze.**  A stamp more than ``window_ns`` behind the newest
  one (a simulator restarted at 0, a bag loop) is a new timeline (``JUMP``): the node resets its
  histories and goes on from there.  A stamp behind by less (a late message) is ignored
  (``LATE``); with a clock, a stamp that far behind the clock is stale (``LATE``), not a jump.
* **Repeats have no side effects.**  The newest stamp again (a lockstep resend) is ``REPEAT``: the
  node replays its cached answer (:meth:`StampGate.answer` / :meth:`StampGate.cached`).
* **Bounded memory.**  :class:`StampBuffer` holds values by stamp for pairing topics, at most
  ``limit`` stamps; :func:`newest_admitted` picks the one state to answer out of a backlog, so a
  burst costs at most one answer's time, not one per queued message.

Every verdict is counted (``StampGate.counts``) for logs and diagnostics.  ``msg_docs/stamps.md``
is the user-facing description.
"""

from __future__ import annotations

from collections import Counter, OrderedDict
from collections.abc import Iterable, Iterator
from enum import Enum
from typing import Any, Generic, TypeVar

#: default window [ns]: one second of sim time (10 control periods at 10 Hz)
DEFAULT_WINDOW_NS = 1_000_000_000
#: default number of stamps a pairing buffer keeps
DEFAULT_BUFFER = 64


class Verdict(str, Enum):
    """What a node does with a stamp."""

    NEW = "new"          # newer than anything accepted: process it
    REPEAT = "repeat"    # the newest accepted stamp again: replay the cached answer, change nothing
    LATE = "late"        # older than the newest (within the window) or stale against the clock: ignore
    FUTURE = "future"    # too far ahead of the clock: refused, never held
    JUMP = "jump"        # a new timeline (time went back, or a confirmed jump ahead): reset, then process

    @property
    def admitted(self) -> bool:
        """NEW or JUMP: the stamp is processed (after a reset for JUMP)."""
        return self in (Verdict.NEW, Verdict.JUMP)


class StampGate:
    """Classifies the stamps of one input stream; see the module docstring for the rules."""

    def __init__(self, window_ns: int = DEFAULT_WINDOW_NS) -> None:
        if int(window_ns) < 0:
            raise ValueError(f"stamp window must be >= 0 ns, got {window_ns}")
        self.window_ns = int(window_ns)
        self.newest: int | None = None
        self.counts: Counter[Verdict] = Counter()
        self._candidate: int | None = None       # a refused far-ahead stamp awaiting confirmation
        self._answer: tuple[int, Any] | None = None

    def reset(self) -> None:
        """Forget the stream (the node restarted its histories); counts are kept."""
        self.newest = None
        self._candidate = None
        self._answer = None

    def check(self, ns: int, clock_ns: int | None = None, *, future_ns: int | None = None) -> Verdict:
        """The verdict for stamp ``ns``; ``clock_ns`` is the node's clock (None: it has none).

        ``future_ns`` overrides the future bound (the simulator allows 0: a command cannot answer a
        state it has not published).  NEW and JUMP make ``ns`` the newest stamp.
        """
        ns = int(ns)
        bound = self.window_ns if future_ns is None else int(future_ns)
        ref = clock_ns if clock_ns is not None else self.newest
        if ref is not None and ns > ref + bound:
            if clock_ns is None and self._candidate is not None and \
                    self._candidate <= ns <= self._candidate + self.window_ns:
                return self._accept(ns, Verdict.JUMP)        # confirmed: time really moved ahead
            if clock_ns is None:
                self._candidate = ns
            return self._count(Verdict.FUTURE)
        self._candidate = None
        if self.newest is None or ns > self.newest:
            return self._accept(ns, Verdict.NEW)
        if ns == self.newest:
            return self._count(Verdict.REPEAT)
        stale = clock_ns is not None and ns < clock_ns - self.window_ns
        if self.newest - ns > self.window_ns and not stale:
            return self._accept(ns, Verdict.JUMP)
        return self._count(Verdict.LATE)

    def _accept(self, ns: int, verdict: Verdict) -> Verdict:
        if verdict is Verdict.JUMP:
            self._answer = None
        self.newest = ns
        self._candidate = None
        return self._count(verdict)

    def _count(self, verdict: Verdict) -> Verdict:
        self.counts[verdict] += 1
        return verdict

    # ---- the cached answer of the newest stamp (replayed on REPEAT) -----------------------------
    def answer(self, ns: int, value: Any) -> None:
        """Remember ``value`` as the answer to stamp ``ns``."""
        self._answer = (int(ns), value)

    def cached(self, ns: int) -> Any:
        """The answer remembered for ``ns``, or None."""
        if self._answer is not None and self._answer[0] == int(ns):
            return self._answer[1]
        return None

    @property
    def refused(self) -> int:
        """Stamps refused as too far ahead so far."""
        return self.counts[Verdict.FUTURE]

    @property
    def jumps(self) -> int:
        return self.counts[Verdict.JUMP]


V = TypeVar("V")


class StampBuffer(Generic[V]):
    """Values by stamp, oldest dropped beyond ``limit`` (pairing two topics by stamp)."""

    def __init__(self, limit: int = DEFAULT_BUFFER) -> None:
        if int(limit) < 1:
            raise ValueError(f"buffer limit must be >= 1, got {limit}")
        self.limit = int(limit)
        self._items: OrderedDict[int, V] = OrderedDict()

    def put(self, ns: int, value: V) -> None:
        self._items[int(ns)] = value
        while len(self._items) > self.limit:
            self._items.popitem(last=False)

    def pop(self, ns: int, default: Any = None) -> V | Any:
        return self._items.pop(int(ns), default)

    def get(self, ns: int, default: Any = None) -> V | Any:
        return self._items.get(int(ns), default)

    def discard_through(self, ns: int) -> None:
        """Drop every stamp <= ``ns`` (answered: nothing older will be paired any more)."""
        for k in [k for k in self._items if k <= ns]:
            del self._items[k]

    def clear(self) -> None:
        self._items.clear()

    def __getitem__(self, ns: int) -> V:
        return self._items[int(ns)]

    def __contains__(self, ns: object) -> bool:
        return ns in self._items

    def __len__(self) -> int:
        return len(self._items)

    def __iter__(self) -> Iterator[int]:
        return iter(self._items)


T = TypeVar("T")


def newest_admitted(items: Iterable[tuple[Verdict, T]]) -> tuple[list[tuple[Verdict, T]], tuple[Verdict, T] | None]:
    """Split a backlog of (verdict, item), in arrival order, into (skipped, answer).

    The answer is the last admitted item (NEW/JUMP), else the last REPEAT (replayed), else None;
    every other admitted item is skipped — a burst is answered once, on its newest state.
    """
    items = list(items)
    admitted = [i for i, (v, _) in enumerate(items) if v.admitted]
    if admitted:
        pick = admitted[-1]
    else:
        repeats = [i for i, (v, _) in enumerate(items) if v is Verdict.REPEAT]
        if not repeats:
            return [], None
        pick = repeats[-1]
    return [items[i] for i in admitted if i != pick], items[pick]
