"""Deadline keeping (issue [J] item 2): K falls under a slow clock, returns under a fast one, never
below samples_min, and lockstep (no policy) is unaffected.  A fake clock makes it deterministic:
each call advances it by the cycle the test wants the controller to measure."""

from __future__ import annotations

import math

import pytest
import torch
from torch import nn

from dpm_ros.mppi import SMPPIConfig
from dpm_ros.mppi.anytime import RECOVER_PLANS, AnytimePolicy, k_ladder
from dpm_ros.mppi.controller import DrivingController
from dpm_ros.mppi.costs import CostFunction, SpeedTracking
from dpm_ros.mppi.settings import DEFAULTS, anytime_policy, load_controller_settings


class SpeedFollower(nn.Module):
    """vx moves halfway to v_des each step; vy = 0; r = vx·δ / 2.9 (kinematic bicycle)."""

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        x, u = h[:, 0, :3], h[:, 0, 3:]
        r_new = x[:, 0] * torch.tan(u[:, 0]) / 2.9
        return torch.stack((0.5 * (u[:, 1] - x[:, 0]), -x[:, 1], r_new - x[:, 2]), dim=-1)


class FakeClock:
    """A step's cycle = ``ms_per_sample`` × K of the step: the first call of a step reads t, the
    second t + cycle (the controller calls it twice per plan)."""

    def __init__(self, ms_per_sample: float) -> None:
        self.ms_per_sample = ms_per_sample
        self.t = 0.0
        self.k = 0
        self.calls = 0

    def __call__(self) -> float:
        self.calls += 1
        if self.calls % 2 == 0:
            self.t += self.ms_per_sample * 1e-3 * self.k
        return self.t


CFG = SMPPIConfig(samples=256, horizon=5, dtype="float64", seed=3)


def controller() -> DrivingController:
    return DrivingController(SpeedFollower(), CostFunction([SpeedTracking()]), CFG, risk=None, v_ref=6.0)


def drive(ctl: DrivingController, clock: FakeClock | None, n: int, start: int = 0) -> list:
    outs = []
    for i in range(start, start + n):
        if clock is not None:
            clock.k = ctl.anytime.k
        outs.append(ctl.step(i * 100_000_000, (5.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
    return outs


def test_ladder_halves_to_samples_min():
    assert k_ladder(1024, 256) == (1024, 512, 256)
    assert k_ladder(1024, 300) == (1024, 512)          # never below samples_min
    assert k_ladder(1024, 1024) == (1024,)
    assert k_ladder(96, 10) == (96, 48, 24, 12)
    with pytest.raises(ValueError):
        k_ladder(256, 512)


def test_k_falls_under_a_slow_clock_and_never_below_samples_min():
    ctl = controller()
    clock = FakeClock(ms_per_sample=2.0)              # K = 256 takes 512 ms: far over an 80 ms budget
    ctl.enable_anytime(AnytimePolicy(256, 64, budget_s=0.08), clock=clock)
    outs = drive(ctl, clock, 12)
    used = [o.plan.samples for o in outs]
    assert used[0] == 256 and used[1] == 64            # down at once, as far as the estimate says
    assert min(used) == 64 and set(used[1:]) == {64}   # 128 ms still over: stays at the bottom, never below
    assert ctl.anytime.steps_down == 1 and ctl.anytime.over_budget == len(outs)


def test_k_steps_down_one_rung_when_just_over():
    p = AnytimePolicy(1024, 128, budget_s=0.08)
    assert p.update(0.085) == 512                      # 42 ms fits 0.8 × 80 ms: one rung
    assert p.update(0.05) == 512                       # within 0.8 of the budget: stays (hysteresis)
    assert p.over_budget == 1


def test_k_steps_down_before_a_miss_when_near_the_budget():
    p = AnytimePolicy(1024, 128, budget_s=0.08)
    assert p.update(0.060) == 1024                     # 75 % of the budget: fine
    assert p.update(0.070) == 512                      # 87 %: the next plan would likely overrun
    assert p.over_budget == 0 and p.steps_down == 1


def test_k_returns_under_a_fast_clock_with_hysteresis():
    ctl = controller()
    clock = FakeClock(ms_per_sample=1.0)
    ctl.enable_anytime(AnytimePolicy(256, 64, budget_s=0.08), clock=clock)
    drive(ctl, clock, 3)
    assert ctl.anytime.k == 64
    clock.ms_per_sample = 0.05                          # the CPU freed up: 256 samples in 12.8 ms
    outs = drive(ctl, clock, 3 * RECOVER_PLANS + 1, start=3)
    used = [o.plan.samples for o in outs]
    assert used[:RECOVER_PLANS] == [64] * RECOVER_PLANS                   # not at the first fast plan
    assert used[RECOVER_PLANS:2 * RECOVER_PLANS] == [128] * RECOVER_PLANS  # one rung per RECOVER_PLANS
    assert used[-1] == 256 and ctl.anytime.k == 256 and ctl.anytime.steps_up == 2


def test_no_step_up_when_the_next_rung_would_be_tight():
    p = AnytimePolicy(256, 64, budget_s=0.08)
    p.update(1.0)
    assert p.k == 64
    for _ in range(5 * RECOVER_PLANS):                  # 64 samples in 30 ms: 128 would take 60 ms > 0.6 × 80
        p.update(0.030)
    assert p.k == 64 and p.steps_up == 0


def test_bad_times_are_ignored():
    p = AnytimePolicy(256, 64, budget_s=0.08)
    for bad in (math.nan, math.inf, -1.0):
        assert p.update(bad) == 256
    assert p.plans == 0


def test_lockstep_unaffected_same_k_and_same_commands():
    """No policy (lockstep, in-process): every plan uses K = samples, bit-identical to before, however
    slow the plans are; a controller with a policy that never steps down gives the same commands."""
    plain = drive(controller(), None, 8)
    assert {o.plan.samples for o in plain} == {CFG.samples}
    ctl = controller()
    clock = FakeClock(ms_per_sample=0.01)
    ctl.enable_anytime(AnytimePolicy(256, 64, budget_s=0.08), clock=clock)
    fast = drive(ctl, clock, 8)
    assert [(o.steer, o.v_des) for o in fast] == [(o.steer, o.v_des) for o in plain]
    assert controller().k_ladder() == (CFG.samples,)


def test_warm_up_plans_every_rung():
    ctl = controller()
    seen = []
    orig = ctl.smppi.plan

    def spy(*a, samples=None, **kw):
        seen.append(samples)
        return orig(*a, samples=samples, **kw)

    ctl.smppi.plan = spy
    ctl.warm_up()
    assert seen == [256]
    seen.clear()
    ctl.enable_anytime(AnytimePolicy(256, 64, budget_s=0.08))
    ctl.warm_up()
    assert seen == [256, 128, 64]


def test_settings_build_the_policy():
    v = load_controller_settings()
    assert "samples_min" in DEFAULTS and "cycle_budget" in DEFAULTS
    p = anytime_policy(v, 0.08)
    assert p.ladder[0] == v["samples"] and p.ladder[-1] >= v["samples_min"] and p.budget_s == 0.08
    assert anytime_policy({**v, "cycle_budget": 0.05}, 0.08).budget_s == 0.05
    assert anytime_policy({**v, "samples": 64}, 0.08).ladder == (64,)     # samples_min above samples: off
    for bad in ({"cycle_budget": -1.0}, {"cycle_budget": math.nan}, {"samples_min": 0}):
        with pytest.raises(ValueError):
            anytime_policy({**v, **bad}, 0.08)
    with pytest.raises(ValueError):
        controller().enable_anytime(AnytimePolicy(512, 64, budget_s=0.08))   # not the controller's K
