"""The node executables: ``--help`` returns at once, bad parameters stop them with status 2."""

from __future__ import annotations

import os
import subprocess

import pytest

from dpm_ros.graph.processes import executable_command

NODES = ("vehicle_simulator", "pi_controller", "profile_driver")


def run(argv, timeout=30.0):
    return subprocess.run(argv, env=dict(os.environ), capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize("node", NODES)
def test_help_prints_usage_and_exits_0(node):
    out = run([*executable_command(node), "--help"], timeout=20.0)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith(f"usage: {node}")


@pytest.mark.parametrize(
    ("node", "param", "reason"),
    [
        ("pi_controller", "kp:=-1.0", "kp: must be >= 0.0"),
        ("vehicle_simulator", "mode:=fast", "must be one of realtime, lockstep"),
        ("vehicle_simulator", "track:=no_such_track", "unknown track 'no_such_track'"),
        ("profile_driver", "profile:=/nonexistent/p.yaml", "cannot read profile"),
    ],
)
def test_bad_parameter_exits_2_with_reason(node, param, reason):
    out = run([*executable_command(node), "--ros-args", "-p", param])
    assert out.returncode == 2, out.stdout + out.stderr
    assert reason in out.stderr
    assert "Traceback" not in out.stderr
