"""Vehicle parameters: ``config/vehicle.yaml`` -> a validated, immutable record.

Each YAML entry is ``{value: ..., source: "..."}`` so that where a number came from stays next to
it.  The numba kernels take the scalars as one float64 array in the order of :data:`SCALARS` and the
tables (torque curve, gear ratios, shift speeds) as separate arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from dpm_ros.vehicle.errors import VehicleConfigError

# Scalar parameters in kernel order ("section.key").
SCALARS: tuple[str, ...] = (
    "chassis.mass", "chassis.yaw_inertia", "chassis.wheelbase", "chassis.cg_to_front_axle",
    "chassis.track_front", "chassis.track_rear", "chassis.cg_height",
    "chassis.roll_stiffness_front_share", "chassis.load_transfer_lag", "chassis.drag_coefficient",
    "chassis.frontal_area", "chassis.air_density", "chassis.rolling_resistance", "chassis.gravity",
    "steering.max_angle", "steering.max_rate", "steering.lag", "steering.ackermann",
    "wheels.radius", "wheels.inertia", "wheels.relaxation_length_long",
    "wheels.relaxation_length_lat", "wheels.low_speed_damping", "wheels.low_speed",
    "wheels.max_transient_slip",
    "tire.nominal_load", "tire.PCX1", "tire.PDX1", "tire.PDX2", "tire.PEX1", "tire.PEX2",
    "tire.PKX1", "tire.PKX2", "tire.PKX3", "tire.PCY1", "tire.PDY1", "tire.PDY2", "tire.PEY1",
    "tire.PEY2", "tire.PKY1", "tire.PKY2", "tire.RBX1", "tire.RBX2", "tire.RCX1", "tire.RBY1",
    "tire.RBY2", "tire.RCY1", "tire.stiffness_mu_sensitivity",
    "engine.inertia", "engine.idle_rpm", "engine.idle_gain", "engine.friction_torque",
    "engine.friction_viscous", "engine.rev_limit_rpm", "engine.throttle_lag",
    "torque_converter.capacity_factor", "torque_converter.stall_torque_ratio",
    "torque_converter.coupling_speed_ratio",
    "transmission.final_drive", "transmission.efficiency", "transmission.awd_front_share",
    "transmission.downshift_hysteresis_kmh", "transmission.shift_time",
    "transmission.shift_torque_dip", "transmission.min_time_between_shifts",
    "brakes.max_torque", "brakes.front_share", "brakes.dead_time", "brakes.lag",
    "brakes.abs_slip_start", "brakes.abs_slip_full",
)
TABLES: tuple[str, ...] = (
    "engine.torque_curve_rpm", "engine.torque_curve_nm", "transmission.gear_ratios",
    "transmission.upshift_light_kmh", "transmission.upshift_full_kmh",
)
# Parameters that must be strictly positive; shares/fractions must lie in [0, 1].
_POSITIVE = {
    "chassis.mass", "chassis.yaw_inertia", "chassis.wheelbase", "chassis.cg_to_front_axle",
    "chassis.track_front", "chassis.track_rear", "chassis.cg_height", "chassis.load_transfer_lag",
    "chassis.gravity", "steering.max_angle", "steering.max_rate", "steering.lag", "wheels.radius",
    "wheels.inertia", "wheels.relaxation_length_long", "wheels.relaxation_length_lat",
    "wheels.low_speed", "wheels.max_transient_slip", "tire.nominal_load", "tire.PDX1", "tire.PDY1",
    "tire.PKX1", "tire.PKY1", "tire.PKY2", "tire.PCX1", "tire.PCY1", "engine.inertia",
    "engine.idle_rpm", "engine.rev_limit_rpm", "engine.throttle_lag",
    "torque_converter.capacity_factor", "torque_converter.stall_torque_ratio",
    "torque_converter.coupling_speed_ratio", "transmission.final_drive", "transmission.efficiency",
    "transmission.shift_time", "brakes.max_torque", "brakes.lag", "brakes.abs_slip_full",
}
_FRACTIONS = {
    "chassis.roll_stiffness_front_share", "steering.ackermann", "tire.stiffness_mu_sensitivity",
    "torque_converter.coupling_speed_ratio", "transmission.efficiency",
    "transmission.awd_front_share", "transmission.shift_torque_dip", "brakes.front_share",
}


@dataclass(frozen=True)
class VehicleParams:
    """All simulator parameters; ``values`` maps "section.key" to floats or float tuples."""

    values: dict[str, Any]
    sources: dict[str, str] = field(default_factory=dict)
    path: str = ""

    def __getitem__(self, key: str) -> Any:
        return self.values[key]

    # Convenience accessors used by the physics layers of the learned models and the controller.
    @property
    def mass(self) -> float:
        return float(self.values["chassis.mass"])

    @property
    def yaw_inertia(self) -> float:
        return float(self.values["chassis.yaw_inertia"])

    @property
    def lf(self) -> float:
        return float(self.values["chassis.cg_to_front_axle"])

    @property
    def lr(self) -> float:
        return float(self.values["chassis.wheelbase"]) - self.lf

    @property
    def wheelbase(self) -> float:
        return float(self.values["chassis.wheelbase"])

    def scalar_array(self) -> np.ndarray:
        """Scalars in :data:`SCALARS` order, for the numba kernels."""
        return np.array([float(self.values[k]) for k in SCALARS], dtype=np.float64)

    def table(self, key: str) -> np.ndarray:
        return np.asarray(self.values[key], dtype=np.float64)

    def replace(self, **changes: Any) -> VehicleParams:
        """Copy with some values changed, keys given as section__key (``chassis__mass=2000``)."""
        values = dict(self.values)
        for k, v in changes.items():
            key = k.replace("__", ".")
            if key not in values:
                raise VehicleConfigError(f"unknown vehicle parameter {key!r}")
            values[key] = v
        return _validated(values, dict(self.sources), self.path)


def _validated(values: dict[str, Any], sources: dict[str, str], path: str) -> VehicleParams:
    where = path or "vehicle parameters"
    for key in SCALARS:
        v = values.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise VehicleConfigError(f"{where}: {key} must be a finite number, got {v!r}")
        values[key] = float(v)
        if key in _POSITIVE and v <= 0:
            raise VehicleConfigError(f"{where}: {key} must be > 0, got {v}")
        if key in _FRACTIONS and not 0.0 <= v <= 1.0:
            raise VehicleConfigError(f"{where}: {key} must be in [0, 1], got {v}")
    for key in TABLES:
        v = values.get(key)
        try:
            arr = tuple(float(x) for x in v)
        except (TypeError, ValueError):
            raise VehicleConfigError(f"{where}: {key} must be a list of numbers") from None
        if not arr or not all(math.isfinite(x) for x in arr):
            raise VehicleConfigError(f"{where}: {key} must be a non-empty list of finite numbers")
        values[key] = arr
    if len(values["transmission.gear_ratios"]) != 8:
        raise VehicleConfigError(f"{where}: transmission.gear_ratios must list 8 gears")
    for key in ("transmission.upshift_light_kmh", "transmission.upshift_full_kmh"):
        if len(values[key]) != 7:
            raise VehicleConfigError(f"{where}: {key} must list 7 upshift speeds (1->2 .. 7->8)")
    rpm, nm = values["engine.torque_curve_rpm"], values["engine.torque_curve_nm"]
    if len(rpm) != len(nm) or any(b <= a for a, b in zip(rpm, rpm[1:])):
        raise VehicleConfigError(f"{where}: engine torque curve needs increasing rpm, same length as torque")
    if values["chassis.cg_to_front_axle"] >= values["chassis.wheelbase"]:
        raise VehicleConfigError(f"{where}: chassis.cg_to_front_axle must be < chassis.wheelbase")
    if values["brakes.abs_slip_start"] >= values["brakes.abs_slip_full"]:
        raise VehicleConfigError(f"{where}: brakes.abs_slip_start must be < brakes.abs_slip_full")
    if values["brakes.dead_time"] < 0:
        raise VehicleConfigError(f"{where}: brakes.dead_time must be >= 0")
    return VehicleParams(values=values, sources=sources, path=path)


def read_vehicle_yaml(path: str | Path | None = None) -> tuple[Path, dict]:
    """(path, the parsed mapping of sections) of a vehicle YAML ('' / None: the shipped ``config/vehicle.yaml``)."""
    if path is None or str(path) == "":
        from dpm_ros.paths import config_file

        path = config_file("vehicle.yaml")
    path = Path(path).expanduser()
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise VehicleConfigError(f"cannot read vehicle config {path}: {err.strerror}") from None
    except yaml.YAMLError as err:
        raise VehicleConfigError(f"vehicle config {path} is not valid YAML: {err}") from None
    if not isinstance(doc, dict):
        raise VehicleConfigError(f"vehicle config {path}: expected a mapping of sections")
    return path, doc


def load_vehicle_params(path: str | Path | None = None) -> VehicleParams:
    """Read and validate a vehicle YAML (default: the shipped ``config/vehicle.yaml``).

    Raises:
        VehicleConfigError: unreadable file, missing key, missing source or out-of-range value.
    """
    path, doc = read_vehicle_yaml(path)
    values: dict[str, Any] = {}
    sources: dict[str, str] = {}
    for section, entries in doc.items():
        if not isinstance(entries, dict):
            raise VehicleConfigError(f"vehicle config {path}: section {section!r} must be a mapping")
        for key, entry in entries.items():
            name = f"{section}.{key}"
            if not isinstance(entry, dict) or "value" not in entry:
                raise VehicleConfigError(f"vehicle config {path}: {name} must be {{value: ..., source: ...}}")
            if not str(entry.get("source", "")).strip():
                raise VehicleConfigError(f"vehicle config {path}: {name} has no source")
            values[name] = entry["value"]
            sources[name] = str(entry["source"])
    missing = [k for k in (*SCALARS, *TABLES) if k not in values]
    if missing:
        raise VehicleConfigError(f"vehicle config {path}: missing {', '.join(missing)}")
    return _validated(values, sources, str(path))
