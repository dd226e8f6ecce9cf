"""Vehicle YAML: every value has a source, bad values are refused with a clear message."""

from __future__ import annotations

import pytest
import yaml

from dpm_ros.paths import config_file
from dpm_ros.vehicle import VehicleConfigError, load_vehicle_params
from dpm_ros.vehicle.params import SCALARS, TABLES


def test_every_parameter_has_a_source(params):
    assert set(SCALARS) | set(TABLES) <= set(params.values)
    for key, src in params.sources.items():
        assert src.strip(), key


def test_xc90_gear_ratios(params):
    assert params["transmission.gear_ratios"] == (5.25, 3.029, 1.95, 1.457, 1.221, 1.0, 0.809, 0.673)
    assert params.lf + params.lr == pytest.approx(params.wheelbase)


def _write(tmp_path, mutate):
    doc = yaml.safe_load(config_file("vehicle.yaml").read_text())
    mutate(doc)
    path = tmp_path / "vehicle.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize("mutate,match", [
    (lambda d: d["chassis"]["mass"].update(value=-1.0), "chassis.mass must be > 0"),
    (lambda d: d["chassis"]["mass"].update(value=float("nan")), "chassis.mass must be a finite"),
    (lambda d: d["chassis"]["mass"].update(source=""), "chassis.mass has no source"),
    (lambda d: d["chassis"].pop("yaw_inertia"), "missing chassis.yaw_inertia"),
    (lambda d: d["transmission"]["gear_ratios"].update(value=[3.0, 2.0]), "8 gears"),
    (lambda d: d["transmission"]["awd_front_share"].update(value=1.5), r"in \[0, 1\]"),
    (lambda d: d["chassis"]["cg_to_front_axle"].update(value=5.0), "must be < chassis.wheelbase"),
])
def test_bad_values_are_refused(tmp_path, mutate, match):
    with pytest.raises(VehicleConfigError, match=match):
        load_vehicle_params(_write(tmp_path, mutate))


def test_unreadable_and_malformed(tmp_path):
    with pytest.raises(VehicleConfigError, match="cannot read"):
        load_vehicle_params(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("chassis: [1, 2")
    with pytest.raises(VehicleConfigError, match="not valid YAML"):
        load_vehicle_params(bad)
