"""The controller's own 10 Hz clock for realtime runs (no lockstep): a command on every tick, on time.

In lockstep the simulator waits for each answer; a realtime simulator (wall time, or its own
/clock) does not.  :class:`RealtimeLoop` is what the ``smppi_controller`` node runs with
``trigger: timer``: each tick takes the newest odometry and starts one plan on a worker thread;
the plan's command is published as soon as it is ready, if that is before the tick's deadline
(``deadline()``, called by the node a fixed fraction of the period after the tick).  Every tick
sends exactly one command: when the plan misses the deadline, when the previous plan is still
running at a tick (an **overrun**), or when no new odometry came, it is the previous plan shifted
by the ticks since it was made (its open-loop continuation), and it is counted.  No odometry for
``stale_ticks`` ticks (or none planned yet): a "stop" — v_des ramping down by ``stop_step`` per
tick and, given a ``safe_stop``, the steering of the safe stop's law from the newest measured
state (:meth:`dpm_ros.control.safe_stop.SafeStop.steering`: the cut's path curvature held, a
yaw rate beyond it damped; msg_docs/failsafe.md), else the steering held.  A late plan is never published (that
would break the rate), but it becomes the fallback.
No ROS import: the node passes in ``plan`` and ``publish``; tests drive ``tick()`` by hand.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from dpm_ros.control.safe_stop import SafeStop

log = logging.getLogger("dpm_ros.realtime")


@dataclass
class LoopStats:
    ticks: int = 0
    plans: int = 0          # plans started
    on_time: int = 0        # plans whose command went out before their deadline
    late: int = 0           # plans that missed their deadline (their command was not sent)
    deadline_misses: int = 0   # ticks whose plan was not ready by the deadline (fallback sent)
    overruns: int = 0       # ticks that found the previous plan still running (fallback sent, no new plan)
    repeats: int = 0        # ticks without new odometry (fallback sent)
    stale: int = 0          # ticks with odometry older than stale_ticks (stop sent)
    errors: int = 0         # plans that raised


@dataclass(frozen=True)
class PlanOutput:
    """What ``plan`` returns: the command now, the whole sequence (T, 2) for fallbacks, and anything else."""

    steer: float
    v_des: float
    actions: np.ndarray
    extra: Any = None


Plan = Callable[[int, Any], PlanOutput]
#: publish(stamp_ns, steer, v_des, kind, output): kind is "plan" | "fallback" | "stop"; output None unless "plan"
Publish = Callable[[int, float, float, str, "PlanOutput | None"], None]


class RealtimeLoop:
    def __init__(self, plan: Plan, publish: Publish, stale_ticks: int = 5, stop_step: float = math.inf,
                 safe_stop: SafeStop | None = None, dt: float = 0.1) -> None:
        """``stop_step`` [m/s per tick]: a "stop" lowers v_des from the last one sent by this much per
        tick (the safe stop's deceleration × dt, msg_docs/failsafe.md); inf = v_des 0 at once.
        ``safe_stop``: a stop steers by its law from the newest payload's ``vx``, ``vy``, ``r`` every
        ``dt`` [s] (a payload without them: the angle held); None: the steering held."""
        if stale_ticks < 1:
            raise ValueError("stale_ticks must be >= 1")
        if not stop_step > 0:
            raise ValueError("stop_step must be > 0")
        self.stop_step = float(stop_step)
        self.safe_stop = safe_stop
        self.dt = float(dt)
        self._last_v = 0.0
        self._plan, self._publish = plan, publish
        self.stale_ticks = int(stale_ticks)
        self.stats = LoopStats()
        self._lock = threading.Lock()
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="smppi_plan")
        self._future: Future | None = None
        self._tick = 0
        self._served = True        # the current tick has sent its command
        self._latest: tuple[int, Any, int] | None = None   # (stamp, payload, tick it arrived in)
        self._planned_stamp: int | None = None
        self._fallback: tuple[int, np.ndarray] | None = None   # (tick the plan started, actions)
        self._last_steer = 0.0
        self._closed = False

    # ---- inputs ---------------------------------------------------------------------------------
    def on_state(self, stamp_ns: int, payload: Any) -> None:
        """Newest odometry (older or repeated stamps are ignored)."""
        with self._lock:
            if self._latest is None or stamp_ns > self._latest[0]:
                self._latest = (int(stamp_ns), payload, self._tick)

    def restart(self) -> None:
        """A new timeline (time went back): forget the newest odometry and the fallback, so the
        next state is taken although its stamp is older (see :mod:`dpm_ros.stamps`)."""
        with self._lock:
            self._latest = None
            self._fallback = None
            self._planned_stamp = None

    def reset_plan(self) -> None:
        """Forget the fallback (e.g. after a reset of the vehicle)."""
        with self._lock:
            self._fallback = None
            self._planned_stamp = None

    # ---- the clock ------------------------------------------------------------------------------
    def tick(self) -> str:
        """One control period: returns what was done ("idle", "plan", "overrun", "repeat", "stale")."""
        with self._lock:
            if self._closed:
                return "idle"
            self._tick += 1
            tick = self._tick
            self._served = True
            self.stats.ticks += 1
            latest = self._latest
            busy = self._future is not None and not self._future.done()
        if latest is None:
            return "idle"
        stamp, payload, arrived = latest
        if tick - arrived > self.stale_ticks:
            self.stats.stale += 1
            self._send(stamp, self._stop_steer(payload), self._stop_v(), "stop", None)
            return "stale"
        if busy:
            self.stats.overruns += 1
            self._send_fallback(stamp, tick)
            return "overrun"
        if stamp == self._planned_stamp:
            self.stats.repeats += 1
            self._send_fallback(stamp, tick)
            return "repeat"
        self.stats.plans += 1
        with self._lock:
            self._planned_stamp = stamp
            self._served = False
        self._future = self._pool.submit(self._run, tick, stamp, payload)
        return "plan"

    def deadline(self) -> bool:
        """The current tick's deadline: if its plan has not sent a command yet, send the fallback now.

        Returns True when a fallback was sent."""
        with self._lock:
            if self._served or self._closed:
                return False
            self._served = True
            tick, stamp = self._tick, self._planned_stamp
            self.stats.deadline_misses += 1
        self._send_fallback(stamp, tick)
        return True

    def _run(self, tick: int, stamp: int, payload: Any) -> None:
        try:
            out = self._plan(stamp, payload)
        except Exception:  # noqa: BLE001 - a failing plan must not kill the loop; the next tick falls back
            self.stats.errors += 1
            log.exception("plan failed")
            return
        with self._lock:
            self._fallback = (tick, np.asarray(out.actions, dtype=np.float64).reshape(-1, 2))
            on_time = tick == self._tick and not self._served and not self._closed
            if on_time:
                self._served = True
                self.stats.on_time += 1
            else:
                self.stats.late += 1
        if on_time:
            self._send(stamp, out.steer, out.v_des, "plan", out)

    def _send_fallback(self, stamp: int, tick: int) -> None:
        with self._lock:
            fb = self._fallback
        if fb is None:                      # nothing planned yet: slow down, the stop's steering
            latest = self._latest
            self._send(stamp, self._stop_steer(latest[1] if latest is not None else None), self._stop_v(), "stop",
                       None)
            return
        made, actions = fb
        j = min(max(tick - made, 0), len(actions) - 1)
        self._send(stamp, float(actions[j, 0]), float(actions[j, 1]), "fallback", None)

    def _stop_v(self) -> float:
        return max(0.0, self._last_v - self.stop_step)

    def _stop_steer(self, payload: Any) -> float:
        """One period of the stop's steering: the safe stop's law on the measured state (started at
        the first stop from it and the last steering sent), or the last steering held."""
        stop = self.safe_stop
        if stop is None:
            return self._last_steer
        vx, vy, r = (float(getattr(payload, k, math.nan)) for k in ("vx", "vy", "r"))
        if not stop.active:
            stop.start(vx, vy, r, self._last_steer)
        return stop.steering(vx, vy, r, self.dt)

    def _send(self, stamp: int, steer: float, v_des: float, kind: str, out: PlanOutput | None) -> None:
        if kind != "stop" and self.safe_stop is not None:
            self.safe_stop.stop()            # a plan (or its shifted continuation) drives again
        self._last_steer = steer
        self._last_v = v_des
        self._publish(stamp, steer, v_des, kind, out)

    # ---- shutdown -------------------------------------------------------------------------------
    def close(self, wait: bool = True) -> None:
        with self._lock:
            self._closed = True
        self._pool.shutdown(wait=wait, cancel_futures=True)

    def wait_idle(self, timeout: float | None = None) -> bool:
        """Block until the running plan (if any) finished; True when idle (for tests)."""
        fut = self._future
        if fut is None:
            return True
        try:
            fut.result(timeout=timeout)
        except Exception:  # noqa: BLE001 - errors are counted in _run
            pass
        return fut.done()
