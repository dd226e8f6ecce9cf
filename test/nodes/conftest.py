"""Every ROS process of this test session stays on this machine, in a domain of its own.

Applied at import, before any test initialises rclpy; child processes inherit the environment.
"""

from dpm_ros.graph.env import apply_isolated_env

ROS_ENV = apply_isolated_env()


import pytest  # noqa: E402


@pytest.fixture()
def make(context):
    """Build nodes in the private context with parameter overrides; destroyed after the test."""
    from rclpy.parameter import Parameter

    nodes = []

    def build(cls, **overrides):
        node = cls(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
        nodes.append(node)
        return node

    yield build
    for n in nodes:
        n.destroy_node()


class NodeProcess:
    """A node run as its own process group, stderr to a file; :meth:`interrupt` sends SIGINT and waits."""

    def __init__(self, argv: list[str], err_path, ready: str, timeout: float = 120.0) -> None:
        import subprocess
        import sys
        import time

        from dpm_ros.graph.env import session_env

        self.err_path = err_path
        with open(err_path, "w") as err:
            self.proc = subprocess.Popen([sys.executable, *argv], env=session_env(), stdout=subprocess.DEVNULL,
                                         stderr=err, stdin=subprocess.DEVNULL, start_new_session=True)
        deadline = time.monotonic() + timeout
        while ready not in self.text():
            assert self.proc.poll() is None and time.monotonic() < deadline, self.text()[-3000:]
            time.sleep(0.05)

    def text(self) -> str:
        return self.err_path.read_text()

    def interrupt(self, timeout: float) -> int:
        import os
        import signal

        os.killpg(self.proc.pid, signal.SIGINT)
        return self.proc.wait(timeout=timeout)

    def kill(self) -> None:
        import os
        import signal

        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()


@pytest.fixture()
def node_process():
    """Start :class:`NodeProcess` es; any still running at the end of the test is killed."""
    started: list[NodeProcess] = []

    def start(argv: list[str], err_path, ready: str, timeout: float = 120.0) -> NodeProcess:
        started.append(NodeProcess(argv, err_path, ready, timeout))
        return started[-1]

    yield start
    for p in started:
        p.kill()
