"""`colcon build` of the package in a temporary workspace gives the ROS layout under install/dpm_ros.

colcon from PyPI (colcon-core + colcon-ros + colcon-python-setup-py, in the ``test`` extra) builds an
ament_python package without a ROS installation: colcon-ros reads package.xml with catkin_pkg and the
build runs setup.py with this interpreter, so neither ament_package nor a sourced ROS is needed.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

PKG = "dpm_ros"
COLCON = [sys.executable, "-c", "import sys; from colcon_core.command import main; sys.exit(main())"]
EXTENSIONS = {"colcon_ros": "colcon-ros", "colcon_python_setup_py": "colcon-python-setup-py"}

if importlib.util.find_spec("colcon_core") is None:
    pytest.skip("colcon is not installed (pip install colcon-core colcon-ros colcon-python-setup-py, "
                "or the package's [test] extra)", allow_module_level=True)


def _colcon(args: list[str], cwd: Path, log_base: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.pop("COLCON_PREFIX_PATH", None)
    cmd = [*COLCON, "--log-base", str(log_base), *args]
    done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=300,
                          stdin=subprocess.DEVNULL)
    assert done.returncode == 0, f"colcon {' '.join(args)} failed:\n{done.stdout}\n{done.stderr}"
    return done


@pytest.fixture(scope="module")
def workspace(tmp_path_factory, install_tools) -> Path:
    missing = [pip for mod, pip in EXTENSIONS.items() if importlib.util.find_spec(mod) is None]
    assert not missing, f"colcon-core is installed but not {missing}: ament_python needs them"
    ws = tmp_path_factory.mktemp("colcon_ws")
    src = install_tools.copy_source(ws / "src" / PKG)
    built = _colcon(["build", "--base-paths", str(src), "--build-base", str(ws / "build"),
                     "--install-base", str(ws / "install"), "--event-handlers", "console_direct-"],
                    ws, ws / "log")
    (ws / "colcon_build.out").write_text(built.stdout + built.stderr)
    return ws


@pytest.fixture(scope="module")
def prefix(workspace) -> Path:
    p = workspace / "install" / PKG  # colcon's default isolated layout: one prefix per package
    assert p.is_dir(), f"colcon installed nothing in {p}"
    return p


def test_built_as_ament_python(prefix):
    """colcon-ros (not plain colcon python) built it: only it adds the AMENT_PREFIX_PATH hook."""
    hook = prefix / "share" / PKG / "hook" / "ament_prefix_path.dsv"
    assert hook.is_file(), f"{hook} missing: colcon did not identify {PKG} as ros.ament_python"


def test_marker_and_manifest_installed_explicitly(workspace):
    """colcon-ros would add the index marker and package.xml itself, with a warning, if setup.py didn't."""
    output = (workspace / "colcon_build.out").read_text()
    assert "doesn't explicitly" not in output, output


def test_node_executables_in_lib_pkg(prefix, nodes):
    for name in nodes:
        path = prefix / "lib" / PKG / name
        assert path.is_file() and os.access(path, os.X_OK), f"missing or not executable: {path}"


def test_console_scripts_in_bin(prefix, nodes, install_tools):
    for name in [*nodes, install_tools.UMBRELLA]:
        path = prefix / "bin" / name
        assert path.is_file() and os.access(path, os.X_OK), f"missing or not executable: {path}"


def test_share_markers(prefix):
    for rel in (f"share/ament_index/resource_index/packages/{PKG}", f"share/{PKG}/package.xml",
                f"share/{PKG}/config/vehicle.yaml"):
        assert (prefix / rel).is_file(), f"{rel} not installed by colcon"
    assert (prefix / "share" / PKG / "msg_docs").is_dir(), (
        f"share/{PKG}/msg_docs/ not installed by colcon (is msg_docs/ empty?)")


def test_ros2run_finds_exactly_the_nodes(prefix, nodes, install_tools):
    env = install_tools.ros_env(prefix)
    found = install_tools.executable_paths(env)
    assert sorted(p.name for p in found) == sorted(nodes)


def test_installed_node_help(prefix, nodes, tmp_path, install_tools):
    env = install_tools.ros_env(prefix)
    node = sorted(nodes)[0]
    install_tools.run_help(install_tools.resolve_executable(env, node), env, tmp_path)


def test_share_trees_and_ament_index(prefix, install_tools):
    """ros2cli's view: ament_index_python finds the prefix, share/dpm_ros has config/ and launch/ whole."""
    from ament_index_python import get_package_prefix

    saved = os.environ.get("AMENT_PREFIX_PATH")
    os.environ["AMENT_PREFIX_PATH"] = str(prefix)
    try:
        assert Path(get_package_prefix(PKG)) == prefix
    finally:
        if saved is None:
            os.environ.pop("AMENT_PREFIX_PATH", None)
        else:
            os.environ["AMENT_PREFIX_PATH"] = saved
    for folder in ("config", "launch"):
        src = install_tools.SOURCE_ROOT / folder
        files = [p.relative_to(src) for p in src.rglob("*") if p.is_file() and "__pycache__" not in p.parts]
        assert files, f"{folder}/ is empty"
        missing = [str(f) for f in files if not (prefix / "share" / PKG / folder / f).is_file()]
        assert not missing, f"colcon did not install share/{PKG}/{folder}/{missing}"
