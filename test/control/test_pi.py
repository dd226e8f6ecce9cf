"""PI speed loop: direction of effort, anti-windup, safe fallbacks, closed loop on the simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dpm_ros.control import PIGains, PISpeedController, load_pi_gains
from dpm_ros.track import load_track
from dpm_ros.vehicle import VehicleSimulator


def test_throttle_when_slow_brake_when_fast():
    pi = PISpeedController()
    thr, brk = pi.update(10.0, 5.0, 0.1)
    assert thr > 0 and brk == 0
    pi.reset()
    thr, brk = pi.update(5.0, 10.0, 0.1)
    assert thr == 0 and brk > 0


def test_anti_windup_bounds_integrator():
    """Saturated for a long time (car held back): the integrator does not grow further."""
    pi = PISpeedController()
    for _ in range(1000):
        thr, _ = pi.update(30.0, 0.0, 0.1)
    assert thr == 1.0
    assert abs(pi.integral) < 1.0  # conditional integration stopped it early
    # and once the error reverses, the loop leaves saturation at once
    thr, brk = pi.update(10.0, 11.0, 0.1)
    assert thr < 0.2


def test_standstill_hold_and_nan_fallback():
    g = PIGains()
    pi = PISpeedController(g)
    assert pi.update(0.0, 0.0, 0.1) == (0.0, g.hold_brake)
    assert pi.update(float("nan"), 3.0, 0.1) == (0.0, g.hold_brake)
    assert pi.update(5.0, float("inf"), 0.1) == (0.0, g.hold_brake)
    assert pi.integral == 0.0


@pytest.mark.parametrize("bad", [{"kp": -1.0}, {"throttle_max": 1.5}, {"ki": math.nan}])
def test_bad_gains_refused(bad):
    with pytest.raises(ValueError, match="PI"):
        PIGains(**bad)


def test_config_file_matches_defaults():
    """config/pi_controller.yaml holds the gains the nodes use; they equal the code defaults."""
    assert load_pi_gains() == PIGains()


@pytest.mark.parametrize("v0,v1", [(0.0, 8.0), (8.0, 12.0), (10.0, 4.0)])
def test_closed_loop_step_on_simulator(v0, v1):
    """On the simulator: overshoot ≤ 0.6 m/s and settled to ±0.3 m/s within 6 s."""
    sim = VehicleSimulator(track=load_track("flat_ground"))
    o = sim.reset(vx=v0)
    pi = PISpeedController(load_pi_gains())
    vs = []
    for _ in range(150):
        thr, brk = pi.update(v1, o.vx, 0.1)
        o = sim.step(0.0, thr, brk)
        vs.append(o.vx)
    vs = np.array(vs)
    overshoot = (vs.max() - v1) if v1 > v0 else (v1 - vs.min())
    assert overshoot <= 0.6
    outside = np.nonzero(np.abs(vs - v1) > 0.3)[0]
    settle = (outside.max() + 1) * 0.1 if outside.size else 0.0
    assert settle <= 6.0
