"""``dpm-ros up --enclaves ROOT``: each node gets the SROS2 ``--enclave ROOT/<node>`` ros argument (issue [H]).

sros2 is not on PyPI, so the enclaves themselves cannot be made here; what is tested is the argv
each node is started with, and that its enclave is one the shipped policy defines."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from dpm_ros.graph.processes import node_command
from dpm_ros.graph.stack import StackSettings, placement, start_stack
from dpm_ros.paths import config_file


class FakeGraph:
    """Records what start_stack asks for; the argv is the real node_command."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.argv: dict[str, list[str]] = {}

    def start(self, executable: str, **kwargs):
        self.argv[executable] = node_command(executable, **kwargs)
        return executable


def _enclave(argv: list[str]) -> str | None:
    ros = argv[argv.index("--ros-args") + 1:]
    return ros[ros.index("--enclave") + 1] if "--enclave" in ros else None


def _policy_enclaves() -> set[str]:
    text = config_file("sros2", "dpm_ros.policy.xml").read_text()
    return set(re.findall(r'<enclave path="([^"]+)"', text))


def test_every_node_of_the_stack_runs_in_its_policy_enclave(tmp_path):
    graph = FakeGraph(tmp_path)
    start_stack(graph, StackSettings(controller="dpmr", record=str(tmp_path / "bag"), enclaves="/dpm_ros"))
    assert set(graph.argv) == {"bag_recorder", "pi_controller", "dpm_estimator", "smppi_controller"}
    got = {node: _enclave(argv) for node, argv in graph.argv.items()}
    assert got == {node: f"/dpm_ros/{node}" for node in graph.argv}
    assert set(got.values()) <= _policy_enclaves()
    sim = node_command("vehicle_simulator", **placement(StackSettings(enclaves="dpm_ros/"), "vehicle_simulator"))
    assert _enclave(sim) == "/dpm_ros/vehicle_simulator" in _policy_enclaves()


def test_without_enclaves_no_node_gets_one_and_the_namespace_still_applies(tmp_path):
    graph = FakeGraph(tmp_path)
    start_stack(graph, StackSettings(controller="dpmr"))
    assert all(_enclave(argv) is None for argv in graph.argv.values())
    both = node_command("pi_controller", **placement(StackSettings(namespace="car1", enclaves="/dpm_ros"),
                                                      "pi_controller"))
    assert "__ns:=/car1" in both and _enclave(both) == "/dpm_ros/pi_controller"


def test_up_takes_the_root_from_its_flag_or_run_settings_and_refuses_a_bad_one():
    from dpm_ros.cli.main import build_parser
    from dpm_ros.cli.up import settings_from

    args = build_parser().parse_args(["up", "--enclaves", "/dpm_ros"])
    assert args.enclaves == "/dpm_ros"
    assert settings_from({"enclaves": "/dpm_ros"}).enclaves == "/dpm_ros"
    assert settings_from({}).enclaves == ""
    with pytest.raises(ValueError, match="enclave root"):
        StackSettings(enclaves="/dpm ros")
