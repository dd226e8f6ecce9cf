"""The few vehicle numbers the learned models, the controller and the training driver need.

One record (:class:`Chassis`) and one derived view of it (:class:`VehicleConstants`, what a model
file stores and the DPM's physics layers read), with one validator and one error type
(:class:`~dpm_ros.vehicle.errors.VehicleConfigError`, a ``ValueError``).  The simulator's full
:class:`~dpm_ros.vehicle.VehicleParams` gives its chassis by :func:`chassis_of`.

m, Iz, lf, lr (and the static Fz split) for the DPM's physics layers; the steering angle and rate
limits for the controller's action bounds and the maneuver driver.  They come from a vehicle
YAML: either our simulator's full ``config/vehicle.yaml`` or a short file for *your* car with only
the ``chassis`` and ``steering`` blocks (see ``config/vehicles/example_car.yaml``).  Entries are
``{value: ..., source: ...}`` as in the full file, or bare numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dpm_ros.vehicle.errors import VehicleConfigError

_REQUIRED = ("chassis.mass", "chassis.yaw_inertia", "chassis.wheelbase", "chassis.cg_to_front_axle",
             "steering.max_angle", "steering.max_rate")

#: optional vehicle-file keys → Chassis fields
_OPTIONAL = {"chassis.cg_height": "cg_height", "transmission.awd_front_share": "drive_front_share",
             "brakes.front_share": "brake_front_share"}


@dataclass(frozen=True)
class Chassis:
    mass: float                  # [kg]
    yaw_inertia: float           # [kg m²]
    wheelbase: float             # [m]
    lf: float                    # CoG to front axle [m]
    max_steer: float             # road-wheel angle bound [rad]
    max_steer_rate: float        # [rad/s]
    gravity: float = 9.81
    front_load_share: float | None = None   # static Fz front / total; None: lr / L (CoG position)
    source: str = ""
    # optional, for the DPM's load transfer / combined-slip options (None where the file lacks them)
    cg_height: float | None = None          # [m]
    drive_front_share: float | None = None  # front share of the drive force
    brake_front_share: float | None = None  # front share of the brake force

    def __post_init__(self) -> None:
        _check(self, f"{self.source or 'vehicle'}:", ("mass", "yaw_inertia", "wheelbase", "lf", "max_steer",
                                                     "max_steer_rate", "gravity", "cg_height"))
        if not self.lf < self.wheelbase:
            raise VehicleConfigError(f"{self.source or 'vehicle'}: cg_to_front_axle {self.lf} must be < wheelbase "
                                     f"{self.wheelbase}")
        if self.max_steer >= 1.5:
            raise VehicleConfigError(f"{self.source or 'vehicle'}: steering.max_angle {self.max_steer} rad is not a "
                                     "road-wheel angle")

    @property
    def lr(self) -> float:
        return self.wheelbase - self.lf

    def model_constants(self) -> VehicleConstants:
        """The DPM's view of this chassis (:class:`VehicleConstants`)."""
        return VehicleConstants(mass=self.mass, yaw_inertia=self.yaw_inertia, lf=self.lf, lr=self.lr,
                                gravity=self.gravity, front_load_share=self.front_load_share,
                                max_steer_rate=self.max_steer_rate, drive_front_share=self.drive_front_share,
                                brake_front_share=self.brake_front_share, cg_height=self.cg_height)


@dataclass(frozen=True)
class VehicleConstants:
    """m, Iz, lf, lr (and g) — the only vehicle knowledge the DPM gets (from the vehicle YAML)."""

    mass: float
    yaw_inertia: float
    lf: float
    lr: float
    gravity: float = 9.81
    front_load_share: float | None = None   # static Fz split; None: from the CoG position, lr / (lf + lr)
    max_steer_rate: float | None = None     # [rad/s] steering actuator rate limit (start value of the learned one)
    drive_front_share: float | None = None  # front share of drive force (combined_slip "ellipse")
    brake_front_share: float | None = None  # front share of braking force (combined_slip "ellipse")
    cg_height: float | None = None          # [m] CoG height (load_transfer)

    def __post_init__(self) -> None:
        _check(self, "vehicle constant", ("mass", "yaw_inertia", "lf", "lr", "gravity", "max_steer_rate", "cg_height"))

    @property
    def front_share(self) -> float:
        return self.lr / (self.lf + self.lr) if self.front_load_share is None else float(self.front_load_share)

    @property
    def fz_front(self) -> float:
        """Static front-axle load [N]."""
        return self.mass * self.gravity * self.front_share

    @property
    def fz_rear(self) -> float:
        return self.mass * self.gravity * (1.0 - self.front_share)

    @classmethod
    def from_vehicle_params(cls, params: Any) -> VehicleConstants:
        """The constants of a full :class:`~dpm_ros.vehicle.VehicleParams` (via its chassis block)."""
        return chassis_of(params).model_constants()



#: optional fields (None: the file lacks them); the shares are fractions in [0, 1]
_MAY_BE_NONE = ("front_load_share", "max_steer_rate", "drive_front_share", "brake_front_share", "cg_height")
_SHARES = ("drive_front_share", "brake_front_share")      # a rear- or front-driven car is 0 or 1


def _check(record: Any, prefix: str, positive: tuple[str, ...]) -> None:
    """The one validator of both records: positive finite numbers, fractions, the static load split."""
    for k in positive:
        v = getattr(record, k)
        if v is None and k in _MAY_BE_NONE:
            continue
        if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise VehicleConfigError(f"{prefix} {k} must be a positive number, got {v!r}")
    for k in _SHARES:
        v = getattr(record, k)
        if v is not None and (isinstance(v, bool) or not (isinstance(v, (int, float)) and 0.0 <= v <= 1.0)):
            raise VehicleConfigError(f"{prefix} {k} must be in [0, 1], got {v!r}")
    share = record.front_load_share
    if share is not None and not (isinstance(share, (int, float)) and 0.0 < share < 1.0):
        raise VehicleConfigError(f"{prefix} front_load_share must be in (0, 1), got {share!r}")


def _value(entry: Any, name: str, path: str) -> float:
    v = entry.get("value") if isinstance(entry, dict) else entry
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise VehicleConfigError(f"vehicle config {path}: {name} must be a number (or {{value, source}}), got {v!r}")
    return float(v)


def load_chassis(path: str | Path | None = None) -> Chassis:
    """The chassis and steering numbers of a vehicle YAML ('' / None: the shipped ``config/vehicle.yaml``)."""
    from dpm_ros.vehicle.params import read_vehicle_yaml

    path, doc = read_vehicle_yaml(path)
    flat: dict[str, Any] = {}
    for section in ("chassis", "steering", "transmission", "brakes"):
        block = doc.get(section) or {}
        if not isinstance(block, dict):
            raise VehicleConfigError(f"vehicle config {path}: section {section!r} must be a mapping")
        for key, entry in block.items():
            flat[f"{section}.{key}"] = entry
    missing = [k for k in _REQUIRED if k not in flat]
    if missing:
        raise VehicleConfigError(f"vehicle config {path}: missing {', '.join(missing)}")
    num = {k: _value(flat[k], k, str(path)) for k in flat if k in _REQUIRED or k in (
        "chassis.gravity", "chassis.front_load_share", *_OPTIONAL)}
    return Chassis(mass=num["chassis.mass"], yaw_inertia=num["chassis.yaw_inertia"],
                   wheelbase=num["chassis.wheelbase"], lf=num["chassis.cg_to_front_axle"],
                   max_steer=num["steering.max_angle"], max_steer_rate=num["steering.max_rate"],
                   gravity=num.get("chassis.gravity", 9.81), front_load_share=num.get("chassis.front_load_share"),
                   source=str(path), **{field: num.get(key) for key, field in _OPTIONAL.items()})


def chassis_of(params: Any = None) -> Chassis:
    """A :class:`Chassis` from itself, a full :class:`~dpm_ros.vehicle.VehicleParams`, or None (the shipped car)."""
    if params is None:
        return load_chassis()
    if isinstance(params, Chassis):
        return params
    return Chassis(mass=params.mass, yaw_inertia=params.yaw_inertia, wheelbase=params.wheelbase, lf=params.lf,
                   max_steer=float(params["steering.max_angle"]), max_steer_rate=float(params["steering.max_rate"]),
                   gravity=float(params["chassis.gravity"]), source=getattr(params, "path", ""),
                   **{field: float(params.values[key]) for key, field in _OPTIONAL.items() if key in params.values})
