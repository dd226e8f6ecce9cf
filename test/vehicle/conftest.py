"""Shared fixtures for the simulator physics tests."""

from __future__ import annotations

import pytest

from dpm_ros.track import load_track
from dpm_ros.vehicle import VehicleSimulator, load_vehicle_params


@pytest.fixture(scope="session")
def params():
    return load_vehicle_params()


@pytest.fixture()
def flat_sim(params):
    """Factory: a simulator on flat ground at friction ``mu``."""

    def make(mu: float = 1.0, **kw) -> VehicleSimulator:
        return VehicleSimulator(params, load_track("flat_ground", mu=mu), **kw)

    return make
