"""Physics of the ground-truth simulator: the behaviours a vehicle dynamicist would check first."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dpm_ros.control import PISpeedController
from dpm_ros.track import load_track
from dpm_ros.vehicle import VehicleSimulator

G = 9.81


def hold_speed(sim, v_des, steer, seconds, pi=None):
    """Drive with the PI at ``v_des`` and fixed ``steer`` (callable of obs or float)."""
    pi = pi or PISpeedController()
    out = []
    obs = sim.observation
    for _ in range(round(seconds / sim.control_dt)):
        d = steer(obs) if callable(steer) else steer
        thr, brk = pi.update(v_des, obs.vx, sim.control_dt)
        obs = sim.step(d, thr, brk)
        out.append(obs)
    return out


@pytest.mark.parametrize("mu", [1.0, 0.5])
def test_cornering_saturates_near_mu_g(flat_sim, mu):
    """A slow steering ramp at constant speed: peak lateral acceleration ≈ μ·g (0.8–1.05 μg)."""
    sim = flat_sim(mu)
    sim.reset(vx=12.0)
    ramp = lambda o: min(0.35, 0.012 * o.t)  # noqa: E731 - 0 → 0.35 rad over ~30 s
    obs = hold_speed(sim, 12.0, ramp, 32.0)
    ay = np.array([abs(o.vx * o.r) for o in obs])  # steady-state centripetal acceleration
    peak = ay.max() / (mu * G)
    assert 0.8 <= peak <= 1.05, f"peak lateral accel {peak:.2f} μg"
    # and the tire forces themselves stay inside the friction circle
    worst = max(float(np.max(np.hypot(o.fx, o.fy) / (o.fz * o.mu + 1e-9))) for o in obs)
    assert worst <= 1.15


@pytest.mark.parametrize("mu", [1.0, 0.5])
def test_braking_distance_near_v2_over_2mug(flat_sim, params, mu):
    """Full brake from 15 m/s: distance ≈ v²/(2μg) plus the actuator delay, within 15 %."""
    v0 = 15.0
    sim = flat_sim(mu)
    sim.reset(pose=(0.0, 0.0, 0.0), vx=v0)
    obs = sim.observation
    for _ in range(100):
        obs = sim.step(0.0, 0.0, 1.0)
        if obs.vx < 1e-3:
            break
    assert obs.vx < 0.01, "car did not stop"
    delay = params["brakes.dead_time"] + params["brakes.lag"]
    expected = v0**2 / (2 * mu * G) + v0 * delay
    assert obs.x == pytest.approx(expected, rel=0.15)
    # a brake never drives the car backwards, and it stays put
    for _ in range(10):  # the tire deflection springs settle within a second
        sim.step(0.0, 0.0, 1.0)
    xs = [sim.step(0.0, 0.0, 1.0).x for _ in range(50)]
    assert max(xs) - min(xs) < 1e-4
    assert sim.observation.vx > -1e-3


@pytest.mark.parametrize("throttle,schedule", [(0.2, "transmission.upshift_light_kmh"),
                                               (1.0, "transmission.upshift_full_kmh")])
def test_upshifts_follow_schedule(flat_sim, params, throttle, schedule):
    """Constant pedal from rest: each upshift happens at the scheduled speed (±3 km/h)."""
    sim = flat_sim(1.0)
    sim.reset()
    shifts = {}
    prev = sim.observation.gear
    for _ in range(900):
        o = sim.step(0.0, throttle, 0.0)
        if o.gear != prev:
            assert o.gear == prev + 1, "no downshift expected at constant pedal"
            shifts[prev] = 3.6 * o.vx
            prev = o.gear
        if o.gear >= 5:
            break
    table = params[schedule]
    assert len(shifts) >= 3
    for gear, kmh in shifts.items():
        assert kmh == pytest.approx(table[gear - 1], abs=3.0), f"{gear}->{gear + 1} at {kmh:.1f} km/h"


def test_shift_has_torque_dip(flat_sim):
    """During an upshift the longitudinal acceleration drops, then recovers."""
    sim = flat_sim(1.0)
    sim.reset()
    acc, shifting = [], []
    for _ in range(80):
        o = sim.step(0.0, 0.6, 0.0)
        acc.append(o.ax)
        shifting.append(o.shifting)
    acc, shifting = np.array(acc), np.array(shifting)
    assert shifting.any()
    first = int(np.argmax(shifting))
    during = acc[first:first + 4]
    assert during.min() < 0.85 * acc[first - 1]
    assert acc[first + 8] > during.min()


def test_energy_does_not_grow_without_input(flat_sim, params):
    """Coasting with no steering, throttle or brake: kinetic energy never increases."""
    sim = flat_sim(1.0)
    sim.reset(vx=15.0)
    m, iz, jw = params.mass, params.yaw_inertia, params["wheels.inertia"]

    def energy(o):
        return 0.5 * m * (o.vx**2 + o.vy**2) + 0.5 * iz * o.r**2 + 0.5 * jw * float(np.sum(o.wheel_speed**2))

    e = [energy(sim.observation)]
    for _ in range(200):
        e.append(energy(sim.step(0.0, 0.0, 0.0)))
    e = np.array(e)
    assert np.all(np.diff(e) <= 1e-6 * e[0]), "energy grew with no input"
    assert e[-1] < e[0]


def test_yaw_response_to_steer_step(flat_sim, params):
    """Steer step at 10 m/s: yaw rate rises to an understeering steady state without oscillating."""
    sim = flat_sim(1.0)
    sim.reset(vx=10.0)
    pi = PISpeedController()
    hold_speed(sim, 10.0, 0.0, 2.0, pi)
    obs = hold_speed(sim, 10.0, 0.05, 5.0, pi)
    r = np.array([o.r for o in obs])
    v = obs[-1].vx
    neutral = v * 0.05 / params.wheelbase
    r_ss = r[-5:].mean()
    assert 0.5 * neutral < r_ss <= 1.0 * neutral, "steady-state yaw gain should show mild understeer"
    t90 = np.argmax(r > 0.9 * r_ss) * sim.control_dt
    assert t90 < 1.0
    assert r.max() < 1.25 * r_ss


def _patch_track(tmp_path, mu_low):
    path = tmp_path / "half_ice.yaml"
    path.write_text(
        "name: half_ice\nkind: flat\ndefault_mu: 1.0\n"
        f"patches:\n  - {{polygon: [[-200, 0], [200, 0], [200, 200], [-200, 200]], mu: {mu_low}}}\n"
    )
    return load_track(str(path))


def test_mu_drop_mid_corner_slides_out(params, tmp_path):
    """Steady corner at ~0.7 g on μ = 1, then the road turns to μ = 0.3: the car slides out wide."""
    track = _patch_track(tmp_path, 0.3)
    sim = VehicleSimulator(params, track)
    # start heading +x below y=0, turning left toward y>0
    sim.reset(pose=(0.0, -40.0, 0.0), vx=12.0)
    obs = hold_speed(sim, 12.0, 0.16, 8.0)
    on_dry = [o for o in obs if o.y < -1.0 and o.t > 2.0]
    on_ice = [o for o in obs if o.y > 2.0]
    assert on_dry and on_ice
    ay_dry = np.median([abs(o.ay) for o in on_dry])
    assert ay_dry > 0.5 * G
    assert all(np.all(o.mu == 0.3) for o in on_ice[3:])
    ay_ice = max(abs(o.ay) for o in on_ice[5:])
    assert ay_ice < 0.35 * G
    # the path opens up: radius v/r on ice far beyond the dry-road radius
    radius_dry = np.median([o.vx / o.r for o in on_dry])
    radius_ice = np.median([o.vx / o.r for o in on_ice[5:]])
    assert radius_ice > 2.0 * radius_dry


def test_standstill_is_stable(flat_sim):
    """Held by the brake for a minute: no NaN, no creeping, wheels at rest."""
    sim = flat_sim(1.0)
    sim.reset(pose=(0.0, 0.0, 0.0))
    for _ in range(10):  # the brake builds up over its dead time and lag; the idle creeps a little
        o = sim.step(0.0, 0.0, 0.3)
    x0 = o.x
    assert abs(x0) < 0.05
    for _ in range(600):
        o = sim.step(0.0, 0.0, 0.3)
    assert abs(o.x - x0) < 1e-4 and abs(o.vx) < 1e-4 and np.all(o.wheel_speed == 0.0)
    assert np.all(np.isfinite(sim.state_vector))


def test_static_loads_and_load_transfer(flat_sim, params):
    """Wheel loads sum to m·g; braking loads the front axle, a left turn the right wheels."""
    sim = flat_sim(1.0)
    sim.reset(vx=12.0)
    o = sim.observation
    assert o.fz.sum() == pytest.approx(params.mass * G, rel=1e-6)
    assert o.fz_front / o.fz.sum() == pytest.approx(params.lr / params.wheelbase, rel=1e-6)
    for _ in range(5):
        o = sim.step(0.0, 0.0, 0.8)
    assert o.fz_front > params.mass * G * params.lr / params.wheelbase * 1.1
    sim.reset(vx=12.0)
    obs = hold_speed(sim, 12.0, 0.08, 4.0)
    o = obs[-1]
    assert o.fz[1] > o.fz[0] and o.fz[3] > o.fz[2]


def test_substep_convergence(params):
    """RK4 at 1 ms and 0.5 ms agree closely over a 5 s manoeuvre."""
    def run(h):
        sim = VehicleSimulator(params, load_track("flat_ground"), substep=h)
        sim.reset(vx=8.0)
        for k in range(50):
            o = sim.step(0.1 * math.sin(0.4 * k), 0.4, 0.0)
        return o

    a, b = run(0.001), run(0.0005)
    assert abs(a.x - b.x) < 0.02 and abs(a.y - b.y) < 0.02 and abs(a.r - b.r) < 1e-3


def test_step_rejects_non_finite(flat_sim):
    sim = flat_sim()
    with pytest.raises(ValueError, match="non-finite"):
        sim.step(float("nan"), 0.0, 0.0)


def test_repeatable(params):
    """Same inputs, same floats: the basis of lockstep bit-for-bit repeatability."""
    def run():
        sim = VehicleSimulator(params, load_track("circle", mu=0.6))
        xs = []
        for k in range(60):
            xs.append(sim.step(0.2 * math.sin(0.3 * k), 0.5, 0.0).x)
        return xs

    assert run() == run()
