"""Physics-only tests of the independent toy simulator (no ROS graph is started)."""

from __future__ import annotations

import importlib.util
import math
import subprocess
import sys
from pathlib import Path

import pytest

SIM_PATH = Path(__file__).with_name('toy_simulator.py')


def _load():
    spec = importlib.util.spec_from_file_location('toy_simulator', SIM_PATH)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


toy = _load()


def _run(car, seconds, steer=0.0, **speed):
    for _ in range(int(round(seconds / 0.1))):
        car.step(0.1, steer, **speed)
    return car.state


def test_straight_line_reaches_v_des():
    car = toy.ToyCar()
    x, y, psi, vx, vy, r = _run(car, 20.0, v_des=15.0)
    assert vx == pytest.approx(15.0, abs=0.3)  # P loop: small steady error from drag
    assert abs(y) < 1e-9 and abs(psi) < 1e-9 and abs(vy) < 1e-9 and abs(r) < 1e-9
    assert x > 150.0


def test_steady_circle_matches_understeer_prediction():
    p = toy.CarParams()
    delta, v = 0.03, 10.0
    car = toy.ToyCar(p, v0=v)
    _, _, _, vx, vy, r = _run(car, 30.0, steer=delta, v_des=v)
    speed = math.hypot(vx, vy)
    radius = speed / r
    predicted = (p.wheelbase + p.understeer_gradient() * speed ** 2) / delta
    assert speed ** 2 / radius < 2.0  # low lateral acceleration: linear tyre range
    assert p.understeer_gradient() > 0  # this car understeers
    assert radius == pytest.approx(predicted, rel=0.10)
    assert radius > p.wheelbase / delta  # and more than the kinematic radius


def test_standstill_with_steering_stays_finite_and_still():
    car = toy.ToyCar()
    state = _run(car, 10.0, steer=0.5, v_des=0.0)
    assert all(math.isfinite(s) for s in state)
    assert state[:2] == (0.0, 0.0) and state[3] == 0.0
    assert car.delta == pytest.approx(0.5, abs=1e-6)
    # creeping at full lock in the kinematic range is finite and follows the kinematic yaw rate
    state = _run(car, 10.0, steer=0.5, v_des=0.8)
    assert all(math.isfinite(s) for s in state)
    vx, r = state[3], state[5]
    assert r == pytest.approx(vx * math.tan(0.5) / car.p.wheelbase, rel=0.02)


def test_brake_stops_without_reversing():
    car = toy.ToyCar(v0=10.0)
    _run(car, 8.0, pedals=(0.0, 0.5))
    assert car.state[3] == 0.0
    x_stop = car.state[0]
    _run(car, 2.0, pedals=(0.3, 0.5))  # brake holds against the throttle at standstill
    assert car.state[0] == x_stop and car.state[3] == 0.0
    _run(car, 2.0, pedals=(0.5, 0.0))
    assert car.state[3] > 1.0


def test_steering_actuator_rate_and_angle_limit():
    car = toy.ToyCar(v0=5.0)
    car.step(0.1, 1.0, v_des=5.0)
    assert car.delta == pytest.approx(0.08, abs=1e-6)  # 0.8 rad/s rate limit for 0.1 s
    _run(car, 3.0, steer=1.0, v_des=5.0)
    assert car.delta == pytest.approx(0.55)


def test_fiala_saturates_at_mu_fz():
    p = toy.CarParams(mu=0.8)
    fmax = p.mu * p.fz_front
    slip_sat = math.atan(3 * fmax / p.cf)
    assert toy.fiala(slip_sat + 0.01, p.cf, fmax) == pytest.approx(fmax)
    assert toy.fiala(-0.5, p.cf, fmax) == pytest.approx(-fmax)
    assert toy.fiala(slip_sat - 1e-6, p.cf, fmax) == pytest.approx(fmax, rel=1e-6)  # continuous
    assert toy.fiala(1e-4, p.cf, fmax) == pytest.approx(p.cf * math.tan(1e-4), rel=1e-3)
    forces = [toy.fiala(a, p.cf, fmax) for a in [i * 0.005 for i in range(100)]]
    assert all(b >= a for a, b in zip(forces, forces[1:])) and max(forces) <= fmax + 1e-9


def test_does_not_import_dpm_ros():
    code = ('import importlib.util, sys\n'
            f'spec = importlib.util.spec_from_file_location("toy_simulator", {str(SIM_PATH)!r})\n'
            'module = importlib.util.module_from_spec(spec)\n'
            'sys.modules[spec.name] = module\n'
            'spec.loader.exec_module(module)\n'
            'bad = [m for m in sys.modules if m == "dpm_ros" or m.startswith("dpm_ros.")]\n'
            'assert not bad, bad\n')
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=60, cwd=str(SIM_PATH.parent))
    assert proc.returncode == 0, proc.stderr
    assert 'import dpm_ros' not in SIM_PATH.read_text()
    assert 'from dpm_ros' not in SIM_PATH.read_text()
