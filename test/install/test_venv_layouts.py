"""Each documented pip install, done the way a user does it in a fresh venv, gives the ROS layout.

``pip install .`` and ``pip install -e .`` (what ``make install`` runs) into a new venv in a temporary
folder, from a copy of the source tree; then, as ros2cli would see it with AMENT_PREFIX_PATH=<venv>:
``ament_index_python.get_package_prefix('dpm_ros')`` is the venv, ``<venv>/lib/dpm_ros`` holds exactly
the eight node executables, ``share/dpm_ros`` holds package.xml, config/, launch/ and msg_docs/, and
``ros2 run dpm_ros <node>``'s file runs the code of that install (the editable source for ``-e``).
(colcon: test_colcon_build.py.)

Kept fast: the venv is made ``--without-pip`` and sees the running environment's site-packages
(numpy, torch, rclpy, pip, setuptools ...) through a plain path line in a .pth file, so the install is
``--no-deps --no-build-isolation`` and takes seconds; that path line runs none of that environment's own
.pth files, so its development install of dpm_ros is not imported (and ``--ignore-installed`` keeps pip
from uninstalling it).
"""

from __future__ import annotations

import os
import site
import subprocess
import sys
from pathlib import Path

import pytest

#: fresh venvs with real pip installs: minutes; `make test-long` (CI) runs them
pytestmark = pytest.mark.long

PKG = "dpm_ros"
MODES = ("pip", "editable")
PROBE = "edited-in-the-source-tree-after-installing"


def _venv_python(venv: Path) -> Path:
    return venv / "bin" / "python"


def _venv_site(venv: Path) -> Path:
    found = sorted(venv.glob("lib/python3*/site-packages"))
    assert len(found) == 1, found
    return found[0]


@pytest.fixture(scope="module", params=MODES)
def install(request, tmp_path_factory, install_tools):
    """(mode, venv, source copy): a fresh venv with the package installed by ``pip install [-e] <src>``."""
    mode = request.param
    work = tmp_path_factory.mktemp(f"venv_{mode}")
    src = install_tools.copy_source(work / "src")
    venv = work / "venv"
    base = getattr(sys, "_base_executable", None) or sys.executable
    subprocess.run([base, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    deps = [p for p in site.getsitepackages() if Path(p).is_dir()]
    (_venv_site(venv) / "zz_dpm_ros_test_deps.pth").write_text("".join(f"{p}\n" for p in deps))
    cmd = [str(_venv_python(venv)), "-m", "pip", "install", "--no-deps", "--no-build-isolation",
           "--no-index", "--ignore-installed", "--disable-pip-version-check", "--no-warn-script-location",
           "--quiet", *(["-e"] if mode == "editable" else []), str(src)]
    done = subprocess.run(cmd, cwd=work, env=_env(venv, install_tools), capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, f"{' '.join(cmd)} failed:\n{done.stdout}\n{done.stderr}"
    return mode, venv, src


def _env(venv: Path, install_tools, **extra: str) -> dict[str, str]:
    """A shell with the venv activated and AMENT_PREFIX_PATH=<venv>:<running env> (rclpy's rmw)."""
    env = dict(os.environ)
    for name in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP"):
        env.pop(name, None)
    env["VIRTUAL_ENV"] = str(venv)
    env["PATH"] = os.pathsep.join([str(venv / "bin"), env.get("PATH", "")])
    env["AMENT_PREFIX_PATH"] = os.pathsep.join([str(venv), str(install_tools.VENV_PREFIX)])
    # the ROS wheels' C libraries live in <their prefix>/lib; their bootstrap .pth (not run here) adds it
    lib = str(install_tools.VENV_PREFIX / "lib")
    env["LD_LIBRARY_PATH"] = os.pathsep.join([lib, *filter(None, env.get("LD_LIBRARY_PATH", "").split(os.pathsep))])
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("ROS_DOMAIN_ID", str(install_tools.domain_id()))
    env["PYTHONUNBUFFERED"] = "1"
    env.update(extra)
    return env


def _prefix_of(package: str, ament_prefix_path: str) -> Path:
    """``ament_index_python.get_package_prefix`` along ``ament_prefix_path`` (what ros2cli runs)."""
    from ament_index_python import PackageNotFoundError, get_package_prefix

    saved = os.environ.get("AMENT_PREFIX_PATH")
    os.environ["AMENT_PREFIX_PATH"] = ament_prefix_path
    try:
        return Path(get_package_prefix(package))
    except PackageNotFoundError as err:
        raise AssertionError(f"ros2cli would say: Package '{package}' not found ({err})") from None
    finally:
        if saved is None:
            os.environ.pop("AMENT_PREFIX_PATH", None)
        else:
            os.environ["AMENT_PREFIX_PATH"] = saved


def test_ament_index_finds_the_venv(install, install_tools):
    _, venv, _ = install
    marker = venv / "share/ament_index/resource_index/packages" / PKG
    assert marker.is_file(), f"no ament index marker {marker}"
    assert _prefix_of(PKG, _env(venv, install_tools)["AMENT_PREFIX_PATH"]) == venv


def test_the_eight_node_executables(install, install_tools, nodes):
    _, venv, _ = install
    found = install_tools.executable_paths(_env(venv, install_tools))
    assert sorted(p.name for p in found) == sorted(nodes), f"lib/{PKG}/ holds {found}"
    assert len(nodes) == 8
    for path in found:
        assert path.parent == venv / "lib" / PKG


def test_console_scripts_use_the_venv_python(install, install_tools, nodes):
    _, venv, _ = install
    for name in [*nodes, install_tools.UMBRELLA]:
        script = venv / "bin" / name
        assert script.is_file() and os.access(script, os.X_OK), f"missing: bin/{name}"
        first = script.read_text().splitlines()[0]
        assert first.startswith("#!") and Path(first[2:].split()[0]).parent == venv / "bin", (
            f"bin/{name} runs {first!r}, not the venv's python")


@pytest.mark.parametrize("folder", ["config", "launch", "msg_docs"])
def test_share_trees(install, folder):
    _, venv, src = install
    share = venv / "share" / PKG
    assert (share / "package.xml").read_bytes() == (src / "package.xml").read_bytes()
    files = sorted(p.relative_to(src / folder) for p in (src / folder).rglob("*")
                   if p.is_file() and "__pycache__" not in p.parts)
    assert files, f"{folder}/ is empty in the source tree"
    missing = [str(f) for f in files if not (share / folder / f).is_file()]
    assert not missing, f"not installed under share/{PKG}/{folder}/: {missing}"


def test_ros2run_runs_the_installed_code(install, install_tools, tmp_path):
    """The file ``ros2 run dpm_ros pi_controller`` executes runs the editable source (``-e``: an edit of
    the source tree shows without reinstalling) or the installed copy (``pip install .``: it does not)."""
    mode, venv, src = install
    env = _env(venv, install_tools)
    module = src / PKG / "nodes" / "pi_controller.py"
    original = module.read_text()
    module.write_text(original + f"\nUSAGE += {PROBE!r}\n")
    try:
        done = install_tools.run_help(install_tools.resolve_executable(env, "pi_controller"), env, tmp_path)
    finally:
        module.write_text(original)
    shown = PROBE in done.stdout + done.stderr
    assert shown == (mode == "editable"), (
        f"{mode}: the edit of {module} {'did not show' if mode == 'editable' else 'showed'}:\n{done.stdout}")
    where = subprocess.run([str(_venv_python(venv)), "-c", f"import {PKG}; print({PKG}.__file__)"], env=env,
                           cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert where.returncode == 0, where.stderr
    want = (src if mode == "editable" else _venv_site(venv)) / PKG / "__init__.py"
    assert Path(where.stdout.strip()).resolve() == want.resolve()


def test_ros2run_node_comes_up_in_the_graph(install, install_tools, graph_probe, tmp_path):
    """One node through its lib/dpm_ros file in the fresh venv: in the ROS graph, then exit 0 on SIGINT."""
    _, venv, _ = install
    env = _env(venv, install_tools)
    path = install_tools.resolve_executable(env, "pi_controller")
    added, _ = install_tools.run_until_sigint(path, env, tmp_path, graph_probe, tmp_path / "logs")
    assert added
