"""`pip install` into a fresh prefix gives the ROS layout, and `ros2 run dpm_ros <node>` works there.

The package is installed once per session (module fixture) from a copy of the source tree with
``pip install --no-deps --no-build-isolation --prefix <tmp>``; the installed copy is then run with
AMENT_PREFIX_PATH=<tmp>:<venv> and PYTHONPATH=<tmp>/lib/python3.X/site-packages, the executables found
the way ros2run finds them (ament index prefix, then the executable files in <prefix>/lib/dpm_ros).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

PKG = "dpm_ros"


@pytest.fixture(scope="module")
def pip_prefix(tmp_path_factory, install_tools) -> Path:
    work = tmp_path_factory.mktemp("pip_install")
    src = install_tools.copy_source(work / "src")
    prefix = work / "prefix"
    cmd = [sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation", "--no-index",
           "--disable-pip-version-check", "--no-warn-script-location", "--quiet",
           # never uninstall the development install of dpm_ros from the running environment
           "--ignore-installed",
           "--prefix", str(prefix), str(src)]
    done = subprocess.run(cmd, cwd=work, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, f"{' '.join(cmd)} failed:\n{done.stdout}\n{done.stderr}"
    return prefix


@pytest.fixture(scope="module")
def env(pip_prefix, install_tools) -> dict[str, str]:
    return install_tools.ros_env(pip_prefix)


def _executable(path: Path) -> bool:
    return path.is_file() and os.access(path, os.X_OK)


def test_console_scripts_in_bin(pip_prefix, nodes, install_tools):
    for name in [*nodes, install_tools.UMBRELLA]:
        assert _executable(pip_prefix / "bin" / name), f"missing or not executable: bin/{name}"


def test_node_shims_in_lib_pkg(pip_prefix, nodes):
    lib = pip_prefix / "lib" / PKG
    assert lib.is_dir(), f"{lib} missing"
    for name in nodes:
        assert _executable(lib / name), f"missing or not executable: lib/{PKG}/{name}"


def test_ament_index_and_share(pip_prefix, install_tools):
    marker = pip_prefix / "share/ament_index/resource_index/packages" / PKG
    assert marker.is_file(), f"ament index marker {marker} missing"
    share = pip_prefix / "share" / PKG
    assert (share / "package.xml").is_file()
    assert (share / "package.xml").read_bytes() == (install_tools.SOURCE_ROOT / "package.xml").read_bytes()
    assert (share / "config" / "vehicle.yaml").is_file(), "share/dpm_ros/config/vehicle.yaml missing"
    assert (share / "msg_docs").is_dir(), "share/dpm_ros/msg_docs/ missing (is msg_docs/ empty?)"


@pytest.mark.parametrize("folder", ["config", "launch", "msg_docs"])
def test_share_trees_complete(pip_prefix, install_tools, folder):
    """Every file of config/, launch/ and msg_docs/ is installed under share/dpm_ros/, same path."""
    src = install_tools.SOURCE_ROOT / folder
    files = sorted(p.relative_to(src) for p in src.rglob("*")
                   if p.is_file() and "__pycache__" not in p.parts) if src.is_dir() else []
    if folder in ("config", "msg_docs"):
        assert files, f"{folder}/ has no files in the source tree, so nothing gets installed"
    missing = [str(f) for f in files if not (pip_prefix / "share" / PKG / folder / f).is_file()]
    assert not missing, f"not installed under share/{PKG}/{folder}/: {missing}"


def test_installed_copy_is_imported(env, pip_prefix, nodes, tmp_path, install_tools):
    """With the test env, `dpm_ros` and each node module come from the prefix, not the checkout."""
    code = ("import importlib, sys\n"
            "for m in sys.argv[1:]:\n"
            "    print(importlib.import_module(m).__file__)\n")
    done = subprocess.run([sys.executable, "-c", code, PKG, *nodes.values()], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    site = install_tools.site_packages(pip_prefix).resolve()
    for line in done.stdout.split():
        assert Path(line).resolve().is_relative_to(site), f"imported {line}, not from {site}"


# `node` is parametrized over setup.py's NODES by pytest_generate_tests in conftest.py.


def test_ros2run_finds_exactly_the_nodes(env, pip_prefix, nodes, install_tools):
    found = install_tools.executable_paths(env)
    assert sorted(p.name for p in found) == sorted(nodes)
    for name in nodes:
        assert install_tools.resolve_executable(env, name) == pip_prefix / "lib" / PKG / name


def test_umbrella_cli_help(env, pip_prefix, tmp_path, install_tools):
    install_tools.run_help(pip_prefix / "bin" / install_tools.UMBRELLA, env, tmp_path)


def test_ros2run_help(env, tmp_path, install_tools, node):
    install_tools.run_help(install_tools.resolve_executable(env, node), env, tmp_path)


def test_ros2run_runs_until_sigint(env, tmp_path, install_tools, graph_probe, node):
    path = install_tools.resolve_executable(env, node)
    added, _ = install_tools.run_until_sigint(path, env, tmp_path, graph_probe, tmp_path / "logs")
    assert added


def test_shipped_models_installed_and_loadable(env, pip_prefix, tmp_path, install_tools):
    """The default FF-NN and DPM travel with the installed package and load from there."""
    for kind in ("ffnn", "dpm"):
        assert (install_tools.site_packages(pip_prefix) / PKG / "models" / "default" / f"{kind}.pt").is_file()
    code = ("from dpm_ros.models.defaults import load_default_model, default_model_path\n"
            "for k in ('ffnn', 'dpm'):\n"
            "    m, meta = load_default_model(k)\n"
            "    print(default_model_path(k), m.config.kind, meta['command'].split()[1])\n")
    done = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    site = install_tools.site_packages(pip_prefix).resolve()
    lines = done.stdout.split("\n")
    assert lines[0].endswith("ffnn train") and lines[1].endswith("dpm train"), done.stdout
    for line in lines[:2]:
        assert Path(line.split()[0]).resolve().is_relative_to(site)
