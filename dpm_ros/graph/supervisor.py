"""Supervising a node graph without ROS: stop signals, how a node ended, and respawn with a limit.

``dpm-ros up`` (and every runner that uses :class:`~dpm_ros.graph.processes.NodeGraph`) owns the
nodes it starts: a stop signal to it stops them all, and a node that dies is reported by name and
exit (code or signal) and started again per a :class:`RespawnPolicy` — as launch_ros's
``respawn``/``respawn_delay`` do, but with a limit.  While a node is down the car is not driven:
our simulator's ``command_timeout`` brakes it (failsafe braking), and in lockstep it steps only
every ``lockstep_timeout`` until commands come back.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class GraphStopped(KeyboardInterrupt):
    """A stop signal reached the supervising process; ``signum`` says which."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def exit_status(self) -> int:
        """The shell's convention for a process ended by this signal (130, 143, 129)."""
        return 128 + self.signum


class StopSignals:
    """SIGINT, SIGTERM and SIGHUP raise :class:`GraphStopped` once (later ones during the stop are
    only counted), also when the process was started with SIGINT ignored (``cmd &`` in a script).
    A SIGHUP that is ignored at start stays ignored: that is what ``nohup`` asks for.

    Installed only on the main thread (elsewhere Python cannot install handlers: a no-op).

    The raise can land inside a C++ call (rclpy's pybind11 turns it into an unrelated RuntimeError,
    or a callback swallows it), so loops also call :meth:`check` and runners ask :meth:`stop` after
    any exception: once a signal was received, the stop is what happened."""

    def __init__(self) -> None:
        self.received: list[int] = []
        self._previous: dict[int, Any] = {}

    def __call__(self, signum: int, frame: Any) -> None:
        self.received.append(signum)
        if len(self.received) == 1:
            raise GraphStopped(signum)

    def stop(self) -> GraphStopped | None:
        """The first stop signal received, as the exception it raised; None before any."""
        return GraphStopped(self.received[0]) if self.received else None

    def check(self) -> None:
        """Raise :class:`GraphStopped` again if a stop signal was received (its first raise may have
        been lost in a C++ frame)."""
        stop = self.stop()
        if stop is not None:
            raise stop

    def install(self) -> StopSignals:
        if threading.current_thread() is not threading.main_thread():
            return self
        for sig in STOP_SIGNALS:
            if sig == signal.SIGHUP and signal.getsignal(sig) == signal.SIG_IGN:
                continue                                   # nohup
            self._previous[sig] = signal.signal(sig, self)
        return self

    def restore(self) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
        self._previous.clear()


def describe_exit(rc: int | None) -> str:
    """``rc`` of a Popen in words: 'exit code 1', 'killed by SIGKILL', 'exited cleanly (0)'."""
    if rc is None:
        return "still running"
    if rc < 0:
        try:
            return f"killed by {signal.Signals(-rc).name}"
        except ValueError:
            return f"killed by signal {-rc}"
    return "exited cleanly (0)" if rc == 0 else f"exit code {rc}"


@dataclass(frozen=True)
class RespawnPolicy:
    """Which nodes come back after they die, how often at most, and after how long.

    ``nodes``: labels to respawn (the simulator is the car and the recorder's bag would not go on:
    neither is respawned by default); ``max_restarts``: per node over the whole run, then the graph
    stops with an error; ``delay``: wall seconds before the restart (launch_ros ``respawn_delay``)."""

    nodes: tuple[str, ...] = ("pi_controller", "dpm_estimator", "smppi_controller")
    max_restarts: int = 3
    delay: float = 1.0

    def __post_init__(self) -> None:
        if isinstance(self.max_restarts, bool) or not isinstance(self.max_restarts, int) or not 0 <= self.max_restarts <= 1000:
            raise ValueError(f"respawn max_restarts must be an integer in [0, 1000], got {self.max_restarts!r}")
        if not isinstance(self.delay, (int, float)) or isinstance(self.delay, bool) or not 0.0 <= float(self.delay) <= 3600.0:
            raise ValueError(f"respawn delay must be in [0, 3600] s, got {self.delay!r}")

    @classmethod
    def from_config(cls, doc: Any) -> RespawnPolicy:
        """From up.yaml's ``respawn:`` block ({enabled, nodes, max_restarts, delay}); false = off."""
        if doc is None or doc is True:
            return cls()
        if doc is False:
            return cls(nodes=())
        if not isinstance(doc, dict):
            raise ValueError(f"respawn must be a mapping {{enabled, nodes, max_restarts, delay}}, got {doc!r}")
        unknown = set(doc) - {"enabled", "nodes", "max_restarts", "delay"}
        if unknown:
            raise ValueError(f"respawn: unknown keys {sorted(unknown)} (known: enabled, nodes, max_restarts, delay)")
        nodes = doc.get("nodes", cls.nodes)
        if isinstance(nodes, str) or not all(isinstance(n, str) for n in nodes or ()):
            raise ValueError(f"respawn nodes must be a list of node names, got {nodes!r}")
        if doc.get("enabled", True) is False:
            nodes = ()
        return cls(nodes=tuple(nodes or ()), max_restarts=doc.get("max_restarts", cls.max_restarts),
                   delay=doc.get("delay", cls.delay))

    def describe(self) -> str:
        if not self.nodes or not self.max_restarts:
            return "respawn off"
        return f"respawn {', '.join(self.nodes)} up to {self.max_restarts}× after {self.delay:g} s"


class Supervisor:
    """Watches a NodeGraph: reports each death by name and exit, respawns per ``policy``.

    ``poll()`` is called from the supervising loop; it returns why the graph must end (a node that
    died and is not respawned, or the respawn limit), else None.  ``finishers``: labels whose clean
    exit (0) is the normal end of a run (the simulator's ``max_duration``).
    """

    def __init__(self, graph: Any, policy: RespawnPolicy, *, say: Callable[[str], None] = print,
                 finishers: Iterable[str] = (), clock: Callable[[], float] = time.monotonic) -> None:
        self.graph = graph
        self.policy = policy
        self.say = say
        self.finishers = set(finishers)
        self.clock = clock
        self.restarts: dict[str, int] = {}
        self.pending: dict[str, float] = {}       # label -> when to restart
        self.respawned: list[tuple[str, float]] = []   # (label, clock) of each restart
        self.finished: str | None = None

    def poll(self) -> str | None:
        now = self.clock()
        for proc in list(self.graph.processes):
            rc = proc.returncode
            if rc is None or proc.label in self.pending or getattr(proc, "stopped", False):   # stopped on purpose
                continue
            if proc.label in self.finishers and rc == 0:
                self.finished = proc.label
                return None
            how = describe_exit(rc)
            done = self.restarts.get(proc.label, 0)
            if proc.label not in self.policy.nodes or done >= self.policy.max_restarts:
                why = ("not respawned" if proc.label not in self.policy.nodes
                       else f"respawn limit {self.policy.max_restarts} reached")
                return f"node {proc.label} (pid {proc.pid}) died: {how}; {why}; log {proc.log_path}"
            self.say(f"up: node {proc.label} (pid {proc.pid}) died: {how}; its commands stop, so the car brakes "
                     f"(simulator command_timeout); respawn {done + 1}/{self.policy.max_restarts} in "
                     f"{self.policy.delay:g} s; log {proc.log_path}")
            self.pending[proc.label] = now + float(self.policy.delay)
        for label, when in list(self.pending.items()):
            if now >= when:
                new = self.graph.respawn(label)
                self.restarts[label] = self.restarts.get(label, 0) + 1
                del self.pending[label]
                self.respawned.append((label, now))
                self.say(f"up: {label} respawned (pid {new.pid})")
        return None


class NodeDied(RuntimeError):
    """A node of a run died and is not respawned: the message names it, how it ended, its last
    error line and its log (one line, for the CLI's ``error:`` line)."""


def last_error_line(log_path: Any, limit: int = 240) -> str:
    """The node's last ERROR line (else its last line) from its log, for a one-line report."""
    try:
        with open(log_path, "rb") as f:
            f.seek(0, 2)
            f.seek(max(0, f.tell() - 16384))
            lines = [ln.strip() for ln in f.read().decode("utf-8", "replace").splitlines() if ln.strip()]
    except OSError:
        return ""
    errors = [ln for ln in lines if "ERROR" in ln or "Error" in ln]
    line = (errors or lines or [""])[-1]
    return line if len(line) <= limit else line[: limit - 1] + "…"


class DeathWatch:
    """The graph runners' use of :class:`Supervisor` (``demo``, ``experiment``, ``collect``,
    ``profile-drive``): no respawn — a run must be one unbroken timeline — so the first node that
    dies ends the run at once with :class:`NodeDied` instead of the runner waiting out its timeout
    and then blaming the wrong thing.  ``finishers`` exit 0 at the normal end (the simulator).

        watch = DeathWatch(graph, finishers=("vehicle_simulator",))
        mon.spin_until(watch.until(lambda: len(mon.odom) > 0), timeout)   # raises NodeDied
    """

    def __init__(self, graph: Any, finishers: Iterable[str] = ("vehicle_simulator",)) -> None:
        self.supervisor = Supervisor(graph, RespawnPolicy(nodes=()), say=lambda _m: None, finishers=finishers)

    def check(self) -> None:
        """Raise :class:`NodeDied` when a node (other than a finisher's clean exit) has ended, and
        GraphStopped again when a stop signal was received."""
        check_stopped = getattr(self.supervisor.graph, "check_stopped", None)
        if check_stopped is not None:
            check_stopped()
        why = self.supervisor.poll()
        if why is None:
            return
        proc = next((p for p in self.supervisor.graph.processes if why.startswith(f"node {p.label} ")), None)
        tail = last_error_line(proc.log_path) if proc is not None else ""
        raise NodeDied(why.replace("; not respawned", "; the run stops") + (f"; last log line: {tail}" if tail else ""))

    def until(self, predicate: Callable[[], bool]) -> Callable[[], bool]:
        """``predicate`` for a spin loop that first checks every node is alive."""
        def check_then() -> bool:
            self.check()
            return predicate()
        return check_then
