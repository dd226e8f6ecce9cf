"""The remedy for noisy odometry: the Cα,r low-pass of the estimator (StiffnessFilter) — its delay,
its noise reduction, off by default, and the estimator's ΔCα computed from the filtered Cα,r."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dpm_ros.models.latent_estimator import LatentEstimator, StiffnessFilter

DT = 100_000_000


def test_off_is_the_identity():
    f = StiffnessFilter(0.0)
    assert [f(k * DT, v) for k, v in enumerate((3.0, -1.0, 7.5))] == [3.0, -1.0, 7.5]


def test_step_reaches_63_percent_after_about_tau():
    tau = 1.0
    f = StiffnessFilter(tau)
    f(0, 0.0)
    y = [f(k * DT, 1.0) for k in range(1, 60)]
    k63 = next(k for k, v in enumerate(y, start=1) if v >= 1 - math.exp(-1))
    assert abs(k63 * 0.1 - tau) <= 0.15                      # the delay the user pays


def test_white_noise_falls_by_the_documented_factor():
    tau, a = 0.5, 0.1 / 0.6
    rng = np.random.default_rng(0)
    x = rng.standard_normal(20000)
    f = StiffnessFilter(tau)
    y = np.array([f(k * DT, float(v)) for k, v in enumerate(x)])
    assert np.std(y[100:]) == pytest.approx(math.sqrt(a / (2 - a)), rel=0.05)


def test_time_going_back_restarts_and_bad_tau_is_refused():
    f = StiffnessFilter(1.0)
    f(0, 0.0)
    f(DT, 10.0)
    assert f(0, 5.0) == 5.0                                  # a new timeline starts from its first value
    assert math.isnan(f(2 * DT, math.nan))
    for bad in (-1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="stiffness_filter_tau"):
            StiffnessFilter(bad)


def test_estimator_computes_delta_c_alpha_from_the_filtered_stiffness():
    from dpm_ros.models.defaults import load_default_model

    model = load_default_model("dpm")[0]
    raw, filt = LatentEstimator(model, 120000.0), LatentEstimator(model, 120000.0, stiffness_filter_tau=1.0)
    ref = StiffnessFilter(1.0)
    rng = np.random.default_rng(1)
    for k in range(12):
        ns, state = k * DT, (8.0, 0.2 + 0.05 * rng.standard_normal(), 0.4 + 0.02 * rng.standard_normal())
        a, b = raw.update(ns, state), filt.update(ns, state)
        assert b.c_alpha_rear == pytest.approx(ref(ns, a.c_alpha_rear))
        assert b.delta_c_alpha == pytest.approx(max(0.0, 120000.0 - b.c_alpha_rear))
        for e in (raw, filt):
            e.record_command(ns, state, (0.05, 8.0))
