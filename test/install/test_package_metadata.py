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
