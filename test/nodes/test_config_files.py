"""The shipped parameter files: one block per node, only declared names, every value valid."""

from __future__ import annotations

import math

import pytest
import yaml

from dpm_ros.control.pi import PIGains, load_pi_gains
from dpm_ros.nodes import pi_controller, profile_driver, vehicle_simulator
from dpm_ros.paths import config_file

NODES = {
    "vehicle_simulator": vehicle_simulator.SPECS,
    "pi_controller": pi_controller.SPECS,
    "profile_driver": profile_driver.SPECS,
}


@pytest.mark.parametrize("node", NODES)
def test_params_file_holds_valid_declared_parameters(node):
    doc = yaml.safe_load(config_file(f"{node}.yaml").read_text(encoding="utf-8"))
    assert list(doc) == [node]
    params = doc[node]["ros__parameters"]
    specs = {s.name: s for s in NODES[node]}
    unknown = set(params) - set(specs) - {"use_sim_time"}
    assert not unknown, f"{node}.yaml sets undeclared parameters {unknown}"
    for name, value in params.items():
        if name == "use_sim_time":
            continue
        _, reason = specs[name].check(value)
        assert reason is None, f"{node}.yaml {name}: {reason}"


def test_graph_params_files_run_controllers_on_sim_time():
    for node in ("pi_controller", "profile_driver"):
        doc = yaml.safe_load(config_file(f"{node}.yaml").read_text(encoding="utf-8"))
        assert doc[node]["ros__parameters"]["use_sim_time"] is True
    sim = yaml.safe_load(config_file("vehicle_simulator.yaml").read_text(encoding="utf-8"))
    assert "use_sim_time" not in sim["vehicle_simulator"]["ros__parameters"]


def test_pi_params_file_mirrors_pigains_defaults():
    assert load_pi_gains(config_file("pi_controller.yaml")) == PIGains()


def test_simulator_file_defaults_match_declared_defaults():
    doc = yaml.safe_load(config_file("vehicle_simulator.yaml").read_text(encoding="utf-8"))
    params = doc["vehicle_simulator"]["ros__parameters"]
    for spec in vehicle_simulator.SPECS:
        if spec.name in params:
            a, b = params[spec.name], spec.default
            assert a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b)), spec.name
