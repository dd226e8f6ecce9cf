"""The upper bound's dynamics: the shipped DPM with the simulator's tires at the true μ."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dpm_ros.models.defaults import load_default_model
from dpm_ros.models.reference import axle_longitudinal_peak, true_axle_pacejka
from dpm_ros.models.true_tires import TrueTireDPM
from dpm_ros.vehicle import load_vehicle_params


@pytest.fixture(scope="module")
def models():
    params = load_vehicle_params()
    dpm = load_default_model("dpm")[0]
    return dpm, TrueTireDPM.from_dpm(dpm, params, mu=1.0), params


def _history(n=16, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(n, 4, 5, generator=g) * torch.tensor([1.0, 0.3, 0.3, 0.1, 1.0]) + torch.tensor([8.0, 0, 0, 0, 8.0])


def test_tires_are_the_simulators_at_the_set_friction_and_fx_is_the_dpms(models):
    dpm, oracle, params = models
    h = _history()
    z = dpm.trunk(dpm.input_norm(h.reshape(len(h), -1)))
    for mu in (1.0, 0.4, 0.65):
        oracle.set_friction(mu)
        c = oracle.coefficients(z)
        want = torch.tensor([*true_axle_pacejka(params, "front", mu), *true_axle_pacejka(params, "rear", mu)])
        torch.testing.assert_close(c[:, 1:], want.expand(len(h), 8), rtol=1e-6, atol=0)
        torch.testing.assert_close(c[:, 0], dpm.coefficients(z)[:, 0], rtol=0, atol=0)
    # the learned model is untouched, and its prediction differs from the oracle's on low friction
    oracle.set_friction(0.4)
    with torch.no_grad():
        assert not torch.allclose(dpm(h), oracle(h))


def test_friction_ellipse_takes_lateral_force_from_the_driven_axle(models):
    _, oracle, params = models
    oracle.set_friction(0.4)
    a = torch.full((3,), -0.05)
    front = tuple(torch.tensor(v) for v in true_axle_pacejka(params, "front", 0.4))
    rear = tuple(torch.tensor(v) for v in true_axle_pacejka(params, "rear", 0.4))
    peak_r = axle_longitudinal_peak(params, "rear", 0.4)
    share_r = 1.0 - float(params["transmission.awd_front_share"])
    fx = torch.tensor([0.0, 0.5 * peak_r / share_r, peak_r / share_r])      # drive: none, half, all of the rear's grip
    fy_f, fy_r = oracle.lateral_forces(a, a, fx, front, rear)
    base_f, base_r = super(TrueTireDPM, oracle).lateral_forces(a, a, fx, front, rear)
    torch.testing.assert_close(fy_r[0], base_r[0])
    torch.testing.assert_close(fy_r[1], base_r[1] * float(np.sqrt(0.75)))
    assert abs(float(fy_r[2])) < 1e-3 * abs(float(base_r[2]))
    assert torch.all(fy_f.abs() <= base_f.abs()) and torch.all(fy_f.abs() > 0)


def test_bad_friction_and_non_dpm_models_are_refused(models):
    _, oracle, params = models
    for bad in (float("nan"), 0.0, -0.3, 5.0):
        with pytest.raises(ValueError):
            oracle.set_friction(bad)
    with pytest.raises(ValueError):
        TrueTireDPM.from_dpm(load_default_model("ffnn")[0], params)


def test_oracle_run_reads_the_friction_under_the_car_and_only_in_process():
    from dpm_ros.experiments.closed_loop import run_closed_loop
    from dpm_ros.experiments.control_experiments import Run, drive, oracle_model
    from dpm_ros.mppi.settings import build_controller, load_controller_settings
    from dpm_ros.track import load_track

    with pytest.raises(ValueError, match="in-process"):
        drive(Run("oracle", "circle", 0.5, 1), in_process=False)
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        track = load_track("circle", mu=0.55)
        model, on_state = oracle_model(track)
        v = load_controller_settings(overrides={"model": "dpm", "samples": 32, "horizon": 10, "compile": False,
                                                "risk_aware": False})
        res = run_closed_loop(track, build_controller(v, track, model=model), None, laps=1, max_time=1.0,
                              on_state=on_state)
    finally:
        torch.set_num_threads(n)
    assert len(res.log) == 10 and model.mu == 0.55
