"""dpm_ros.nodes.lifecycle.wants_help: ``-h``/``--help`` count only before ``--ros-args``."""

from __future__ import annotations

from dpm_ros.nodes.lifecycle import wants_help


def test_wants_help_only_before_ros_args():
    assert wants_help(["node", "--help"])
    assert wants_help(["node", "-h", "--ros-args"])
    assert not wants_help(["node", "--ros-args", "-p", "x:=1"])
    assert not wants_help(["node"])
