"""Launch files: valid Python, only launch_ros Node actions for executables this package installs,
parameter files that exist.  (ros2 launch itself is not on PyPI; a full ROS install runs them.)"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LAUNCH = sorted((ROOT / "launch").glob("*.launch.py"))


def _nodes() -> set[str]:
    tree = ast.parse((ROOT / "setup.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "NODES":
            return set(ast.literal_eval(node.value))
    raise AssertionError("NODES not found in setup.py")


def test_there_is_a_launch_file():
    assert LAUNCH


@pytest.mark.parametrize("path", LAUNCH, ids=lambda p: p.name)
def test_launch_file_references_installed_executables(path):
    tree = ast.parse(path.read_text())
    fn = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "generate_launch_description"]
    assert fn, "generate_launch_description() missing"
    executables, params = set(), set()
    for call in ast.walk(tree):
        if isinstance(call, ast.Call) and getattr(call.func, "id", "") == "Node":
            kw = {k.arg: k.value for k in call.keywords}
            assert ast.literal_eval(kw["package"]) == "dpm_ros"
            executables.add(ast.literal_eval(kw["executable"]))
        if isinstance(call, ast.Constant) and isinstance(call.value, str) and call.value.endswith(".yaml"):
            params.add(call.value)
    assert executables and executables <= _nodes()
    for name in params:
        assert (ROOT / "config" / name).is_file(), name
