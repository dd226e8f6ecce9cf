"""PI low-level speed controller: desired speed v_des -> throttle / brake pedal positions.

The paper drives an automatic-gearbox car with v_des as the action and lets a PI loop handle the
pedals, because throttle-to-acceleration changes with every gear shift.  One signed effort
u = kff·v_des + kp·e + ki·∫e is split into throttle (u > 0) and brake (u < 0, times brake_ratio).
Anti-windup is conditional integration: the integrator does not grow while the effort is saturated
in the direction the error pushes.  Below ``hold_speed`` with v_des ≈ 0 it holds the car with a
fixed brake, so an idling torque converter cannot creep it forward.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import yaml


@dataclass(frozen=True)
class PIGains:
    """Gains and limits of the PI speed loop (``config/pi_controller.yaml``)."""

    kp: float = 0.35            # effort per m/s of speed error
    ki: float = 0.05            # effort per m of integrated error
    kff: float = 0.012          # feed-forward effort per m/s of v_des (rolling + aero drag)
    integral_limit: float = 4.0  # |∫e| bound [m]
    brake_ratio: float = 0.6    # brake pedal per unit negative effort
    throttle_max: float = 1.0
    brake_max: float = 1.0
    hold_speed: float = 0.3     # [m/s] below this with v_des < hold_vdes: hold brake
    hold_vdes: float = 0.05     # [m/s]
    hold_brake: float = 0.3     # brake pedal used to hold the car at standstill

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"PI gain {f.name} must be a finite number, got {v!r}")
        for name in ("kp", "ki", "kff", "integral_limit", "brake_ratio", "hold_speed", "hold_vdes",
                     "hold_brake"):
            if getattr(self, name) < 0:
                raise ValueError(f"PI gain {name} must be >= 0, got {getattr(self, name)}")
        for name in ("throttle_max", "brake_max", "hold_brake"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"PI limit {name} must be in [0, 1], got {getattr(self, name)}")

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def load_pi_gains(path: str | Path | None = None) -> PIGains:
    """Read gains from a ROS params YAML (``pi_controller: ros__parameters: {...}``)."""
    if path is None:
        from dpm_ros.paths import config_file

        path = config_file("pi_controller.yaml")
    with open(path, encoding="utf-8") as fh:
        doc: Any = yaml.safe_load(fh) or {}
    params = doc.get("pi_controller", {}).get("ros__parameters", doc)
    names = {f.name for f in fields(PIGains)}
    return PIGains(**{k: float(v) for k, v in params.items() if k in names})


class PISpeedController:
    """Discrete PI speed loop; call :meth:`update` once per control period."""

    def __init__(self, gains: PIGains | None = None) -> None:
        self.gains = gains or PIGains()
        self.integral = 0.0

    def reset(self) -> None:
        self.integral = 0.0

    def update(self, v_des: float, v: float, dt: float) -> tuple[float, float]:
        """Return (throttle, brake) in [0, 1] for desired speed ``v_des`` and measured ``v`` [m/s].

        Non-finite inputs give the safe command: no throttle, hold brake, integrator reset.
        """
        g = self.gains
        if not (math.isfinite(v_des) and math.isfinite(v) and math.isfinite(dt)) or dt < 0:
            self.integral = 0.0
            return 0.0, g.hold_brake
        v_des = max(0.0, v_des)
        if v_des < g.hold_vdes and v < g.hold_speed:
            self.integral = 0.0
            return 0.0, g.hold_brake
        err = v_des - v
        effort_p = g.kff * v_des + g.kp * err
        candidate = self.integral + err * dt
        candidate = min(g.integral_limit, max(-g.integral_limit, candidate))
        effort = effort_p + g.ki * candidate
        saturated_high = effort > g.throttle_max and err > 0
        saturated_low = effort < -g.brake_max / max(g.brake_ratio, 1e-9) and err < 0
        if not (saturated_high or saturated_low):
            self.integral = candidate
        effort = effort_p + g.ki * self.integral
        if effort >= 0.0:
            return min(effort, g.throttle_max), 0.0
        return 0.0, min(-effort * g.brake_ratio, g.brake_max)
