"""The failsafe stop: the core law, and mid-corner stops on the circle at its limit speed.

Issue [F] part 3: "brake 0.5, steering held" spun the car mid-corner at μ ≤ 0.7; the safe stop
(a deceleration target, jerk-limited inside the friction circle, a curvature-holding, yaw-damping
steering law) must stop it with |β| < 10° and inside the lane at μ 0.4, 0.7 and 1.0.
"""

from __future__ import annotations

import math

import pytest

from dpm_ros.control import PISpeedController
from dpm_ros.control.safe_stop import (
    STOPPED_SPEED,
    BrakeFeedback,
    CarFailsafe,
    SafeStop,
    SafeStopConfig,
    pedal_per_decel,
    pi_stop_pedals,
)
from dpm_ros.driving.path_following import PurePursuit
from dpm_ros.track import load_track
from dpm_ros.vehicle import VehicleSimulator, load_vehicle_params

G, R, V_MAX = 9.81, 20.0, 11.11       # as dpm_ros.experiments.control_experiments
DT = 0.1
HOLD_STEPS = 5                         # command_timeout 0.5 s: the last commands are held this long
BETA_MAX = math.radians(10.0)
HALF_LANE = 8.0


# ---- the law ------------------------------------------------------------------------------------
def test_config_refuses_bad_values():
    for bad in ({"decel": 0.0}, {"decel": math.nan}, {"jerk": -1.0}, {"yaw_gain": math.inf}, {"max_steer": 0}):
        with pytest.raises(ValueError):
            SafeStopConfig(**bad)


def test_decel_is_jerk_limited_and_reaches_the_target():
    stop = SafeStop(SafeStopConfig(decel=3.0, jerk=6.0))
    stop.start(10.0, 0.0, 0.0, 0.0)
    a = [stop.update(10.0, 0.0, 0.0, DT).decel for _ in range(8)]
    assert a[0] == pytest.approx(0.6)
    assert all(b - a_ <= 0.6 + 1e-12 for a_, b in zip(a, a[1:]))
    assert a[-1] == pytest.approx(3.0)


def test_decel_shares_the_friction_circle_with_the_corner():
    """At the cut the corner uses 4 m/s² laterally: braking starts small and grows as the speed falls."""
    stop = SafeStop(SafeStopConfig(decel=3.0, jerk=100.0))
    v, r = 8.0, 0.5                                     # a_y = 4 m/s²
    stop.start(v, 0.0, r, 0.1)
    assert stop.update(v, 0.0, r, DT).decel == pytest.approx(0.75)   # the floor: a quarter of the target
    assert stop.update(4.0, 0.0, 0.25, DT).decel == pytest.approx(3.0)  # a_y 1: sqrt(16 - 1) > 3


def test_steering_countersteers_a_yaw_rate_beyond_the_path_and_is_rate_limited():
    cfg = SafeStopConfig(yaw_gain=0.3, steer_rate=0.5)
    stop = SafeStop(cfg)
    stop.start(10.0, 0.0, 0.5, 0.1)                     # κ = 0.05 1/m
    held = stop.update(10.0, 0.0, 0.5, DT).steer        # on the path: steering held
    assert held == pytest.approx(0.1)
    spun = stop.update(10.0, 0.0, 1.5, DT).steer        # yaw rate 1 rad/s too high: steer out, ≤ 0.05 rad
    assert spun == pytest.approx(0.1 - 0.5 * DT)


def test_speed_target_falls_at_the_decel_and_stops_at_zero():
    stop = SafeStop(SafeStopConfig(decel=3.0, jerk=1e6))
    stop.start(6.0, 0.0, 0.0, 0.0)
    v = 6.0
    for _ in range(40):
        v = stop.update(v, 0.0, 0.0, DT).v_target
    assert v == 0.0
    assert stop.update(0.0, 0.0, 0.0, DT).decel == 0.0   # stopped: nothing more asked


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_state_gives_finite_commands(bad):
    stop = SafeStop()
    stop.start(bad, bad, bad, bad)
    for state in ((bad, 0.0, 0.0), (5.0, bad, 0.0), (5.0, 0.0, bad)):
        cmd = stop.update(*state, DT)
        assert all(math.isfinite(x) for x in cmd)
    fb = BrakeFeedback(0.1)
    assert 0.0 <= fb(3.0, bad, DT) <= 1.0
    fs = CarFailsafe(SafeStopConfig(), 0.1)
    out = fs.command((0.0, 0.0, 0.0), True, True, bad, bad, bad, bad, bad, DT)
    assert all(math.isfinite(x) for x in out) and out[1] == 0.0 and 0.0 <= out[2] <= 1.0


def test_brake_feedback_corrects_a_weak_brake():
    """Measured deceleration below the target: the integral adds pedal, bounded."""
    fb = BrakeFeedback(0.1, ki=0.05)
    p0 = fb(3.0, -3.0, DT)
    assert p0 == pytest.approx(0.3)
    for _ in range(100):
        p = fb(3.0, -1.0, DT)
    assert p > p0 and p <= 1.0


def test_car_failsafe_passes_fresh_commands_through():
    fs = CarFailsafe(SafeStopConfig(), 0.1)
    assert fs.command((0.2, 0.4, 0.0), False, False, 5.0, 0.0, 0.1, 0.0, 0.2, DT) == (0.2, 0.4, 0.0)
    steer, thr, brk = fs.command((0.2, 0.4, 0.0), False, True, 5.0, 0.0, 0.1, 0.0, 0.2, DT)
    assert steer == 0.2 and thr == 0.0 and brk > 0.0                 # pedals stale only: steering passes
    assert fs.active
    fs.command((0.2, 0.4, 0.0), False, False, 5.0, 0.0, 0.1, 0.0, 0.2, DT)
    assert not fs.active


# ---- stops on the simulator ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def cars():
    """Our XC90, and the same car with a rear-biased brake split (front share 0.4, like a car whose
    brake balance we do not know): the old failsafe stays stable on the first (|β| ≈ 6°) only."""
    xc90 = load_vehicle_params()
    return {"xc90": xc90, "rear_brakes": xc90.replace(brakes__front_share=0.4)}


def limit_speed(mu: float) -> float:
    """The circle's limit speed as the experiments take it: min(v_max, √(μ g R))."""
    return min(V_MAX, math.sqrt(mu * G * R))


def corner_at_limit(params, mu: float):
    """The car on the circle at its limit speed, pure pursuit + PI, after 8 s: (sim, obs, commands)."""
    track = load_track("circle", mu=mu)
    sim = VehicleSimulator(params, track)
    v = limit_speed(mu)
    obs = sim.reset(vx=v)
    pp, pi = PurePursuit(track, params.wheelbase), PISpeedController()
    for _ in range(80):
        steer = max(-0.5, min(0.5, pp(obs.x, obs.y, obs.yaw, obs.vx).steer))
        thr, brk = pi.update(v, obs.vx, DT)
        obs = sim.step(steer, thr, brk)
    assert obs.vx > 0.97 * v and abs(float(track.distance_to_centerline(obs.x, obs.y))) < 1.5
    return track, sim, obs, (steer, thr, brk)


def stop_in_corner(params, mu: float, policy: str, seconds: float = 12.0):
    """Commands cut mid-corner; returns the observations from the cut on and the track.

    ``policy``: ``pi`` (our graph: the PI tracks the stop's speed ramp, the car's failsafe steers),
    ``car`` (no PI either: the car's failsafe brakes on measured deceleration), ``old`` (brake 0.5,
    steering held: the failsafe before issue [F]).
    """
    track, sim, obs, held = corner_at_limit(params, mu)
    rows = []
    for _ in range(HOLD_STEPS):
        obs = sim.step(*held)
        rows.append(obs)
    car = CarFailsafe(SafeStopConfig(max_steer=0.5), pedal_per_decel(
        params.mass, params["wheels.radius"], params["brakes.max_torque"]))
    ramp, pi = SafeStop(SafeStopConfig(max_steer=0.5)), PISpeedController()
    for _ in range(round(seconds / DT)):
        if policy == "old":
            cmd = (held[0], 0.0, 0.5)
        elif policy == "car":
            cmd = car.command(held, True, True, obs.vx, obs.vy, obs.r, obs.ax, obs.steer, DT)
        else:
            pedals = pi_stop_pedals(ramp, pi, obs.vx, obs.vy, obs.r, DT)
            cmd = car.command((held[0], *pedals), True, False, obs.vx, obs.vy, obs.r, obs.ax, obs.steer, DT)
        obs = sim.step(*cmd)
        rows.append(obs)
    return track, rows


def worst(track, rows):
    """(max |β| while moving [rad], max distance to the centre line [m], final speed [m/s])."""
    moving = [o for o in rows if o.speed > STOPPED_SPEED]   # β = atan(vy/vx) is undefined at standstill
    beta = max(abs(o.beta) for o in moving)
    off = max(abs(float(track.distance_to_centerline(o.x, o.y))) for o in rows)
    return beta, off, rows[-1].speed


@pytest.mark.parametrize("car_name", ["xc90", "rear_brakes"])
@pytest.mark.parametrize("policy", ["pi", "car"])
@pytest.mark.parametrize("mu", [0.4, 0.7, 1.0])
def test_safe_stop_mid_corner_is_stable_and_stays_in_lane(cars, car_name, mu, policy):
    track, rows = stop_in_corner(cars[car_name], mu, policy)
    beta, off, v_end = worst(track, rows)
    assert beta < BETA_MAX, f"|beta| reached {math.degrees(beta):.1f} deg"
    assert off < HALF_LANE
    assert v_end < STOPPED_SPEED
    decel = [-o.ax for o in rows[HOLD_STEPS:] if o.speed > 1.0]
    assert max(decel) < 3.0 * 1.3                       # the physical target, not a fixed pedal


def test_old_fixed_brake_with_steering_held_spins_the_car(cars):
    """The policy this replaces, on the rear-biased car: |β| > 10° mid-corner (measured 10.5° at μ 0.4,
    10.8° at μ 0.7, both while faster than 1 m/s); the safe stop keeps the same car under 5°."""
    betas = {mu: worst(*stop_in_corner(cars["rear_brakes"], mu, "old"))[0] for mu in (0.4, 0.7, 1.0)}
    assert max(betas.values()) > BETA_MAX, {mu: math.degrees(b) for mu, b in betas.items()}


# ---- property: any state, finite or not -----------------------------------------------------------
from hypothesis import Phase, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_any = st.one_of(st.floats(-1e6, 1e6), st.sampled_from([math.nan, math.inf, -math.inf]))


@settings(max_examples=200, deadline=None, derandomize=True, database=None, phases=(Phase.explicit, Phase.generate))
@given(start=st.tuples(_any, _any, _any, _any), states=st.lists(st.tuples(_any, _any, _any, _any), min_size=1,
                                                                max_size=6), dt=st.sampled_from([0.1, 0.0, math.nan]))
def test_the_stop_is_finite_and_bounded_for_any_state(start, states, dt):
    """For any start and measured states (NaN/inf included): steering within the lock, v_target ≥ 0,
    decel in [0, decel], and the car failsafe's pedals in [0, 1] with the throttle closed."""
    cfg = SafeStopConfig(max_steer=0.5)
    stop, car = SafeStop(cfg), CarFailsafe(cfg, 0.1)
    stop.start(*start)
    for vx, vy, r, ax in states:
        cmd = stop.update(vx, vy, r, dt)
        assert all(math.isfinite(x) for x in cmd)
        assert abs(cmd.steer) <= 0.5 and cmd.v_target >= 0.0 and 0.0 <= cmd.decel <= cfg.decel
        steer, thr, brk = car.command((0.1, 0.3, 0.0), True, True, vx, vy, r, ax, start[3], dt)
        assert math.isfinite(steer) and abs(steer) <= 0.5 and thr == 0.0 and 0.0 <= brk <= 1.0
