"""Ground-truth vehicle simulator core (no ROS): parameters, tire, powertrain, dynamics, simulator."""

from dpm_ros.vehicle.errors import VehicleConfigError, VehicleError
from dpm_ros.vehicle.observation import WHEEL_NAMES, VehicleObservation
from dpm_ros.vehicle.params import VehicleParams, load_vehicle_params
from dpm_ros.vehicle.simulator import VehicleSimulator

__all__ = [
    "WHEEL_NAMES",
    "VehicleConfigError",
    "VehicleError",
    "VehicleObservation",
    "VehicleParams",
    "VehicleSimulator",
    "load_vehicle_params",
]
