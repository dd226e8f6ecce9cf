"""The four training maneuvers of the paper (Sec. IV-C), as drivers that answer odometry.

A :class:`ManeuverDriver` maps ``(t, state)`` to ``(steer [rad], v_des [m/s])``: ``t`` is the time
since the first odometry message ([s], ``(ns - ns0) * 1e-9``), ``state = (x, y, yaw, vx, vy, r)`` is
what ``/vehicle/odom`` carries.  Drivers never see friction or other ground truth; the track
maneuvers use the track's *geometry* only (centre line, width, curvature).  Each driver owns one
``numpy.random.Generator`` seeded once in its constructor, so a seed fixes the whole command
sequence for a given sequence of states.  Call :meth:`command` once per new stamp: it advances the
driver's state (random segments, adaptation); repeated stamps are the caller's business (the node
caches its last answer).

* :class:`ZigZag` (track): pure pursuit on the centre line at 3-6 m/s with a superimposed sinusoidal
  steering weave, random amplitude/period per cycle.
* :class:`HighSpeed` (track): pure pursuit as fast as allowed — up to ``v_max``, braking for corners
  from the curvature ahead and a lateral-acceleration budget that shrinks while the driver sees the
  car slide (slip toward the outside, yaw rate above the steered one, a front axle that no longer
  answers its slip angle, running wide) and grows back slowly.
* :class:`Slide` (flat ground): run-ups to 7-11 m/s followed by steering steps, ramps, flicks,
  throttle lifts or braking in the turn (or 4-7 m/s and then full throttle in the turn), then a
  recovery; spins are caught, and the car returns toward the origin when far away.
* :class:`RandomMotion` (flat ground): smooth random (δ, v_des) — smoothstep transitions between
  random knots over the whole steering range and [0, v_max], plus Ornstein-Uhlenbeck jitter;
  spins are caught, and the car returns toward the origin when far away.

Every command is clipped to ±``steering.max_angle`` and [0, ``v_max``].  On a track, a car outside
the lane (``track.is_outside``) is slowed to ``v_recover`` and steered back to the centre line.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from dpm_ros.driving.path_following import PurePursuit, SpeedEnvelope, wrap_angle
from dpm_ros.planar import PlanarState
from dpm_ros.track import Track, TrackError
from dpm_ros.vehicle import VehicleParams
from dpm_ros.vehicle.chassis import Chassis, chassis_of

#: The paper's speed limit: 40 km/h.
V_MAX = 40.0 / 3.6
MANEUVERS = ("zigzag", "high_speed", "slide", "random")
TRACK_MANEUVERS = ("zigzag", "high_speed")
FLAT_MANEUVERS = ("slide", "random")


#: the odometry floats a driver uses (x, y, yaw, vx, vy, r)
DriverState = PlanarState


def yaw_through_quaternion(yaw: float) -> float:
    """The yaw a node reads back from ``/vehicle/odom``: yaw -> quaternion -> yaw.

    Exactly the arithmetic of :func:`dpm_ros.nodes.messages.yaw_to_quaternion` followed by
    :func:`dpm_ros.nodes.messages.quaternion_to_yaw` (a few ulp from ``yaw``), so an in-process run
    feeds its driver the very floats the graph's driver node gets.
    """
    half = 0.5 * yaw
    qx, qy, qz, qw = 0.0, 0.0, math.sin(half), math.cos(half)
    siny = 2.0 * (qw * qz + qx * qy)
    cosy = 1.0 - 2.0 * (qy * qy + qz * qz)
    return math.atan2(siny, cosy)


@runtime_checkable
class ManeuverDriver(Protocol):
    """``command(t, state) -> (steer [rad], v_des [m/s])``, once per new odometry stamp."""

    name: str

    def command(self, t: float, state: Sequence[float]) -> tuple[float, float]: ...


def _smoothstep(u: float) -> float:
    u = min(max(u, 0.0), 1.0)
    return u * u * (3.0 - 2.0 * u)


class _Driver:
    """Clipping, the non-finite guard, dt bookkeeping and the seeded generator of every maneuver."""

    name = ""

    def __init__(self, seed: int, v_max: float, params: Chassis | VehicleParams | None) -> None:
        if not (math.isfinite(v_max) and v_max > 0):
            raise ValueError(f"v_max must be > 0, got {v_max}")
        if isinstance(seed, bool) or int(seed) != seed or seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
        params = chassis_of(params)
        self._params = params
        self.steer_max = float(params.max_steer)
        self.wheelbase = float(params.wheelbase)
        self.v_max = float(v_max)
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.t_prev: float | None = None
        self.last_steer = 0.0
        self.last_v_des = 0.0

    def command(self, t: float, state: Sequence[float]) -> tuple[float, float]:
        """(steer, v_des) for the odometry ``state`` at ``t`` (advances the driver)."""
        st = DriverState(*(float(v) for v in state))
        t = float(t)
        if not (math.isfinite(t) and all(math.isfinite(v) for v in st)):
            return 0.0, 0.0  # no usable odometry: straight ahead, stop; the state does not advance
        dt = 0.0 if self.t_prev is None else max(t - self.t_prev, 0.0)
        self.t_prev = t
        steer, v_des = self._command(t, dt, st)
        steer = min(max(steer, -self.steer_max), self.steer_max) if math.isfinite(steer) else 0.0
        v_des = min(max(v_des, 0.0), self.v_max) if math.isfinite(v_des) else 0.0
        self.last_steer, self.last_v_des = steer, v_des
        return steer, v_des

    def _command(self, t: float, dt: float, st: DriverState) -> tuple[float, float]:
        raise NotImplementedError

    # helpers ---------------------------------------------------------------------------------
    def heading_steer(self, st: DriverState, yaw_goal: float, gain: float = 1.2, limit: float = 0.3) -> float:
        """Steer toward heading ``yaw_goal`` (P on the heading error, damped by the yaw rate)."""
        err = wrap_angle(yaw_goal - st.yaw)
        return min(max(gain * err - 0.3 * st.r, -limit), limit)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(seed={self.seed}, v_max={self.v_max:g})"


class _TrackDriver(_Driver):
    """Common parts of the track maneuvers: pure pursuit, speed envelope, off-track recovery."""

    def __init__(self, track: Track, seed: int, v_max: float, params: Chassis | VehicleParams | None,
                 v_recover: float = 3.0, **pursuit: float) -> None:
        super().__init__(seed, v_max, params)
        if track.path is None or track.width is None:
            raise TrackError(f"{self.name} needs a track with a centre line; {track.name!r} is flat ground")
        self.track = track
        self.half_width = 0.5 * float(track.width)
        self.pursuit = PurePursuit(track, self.wheelbase, **pursuit)
        self.envelope = SpeedEnvelope(track)
        self.v_recover = float(v_recover)
        self.outside_steps = 0

    def recover(self, st: DriverState, v: float) -> tuple[float, float]:
        """Outside the lane: head for the centre line ``lookahead_min`` ahead at ``v_recover`` at most."""
        self.outside_steps += 1
        back = self.pursuit(st.x, st.y, st.yaw, st.vx, lookahead=self.pursuit.lookahead_min)
        return 1.5 * back.bearing, min(v, self.v_recover)

    def countersteer(self, st: DriverState, steer: float, gain: float) -> float:
        """Yaw-rate feedback against oversteer: only when the car yaws faster than ``steer`` asks."""
        r_des = st.vx * math.tan(steer) / self.wheelbase
        excess = st.r - r_des
        return steer - gain * excess if excess * st.r > 0.0 else steer


class ZigZag(_TrackDriver):
    """Zig-zag along the centre line at low speed (pure pursuit + random steering weave)."""

    name = "zigzag"

    def __init__(self, track: Track, seed: int = 0, v_max: float = V_MAX, params: Chassis | VehicleParams | None = None, *,
                 v_range: tuple[float, float] = (3.0, 6.0), hold_range: tuple[float, float] = (6.0, 15.0),
                 amp_range: tuple[float, float] = (0.04, 0.16), period_range: tuple[float, float] = (1.5, 4.0),
                 a_lat: float = 3.0, a_brake: float = 2.0) -> None:
        super().__init__(track, seed, v_max, params, lookahead_min=4.0, lookahead_time=0.8)
        self.v_range, self.hold_range = v_range, hold_range
        self.amp_range, self.period_range = amp_range, period_range
        self.a_lat, self.a_brake = float(a_lat), float(a_brake)
        self.w_start, self.w_amp, self.w_period = 0.0, 0.0, 1.0
        self.v_start, self.v_target, self.v_hold = 0.0, 0.0, 1.0
        self._new_weave(0.0)
        self._new_speed(0.0)

    def _new_weave(self, start: float) -> None:
        sign = 1.0 if self.rng.random() < 0.5 else -1.0
        self.w_start = start
        self.w_amp = sign * float(self.rng.uniform(*self.amp_range))
        self.w_period = float(self.rng.uniform(*self.period_range))

    def _new_speed(self, start: float) -> None:
        self.v_start = start
        self.v_target = float(self.rng.uniform(*self.v_range))
        self.v_hold = float(self.rng.uniform(*self.hold_range))

    def _command(self, t: float, dt: float, st: DriverState) -> tuple[float, float]:
        while t - self.w_start >= self.w_period:
            self._new_weave(self.w_start + self.w_period)
        while t - self.v_start >= self.v_hold:
            self._new_speed(self.v_start + self.v_hold)
        tr = self.pursuit(st.x, st.y, st.yaw, st.vx)
        v = min(self.v_target, self.envelope.v_allowed(tr.s, st.vx, self.a_lat, self.a_brake))
        if tr.outside:
            return self.recover(st, v)
        weave = self.w_amp * math.sin(2.0 * math.pi * (t - self.w_start) / self.w_period)
        if weave * tr.offset > 0.0:  # the weave pushes further out: fade it toward the lane edge
            weave *= min(max((self.half_width - abs(tr.offset)) / (0.5 * self.half_width), 0.0), 1.0)
        return tr.steer + weave, v


class HighSpeed(_TrackDriver):
    """Centre line as fast as allowed, with a lateral-acceleration budget adapted to observed sliding.

    v_des is the lowest of ``v_max`` times a random cap (85-100 %, redrawn every 10-25 s), the
    :class:`~dpm_ros.driving.path_following.SpeedEnvelope` speed for the budget ``a_lat`` (braking
    at ``brake_ratio * a_lat``), and — a friction circle — ``vx + accel_margin * headroom`` with
    ``headroom = 1 - |vx r| / a_lat`` (at least ``min_headroom``), so the throttle opens only as far
    as the cornering leaves room.  Steering is pure pursuit plus yaw-rate countersteer against
    oversteer.

    Slide indicators, from odometry, the driver's own last command and the track geometry only
    (never μ): the body slips toward the outside of the turn by more than ``beta_slide``; the car
    yaws faster than ``yaw_ratio_over`` times the kinematic ``vx tan(δ) / L``; the front axle's
    lateral acceleration per slip angle, ``|vx r| / |α_f|`` with ``α_f = atan((vy + lf r) / vx) − δ``,
    falls below ``stiffness_slide`` times its dry-road linear value ``front_ay_per_rad`` (the
    driver's feel for the car); or the car runs wide by ``wide_slide`` half-widths in a corner.
    While sliding the budget shrinks by the factor ``drop`` per second (not below ``a_lat_min``);
    otherwise it grows by ``recover_rate`` [m/s² per s] up to ``a_lat_max``.  Oversteer also holds
    the speed (no lift, no hard braking).
    """

    name = "high_speed"

    def __init__(self, track: Track, seed: int = 0, v_max: float = V_MAX, params: Chassis | VehicleParams | None = None, *,
                 a_lat0: float = 6.0, a_lat_min: float = 2.5, a_lat_max: float = 9.0, brake_ratio: float = 0.7,
                 drop: float = 0.5, recover_rate: float = 0.12, beta_slide: float = 0.05,
                 yaw_ratio_over: float = 1.3, front_ay_per_rad: float = 100.0, stiffness_slide: float = 0.5,
                 wide_slide: float = 0.6, accel_margin: float = 3.0, min_headroom: float = 0.15,
                 countersteer_gain: float = 0.3, cap_range: tuple[float, float] = (0.85, 1.0),
                 hold_range: tuple[float, float] = (10.0, 25.0)) -> None:
        super().__init__(track, seed, v_max, params, lookahead_min=5.0, lookahead_time=0.7, lookahead_max=14.0)
        self.a_lat = float(a_lat0)
        self.a_lat_min, self.a_lat_max = float(a_lat_min), float(a_lat_max)
        self.brake_ratio, self.drop, self.recover_rate = float(brake_ratio), float(drop), float(recover_rate)
        self.beta_slide, self.yaw_ratio_over = float(beta_slide), float(yaw_ratio_over)
        self.front_ay_per_rad, self.stiffness_slide = float(front_ay_per_rad), float(stiffness_slide)
        self.wide_slide = float(wide_slide)
        self.accel_margin, self.min_headroom = float(accel_margin), float(min_headroom)
        self.countersteer_gain = float(countersteer_gain)
        self.lf = float(self._params.lf)
        self.slide_reasons: dict[str, int] = {}
        self.cap_range, self.hold_range = cap_range, hold_range
        self.cap_start, self.cap, self.cap_hold = 0.0, 1.0, 1.0
        self.sliding = ""
        self.slide_steps = 0
        self._new_cap(0.0)

    def _new_cap(self, start: float) -> None:
        self.cap_start = start
        self.cap = float(self.rng.uniform(*self.cap_range))
        self.cap_hold = float(self.rng.uniform(*self.hold_range))

    def slide_indicator(self, st: DriverState, offset: float, kappa: float) -> str:
        """Why the driver thinks the car slides ("" if it does not), from odometry and geometry only."""
        if st.vx < 3.0:
            return ""
        delta = self.last_steer
        beta = math.atan2(st.vy, st.vx)
        turn = 1.0 if st.r >= 0.0 else -1.0
        # oversteer: the body slips toward the outside of the turn, or yaws faster than steered
        if abs(st.r) > 0.1 and turn * beta < -self.beta_slide:
            return "beta"
        r_kin = st.vx * math.tan(delta) / self.wheelbase
        if abs(r_kin) > 0.15 and st.r * r_kin > self.yaw_ratio_over * r_kin * r_kin:
            return "yaw_over"
        # understeer: the front axle's lateral acceleration per slip angle has collapsed
        alpha_f = math.atan((st.vy + self.lf * st.r) / st.vx) - delta
        if abs(alpha_f) > 0.03 and abs(st.vx * st.r) < self.stiffness_slide * self.front_ay_per_rad * abs(alpha_f):
            return "front"
        # the car runs wide in a corner
        if abs(kappa) > 1e-3 and offset * kappa < -self.wide_slide * self.half_width:
            return "wide"
        return ""

    def _command(self, t: float, dt: float, st: DriverState) -> tuple[float, float]:
        while t - self.cap_start >= self.cap_hold:
            self._new_cap(self.cap_start + self.cap_hold)
        tr = self.pursuit(st.x, st.y, st.yaw, st.vx)
        kappa = self.envelope.kappa_at(tr.s)
        self.sliding = self.slide_indicator(st, tr.offset, kappa)
        if self.sliding:
            self.slide_steps += 1
            self.slide_reasons[self.sliding] = self.slide_reasons.get(self.sliding, 0) + 1
            self.a_lat = max(self.a_lat_min, self.a_lat * self.drop ** dt)
        else:
            self.a_lat = min(self.a_lat_max, self.a_lat + self.recover_rate * dt)
        v = min(self.cap * self.v_max,
                self.envelope.v_allowed(tr.s, st.vx, self.a_lat, self.brake_ratio * self.a_lat))
        if tr.outside:
            return self.recover(st, v)
        # friction circle: open the throttle only as far as the lateral budget leaves room
        headroom = max(1.0 - abs(st.vx * st.r) / self.a_lat, self.min_headroom)
        v = min(v, max(st.vx, 0.0) + self.accel_margin * headroom)
        if self.sliding in ("beta", "yaw_over"):  # oversteer: neither lift nor brake hard
            v = max(v, st.vx - 0.5)
        return self.countersteer(st, tr.steer, self.countersteer_gain), v


class _FlatDriver(_Driver):
    """Flat-ground maneuvers: kept within ``arena_radius`` of the origin, spins caught.

    A spin — body slip ``|atan2(vy, vx)|`` above ``beta_spin`` at more than 2 m/s — is answered
    with wheels pointed along the velocity (δ = β, clipped) and v_des = 0 until the slip is below
    ``beta_spin_exit`` or the car below 1.5 m/s: large slip angles happen, donuts do not last.
    """

    def __init__(self, seed: int, v_max: float, params: Chassis | VehicleParams | None, arena_radius: float,
                 beta_spin: float, beta_spin_exit: float = 0.25) -> None:
        super().__init__(seed, v_max, params)
        if not arena_radius > 0:
            raise ValueError(f"arena_radius must be > 0, got {arena_radius}")
        self.arena_radius = float(arena_radius)
        self.beta_spin, self.beta_spin_exit = float(beta_spin), float(beta_spin_exit)
        self.spinning = False
        self.spins = 0

    def far_away(self, st: DriverState) -> bool:
        return math.hypot(st.x, st.y) > self.arena_radius

    def home_steer(self, st: DriverState, limit: float = 0.3) -> float:
        return self.heading_steer(st, math.atan2(-st.y, -st.x), limit=limit)

    def spin_check(self, st: DriverState) -> float | None:
        """β while a spin is being caught (the caller then answers ``(β, 0)``), else None."""
        speed = math.hypot(st.vx, st.vy)
        beta = math.atan2(st.vy, max(st.vx, 1e-3))
        if self.spinning:
            if abs(beta) < self.beta_spin_exit or speed < 1.5:
                self.spinning = False
        elif speed > 2.0 and abs(beta) > self.beta_spin:
            self.spinning = True
            self.spins += 1
        return beta if self.spinning else None


class Slide(_FlatDriver):
    """Drive to slide: run-up, a hard action (step, ramp, flick, lift-off, braking, power), recovery.

    ``phase`` is ``"runup"`` (accelerate to a random target — 7 m/s to ``v_max``, 4-7 m/s before a
    ``power`` action — holding the heading, or heading home when farther than ``arena_radius``,
    until at 92 % of the target, at most 10 s), ``"action"`` (one of :data:`ACTIONS`, about 1.5-4 s,
    steering amplitude in ``amp_range``) or ``"recover"`` (wheels straight at half speed, 1-2.5 s).
    Spins are caught as described in :class:`_FlatDriver` and followed by a recovery.
    """

    name = "slide"
    ACTIONS = ("step", "ramp", "flick", "lift", "brake", "power")

    def __init__(self, seed: int = 0, v_max: float = V_MAX, params: Chassis | VehicleParams | None = None, *,
                 v_range: tuple[float, float] = (7.0, V_MAX), power_v_range: tuple[float, float] = (4.0, 7.0),
                 amp_range: tuple[float, float] = (0.25, 0.5), arena_radius: float = 150.0,
                 beta_spin: float = 0.8) -> None:
        super().__init__(seed, v_max, params, arena_radius, beta_spin)
        self.v_range = (min(v_range[0], self.v_max), min(v_range[1], self.v_max))
        self.power_v_range = (min(power_v_range[0], self.v_max), min(power_v_range[1], self.v_max))
        self.amp_range = (min(amp_range[0], self.steer_max), min(amp_range[1], self.steer_max))
        self.phase = "runup"
        self.phase_start = 0.0
        self.action = ""
        self.actions_done = 0
        self.sign, self.amp, self.amp2, self.t_a, self.t_b = 1.0, 0.0, 0.0, 0.0, 0.0
        self.v_target = 0.0
        self.yaw_goal: float | None = None
        self._start_runup(0.0)

    def _start_runup(self, t: float) -> None:
        self.phase, self.phase_start = "runup", t
        self.action = self.ACTIONS[int(self.rng.integers(len(self.ACTIONS)))]
        self.v_target = float(self.rng.uniform(*(self.power_v_range if self.action == "power" else self.v_range)))
        self.yaw_goal = None  # taken from the first state of the phase

    def _start_action(self, t: float) -> None:
        self.phase, self.phase_start = "action", t
        self.sign = 1.0 if self.rng.random() < 0.5 else -1.0
        self.amp = float(self.rng.uniform(*self.amp_range))
        self.amp2 = float(self.rng.uniform(0.5, 1.0)) * self.amp  # flick: first (opposite) swing
        self.t_a = float(self.rng.uniform(0.5, 1.2))  # flick swing / lift and ramp timing
        self.t_b = float(self.rng.uniform(1.5, 3.0))  # main part
        self.actions_done += 1

    def _start_recover(self, t: float) -> None:
        self.phase, self.phase_start = "recover", t
        self.t_b = float(self.rng.uniform(1.0, 2.5))

    def _command(self, t: float, dt: float, st: DriverState) -> tuple[float, float]:
        beta = self.spin_check(st)
        if beta is not None:
            if self.phase != "spin":
                self.phase, self.phase_start = "spin", t
            return beta, 0.0
        if self.phase == "spin":
            self._start_recover(t)
        return self._phase_command(t, st)

    def _phase_command(self, t: float, st: DriverState) -> tuple[float, float]:
        tau = t - self.phase_start
        if self.phase == "runup":
            if self.yaw_goal is None:
                self.yaw_goal = st.yaw
            far = self.far_away(st)
            if far:
                self.yaw_goal = math.atan2(-st.y, -st.x)
            ready = st.vx >= 0.92 * self.v_target and tau >= 1.5
            if (ready or tau >= 10.0) and not far:
                self._start_action(t)
                return self._phase_command(t, st)
            return self.heading_steer(st, self.yaw_goal, limit=0.25), self.v_target
        if self.phase == "action":
            if tau >= self.action_length():
                self._start_recover(t)
                return self._phase_command(t, st)
            return self.action_command(tau)
        if tau >= self.t_b:
            self._start_runup(t)
            return self._phase_command(t, st)
        return 0.0, 0.5 * self.v_target

    def action_length(self) -> float:
        return self.t_a + self.t_b if self.action in ("flick", "ramp", "lift") else self.t_b

    def action_command(self, tau: float) -> tuple[float, float]:
        s, a, v = self.sign, self.amp, self.v_target
        if self.action == "step":
            return s * a, v
        if self.action == "ramp":
            return s * a * min(tau / self.t_b, 1.0), v
        if self.action == "flick":
            return (-s * self.amp2, v) if tau < self.t_a else (s * a, v)
        if self.action == "lift":  # throttle held into the turn, then lifted (v_des far below v)
            return s * a, (v if tau < self.t_a else 0.3 * v)
        if self.action == "power":  # full lock-ish at moderate speed, then floor it: power oversteer
            return s * a, self.v_max
        return s * a, 0.0  # brake: hard braking in the turn


class RandomMotion(_FlatDriver):
    """Smooth random steering and speed: smoothstep between random knots plus OU jitter on δ.

    Steering knots are uniform over ±``steer_max`` every 0.5-3 s, speed knots uniform over
    [0, ``v_max``] every 2-8 s; the steering gets an Ornstein-Uhlenbeck term (rate ``theta``,
    intensity ``sigma``).  Farther than ``arena_radius`` from the origin, the steering turns home.
    """

    name = "random"

    def __init__(self, seed: int = 0, v_max: float = V_MAX, params: Chassis | VehicleParams | None = None, *,
                 steer_interval: tuple[float, float] = (0.5, 3.0), speed_interval: tuple[float, float] = (2.0, 8.0),
                 theta: float = 1.5, sigma: float = 0.05, arena_radius: float = 150.0,
                 beta_spin: float = 0.6) -> None:
        super().__init__(seed, v_max, params, arena_radius, beta_spin)
        self.steer_interval, self.speed_interval = steer_interval, speed_interval
        self.theta, self.sigma = float(theta), float(sigma)
        self.ou = 0.0
        self.s_knot = [0.0, 0.0, 0.0, 1.0]  # from, to, start, length
        self.v_knot = [0.0, 0.0, 0.0, 1.0]
        self._next_steer(0.0, 0.0)
        self._next_speed(0.0, 0.0)

    def _next_steer(self, start: float, frm: float) -> None:
        self.s_knot = [frm, float(self.rng.uniform(-self.steer_max, self.steer_max)), start,
                       float(self.rng.uniform(*self.steer_interval))]

    def _next_speed(self, start: float, frm: float) -> None:
        self.v_knot = [frm, float(self.rng.uniform(0.0, self.v_max)), start,
                       float(self.rng.uniform(*self.speed_interval))]

    @staticmethod
    def _value(knot: list[float], t: float) -> float:
        a, b, t0, length = knot
        return a + (b - a) * _smoothstep((t - t0) / length)

    def _command(self, t: float, dt: float, st: DriverState) -> tuple[float, float]:
        while t - self.s_knot[2] >= self.s_knot[3]:
            self._next_steer(self.s_knot[2] + self.s_knot[3], self.s_knot[1])
        while t - self.v_knot[2] >= self.v_knot[3]:
            self._next_speed(self.v_knot[2] + self.v_knot[3], self.v_knot[1])
        self.ou += -self.theta * self.ou * dt + self.sigma * math.sqrt(dt) * float(self.rng.standard_normal())
        steer = self._value(self.s_knot, t) + self.ou
        v = self._value(self.v_knot, t)
        if self.far_away(st):
            steer = self.home_steer(st)
        beta = self.spin_check(st)
        return (steer, v) if beta is None else (beta, 0.0)


def make_driver(maneuver: str, track: Track | None = None, seed: int = 0, v_max: float = V_MAX,
                params: Chassis | VehicleParams | None = None) -> _Driver:
    """The driver for ``maneuver`` (one of :data:`MANEUVERS`).

    The track maneuvers need ``track`` (geometry only); the flat-ground ones ignore it.

    Raises:
        ValueError: unknown maneuver, bad seed or v_max.
        TrackError: a track maneuver without a track that has a centre line.
    """
    if maneuver in TRACK_MANEUVERS:
        if track is None:
            raise TrackError(f"{maneuver} needs a track with a centre line")
        cls = ZigZag if maneuver == "zigzag" else HighSpeed
        return cls(track, seed, v_max, params)
    if maneuver == "slide":
        return Slide(seed, v_max, params)
    if maneuver == "random":
        return RandomMotion(seed, v_max, params)
    raise ValueError(f"unknown maneuver {maneuver!r}; one of {', '.join(MANEUVERS)}")
