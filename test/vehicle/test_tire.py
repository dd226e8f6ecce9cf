"""Magic Formula tire: peak, symmetry, load and friction dependency, combined slip."""

from __future__ import annotations

import numpy as np
import pytest

from dpm_ros.vehicle.tire import magic_formula_np


def test_lateral_peak_scales_with_mu(params):
    p = params.scalar_array()
    alpha = np.linspace(-0.5, 0.5, 2001)
    fz = params["tire.nominal_load"]
    for mu in (1.0, 0.7, 0.4):
        _, fy = magic_formula_np(0.0, alpha, fz, mu, p)
        peak = np.abs(fy).max() / fz
        assert peak == pytest.approx(params["tire.PDY1"] * mu, rel=0.01)
        np.testing.assert_allclose(fy, -fy[::-1], atol=1e-6)  # odd in α


def test_cornering_stiffness_and_mu_sensitivity(params):
    p = params.scalar_array()
    fz = params["tire.nominal_load"]
    a = 1e-4
    c1 = magic_formula_np(0.0, a, fz, 1.0, p)[1] / a
    c4 = magic_formula_np(0.0, a, fz, 0.4, p)[1] / a
    assert 60e3 < c1 < 110e3  # N/rad, SUV tire
    assert c4 / c1 == pytest.approx(1 - params["tire.stiffness_mu_sensitivity"] * 0.6, rel=1e-3)


def test_load_degressive(params):
    """Peak friction falls with load (PDY2 < 0): doubling the load less than doubles the force."""
    p = params.scalar_array()
    alpha = np.linspace(0, 0.4, 401)
    fz = params["tire.nominal_load"]
    f1 = magic_formula_np(0.0, alpha, fz, 1.0, p)[1].max()
    f2 = magic_formula_np(0.0, alpha, 2 * fz, 1.0, p)[1].max()
    assert 1.7 * f1 < f2 < 2.0 * f1


def test_combined_slip_reduces_lateral_force(params):
    """Braking at the friction limit leaves little lateral force (friction ellipse)."""
    p = params.scalar_array()
    fz = params["tire.nominal_load"]
    _, fy_free = magic_formula_np(0.0, 0.08, fz, 1.0, p)
    fx_b, fy_b = magic_formula_np(-0.15, 0.08, fz, 1.0, p)
    assert fy_b < 0.6 * fy_free and fx_b < 0
    assert np.hypot(fx_b, fy_b) <= 1.1 * params["tire.PDX1"] * fz


def test_no_load_no_force(params):
    fx, fy = magic_formula_np(0.1, 0.1, 0.0, 1.0, params.scalar_array())
    assert fx == 0.0 and fy == 0.0
