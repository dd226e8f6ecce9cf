"""Every node executable, started as a user starts it, fails a bad start in one line (issue [F]).

A missing params file, an unknown parameter name (``-p`` or the node's own params-file section), a
wrong-typed value and a truncated model file: exit status 2 within seconds, exactly one ERROR line
with the reason (unknown names: with the names the node knows), no traceback.  A wildcard section
(``/**:``) is shared by every node started with the file, so names another node owns only warn.
"""

from __future__ import annotations

import ast
import subprocess
import time
from pathlib import Path

import pytest

from dpm_ros.graph.env import session_env
from dpm_ros.graph.processes import executable_command

#: every node executable started as a process with each bad start (40 starts): minutes; `make test-long`
pytestmark = pytest.mark.long

ROOT = Path(__file__).resolve().parents[2]


def _nodes() -> list[str]:
    tree = ast.parse((ROOT / "setup.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "NODES":
            return sorted(ast.literal_eval(node.value))
    raise AssertionError("NODES not found in setup.py")


NODES = _nodes()
STR_PARAM = {"bag_player": "bag", "bag_recorder": "output"}   # a string parameter of each node (else interface)


def start(node: str, *ros_args: str, timeout: float = 180.0) -> subprocess.CompletedProcess:
    return subprocess.run([*executable_command(node), "--ros-args", *ros_args], env=session_env(),
                          capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)


def one_error_line(out: subprocess.CompletedProcess, reason: str) -> str:
    """The run failed with status 2 and exactly one ERROR line, which holds ``reason``."""
    text = out.stdout + out.stderr
    assert out.returncode == 2, text[-3000:]
    assert "Traceback" not in text, text[-3000:]
    errors = [line for line in text.splitlines() if "ERROR" in line]
    assert len(errors) == 1, text[-3000:]
    assert reason in errors[0], errors[0]
    return errors[0]


def test_every_node_is_covered():
    assert {"vehicle_simulator", "pi_controller", "dpm_estimator", "smppi_controller"} <= set(NODES)
    assert len(NODES) == len(list((ROOT / "shims").iterdir()))


@pytest.mark.parametrize("node", NODES)
def test_missing_params_file(node, tmp_path):
    missing = tmp_path / "nope.yaml"
    one_error_line(start(node, "--params-file", str(missing)), f"params file {missing}: no such file")


@pytest.mark.parametrize("node", NODES)
def test_unknown_parameter_on_the_command_line_is_refused_with_the_known_names(node):
    t0 = time.monotonic()
    line = one_error_line(start(node, "-p", "no_such_param:=1"), "unknown parameter no_such_param;")
    assert time.monotonic() - t0 < 60.0       # the simulator refuses before it compiles its kernels
    known = line.split(" knows: ", 1)[1].split(", ")
    assert {STR_PARAM.get(node, "interface"), "use_sim_time"} <= set(known)


@pytest.mark.parametrize("node", NODES)
def test_unknown_parameter_in_the_nodes_own_section_is_refused(node, tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text(f"{node}:\n  ros__parameters:\n    use_sim_time: false\n    no_such_param: 1\n")
    one_error_line(start(node, "--params-file", str(f)), "unknown parameter no_such_param;")


@pytest.mark.parametrize("node", NODES)
def test_wrong_typed_value_is_refused_with_the_reason(node):
    name = STR_PARAM.get(node, "interface")
    one_error_line(start(node, "-p", f"{name}:=1"), f"{name}: expected a string value, got '1' (integer)")


@pytest.mark.parametrize("node", ["dpm_estimator", "smppi_controller"])
def test_truncated_model_file(node, tmp_path):
    from dpm_ros.models.defaults import default_model_path

    good = Path(default_model_path("dpm")).read_bytes()
    bad = tmp_path / "truncated.pt"
    bad.write_bytes(good[: len(good) // 2])
    one_error_line(start(node, "-p", f"model:={bad}"), f"model '{bad}'")


def test_unparseable_params_file(tmp_path):
    f = tmp_path / "broken.yaml"
    f.write_text("pi_controller:\n  ros__parameters:\n    kp: [1,\n")
    one_error_line(start("pi_controller", "--params-file", str(f)), "not valid YAML at line")


@pytest.mark.parametrize(("rule", "reason"), [("kp:=", "no value"), ("kp:=[1,", "not valid YAML")])
def test_bad_parameter_rule(rule, reason):
    one_error_line(start("pi_controller", "-p", rule), reason)


def test_shared_wildcard_section_only_warns(tmp_path, node_process):
    """`/**:` may carry other nodes' parameters (here the simulator's ``mode``): the node starts."""
    f = tmp_path / "shared.yaml"
    f.write_text("/**:\n  ros__parameters:\n    use_sim_time: false\n    mode: lockstep\n"
                 "profile_driver:\n  ros__parameters:\n    profile: demo\n")
    p = node_process(["-m", "dpm_ros.nodes.profile_driver", "--ros-args", "--params-file", str(f),
                      "-p", "start_type_description_service:=true"],             # rclpy's own: accepted
                     tmp_path / "err.txt", ready="profile 'demo'", timeout=60.0)
    assert "ignoring mode from a shared (wildcard) params-file section" in p.text()
    assert p.interrupt(timeout=20.0) == 0
    assert "Traceback" not in p.text() and "ERROR" not in p.text()


def test_wildcard_name_the_node_itself_sets_is_still_refused(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("/**:\n  ros__parameters:\n    mode: lockstep\n"
                 "pi_controller:\n  ros__parameters:\n    mode: lockstep\n")
    one_error_line(start("pi_controller", "--params-file", str(f)), "unknown parameter mode;")
