"""The failsafe when commands stop: a physical deceleration with a steering law that keeps the car stable.

Why not "brake 0.5, steering held": pedal 0.5 is ≈ 5 m/s² on this car, more than a μ ≤ 0.5 road
can give on top of a corner's lateral acceleration; the forward load transfer then unloads the
rear axle and the car spins (measured on the circle: |β| up to 75° at μ 0.7, ``test/control/
test_safe_stop.py``).  The car does not know μ, so the stop is a deceleration target ``decel``
[m/s²], conservative by default (3 m/s²), brought in with a jerk limit and shared with the lateral
acceleration the corner still needs (friction circle on the budget seen at the cut), while the
steering holds the path curvature the car had at the cut and damps any yaw rate beyond it
(an ESC-like countersteer).  All of it from measured vx, vy, r and the applied steering angle.

Two users: the PI (``v_des`` stale) tracks :meth:`SafeStop.speed_target`, a speed falling at the
allowed deceleration; the simulator (its own command timeout, standing in for a car's failsafe)
turns the same deceleration into brake pedal with :class:`BrakeFeedback` on the measured
deceleration, and steers with :meth:`SafeStop.steering` when the steering commands are stale.
No ROS; see ``msg_docs/failsafe.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

#: below this speed [m/s] the path curvature is not measurable; the steering then holds its angle
V_MIN_CURVATURE = 1.0
#: below this speed [m/s] the car counts as stopped (no deceleration asked; the hold brake holds it)
STOPPED_SPEED = 0.1


class StopCommand(NamedTuple):
    """One period of the stop."""

    steer: float       # road-wheel angle [rad]
    v_target: float    # speed to track now [m/s] (the PI's v_des)
    decel: float       # deceleration asked now [m/s², ≥ 0] (the brake feedback's target)


@dataclass(frozen=True)
class SafeStopConfig:
    """The failsafe's settings (``config/vehicle_simulator.yaml``, ``config/pi_controller.yaml``)."""

    decel: float = 3.0              # [m/s²] target deceleration (μ unknown: conservative)
    jerk: float = 6.0               # [m/s³] ramp-in of the deceleration (load transfer)
    yaw_gain: float = 0.3           # [rad per rad/s] steering per yaw-rate excess over v·κ_cut
    steer_rate: float = 0.5         # [rad/s] most steering change of the law
    max_steer: float = 0.5          # [rad] road-wheel limit

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"safe stop {f.name} must be a finite number >= 0, got {v!r}")
        for name in ("decel", "jerk", "steer_rate", "max_steer"):
            if getattr(self, name) <= 0:
                raise ValueError(f"safe stop {name} must be > 0, got {getattr(self, name)}")


def _finite(*v: float) -> bool:
    return all(math.isfinite(x) for x in v)


class SafeStop:
    """One stop: :meth:`start` at the cut, then :meth:`update` once per control period."""

    def __init__(self, config: SafeStopConfig | None = None) -> None:
        self.config = config or SafeStopConfig()
        self.active = False
        self.elapsed = 0.0
        self.kappa = 0.0          # path curvature at the cut [1/m]
        self.steer = 0.0          # last steering of the law [rad]
        self.v_target = 0.0       # speed the stop aims at now [m/s]
        self.a_budget = 0.0       # friction budget seen at the cut [m/s²]

    def start(self, vx: float, vy: float, r: float, steer: float) -> None:
        """Begin a stop from the measured state and the applied road-wheel angle."""
        vx, vy, r, steer = (x if math.isfinite(x) else 0.0 for x in (vx, vy, r, steer))
        v = math.hypot(vx, vy)
        self.active = True
        self.elapsed = 0.0
        self.kappa = r / v if v > V_MIN_CURVATURE else 0.0
        self.steer = max(-self.config.max_steer, min(self.config.max_steer, steer))
        self.v_target = v
        # whatever the corner was using the road gave; never less than the target itself
        self.a_budget = max(abs(v * r), self.config.decel)

    def stop(self) -> None:
        self.active = False

    def decel_now(self, vx: float, r: float) -> float:
        """Deceleration allowed now [m/s² ≥ 0]: jerk-limited, inside the friction circle of the budget."""
        cfg = self.config
        a = min(cfg.decel, cfg.jerk * self.elapsed)
        a_lat = abs(vx * r) if _finite(vx, r) else self.a_budget
        room = math.sqrt(max(self.a_budget ** 2 - a_lat ** 2, 0.0))
        # at least a small share, so a car at its lateral limit still slows (and so frees grip)
        return min(a, max(room, 0.25 * cfg.decel))

    def update(self, vx: float, vy: float, r: float, dt: float) -> StopCommand:
        """Advance the stop by ``dt`` [s] from the measured state; starts one if none is active."""
        if not self.active:
            self.start(vx, vy, r, self.steer)
        dt = dt if math.isfinite(dt) and dt > 0 else 0.0
        self.elapsed += dt
        v_meas = math.hypot(vx, vy) if _finite(vx, vy) else self.v_target
        a = self.decel_now(vx, r) if v_meas > STOPPED_SPEED else 0.0
        # the target never runs ahead of the car by more than the PI needs to brake at ``a``
        self.v_target = max(0.0, min(self.v_target, v_meas + 0.5) - a * dt) if a > 0 else 0.0
        return StopCommand(self.steering(vx, vy, r, dt), self.v_target, a)

    def steering(self, vx: float, vy: float, r: float, dt: float) -> float:
        """Hold the cut's path curvature, countersteer a yaw rate beyond it; rate limited."""
        cfg = self.config
        if not _finite(vx, vy, r, dt):
            return self.steer
        v = math.hypot(vx, vy)
        want = self.steer
        if v > V_MIN_CURVATURE:
            want = self.steer + cfg.yaw_gain * (v * self.kappa - r)
        step = cfg.steer_rate * max(dt, 0.0)
        want = max(self.steer - step, min(self.steer + step, want))
        self.steer = max(-cfg.max_steer, min(cfg.max_steer, want))
        return self.steer


class BrakeFeedback:
    """Brake pedal for a deceleration target without a PI: feed-forward plus integral feedback.

    ``pedal_per_decel`` [1/(m/s²)] is the car's pedal for 1 m/s² (from its brake torque, wheel
    radius and mass); the integral corrects it on the measured deceleration −a_x.
    """

    def __init__(self, pedal_per_decel: float, ki: float = 0.05, pedal_max: float = 1.0) -> None:
        if not (math.isfinite(pedal_per_decel) and pedal_per_decel > 0):
            raise ValueError(f"pedal_per_decel must be > 0, got {pedal_per_decel}")
        self.pedal_per_decel = float(pedal_per_decel)
        self.ki = float(ki)
        self.pedal_max = float(pedal_max)
        self.integral = 0.0

    def reset(self) -> None:
        self.integral = 0.0

    def __call__(self, decel: float, measured_ax: float, dt: float) -> float:
        """Pedal in [0, pedal_max] for deceleration ``decel`` [m/s²] given the measured a_x [m/s²]."""
        if not _finite(decel, measured_ax, dt):
            return min(self.pedal_max, self.pedal_per_decel * decel) if math.isfinite(decel) else 0.0
        ff = self.pedal_per_decel * decel
        err = decel - (-measured_ax)
        cand = self.integral + self.ki * err * dt
        pedal = ff + cand
        if 0.0 <= pedal <= self.pedal_max:
            self.integral = cand
        return max(0.0, min(self.pedal_max, ff + self.integral))


def pedal_per_decel(mass: float, wheel_radius: float, brake_torque: float) -> float:
    """Brake pedal per m/s² of deceleration [1/(m/s²)]: m·r_w / T_brake,max (pedal 1 = full torque)."""
    return float(mass) * float(wheel_radius) / float(brake_torque)


class CarFailsafe:
    """What a car does on its own when commands go stale; the simulator node's failsafe block.

    Stale steering: the :class:`SafeStop` steering law.  Stale pedals: brake pedal from
    :class:`BrakeFeedback` on the stop's deceleration, ``hold_brake`` once slower than
    ``hold_speed``.  Fresh commands pass through; when both are fresh again the stop ends.
    """

    def __init__(self, config: SafeStopConfig, pedal_per_decel: float, hold_brake: float = 0.5,
                 hold_speed: float = 0.3) -> None:
        self.stop = SafeStop(config)
        self.brake = BrakeFeedback(pedal_per_decel)
        self.hold_brake = float(hold_brake)
        self.hold_speed = float(hold_speed)

    @property
    def active(self) -> bool:
        return self.stop.active

    def reset(self) -> None:
        """Forget the stop in progress (a new car state: the simulator's reset)."""
        self.stop.stop()
        self.brake.reset()

    def command(self, held: tuple[float, float, float], steering_stale: bool, pedals_stale: bool,
                vx: float, vy: float, r: float, ax: float, steer_applied: float,
                dt: float) -> tuple[float, float, float]:
        """(steer, throttle, brake) for the next period from the ``held`` commands and the measured state."""
        if not (steering_stale or pedals_stale):
            self.stop.stop()
            self.brake.reset()
            return held
        if not self.stop.active:
            self.stop.start(vx, vy, r, steer_applied)
            self.brake.reset()
        cmd = self.stop.update(vx, vy, r, dt)
        steer = cmd.steer if steering_stale else held[0]
        if not pedals_stale:
            return steer, held[1], held[2]
        speed = math.hypot(vx, vy) if _finite(vx, vy) else math.inf
        if speed < self.hold_speed:
            return steer, 0.0, self.hold_brake
        return steer, 0.0, self.brake(cmd.decel, ax, dt)


def pi_stop_pedals(stop: SafeStop, pi, vx: float, vy: float, r: float, dt: float) -> tuple[float, float]:
    """One period of the stop through a PI speed loop (``pi.update(v_des, v, dt)``): the PI tracks
    the stop's speed target; a stop never opens the throttle (it coasts instead)."""
    v_target = stop.update(vx, vy, r, dt).v_target
    _, brake = pi.update(v_target, vx, dt)
    return 0.0, brake
