"""Start dpm_ros nodes as separate processes and stop them again (no ros2cli / launch needed).

Each node runs in its own process group (so a signal reaches the re-executed interpreter and any
children), with one log file holding its stdout and stderr.  :class:`NodeGraph` is a context manager
that stops everything it started on exit: SIGINT to every group, wait (10 s unless told), then
SIGKILL.  Inside the block SIGINT, SIGTERM and SIGHUP to this process raise
:class:`~dpm_ros.graph.supervisor.GraphStopped` (also when the shell started it with SIGINT
ignored), and on Linux each node gets SIGTERM if this process dies, even by SIGKILL.

    with NodeGraph(env=isolated_ros_env()) as graph:   # or NodeGraph() in a test session
        sim = graph.start("vehicle_simulator", params_files=[cfg], params={"mode": "lockstep"})
        pi = graph.start("pi_controller", params={"use_sim_time": True})
        ...
    # both stopped here; graph.returncodes() has their exit statuses
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from dpm_ros.graph.env import session_env


def format_param_value(value: Any) -> str:
    """A value in the YAML syntax of ``-p name:=value``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        return repr(value)
    if isinstance(value, (list, tuple)):
        if not value:
            raise ValueError("empty lists cannot be passed as -p name:=[] (no type); leave the default")
        return "[" + ", ".join(format_param_value(v) for v in value) + "]"
    if isinstance(value, (str, os.PathLike)):
        text = os.fspath(value)
        import yaml

        if not text or yaml.safe_load(text) != text or any(ch in text for ch in ",[]{}:#"):
            return "'" + text.replace("'", "''") + "'"
        return text
    raise TypeError(f"cannot pass {value!r} as a ROS parameter")


def executable_command(executable: str) -> list[str]:
    """The console script in this interpreter's bin, else ``python -m dpm_ros.nodes.<executable>``;
    a path to a ``.py`` file runs that file with this interpreter (e.g. somebody else's simulator node)."""
    if executable.endswith(".py") and Path(executable).is_file():
        return [sys.executable, str(Path(executable).resolve())]
    script = Path(sys.prefix) / "bin" / executable
    if script.is_file() and os.access(script, os.X_OK):
        return [str(script)]
    return [sys.executable, "-m", f"dpm_ros.nodes.{executable}"]


def node_command(
    executable: str,
    *,
    name: str | None = None,
    namespace: str | None = None,
    params_files: Iterable[str | os.PathLike[str]] = (),
    params: Mapping[str, Any] | None = None,
    remaps: Mapping[str, str] | None = None,
    args: Sequence[str] = (),
    ros_args: Sequence[str] = (),
) -> list[str]:
    """argv of one node: ``<exe> [args] --ros-args [-r __node:=name] --params-file ... -p k:=v -r a:=b``."""
    cmd = [*executable_command(executable), *args, "--ros-args"]
    if name:
        cmd += ["-r", f"__node:={name}"]
    if namespace:
        cmd += ["-r", f"__ns:={namespace}"]
    for f in params_files:
        cmd += ["--params-file", os.fspath(f)]
    for key, value in (params or {}).items():
        cmd += ["-p", f"{key}:={format_param_value(value)}"]
    for src, dst in (remaps or {}).items():
        cmd += ["-r", f"{src}:={dst}"]
    cmd += list(ros_args)
    return cmd


def _default_stop_signals() -> None:
    """In the child before exec: SIGINT/SIGTERM back to their defaults.

    A shell starts background jobs (``dpm-ros up &``) with SIGINT ignored, and an ignored signal
    stays ignored across exec — the nodes would then only die by SIGKILL and a recorder could not
    finalize its bag.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGHUP, signal.SIG_DFL)
    _die_with_parent()


def _die_with_parent() -> None:
    """Linux: the node gets SIGTERM (a clean stop) when the process that started it dies, even by
    SIGKILL, so a killed supervisor leaves no node driving the car (``prctl(PR_SET_PDEATHSIG)``)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM), 0, 0, 0)   # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class NodeProcess:
    """One started node: its Popen, process group and log file."""

    def __init__(self, label: str, argv: list[str], log_path: Path, env: Mapping[str, str],
                 cwd: str | os.PathLike[str] | None = None, append: bool = False) -> None:
        self.label = label
        self.argv = argv
        self.log_path = log_path
        self.env = dict(env)
        self.cwd = cwd
        self._log = open(log_path, "ab" if append else "wb")  # noqa: SIM115 - closed in wait()/stop()
        self.popen = subprocess.Popen(
            argv, env=dict(env), cwd=cwd, stdin=subprocess.DEVNULL, stdout=self._log,
            stderr=subprocess.STDOUT, start_new_session=True, preexec_fn=_default_stop_signals,
        )
        self.pgid = self.popen.pid  # start_new_session: the child leads its own group
        self.stopped = False        # stop()/kill()/stop_all() asked it to end (a supervisor sees no death)
        self.executable = ""        # the node's executable name (NodeGraph.start sets it)

    @property
    def pid(self) -> int:
        return self.popen.pid

    @property
    def returncode(self) -> int | None:
        return self.popen.poll()

    def running(self) -> bool:
        return self.popen.poll() is None

    def send_signal(self, sig: int) -> None:
        """Signal the whole process group (ignored when it is gone)."""
        try:
            os.killpg(self.pgid, sig)
        except ProcessLookupError:
            pass

    def wait(self, timeout: float | None = None) -> int | None:
        """Exit status, or None if still running after ``timeout`` seconds."""
        try:
            rc = self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            return None
        self._reap_group()
        return rc

    def _reap_group(self) -> None:
        self.send_signal(signal.SIGKILL)  # leftovers of the group (the leader is gone already)
        if not self._log.closed:
            self._log.close()

    def stop(self, timeout: float = 10.0, sig: int = signal.SIGINT) -> int:
        """``sig`` to the group, wait up to ``timeout`` s, then SIGKILL; returns the exit status."""
        self.stopped = True
        if self.running():
            self.send_signal(sig)
        rc = self.wait(timeout)
        if rc is None:
            self.kill()
            rc = self.popen.wait()
        return rc

    def kill(self) -> int:
        """SIGKILL the group and wait."""
        self.stopped = True
        self.send_signal(signal.SIGKILL)
        rc = self.popen.wait()
        self._reap_group()
        return rc

    def log(self) -> str:
        """Everything the node printed so far."""
        try:
            return self.log_path.read_text(encoding="utf-8", errors="replace")
        except OSError:
            return ""

    def __repr__(self) -> str:
        return f"NodeProcess({self.label!r}, pid={self.pid}, rc={self.returncode})"


#: executables :meth:`NodeGraph.stop_all` stops after every other node (they record the others)
LAST_TO_STOP = ("bag_recorder",)


class NodeGraph:
    """Starts nodes as processes with one environment; a context manager that stops them all.

    ``env`` defaults to :func:`dpm_ros.graph.env.session_env`: the test session's isolated domain
    when a conftest applied one, else a freshly picked isolated domain.
    """

    def __init__(self, env: Mapping[str, str] | None = None, log_dir: str | os.PathLike[str] | None = None,
                 cwd: str | os.PathLike[str] | None = None) -> None:
        self.env = dict(session_env() if env is None else env)
        self.log_dir = Path(tempfile.mkdtemp(prefix="dpm_ros_graph_") if log_dir is None else log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.cwd = cwd
        self.processes: list[NodeProcess] = []   # the current process of each label
        self.exited: list[NodeProcess] = []      # processes replaced by respawn()
        self._signals: Any = None

    def start(self, executable: str, *, label: str | None = None, env: Mapping[str, str] | None = None,
              prefix: Sequence[str] = (), **kwargs: Any) -> NodeProcess:
        """Start ``executable`` (console script / ``dpm_ros.nodes`` module); kwargs: see :func:`node_command`.

        ``prefix``: argv put in front, a command that execs the node in place (same pid, so signals and
        the process group still reach it), e.g. ``ip netns exec <ns>`` to run it on another "host"."""
        argv = [*prefix, *node_command(executable, **kwargs)]
        base = label or kwargs.get("name") or executable
        taken = {p.label for p in self.processes}
        label, i = base, 1
        while label in taken:
            i += 1
            label = f"{base}_{i}"
        proc = NodeProcess(label, argv, self.log_dir / f"{label}.log", {**self.env, **(env or {})}, self.cwd)
        proc.executable = executable
        self.processes.append(proc)
        return proc

    def respawn(self, label: str) -> NodeProcess:
        """Start ``label``'s node again with the same argv and environment (its log file goes on);
        the exited process moves to ``exited``."""
        i, old = next((i, p) for i, p in enumerate(self.processes) if p.label == label)
        if old.running():
            raise RuntimeError(f"{label} is still running (pid {old.pid})")
        old.wait(0)
        proc = NodeProcess(label, old.argv, old.log_path, old.env, old.cwd, append=True)
        proc.executable = old.executable
        self.exited.append(old)
        self.processes[i] = proc
        return proc

    def stop_all(self, timeout: float = 10.0, sig: int = signal.SIGINT,
                 last: Iterable[str] = LAST_TO_STOP) -> dict[str, int]:
        """``sig`` to every running node, wait until ``timeout`` s, then SIGKILL the rest.

        Nodes whose executable is in ``last`` (the recorder) get ``sig`` only once the others have
        ended: what the simulator publishes on its way out still reaches the bag.  Each phase has its
        own ``timeout``."""
        late = [p for p in self.processes if p.executable in set(last)]
        out: dict[str, int] = {}
        for phase in ([p for p in self.processes if p not in late], late):
            for p in phase:
                p.stopped = True
                if p.running():
                    p.send_signal(sig)
            deadline = time.monotonic() + timeout
            for p in phase:
                rc = p.wait(max(0.0, deadline - time.monotonic()))
                if rc is None:
                    rc = p.kill()
                out[p.label] = rc
        return {p.label: out[p.label] for p in self.processes}

    def guard(self, monitor: Any, finishers: Iterable[str] = ("vehicle_simulator",)) -> Any:
        """Make ``monitor``'s waits end at once when a node of this graph dies (not a ``finishers``'
        clean exit, not a node stopped on purpose): they raise
        :class:`~dpm_ros.graph.supervisor.NodeDied` naming it and how it ended — the runners'
        (demo, experiment, collect, profile-drive) use of ``dpm-ros up``'s :class:`Supervisor`."""
        from dpm_ros.graph.supervisor import DeathWatch

        watch = DeathWatch(self, finishers)
        monitor.guard = watch.check
        return watch

    def returncodes(self) -> dict[str, int | None]:
        return {p.label: p.returncode for p in self.processes}

    def logs(self) -> dict[str, str]:
        return {p.label: p.log() for p in self.processes}

    def __enter__(self) -> NodeGraph:
        from dpm_ros.graph.supervisor import StopSignals

        # SIGINT/SIGTERM/SIGHUP to this process end the block (GraphStopped), so every node stops
        self._signals = StopSignals().install()
        return self

    def stop_received(self):
        """The stop signal this block received (a GraphStopped), or None."""
        return self._signals.stop() if self._signals is not None else None

    def check_stopped(self) -> None:
        """Raise GraphStopped if a stop signal was received in this block (for spin loops' guards)."""
        if self._signals is not None:
            self._signals.check()

    def __exit__(self, *exc: object) -> None:
        try:
            self.stop_all()
        finally:
            if self._signals is not None:
                self._signals.restore()
                self._signals = None
