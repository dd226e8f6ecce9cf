"""Is a command stream stale?  A latch with hysteresis and counted, throttled reports — no ROS.

Why: the PI called v_des stale when its newest stamp was more than ``v_des_timeout`` behind the
odometry and "back" on the next fresh v_des.  A controller whose answers lag by about the timeout
(a loaded machine, realtime) then flipped every period: 137 "stale" / "back" lines in 5 minutes,
and the integrator reset each time.  Here the stream turns stale at once (safety first) but counts
as back only after it has stayed fresh for ``hold_ns`` of stamp time, and the log lines are at most
one per ``report_every_ns`` with the episodes counted, so a flapping stream is one line with a count.
"""

from __future__ import annotations

from dataclasses import dataclass, field

STALE, BACK = "stale", "back"


@dataclass
class StaleLatch:
    """Stale when ``now - last > timeout_ns``; back once fresh (age <= timeout) for ``hold_ns``.

    Times are stamps in ns (the PI uses odometry stamps, so it is deterministic and follows sim
    time).  ``episodes`` counts the transitions to stale, ``suppressed`` the transitions whose
    report was withheld by the throttle since the last report.
    """

    timeout_ns: int
    hold_ns: int | None = None            # None: the timeout itself
    report_every_ns: int = 5_000_000_000
    stale: bool = False
    episodes: int = 0
    suppressed: int = 0
    _fresh_since: int | None = field(default=None, repr=False)
    _last_report: int | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.timeout_ns <= 0:
            raise ValueError(f"timeout must be > 0, got {self.timeout_ns} ns")
        if self.hold_ns is None:
            self.hold_ns = self.timeout_ns
        if self.hold_ns < 0 or self.report_every_ns < 0:
            raise ValueError("hold and report interval must be >= 0")

    def update(self, now_ns: int, last_ns: int) -> str | None:
        """The new state for the newest stamp ``now_ns`` and the stream's newest ``last_ns``.

        Returns ``STALE`` or ``BACK`` on a transition, else None.
        """
        age = now_ns - last_ns
        if age > self.timeout_ns:
            self._fresh_since = None
            if not self.stale:
                self.stale = True
                self.episodes += 1
                return STALE
            return None
        if not self.stale:
            return None
        if self._fresh_since is None or now_ns < self._fresh_since:   # (time went back: a new timeline)
            self._fresh_since = now_ns
        if now_ns - self._fresh_since >= self.hold_ns:
            self.stale = False
            self._fresh_since = None
            return BACK
        return None

    def report(self, transition: str | None, now_ns: int) -> str | None:
        """The counts to log with ``transition`` now, or None: at most one report per ``report_every_ns``.

        A withheld transition is counted and named in the next report (``episode 3; 4 changes not
        logged since the last report``).
        """
        if transition is None:
            return None
        if self._last_report is not None and 0 <= now_ns - self._last_report < self.report_every_ns:
            self.suppressed += 1
            return None
        self._last_report = now_ns
        text = f"episode {self.episodes}"
        if self.suppressed:
            text += f"; {self.suppressed} changes not logged since the last report"
        self.suppressed = 0
        return text
