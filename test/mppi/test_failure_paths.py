"""Controller failure paths (issue [F] part 4): infeasible iterations, non-finite inputs, bounds.

The infeasible case (every cost non-finite) used to compute inf − inf: NaN weights and a NaN warm
start.  Now the previous plan is kept, shifted, and counted.  The property tests check the core's
contract for any finite state, history and v_ref (commands finite and within bounds) and for any
input with non-finite values (the documented fallback, never a NaN).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from torch import nn

from dpm_ros.mppi import SMPPI, SMPPIConfig
from dpm_ros.mppi.controller import DrivingController
from dpm_ros.mppi.costs import CostFunction, SpeedTracking
from dpm_ros.track import load_track


class SpeedFollower(nn.Module):
    """vx moves halfway to v_des each step; vy = 0; r = vx·δ / 2.9 (kinematic bicycle)."""

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        x, u = h[:, 0, :3], h[:, 0, 3:]
        r_new = x[:, 0] * torch.tan(u[:, 0]) / 2.9
        return torch.stack((0.5 * (u[:, 1] - x[:, 0]), -x[:, 1], r_new - x[:, 2]), dim=-1)


class Infeasible:
    """Every sample costs ``value`` (inf or NaN): nothing to weight."""

    def __init__(self, value: float) -> None:
        self.value = value

    def __call__(self, traj, ctx) -> torch.Tensor:
        return torch.full((traj.px.shape[0],), self.value, dtype=traj.px.dtype)


def history(vx=5.0):
    h = torch.zeros(4, 5, dtype=torch.float64)
    h[:, 0] = vx
    return h


CFG = SMPPIConfig(samples=32, horizon=8, dtype="float64", seed=1)


@pytest.mark.parametrize("value", [math.inf, math.nan, -math.inf])
def test_all_costs_non_finite_keeps_the_previous_plan_shifted(value):
    s = SMPPI(SpeedFollower(), CostFunction([SpeedTracking()]), CFG)
    s.reset((0.05, 5.0))
    for _ in range(3):
        first = s.plan(history(), torch.zeros(3), v_ref=8.0)
    assert first.fallback is None and s.infeasible == 0
    s.costs = Infeasible(value)
    res = s.plan(history(), torch.zeros(3), v_ref=8.0)
    assert res.fallback == "infeasible" and s.infeasible == 1
    assert torch.isfinite(res.actions).all() and torch.isfinite(s.V).all()
    # the plan before, one step on (its last action repeated at the end)
    np.testing.assert_allclose(res.actions[:-1].numpy(), first.actions[1:].numpy(), atol=1e-12)
    assert res.action == pytest.approx(tuple(first.actions[1].tolist()))
    again = s.plan(history(), torch.zeros(3), v_ref=8.0)
    assert s.infeasible == 2 and torch.isfinite(again.actions).all()


def test_some_infinite_costs_still_update():
    """Only some samples infeasible: they get weight 0, the others update the plan (no fallback)."""

    class Half:
        def __call__(self, traj, ctx):
            c = (traj.vx[:, -1] - ctx.v_ref) ** 2
            c[::2] = math.inf
            return c

    s = SMPPI(SpeedFollower(), Half(), CFG)
    res = s.plan(history(), torch.zeros(3), v_ref=8.0)
    assert res.fallback is None and math.isfinite(res.min_cost) and res.effective_samples >= 1.0
    assert torch.isfinite(res.actions).all()


# ---- the controller core: property tests --------------------------------------------------------
_CORE: dict[str, DrivingController] = {}


def core() -> DrivingController:
    """The shipped DPM on the circle's costs, K = 16, T = 5 (each example a few ms); built once."""
    if "c" not in _CORE:
        from dpm_ros.models.defaults import load_default_model
        from dpm_ros.mppi.settings import build_controller, load_controller_settings

        v = load_controller_settings(overrides={"samples": 16, "horizon": 5, "compile": False, "threads": 1})
        _CORE["c"] = build_controller(v, load_track("circle"), model=load_default_model("dpm")[0])
    c = _CORE["c"]
    c.reset()
    c.v_ref_fixed = 11.11
    c.smppi.gen.manual_seed(0)
    return c


finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
speed = st.floats(min_value=-5.0, max_value=60.0, allow_nan=False)
state = st.tuples(speed, st.floats(-20.0, 20.0), st.floats(-5.0, 5.0))
pose = st.tuples(finite, finite, st.floats(-10.0, 10.0))
bad = st.sampled_from([math.nan, math.inf, -math.inf])
PROPS = settings(max_examples=40, deadline=None, derandomize=True, database=None,
                 phases=(Phase.explicit, Phase.generate),    # no shrinking: a failure prints as found
                 suppress_health_check=[HealthCheck.too_slow])


def within_bounds(c: DrivingController, out) -> bool:
    """Finite and inside the configured bounds (up to their float32 rounding: the plan's dtype)."""
    cfg, tol = c.smppi.config, 1e-6
    return (math.isfinite(out.steer) and math.isfinite(out.v_des) and abs(out.steer) <= cfg.steer_limit + tol
            and cfg.speed_min - tol <= out.v_des <= cfg.speed_max + tol)


@PROPS
@given(states=st.lists(st.tuples(state, pose), min_size=1, max_size=5),
       v_ref=st.floats(min_value=0.01, max_value=40.0), dca=st.one_of(st.none(), st.floats(-1e9, 1e12)))
def test_finite_inputs_give_finite_bounded_commands(states, v_ref, dca):
    """Any finite state sequence (the history builds from it), any v_ref and ΔCα: bounded, finite."""
    c = core()
    c.v_ref_fixed = v_ref
    for k, (x, p) in enumerate(states):
        out = c.step(k * 100_000_000, x, p, dca)
        assert within_bounds(c, out), out
        assert out.fallback in (None, "infeasible")


@PROPS
@given(x=state, p=pose, which=st.integers(0, 5), value=bad, before=st.integers(0, 3))
def test_non_finite_input_gives_the_documented_fallback(x, p, which, value, before):
    """A non-finite value anywhere in state or pose: steering held, v_des one step down, counted."""
    c = core()
    last = None
    for k in range(before):
        last = c.step(k * 100_000_000, (8.0, 0.0, 0.4), (20.0, 0.0, 1.57))
    vals = list(x) + list(p)
    vals[which] = value
    n0 = c.fallbacks["non_finite_input"]
    out = c.step(before * 100_000_000, vals[:3], vals[3:])
    assert out.fallback == "non_finite_input" and out.plan is None
    assert c.fallbacks["non_finite_input"] == n0 + 1
    assert within_bounds(c, out)
    cfg = c.smppi.config
    if last is not None:
        assert out.steer == pytest.approx(last.steer)
        assert out.v_des == pytest.approx(max(cfg.speed_min, last.v_des - c.fallback_decel * cfg.dt))
    # and the next finite state plans again, from the fallback's command
    nxt = c.step((before + 1) * 100_000_000, (8.0, 0.0, 0.4), (20.0, 0.0, 1.57))
    assert nxt.fallback in (None, "infeasible") and within_bounds(c, nxt)


def test_infeasible_iteration_is_counted_by_the_controller():
    c = core()
    real = c.smppi.costs
    c.smppi.costs = Infeasible(math.inf)
    try:
        out = c.step(0, (8.0, 0.0, 0.4), (20.0, 0.0, 1.57))
    finally:
        c.smppi.costs = real
    assert out.fallback == "infeasible" and c.fallbacks["infeasible"] >= 1 and within_bounds(c, out)


def test_non_finite_fallback_steers_by_the_safe_stop_law():
    """A pose gone NaN while vx, vy, r are still measured (issue [F]): the fallback's steering is
    :class:`SafeStop`'s law — the cut's path curvature held, a yaw rate beyond it countersteered,
    rate limited — the same numbers as SafeStop itself (one law); the old fallback held the angle.
    With nothing measurable the angle is held; the next plan ends the stop."""
    from dpm_ros.control.safe_stop import SafeStop, SafeStopConfig

    c = core()
    for k in range(3):
        last = c.step(k * 100_000_000, (8.0, 0.0, 0.4), (20.0, 0.0, 1.57))
    cfg = c.smppi.config
    ref = SafeStop(SafeStopConfig(max_steer=cfg.steer_limit))
    cut = (8.0, 0.0, 0.4)
    ref.start(*cut, min(max(last.steer, -cfg.steer_limit), cfg.steer_limit))
    nan_pose = (math.nan, 0.0, 1.57)
    states = [cut, (8.0, 0.6, 0.9), (8.0, 0.6, 0.9), (8.0, 0.6, 0.9), (math.nan, 0.0, 0.9)]
    got, want = [], []
    for j, x in enumerate(states):
        out = c.step((3 + j) * 100_000_000, x, nan_pose)
        assert out.fallback == "non_finite_input" and within_bounds(c, out)
        got.append(out.steer)
        want.append(ref.steering(*x, cfg.dt))
    assert got == pytest.approx(want)
    assert got[0] == pytest.approx(last.steer)                       # at the cut: nothing to correct
    assert got[3] < got[1] < got[0]                                  # yaw rate above v·κ: countersteer
    assert 0 < got[0] - got[3] <= 3 * 0.5 * cfg.dt + 1e-9                 # at most the law's 0.5 rad/s
    assert got[4] == pytest.approx(got[3])                           # vx not measurable: held
    assert c.safe_stop.active
    c.step(8 * 100_000_000, (8.0, 0.0, 0.4), (20.0, 0.0, 1.57))
    assert not c.safe_stop.active                                    # planning again: the stop is over
