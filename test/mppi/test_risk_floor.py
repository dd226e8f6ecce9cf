"""The risk law's noise floor (issue [L] remedy 2): off by default and then the paper's law exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dpm_ros.mppi.risk import RiskSpeedLaw
from dpm_ros.mppi.settings import load_controller_settings, risk_law


def paper(d: float, v_max=11.11, v_min=3.0, w1=1.0, w2=1e-3, w3=1.0) -> float:
    return min(v_max, max(v_min, v_max - w1 * math.log(w2 * max(0.0, d) + w3)))


GRID = [-5e3, 0.0, 1.0, 999.0, 4999.0, 5000.0, 12_000.0, 26_714.0, 1e6]


def test_the_shipped_settings_keep_the_paper_law_exactly():
    """DPM-R with the shipped config must give the v_ref it gave before the floor existed."""
    law = risk_law(load_controller_settings())
    assert law.floor == 0.0 and RiskSpeedLaw().floor == 0.0
    for d in GRID + list(np.random.default_rng(0).uniform(0, 1e5, 200)):
        assert law(d) == paper(d)                                # bit-identical, not approx
    assert math.isclose(law(math.nan), 3.0)                      # no estimate: still cautious


def test_below_the_floor_is_no_risk_and_above_it_unchanged():
    law = RiskSpeedLaw(floor=5000.0)
    assert law(4999.0) == law(0.0) == 11.11                      # noise below the floor: full speed
    for d in (5000.0, 12_000.0, 26_714.0, 1e6):
        assert law(d) == paper(d)                                # a risk at/above the floor: the paper's v_ref
    assert law(math.nan) == 3.0 and law(-1.0) == 11.11


def test_the_floor_reaches_the_law_from_the_settings():
    v = load_controller_settings(overrides={"risk_floor": 8000.0})
    assert risk_law(v)(7999.0) == 11.11 and risk_law(v)(8000.0) == paper(8000.0)


@pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf])
def test_a_bad_floor_is_refused_in_one_line(bad):
    with pytest.raises(ValueError, match="floor must be"):
        RiskSpeedLaw(floor=bad)
    with pytest.raises(ValueError, match="floor must be"):
        risk_law(load_controller_settings(overrides={"risk_floor": bad}))
