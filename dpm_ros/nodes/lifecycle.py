"""The process lifecycle of every node: start (and every start failure as one line), spin, stop, exit.

:func:`run_node` is each node module's ``main``: ``--help``, checked ROS arguments, ``prepare``,
rclpy init, the node, the executor loop, a clean stop on SIGINT/SIGTERM with a watchdog, the exit
status.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

from dpm_ros.nodes.errors import NodeConfigError, ParameterError
from dpm_ros.nodes.params import set_ros_argv


def wants_help(argv: Sequence[str]) -> bool:
    """True when ``-h``/``--help`` appears before ``--ros-args`` (ROS arguments never use them)."""
    for a in argv[1:]:
        if a == "--ros-args":
            return False
        if a in ("-h", "--help"):
            return True
    return False


SPIN_POLL_S = 0.2  # [s wall] longest time a node waits before it notices a stop request
HARD_STOP_S = 8.0  # [s wall] a node still running this long after SIGINT/SIGTERM leaves (NodeGraph waits 10)


class _StopRequest:
    """Python-level SIGINT/SIGTERM handler: records the signal, the spin loop then ends cleanly.

    rclpy's own handlers shut the context down from a separate thread, which races with the executor
    (seen here: a wait that never wakes, and a ``take_message`` failing mid-shutdown with a
    traceback).  Handling the signal on the main thread and shutting down in order avoids both.

    ``hard_stop_s``: a watchdog for a stop that hangs.  The signal also wakes a helper thread
    (``signal.set_wakeup_fd``; it works while the main thread is blocked in C++, where the Python
    handler cannot run); if the process still runs that long after the signal, it leaves with
    ``os._exit(0)`` and a line on stderr.  Seen in CI once: a PI node that had stopped driving never
    returned from its stop after SIGINT and was killed (-9), failing the run.  None: no watchdog
    (the bag recorder, whose stop finalizes a bag and must not be cut short).
    """

    def __init__(self, hard_stop_s: float | None = None) -> None:
        self.signum: int | None = None
        self.hard_stop_s = hard_stop_s
        self._previous: dict[int, Any] = {}
        self._wakeup: tuple[int, int] | None = None

    def __call__(self, signum: int, frame: Any) -> None:
        self.signum = signum

    def install(self) -> None:
        import signal

        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._previous[sig] = signal.signal(sig, self)
            except ValueError:  # not the main thread: leave signals to rclpy
                return
        if self.hard_stop_s is not None:
            self._arm_watchdog()

    def _arm_watchdog(self) -> None:
        import signal
        import threading

        r, w = os.pipe()
        os.set_blocking(w, False)
        try:
            signal.set_wakeup_fd(w, warn_on_full_buffer=False)
        except ValueError:
            os.close(r)
            os.close(w)
            return
        self._wakeup = (r, w)
        threading.Thread(target=self._watch, args=(r,), daemon=True, name="stop_watchdog").start()

    def _watch(self, fd: int) -> None:
        try:
            os.read(fd, 1)                  # blocks until a handled signal arrives, or restore() writes
        except OSError:
            return
        if self._wakeup is not None:
            time.sleep(self.hard_stop_s)
        if self._wakeup is None:            # restored: run_node got through its stop in time
            os.close(fd)
            return
        sys.stderr.write(f"dpm_ros: the node did not stop within {self.hard_stop_s:g} s of the signal; "
                         "leaving without cleanup\n")
        sys.stderr.flush()
        os._exit(0)

    def restore(self) -> None:
        import signal

        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()
        if self._wakeup is not None:        # disarm: a later signal (in-process callers) must not exit
            _, w = self._wakeup
            self._wakeup = None
            try:
                signal.set_wakeup_fd(-1)
            except ValueError:
                pass
            try:
                os.write(w, b"\0")          # wakes a watchdog still waiting for a signal
            except OSError:
                pass
            os.close(w)

    @property
    def installed(self) -> bool:
        return bool(self._previous)


def make_executor(context: Any = None) -> Any:
    """rclpy's EventsExecutor where available (several times less overhead per callback, which is
    what bounds a lockstep graph's speed), else the SingleThreadedExecutor.

    ``DPM_ROS_EXECUTOR=single`` forces the classic executor.
    """
    from rclpy.executors import SingleThreadedExecutor

    if os.environ.get("DPM_ROS_EXECUTOR", "events") != "single":
        try:
            from rclpy.experimental import EventsExecutor

            return EventsExecutor(context=context)
        except ImportError:
            pass
    return SingleThreadedExecutor(context=context)


#: Parameters rclpy declares on every node itself.
RCLPY_PARAMETERS = ("use_sim_time", "start_type_description_service")


def _early_unknown(node_cls: Any, argv: Sequence[str], name: str) -> str | None:
    """Unknown names set for the node, found before ``prepare`` (the simulator compiles for a minute
    on a fresh install) from the node module's ``SPECS``; :meth:`dpm_ros.nodes.params.NodeParams._refuse_unknown` stays
    the authority once the node exists."""
    from dpm_ros.param_sources import names_set_for, node_fqn

    specs = getattr(sys.modules.get(getattr(node_cls, "__module__", ""), None), "SPECS", None)
    if not specs:
        return None
    known = {s.name for s in specs} | set(RCLPY_PARAMETERS)
    unknown = sorted(names_set_for(argv, node_fqn(argv, name)) - known)
    if not unknown:
        return None
    return (f"unknown parameter{'s' if len(unknown) > 1 else ''} {', '.join(unknown)}; "
            f"{name} knows: {', '.join(sorted(known))}")


def _rcl_error_text(err: BaseException) -> str:
    """rcl's message without its C source locations (``..., at /project/src/parser.c:271``)."""
    import re

    text = " ".join(str(err).split())
    return re.sub(r",? at [^,]*\.c:\d+", "", text).strip()


def _param_error_text(err: BaseException) -> str:
    """The reason of a refused start value, without rclpy's 'Invalid parameter value (...)' wrapper."""
    import re

    text = " ".join(str(err).split())
    m = re.fullmatch(r"Invalid parameter value \((.*)\) for parameter\. Reason: (.*): (\S+)", text)
    if m:
        value, reason, name = m.groups()
        return reason if reason.startswith(f"{name}:") else f"{name}: {reason}"
    m = re.fullmatch(r"Trying to set parameter '(.*)' to '(.*)' of type '(\w+)', expecting type '(?:Type\.)?(\w+)': .*",
                     text)
    if m:
        name, value, got, want = m.groups()
        return f"{name}: expected a {want.lower()} value, got {value!r} ({got.lower()})"
    return text


def _start_error_text(err: BaseException) -> str:
    """One line for an unexpected start failure: its type and first line (``DPM_ROS_TRACEBACK=1`` prints all)."""
    if os.environ.get("DPM_ROS_TRACEBACK"):
        import traceback

        traceback.print_exception(err)
    lines = str(err).strip().splitlines()
    return f"{type(err).__name__}: {lines[0] if lines else '(no message)'}"


def run_node(node_cls: Callable[[], Any], args: Sequence[str] | None = None, *, usage: str = "",
             prepare: Callable[[], None] | None = None, hard_stop_s: float | None = HARD_STOP_S,
             skip_finalization: Callable[[], bool] | None = None) -> int:
    """init -> construct -> spin -> destroy -> shutdown; returns the process exit status.

    ``skip_finalization``: asked once the node is destroyed and rclpy shut down; True leaves the
    process at once with that status (``os._exit``), without interpreter finalization — for a node
    whose background threads cannot survive teardown (the controller's torch.compile worker).

    ``prepare`` runs before the node joins the graph (e.g. compiling numba kernels, which can take
    seconds on a fresh install), so a node that is visible is also responsive to SIGINT.

    SIGINT/SIGTERM end the spin loop (within ``SPIN_POLL_S``), then the node is destroyed and
    rclpy shut down: exit status 0, no traceback; a stop that hangs ends ``hard_stop_s`` after the
    signal (see :class:`_StopRequest`).  A node that sets ``self.finished`` (an rclpy
    Future) stops when it completes and exits with ``self.exit_code`` (default 0).  Every start
    failure — bad ROS arguments or params file, an unknown parameter name, a refused value, a
    configuration or model file the node cannot use, an exception in ``prepare`` or the constructor
    — is one ERROR line with the reason and exit status 2, never a traceback (msg_docs/README.md).
    """
    try:
        rc = _run_node(node_cls, args, usage, prepare, hard_stop_s)
    finally:
        set_ros_argv(None)                 # an in-process caller's next node reads its own argv
    if skip_finalization is not None and skip_finalization():
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(rc)
    return rc


#: [s] at the stop, how long a node waits for its reliable subscribers to acknowledge what it published
ACK_WAIT_S = 0.3


def _deliver_last_messages(node: Any) -> None:
    """Wait (at most ``ACK_WAIT_S`` in all) until every reliable subscriber acknowledged this node's
    last messages: destroying a publisher drops what is still in flight, so a recorder missed the
    last step a node published just before its stop.  Best-effort publishers return at once."""
    from rclpy.duration import Duration

    deadline = time.monotonic() + ACK_WAIT_S
    try:
        for pub in list(node.publishers):
            left = deadline - time.monotonic()
            if left <= 0:
                return
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
    except Exception:  # noqa: BLE001 - a context already shut down: nothing more can be delivered
        return


def _run_node(node_cls: Callable[[], Any], args: Sequence[str] | None, usage: str,
              prepare: Callable[[], None] | None, hard_stop_s: float | None) -> int:
    import rclpy
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    from rclpy.executors import ExternalShutdownException
    from rclpy.impl.implementation_singleton import rclpy_implementation
    from rclpy.logging import get_logger
    from rclpy.signals import SignalHandlerOptions

    from dpm_ros.param_sources import ros_args_error

    RCLError = rclpy_implementation.RCLError
    argv = list(sys.argv if args is None else args)
    if wants_help(argv):
        print(usage.strip() or f"usage: {argv[0] if argv else 'node'} [--ros-args ...]")
        return 0
    name = getattr(node_cls, "NODE_NAME", getattr(node_cls, "__name__", "node"))
    reason = ros_args_error(argv) or _early_unknown(node_cls, argv, name)
    if reason:                             # a missing params file, a bad -p rule, a typo: one line, at once
        get_logger(name).error(f"cannot start: {reason}")
        return 2
    set_ros_argv(argv)
    stop = _StopRequest(hard_stop_s)
    stop.install()
    rc = 0
    node = None
    if prepare is not None:
        try:
            prepare()
        except Exception as err:  # noqa: BLE001 - a start failure is one line, not a traceback
            stop.restore()
            get_logger(name).error(f"cannot start: {_start_error_text(err)}")
            return 2
        if stop.signum is not None:
            stop.restore()
            return 0
    try:
        try:
            rclpy.init(args=argv, signal_handler_options=(SignalHandlerOptions.NO if stop.installed
                                                          else SignalHandlerOptions.ALL))
        except RCLError as err:              # bad --ros-args (remap syntax, a -p value rcl cannot parse)
            get_logger(name).error(f"cannot start: {_rcl_error_text(err)}")
            return 2
        try:
            node = node_cls()
        except (ParameterError, NodeConfigError, InvalidParameterValueException,
                InvalidParameterTypeException) as err:
            if stop.signum is None:
                get_logger(name).error(f"cannot start: {_param_error_text(err)}")
                rc = 2
            return rc
        except Exception as err:  # noqa: BLE001 - e.g. an unreadable model file: one line, exit 2
            if stop.signum is None:
                get_logger(name).error(f"cannot start: {_start_error_text(err)}")
                rc = 2
            return rc
        executor = make_executor()
        executor.add_node(node)
        finished = getattr(node, "finished", None)
        while stop.signum is None and rclpy.ok() and not (finished is not None and finished.done()):
            executor.spin_once(timeout_sec=SPIN_POLL_S)
        if stop.signum is None and finished is not None and finished.done():
            rc = int(getattr(node, "exit_code", 0))
    except (KeyboardInterrupt, ExternalShutdownException):
        rc = 0
    finally:
        if node is not None:
            _deliver_last_messages(node)
            try:
                node.destroy_node()
            except Exception as err:  # noqa: BLE001 - the stop goes on, but it is said (one line)
                sys.stderr.write(f"[{name}] error while stopping: {type(err).__name__}: {err}\n")
                sys.stderr.flush()
        rclpy.try_shutdown()
        stop.restore()
    return rc
