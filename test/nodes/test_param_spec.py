"""Parameter specs of dpm_ros.nodes.params: ranges, choices, arrays, descriptors (no ROS graph needed)."""

from __future__ import annotations

import math

import pytest

from dpm_ros.nodes.params import BOOL, FLOAT_ARRAY, STR_ARRAY, ParamSpec


# ---- parameter specs ------------------------------------------------------------------------
def test_param_spec_float_range_and_nan():
    rate = ParamSpec("rate_hz", 10.0, "rate", lo=0.0, hi=100.0, lo_open=True)
    assert rate.check(10) == (10.0, None)  # integers are accepted for floats
    assert rate.check(0.0)[1] == "must be > 0.0, got 0.0"
    assert rate.check(101.0)[1] == "must be <= 100.0, got 101.0"
    assert "NaN" in rate.check(math.nan)[1]
    assert "finite" in rate.check(math.inf)[1]
    assert "number" in rate.check("fast")[1]
    assert "number" in rate.check(True)[1]
    mu = ParamSpec("mu", math.nan, "mu", lo=0.0, hi=2.0, lo_open=True, allow_nan=True)
    value, reason = mu.check(math.nan)
    assert reason is None and math.isnan(value)
    assert mu.check(2.5)[1] == "must be <= 2.0, got 2.5"


def test_param_spec_choices_arrays_and_bool():
    mode = ParamSpec("mode", "realtime", "mode", choices=("realtime", "lockstep"))
    assert mode.check("lockstep") == ("lockstep", None)
    assert "one of realtime, lockstep" in mode.check("fast")[1]
    arr = ParamSpec("corner_mu", [], "mu per corner", kind=FLOAT_ARRAY, lo=0.0, hi=2.0, lo_open=True)
    assert arr.check([]) == ([], None)
    assert arr.check([1, 0.5]) == ([1.0, 0.5], None)
    assert arr.check([0.5, -1.0])[1] == "element 1 must be > 0.0, got -1.0"
    names = ParamSpec("inputs", ["steering"], "inputs", choices=("steering", "pedals"))
    assert names.kind == STR_ARRAY
    assert "element 0 must be one of" in names.check(["wheel"])[1]
    flag = ParamSpec("flag", True, "flag")
    assert flag.kind == BOOL and "true or false" in flag.check(1)[1]


def test_param_spec_refuses_bad_default_and_builds_descriptor():
    with pytest.raises(ValueError, match="default"):
        ParamSpec("x", -1.0, "x", lo=0.0)
    d = ParamSpec("x", 1.0, "gain", lo=0.0, hi=2.0, unit="1/s", dynamic=False).descriptor()
    assert d.read_only and d.dynamic_typing and "[1/s]" in d.description
    assert d.floating_point_range[0].from_value == 0.0 and d.floating_point_range[0].to_value == 2.0
    assert "[0.0, 2.0]" in d.additional_constraints
