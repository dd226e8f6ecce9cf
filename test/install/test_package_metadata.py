"""package.xml, setup.py and shims/ agree with each other and with what dpm_ros/ imports."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

PKG = "dpm_ros"
REQUIRED_EXEC_DEPENDS = {
    "rclpy", "std_msgs", "geometry_msgs", "nav_msgs", "sensor_msgs", "visualization_msgs",
    "diagnostic_msgs", "rosgraph_msgs", "std_srvs",
}
INTERFACE_SUBMODULES = {"msg", "srv", "action"}

#: ROS packages imported by launch/*.launch.py or needed by ``ros2 launch`` (their names are their keys).
LAUNCH_EXEC_DEPENDS = {"launch", "launch_ros", "ros2launch", "ament_index_python"}
#: rosdep key of each Python library that dpm_ros/ or launch/ imports, by top-level module.
PYTHON_KEYS = {
    "numpy": "python3-numpy", "yaml": "python3-yaml", "torch": "python3-torch", "numba": "python3-numba",
    "matplotlib": "python3-matplotlib", "tqdm": "python3-tqdm",
    # `mcap` has no key of its own: the pip key mcap-ros2-support installs it (a pip dependency), and
    # mcap brings zstandard and lz4 (its Requires-Dist), which have none either
    "mcap": "mcap-ros2-support", "mcap_ros2": "mcap-ros2-support",
    "zstandard": "mcap-ros2-support", "lz4": "mcap-ros2-support",
}
#: imported only behind an extra, never on a node's or the CLI's normal path
OPTIONAL_IMPORTS = {"pytorch_mppi": "the [bench] extra (dpm-ros bench controller, the peer implementation)",
                    "psutil": "dpm-ros bench soak's process sampler when present (else /proc)",
                    "rosbags": "dpm-ros bench recorder's independent-reader check (the [test] extra, test_depend "
                               "python3-rosbags-pip; a missing reader is reported, not raised)"}
#: setup.py install_requires -> the package.xml key that provides it on a ROS install
REQUIREMENT_KEYS = {
    "numpy": "python3-numpy", "numba": "python3-numba", "pyyaml": "python3-yaml", "torch": "python3-torch",
    "mcap": "mcap-ros2-support", "mcap-ros2-support": "mcap-ros2-support",
    "matplotlib": "python3-matplotlib", "tqdm": "python3-tqdm",
    "ros-jazzy-rclpy": "rclpy", "ros-jazzy-common-interfaces": "std_msgs",
}
#: Non-ROS-package keys that exist in rosdistro's rosdep/python.yaml (checked at ros/rosdistro
#: 8468e88ccd523427f9131e39d2af0938f1c298b2).  python3-pytorch-pip is an end-of-life alias there.
ROSDISTRO_PYTHON_KEYS = {
    "python3-numpy", "python3-yaml", "python3-torch", "python3-numba", "python3-matplotlib",
    "python3-tqdm", "mcap-ros2-support", "python3-pytest", "python3-hypothesis", "python3-rosbags-pip",
    "python3-colcon-common-extensions",
}


@pytest.fixture(scope="module")
def root(install_tools) -> Path:
    return install_tools.SOURCE_ROOT


@pytest.fixture(scope="module")
def manifest(root) -> ET.Element:
    return ET.parse(root / "package.xml").getroot()


def _run_depends(manifest: ET.Element) -> set[str]:
    """Packages needed at run time: <exec_depend> and <depend> (which implies exec) in format 3."""
    return {e.text.strip() for tag in ("exec_depend", "depend") for e in manifest.iter(tag) if e.text}


def _ament_index(resource_type: str) -> set[str]:
    """Names registered under ``resource_type`` in the ament index of the venv and AMENT_PREFIX_PATH."""
    prefixes = [sys.prefix, *filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep))]
    names: set[str] = set()
    for prefix in prefixes:
        folder = Path(prefix, "share", "ament_index", "resource_index", resource_type)
        if folder.is_dir():
            names |= {p.name for p in folder.iterdir() if not p.name.startswith(".")}
    return names


def _imports(root: Path) -> dict[str, set[str]]:
    """Absolute module paths imported by each .py file under dpm_ros/ (``from a.b import c`` -> a.b)."""
    out = {}
    for path in sorted((root / PKG).rglob("*.py")):
        if "__pycache__" in path.parts:
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        mods = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                mods |= {alias.name for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                mods.add(node.module)
                # `from std_msgs import msg` imports the interface submodule too
                mods |= {f"{node.module}.{a.name}" for a in node.names if a.name in INTERFACE_SUBMODULES}
        out[str(path.relative_to(root))] = mods
    return out


def test_format_3_and_ament_python(manifest):
    assert manifest.tag == "package"
    assert manifest.get("format") == "3", "package.xml must be format 3"
    assert manifest.findtext("name") == PKG
    build_types = [e.text for e in manifest.iter("build_type")]
    assert build_types == ["ament_python"], f"export/build_type is {build_types}"
    export = manifest.find("export")
    assert export is not None and export.findtext("build_type") == "ament_python"


def test_required_exec_depends(manifest):
    missing = REQUIRED_EXEC_DEPENDS - _run_depends(manifest)
    assert not missing, f"package.xml lacks <exec_depend> for {sorted(missing)}"


def test_every_imported_ros_package_is_an_exec_depend(root, manifest):
    """Any ROS interface package (``<pkg>.msg/.srv/.action`` or in the rosidl_interfaces index) or other
    package of the ament index (rclpy, ament_index_python, ...) imported under dpm_ros/ is declared."""
    interface_pkgs = _ament_index("rosidl_interfaces")
    ros_pkgs = _ament_index("packages") - {PKG}
    declared = _run_depends(manifest)
    undeclared: dict[str, set[str]] = {}
    for file, mods in _imports(root).items():
        for mod in mods:
            parts = mod.split(".")
            top = parts[0]
            if top == PKG:
                continue
            is_interface = (len(parts) > 1 and parts[1] in INTERFACE_SUBMODULES) or top in interface_pkgs
            if (is_interface or top in ros_pkgs) and top not in declared:
                undeclared.setdefault(top, set()).add(file)
    assert not undeclared, "imported but not an <exec_depend> in package.xml: " + "; ".join(
        f"{pkg} (in {', '.join(sorted(files))})" for pkg, files in sorted(undeclared.items()))


def _module_imports(path: Path) -> set[str]:
    """Top-level modules imported anywhere in ``path`` (absolute imports only)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out


def _all_depends(manifest: ET.Element) -> set[str]:
    tags = ("exec_depend", "depend", "test_depend", "build_depend", "build_export_depend")
    return {e.text.strip() for tag in tags for e in manifest.iter(tag) if e.text}


def test_launch_files_imports_are_exec_depends(root, manifest):
    """``ros2 launch dpm_ros <file>`` needs launch, launch_ros, ros2launch and ament_index_python."""
    imported = set().union(*(_module_imports(p) for p in sorted((root / "launch").glob("*.py"))))
    declared = _run_depends(manifest)
    assert imported - set(sys.stdlib_module_names) - {PKG} <= LAUNCH_EXEC_DEPENDS, imported
    missing = LAUNCH_EXEC_DEPENDS - declared
    assert not missing, f"package.xml lacks <exec_depend> for {sorted(missing)}"


def test_every_python_library_imported_has_its_rosdep_key(root, manifest):
    """Each third-party Python library imported by dpm_ros/ or launch/ is a run dependency by its key,
    so ``rosdep install --from-paths src`` installs what the nodes import."""
    ros = (_ament_index("packages") | _ament_index("rosidl_interfaces") | REQUIRED_EXEC_DEPENDS
           | LAUNCH_EXEC_DEPENDS | {"builtin_interfaces", "rcl_interfaces"})
    files = [p for p in sorted((root / PKG).rglob("*.py")) if "__pycache__" not in p.parts]
    files += sorted((root / "launch").glob("*.py"))
    declared = _run_depends(manifest)
    unknown: dict[str, set[str]] = {}
    undeclared: dict[str, set[str]] = {}
    for path in files:
        for top in _module_imports(path) - set(sys.stdlib_module_names) - {PKG} - ros - set(OPTIONAL_IMPORTS):
            rel = str(path.relative_to(root))
            if top not in PYTHON_KEYS:
                unknown.setdefault(top, set()).add(rel)
            elif PYTHON_KEYS[top] not in declared:
                undeclared.setdefault(PYTHON_KEYS[top], set()).add(rel)
    assert not unknown, "imports without a rosdep key in PYTHON_KEYS (add the key here and in package.xml): " + \
        "; ".join(f"{m} ({', '.join(sorted(f))})" for m, f in sorted(unknown.items()))
    assert not undeclared, "package.xml lacks <exec_depend> for: " + "; ".join(
        f"{k} (imported by {', '.join(sorted(f)[:3])})" for k, f in sorted(undeclared.items()))


def _install_requires(setup_py: Path) -> list[str]:
    tree = ast.parse(setup_py.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "setup":
            for kw in node.keywords:
                if kw.arg == "install_requires":
                    return list(ast.literal_eval(kw.value))
    raise AssertionError("setup.py has no literal install_requires= in setup()")


def test_every_install_requires_is_a_run_dependency(root, manifest):
    """pip's dependencies and rosdep's agree: each install_requires entry has its package.xml key."""
    declared = _run_depends(manifest)
    for req in _install_requires(root / "setup.py"):
        name = re.split(r"[\[<>=!~ ;]", req, maxsplit=1)[0].lower()
        assert name in REQUIREMENT_KEYS, f"install_requires {req!r}: no rosdep key in REQUIREMENT_KEYS"
        assert REQUIREMENT_KEYS[name] in declared, f"install_requires {req!r}: package.xml lacks {REQUIREMENT_KEYS[name]}"


def test_python_keys_exist_in_rosdistro(manifest):
    """Keys that are not ROS package names must be rosdistro's (a made-up key makes rosdep fail)."""
    ros = _ament_index("packages") | REQUIRED_EXEC_DEPENDS | LAUNCH_EXEC_DEPENDS | {
        "builtin_interfaces", "rcl_interfaces"}
    keys = _all_depends(manifest) - ros
    unknown = keys - ROSDISTRO_PYTHON_KEYS
    assert not unknown, f"package.xml keys not in rosdistro's python.yaml: {sorted(unknown)}"


def _setup_version(setup_py: Path) -> str:
    tree = ast.parse(setup_py.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "setup":
            for kw in node.keywords:
                if kw.arg == "version":
                    return ast.literal_eval(kw.value)
    raise AssertionError("setup.py has no literal version= in setup()")


def test_versions_agree(root, manifest):
    xml_version = manifest.findtext("version")
    assert re.fullmatch(r"\d+\.\d+\.\d+", xml_version or ""), f"package.xml version {xml_version!r}"
    assert _setup_version(root / "setup.py") == xml_version
    init = ast.parse((root / PKG / "__init__.py").read_text())
    versions = [ast.literal_eval(n.value) for n in init.body if isinstance(n, ast.Assign)
                and any(getattr(t, "id", None) == "__version__" for t in n.targets)]
    assert versions in ([], [xml_version]), f"dpm_ros.__version__ {versions} != {xml_version}"


def test_every_node_has_a_shim_and_vice_versa(root, nodes):
    shims = {p.name for p in (root / "shims").iterdir() if p.is_file() and not p.name.startswith(".")}
    assert shims == set(nodes), (
        f"shims without a node: {sorted(shims - set(nodes))}; nodes without a shim: "
        f"{sorted(set(nodes) - shims)}")


def test_shims_are_executable_scripts_for_their_node(root, nodes):
    for name, module in nodes.items():
        shim = root / "shims" / name
        text = shim.read_text()
        assert text.startswith("#!"), f"shims/{name} has no #! line"
        assert os.access(shim, os.X_OK), f"shims/{name} is not executable (chmod +x)"
        assert f'bin/{name}"' in text, f"shims/{name} does not exec the {name} console script"
        assert module in text, f"shims/{name} does not fall back to `python3 -m {module}`"


def test_shims_executable_in_git(root, nodes):
    """A fresh clone (CI) gets the exec bit only if git recorded mode 100755."""
    if not (root / ".git").exists():
        pytest.skip(f"{root} is not a git checkout")
    done = subprocess.run(["git", "ls-files", "-s", "shims"], cwd=root, capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"git ls-files failed: {done.stderr.strip()}")
    modes = {Path(line.split("\t")[1]).name: line.split()[0] for line in done.stdout.splitlines()}
    for name in nodes:
        if name in modes:  # not yet committed shims are covered by the on-disk check above
            assert modes[name] == "100755", f"shims/{name} is committed as {modes[name]}, not 100755"


def test_console_scripts_point_at_nodes(root, nodes):
    """Each NODES module exists under dpm_ros/ and defines main(), which the console script calls."""
    for name, module in nodes.items():
        path = root.joinpath(*module.split(".")).with_suffix(".py")
        assert path.is_file(), f"{name}: module {module} ({path.relative_to(root)}) does not exist"
        tree = ast.parse(path.read_text())
        assert any(isinstance(n, ast.FunctionDef) and n.name == "main" for n in tree.body), (
            f"{name}: {module} has no top-level main()")


def test_umbrella_cli_module_has_main(root):
    path = root / PKG / "cli" / "main.py"
    assert path.is_file(), "dpm_ros/cli/main.py (the dpm-ros console script) does not exist"
    tree = ast.parse(path.read_text())
    assert any(isinstance(n, ast.FunctionDef) and n.name == "main" for n in tree.body), (
        "dpm_ros/cli/main.py has no top-level main()")
