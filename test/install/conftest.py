"""Shared helpers for the install-layout tests (pip prefix and colcon workspace).

Everything here works on a *copy* of the source tree in a temporary folder, so the builds never write
``build/`` or ``*.egg-info`` into the checkout and the installed code, not the checkout, is what runs.

``DPM_ROS_INSTALL_TEST_SOURCE`` may point at another source tree to copy (used while developing these
tests against a tree with stand-in nodes); by default the repository holding this file is copied.
"""

from __future__ import annotations

import ast
import os
import shutil
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path
from types import SimpleNamespace

import pytest

PACKAGE = "dpm_ros"
REPO_ROOT = Path(__file__).resolve().parents[2]
SOURCE_ROOT = Path(os.environ.get("DPM_ROS_INSTALL_TEST_SOURCE") or REPO_ROOT).resolve()
VENV_PREFIX = Path(sys.prefix)
UMBRELLA = "dpm-ros"

# Never copied into the temporary source tree: VCS data, environments, build outputs, recordings.
_TOP_LEVEL_SKIP = {
    ".git", ".venv", "venv", "build", "install", "log", "bags", "runs", "results", "test",
    ".pytest_cache", ".mypy_cache", ".ruff_cache", ".hypothesis",
}
_ANYWHERE_SKIP = ("__pycache__", "*.egg-info", "*.pyc", "*.pyo")

HELP_TIMEOUT_S = 20.0  # `<node> --help` must be done well within this
START_TIMEOUT_S = 30.0  # a node must show up in the ROS graph within this
STOP_TIMEOUT_S = 10.0  # and exit within this after SIGINT


def read_nodes(setup_py: Path = SOURCE_ROOT / "setup.py") -> dict[str, str]:
    """``NODES`` from setup.py (executable name -> module), read with ast, without running setup()."""
    tree = ast.parse(setup_py.read_text(), filename=str(setup_py))
    for stmt in tree.body:
        targets = stmt.targets if isinstance(stmt, ast.Assign) else (
            [stmt.target] if isinstance(stmt, ast.AnnAssign) else [])
        if any(isinstance(t, ast.Name) and t.id == "NODES" for t in targets):
            return dict(ast.literal_eval(stmt.value))
    raise AssertionError(f"{setup_py} defines no NODES dict")


def copy_source(dest: Path) -> Path:
    """Copy the package source tree (without VCS data, venvs and build outputs) to ``dest``."""
    anywhere = shutil.ignore_patterns(*_ANYWHERE_SKIP)

    def ignore(folder: str, names: list[str]) -> set[str]:
        skipped = set(anywhere(folder, names))
        if Path(folder).resolve() == SOURCE_ROOT:
            skipped |= _TOP_LEVEL_SKIP & set(names)
        return skipped

    shutil.copytree(SOURCE_ROOT, dest, ignore=ignore, symlinks=True)
    return dest


def site_packages(prefix: Path) -> Path:
    """The one ``<prefix>/lib*/python3.*/site-packages`` that holds the installed package."""
    found = sorted(p for p in prefix.glob("lib*/python3*/site-packages") if (p / PACKAGE).is_dir())
    assert len(found) == 1, f"expected one site-packages with {PACKAGE}/ under {prefix}, got {found}"
    return found[0]


def ros_env(prefix: Path, **extra: str) -> dict[str, str]:
    """Environment for running the copy installed in ``prefix``, like a sourced ROS workspace would.

    AMENT_PREFIX_PATH lists the install prefix first, then the venv (rclpy and the message packages);
    PYTHONPATH puts the installed ``dpm_ros`` before anything else, so the checkout is never imported.
    DDS stays on this machine in the domain the test run was given.
    """
    env = dict(os.environ)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join([str(prefix), str(VENV_PREFIX)])
    env["PYTHONPATH"] = str(site_packages(prefix))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("ROS_DOMAIN_ID", str(domain_id()))
    env["PYTHONUNBUFFERED"] = "1"
    env.pop("PYTHONHOME", None)
    env.update(extra)
    return env


def domain_id() -> int:
    """The run's ROS_DOMAIN_ID, or a private one (200-230) when none was given."""
    value = os.environ.get("ROS_DOMAIN_ID")
    return int(value) if value else 200 + os.getpid() % 31


def executable_paths(prefix_env: dict[str, str], package: str = PACKAGE) -> list[Path]:
    """What ``ros2 run <package> <TAB>`` would offer: the executable files under ``<prefix>/lib/<package>``.

    The prefix comes from the ament index (``ament_index_python.get_package_prefix``) searched along
    the AMENT_PREFIX_PATH of ``prefix_env``, as ros2cli does; hidden folders are not walked.
    """
    from ament_index_python import get_package_prefix

    saved = os.environ.get("AMENT_PREFIX_PATH")
    os.environ["AMENT_PREFIX_PATH"] = prefix_env["AMENT_PREFIX_PATH"]
    try:
        prefix = Path(get_package_prefix(package))
    finally:
        if saved is None:
            os.environ.pop("AMENT_PREFIX_PATH", None)
        else:
            os.environ["AMENT_PREFIX_PATH"] = saved
    found = []
    for folder, subfolders, files in os.walk(prefix / "lib" / package):
        subfolders[:] = sorted(d for d in subfolders if not d.startswith("."))
        found += [Path(folder, f) for f in sorted(files) if os.access(Path(folder, f), os.X_OK)]
    return found


def resolve_executable(prefix_env: dict[str, str], executable: str, package: str = PACKAGE) -> Path:
    """The file ``ros2 run <package> <executable>`` would execute (exactly one basename match)."""
    matches = [p for p in executable_paths(prefix_env, package) if p.name == executable]
    assert matches, f"ros2 run {package} {executable}: no executable found"
    assert len(matches) == 1, f"ros2 run {package} {executable}: multiple executables {matches}"
    return matches[0]


def run_help(path: Path, env: dict[str, str], cwd: Path) -> subprocess.CompletedProcess:
    """Run ``<path> --help`` and check it exits 0, promptly, printing a usage text and no traceback."""
    start = time.monotonic()
    try:
        done = subprocess.run([str(path), "--help"], env=env, cwd=cwd, capture_output=True,
                              text=True, timeout=HELP_TIMEOUT_S, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired as exc:
        raise AssertionError(f"{path} --help still running after {HELP_TIMEOUT_S:.0f} s") from exc
    elapsed = time.monotonic() - start
    output = done.stdout + done.stderr
    assert done.returncode == 0, f"{path} --help exited {done.returncode}:\n{output}"
    assert "Traceback" not in output, f"{path} --help printed a traceback:\n{output}"
    assert "usage" in output.lower(), f"{path} --help printed no usage text:\n{output}"
    done.elapsed = elapsed  # type: ignore[attr-defined]
    return done


class GraphProbe:
    """A node in its own rclpy context that watches which nodes exist in the test's ROS domain."""

    def __init__(self, domain: int):
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("dpm_ros_install_test_probe", context=self.context,
                                      start_parameter_services=False)

    def nodes(self) -> Counter:
        """(name, namespace) -> how many nodes of that name the graph lists.  A count, not a set: a
        node killed by an earlier test can linger in discovery under the same name for a while."""
        found = Counter(self.node.get_node_names_and_namespaces())
        found[(self.node.get_name(), self.node.get_namespace())] -= 1
        return +found

    def close(self) -> None:
        self.node.destroy_node()
        self._rclpy.shutdown(context=self.context)


def run_until_sigint(path: Path, env: dict[str, str], cwd: Path, probe: GraphProbe,
                     logs: Path) -> tuple[set, str]:
    """Start ``path`` with no arguments, wait for its node(s) in the graph, SIGINT it, check exit 0.

    Returns the nodes it added to the graph and its stderr.
    """
    logs.mkdir(parents=True, exist_ok=True)
    out_path, err_path = logs / f"{path.name}.out", logs / f"{path.name}.err"
    before = probe.nodes()
    with open(out_path, "w") as out, open(err_path, "w") as err:
        proc = subprocess.Popen([str(path)], env=env, cwd=cwd, stdout=out, stderr=err,
                                stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        added: Counter = Counter()
        while time.monotonic() < deadline and proc.poll() is None:
            added = probe.nodes() - before
            if added:
                break
            time.sleep(0.05)

        def logs_text() -> str:
            return f"--- stdout ---\n{out_path.read_text()}\n--- stderr ---\n{err_path.read_text()}"

        assert proc.poll() is None, (
            f"{path} exited by itself with {proc.returncode} instead of running:\n{logs_text()}")
        assert added, f"{path} put no node in the ROS graph within {START_TIMEOUT_S:.0f} s:\n{logs_text()}"
        time.sleep(0.5)  # it has to *stay* up, not just come up
        assert proc.poll() is None, (
            f"{path} exited by itself with {proc.returncode} after starting:\n{logs_text()}")

        os.killpg(proc.pid, signal.SIGINT)
        try:
            rc = proc.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired as exc:
            raise AssertionError(
                f"{path} still running {STOP_TIMEOUT_S:.0f} s after SIGINT:\n{logs_text()}") from exc
        stderr = err_path.read_text()
        assert rc == 0, f"{path} exited {rc} on SIGINT (want 0):\n{logs_text()}"
        assert "Traceback" not in stderr, f"{path} printed a traceback on SIGINT:\n{logs_text()}"
        return added, stderr
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=5)


def pytest_generate_tests(metafunc):
    """A test taking ``node`` runs once per executable in setup.py's NODES."""
    if "node" in metafunc.fixturenames:
        metafunc.parametrize("node", sorted(read_nodes()))


@pytest.fixture(scope="session")
def install_tools() -> SimpleNamespace:
    """The helpers above, for the test modules (which cannot import conftest reliably)."""
    return SimpleNamespace(
        PACKAGE=PACKAGE, SOURCE_ROOT=SOURCE_ROOT, VENV_PREFIX=VENV_PREFIX, UMBRELLA=UMBRELLA,
        read_nodes=read_nodes, copy_source=copy_source, site_packages=site_packages,
        ros_env=ros_env, domain_id=domain_id, executable_paths=executable_paths,
        resolve_executable=resolve_executable, run_help=run_help, GraphProbe=GraphProbe,
        run_until_sigint=run_until_sigint,
    )


@pytest.fixture(scope="session")
def nodes() -> dict[str, str]:
    return read_nodes()


@pytest.fixture(scope="module")
def graph_probe():
    """A GraphProbe in the run's domain; with LOCALHOST discovery like every process here."""
    saved = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    probe = GraphProbe(domain_id())
    try:
        yield probe
    finally:
        probe.close()
        if saved is None:
            os.environ.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
        else:
            os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = saved
