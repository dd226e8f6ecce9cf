"""The chassis YAML: the shipped XC90 file or a short file for your car; bad values refused."""

from __future__ import annotations

import math

import pytest
import yaml

from dpm_ros.vehicle import load_vehicle_params
from dpm_ros.vehicle.chassis import chassis_of, load_chassis
from dpm_ros.vehicle.errors import VehicleConfigError


def test_shipped_vehicle_gives_the_same_constants_as_the_full_params():
    car, full = load_chassis(), load_vehicle_params()
    assert car.mass == full.mass and car.lf == full.lf and math.isclose(car.lr, full.lr)
    assert car.max_steer == full["steering.max_angle"] and car.max_steer_rate == full["steering.max_rate"]
    assert chassis_of(full) .mass == car.mass
    k = car.model_constants()
    assert math.isclose(k.fz_front, car.mass * 9.81 * car.lr / car.wheelbase)


def test_short_file_with_bare_numbers_and_an_fz_split(tmp_path):
    f = tmp_path / "car.yaml"
    f.write_text(yaml.safe_dump({"chassis": {"mass": 1200, "yaw_inertia": {"value": 1800.0, "source": "CAD"},
                                             "wheelbase": 2.5, "cg_to_front_axle": 1.0, "front_load_share": 0.62},
                                 "steering": {"max_angle": 0.6, "max_rate": 1.0}}))
    car = load_chassis(f)
    k = car.model_constants()
    assert k.mass == 1200 and math.isclose(k.lr, 1.5)
    assert math.isclose(k.fz_front, 1200 * 9.81 * 0.62) and math.isclose(k.fz_front + k.fz_rear, 1200 * 9.81)


@pytest.mark.parametrize("chassis, steering, words", [
    ({"mass": 1200, "yaw_inertia": 1800, "wheelbase": 2.5}, {"max_angle": 0.5, "max_rate": 1}, "missing"),
    ({"mass": -1, "yaw_inertia": 1800, "wheelbase": 2.5, "cg_to_front_axle": 1}, {"max_angle": 0.5, "max_rate": 1},
     "mass"),
    ({"mass": 1, "yaw_inertia": 1800, "wheelbase": 2.5, "cg_to_front_axle": 3}, {"max_angle": 0.5, "max_rate": 1},
     "wheelbase"),
    ({"mass": 1, "yaw_inertia": 1800, "wheelbase": 2.5, "cg_to_front_axle": 1}, {"max_angle": 30, "max_rate": 1},
     "road-wheel"),
    ({"mass": "heavy", "yaw_inertia": 1800, "wheelbase": 2.5, "cg_to_front_axle": 1},
     {"max_angle": 0.5, "max_rate": 1}, "number"),
])
def test_bad_chassis_refused(tmp_path, chassis, steering, words):
    f = tmp_path / "car.yaml"
    f.write_text(yaml.safe_dump({"chassis": chassis, "steering": steering}))
    with pytest.raises(VehicleConfigError, match=words):
        load_chassis(f)


def test_controller_steering_limits_come_from_the_vehicle_file(tmp_path):
    from dpm_ros.mppi.settings import load_controller_settings, smppi_config

    f = tmp_path / "car.yaml"
    f.write_text(yaml.safe_dump({"chassis": {"mass": 1200, "yaw_inertia": 1800, "wheelbase": 2.5,
                                             "cg_to_front_axle": 1.0},
                                 "steering": {"max_angle": 0.61, "max_rate": 0.9}}))
    shipped = smppi_config(load_controller_settings())
    # config/vehicle.yaml: full lock 0.5 rad, of which the plan uses steer_lock_share (0.8)
    assert shipped.steer_limit == pytest.approx(0.4) and shipped.steer_rate_limit == 0.7
    mine = smppi_config(load_controller_settings(overrides={"vehicle": str(f)}))
    assert mine.steer_limit == pytest.approx(0.8 * 0.61) and mine.steer_rate_limit == 0.9
    full = smppi_config(load_controller_settings(overrides={"vehicle": str(f), "steer_lock_share": 1.0}))
    assert full.steer_limit == 0.61
    with pytest.raises(ValueError, match="steer_lock_share"):
        smppi_config(load_controller_settings(overrides={"steer_lock_share": 1.5}))
    fixed = smppi_config(load_controller_settings(overrides={"vehicle": str(f), "steer_limit": 0.3}))
    assert fixed.steer_limit == 0.3 and fixed.steer_rate_limit == 0.9


def test_the_example_car_file_loads():
    from dpm_ros.paths import config_file

    car = load_chassis(config_file("vehicles/example_car.yaml"))
    assert car.mass == 1450.0 and math.isclose(car.lr, 1.5) and car.max_steer == 0.55
