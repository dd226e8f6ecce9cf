"""The fast CPU rollout (dpm_ros.mppi.fast_rollout, SMPPI ``rollout: fast``) is pinned to the torch model.

States and costs within 1e-5 relative over random histories and action sequences, for the shipped
FF-NN and DPM and for every physics option the shipped models use (steering command /
learned_lag / rate_limited, 1 or 4 sub-steps, transient slip on/off, physics guard on/off), in
float64 where both paths compute the same equations to rounding; in float32 per channel against
its scale (torch float32 itself is only ≈ 2e-5 elementwise from float64 on these rollouts).
K is not a multiple of the SIMD width or of the 64-sample block (float32: 3 blocks over 2 threads),
so the padded lanes and the split over threads are covered too.
"""

from __future__ import annotations

import dataclasses
import os
import shutil

import pytest
import torch

from dpm_ros.models.defaults import load_default_model
from dpm_ros.models.dpm import DeepPacejkaModel
from dpm_ros.mppi.config import SMPPIConfig
from dpm_ros.mppi.costs import CostContext, default_costs
from dpm_ros.mppi.fast_rollout import FastRollout, FastRolloutError, unsupported
from dpm_ros.mppi.rollout import rollout
from dpm_ros.mppi.smppi import SMPPI
from dpm_ros.track import load_track

RTOL = 1e-5


def _fast_or_skip(model, dtype):
    """Skip only where no C++ compiler exists (the torch path is what runs there); a kernel that fails
    to build where a compiler exists is a failure, not a skip."""
    try:
        return FastRollout(model, dtype, threads=2)
    except FastRolloutError as err:
        if os.environ.get("CXX") or shutil.which("g++") or shutil.which("c++"):
            raise
        pytest.skip(f"fast rollout unavailable: {err}")


def random_problem(k: int, t_len: int, seed: int, dtype=torch.float64):
    """A random history (H = 4) and K action sequences, including slow states under the vx floor."""
    g = torch.Generator().manual_seed(seed)
    u = lambda *s: torch.rand(*s, generator=g, dtype=dtype)   # noqa: E731
    h = torch.empty(4, 5, dtype=dtype)
    h[:, 0] = 0.5 + 11.0 * u(1)                 # vx: one history per seed, from below the floor to 11.5 m/s
    h[:, 1] = 0.6 * (u(4) - 0.5)
    h[:, 2] = 0.8 * (u(4) - 0.5)
    h[:, 3] = 0.6 * (u(4) - 0.5)
    h[:, 4] = h[:, 0] + 2.0 * (u(4) - 0.5)
    steer = (h[0, 3] + 0.08 * torch.randn(k, t_len, generator=g, dtype=dtype).cumsum(1)).clamp(-0.5, 0.5)
    speed = (h[0, 4] + 0.4 * torch.randn(k, t_len, generator=g, dtype=dtype).cumsum(1)).clamp(0.0, 11.11)
    pose = torch.tensor([2.0, -20.0, 0.1], dtype=dtype) + 0.5 * (u(3) - 0.5)
    return h, pose, torch.stack([steer, speed], -1)


def variants():
    """The shipped models and the DPM under every physics option they use (the shipped trunk's weights)."""
    dpm, _ = load_default_model("dpm")
    ffnn, _ = load_default_model("ffnn")
    out = [("shipped dpm", dpm), ("shipped ffnn", ffnn)]
    for steering in ("command", "learned_lag", "rate_limited"):
        for relaxation in (False, True):
            for substeps in (1, 4):
                for guard in (True, False):
                    if (steering, relaxation, substeps, guard) == ("rate_limited", True, 4, True):
                        continue                     # the shipped DPM itself
                    cfg = dataclasses.replace(dpm.config, steering=steering, relaxation=relaxation,
                                              substeps=substeps, physics_guard=guard)
                    m = DeepPacejkaModel(cfg)
                    m.load_state_dict(dpm.state_dict(), strict=False)
                    with torch.no_grad():
                        if steering != "command":
                            m.log_tau.fill_(-2.5)    # τ ≈ 0.08 s
                        if relaxation:
                            m.log_sigma.copy_(torch.tensor([-0.4, -0.9]))
                    out.append((f"dpm {steering} relax={relaxation} n={substeps} guard={guard}", m))
    return out


def _costs(traj, dtype):
    costs = default_costs(load_track("circle"), dtype=dtype)
    return costs(traj, CostContext(v_ref=8.0))


def _rel(a, b):
    return float(((a - b).abs() / b.abs().clamp_min(1e-12)).max())


@pytest.mark.parametrize("name,model", variants(), ids=lambda v: v if isinstance(v, str) else "")
def test_fast_rollout_matches_torch_float64(name, model):
    model = model.double().eval()
    fast = _fast_or_skip(model, torch.float64)
    for seed in range(3):
        h, pose, act = random_problem(37, 12, seed)
        with torch.no_grad():
            ref = rollout(model, h, pose, act, 0.1)
        got = fast(h, pose, act, 0.1)
        a, b = got.stacked(), ref.stacked()
        assert torch.isfinite(b).all()
        # elementwise, scale floor 1e-6 for channels that pass through zero (vy, r, yaw)
        err = float(((a - b).abs() / b.abs().clamp_min(1e-6)).max())
        assert err < RTOL, f"{name} seed {seed}: states off by {err:.2e} relative"
        c_ref, c_got = _costs(ref, torch.float64), _costs(got, torch.float64)
        assert _rel(c_got, c_ref) < RTOL, f"{name} seed {seed}: costs off by {_rel(c_got, c_ref):.2e}"


@pytest.mark.parametrize("kind", ["dpm", "ffnn"])
def test_fast_rollout_matches_torch_float32(kind):
    model, _ = load_default_model(kind)
    model.eval()
    fast = _fast_or_skip(model, torch.float32)
    for seed in range(3):
        h, pose, act = (x.float() for x in random_problem(150, 30, seed + 10))   # 3 blocks of 64, 2 threads
        with torch.no_grad():
            ref = rollout(model, h, pose, act, 0.1).stacked()
        got = fast(h, pose, act, 0.1).stacked()
        scale = ref.abs().amax(dim=(0, 1)).clamp_min(1e-3)      # per channel
        err = float(((got - ref).abs().amax(dim=(0, 1)) / scale).max())
        assert err < RTOL, f"{kind} seed {seed}: float32 states off by {err:.2e} of the channel scale"


def test_fast_rollout_is_not_the_torch_model_with_other_weights():
    """The pin can fail: a changed weight in the torch model shows up against the kernel built before."""
    model, _ = load_default_model("dpm")
    model = model.double().eval()
    fast = _fast_or_skip(model, torch.float64)
    h, pose, act = random_problem(16, 10, 0)
    with torch.no_grad():
        model.trunk.out.bias[3] += 0.05           # front D
        ref = rollout(model, h, pose, act, 0.1).stacked()
    got = fast(h, pose, act, 0.1).stacked()
    assert float(((got - ref).abs() / ref.abs().clamp_min(1e-6)).max()) > 1e-3


def test_smppi_fast_setting_gives_the_torch_plan():
    """The controller setting: the same plan (float64) with ``rollout: fast`` as with the torch rollout."""
    model, _ = load_default_model("dpm")
    model = model.double().eval()
    costs = default_costs(load_track("circle"), dtype=torch.float64)
    plans = {}
    for path in ("torch", "fast"):
        cfg = SMPPIConfig(samples=50, horizon=15, dtype="float64", rollout=path, threads=1)
        smppi = SMPPI(model, costs, cfg)
        if path == "fast" and smppi.rollout_path != "fast":
            pytest.skip(f"fast rollout unavailable: {smppi.rollout_note}")
        assert smppi.rollout_path == path
        h, pose, _ = random_problem(1, 1, 4)
        out = [smppi.plan(h, pose, 8.0) for _ in range(3)]
        plans[path] = (torch.tensor([p.action for p in out]), out[-1].trajectory, torch.tensor([p.min_cost for p in out]))
    for a, b in zip(plans["fast"], plans["torch"]):
        assert _rel(a, b) < RTOL


def test_setting_validated_and_unsupported_models_keep_torch():
    with pytest.raises(ValueError, match="rollout must be one of"):
        SMPPIConfig(rollout="numba")
    with pytest.raises(ValueError, match="CPU-only"):
        SMPPIConfig(rollout="fast", device="cuda")
    dpm, _ = load_default_model("dpm")
    other = DeepPacejkaModel(dataclasses.replace(dpm.config, tire_model="friction_scaled"))
    assert "tire_model" in unsupported(other)
    smppi = SMPPI(other, default_costs(load_track("circle")), SMPPIConfig(samples=8, horizon=3, rollout="fast"))
    assert smppi.rollout_path == "torch" and "tire_model" in smppi.rollout_note
    assert smppi.plan(torch.zeros(4, 5) + 5.0, torch.zeros(3), 5.0).fallback is None


@pytest.mark.skipif(not torch.cuda.is_available(),
                    reason="no CUDA device: the fast rollout is CPU-only and the torch rollout is the CUDA path; "
                           "this checks the CUDA torch rollout against the CPU kernel where a GPU exists")
def test_cuda_torch_rollout_matches_cpu_kernel():
    model, _ = load_default_model("dpm")
    model = model.double().eval()
    fast = _fast_or_skip(model, torch.float64)
    h, pose, act = random_problem(64, 30, 1)
    with torch.no_grad():
        ref = rollout(model.cuda(), h.cuda(), pose.cuda(), act.cuda(), 0.1).stacked().cpu()
    got = fast(h, pose, act, 0.1).stacked()
    assert float(((got - ref).abs() / ref.abs().clamp_min(1e-6)).max()) < RTOL


@pytest.mark.long      # two controllers and the circle's cost map: ≈ 40 s on this loaded machine
def test_bench_fast_rows_have_every_figure():
    """``dpm-ros bench controller --fast``'s rows (tiny, eager, no peer): each figure there and consistent."""
    from dpm_ros.experiments.controller_bench_fast import fast_rows, fast_table

    seen = []
    try:
        rows = fast_rows([16], t=3, threads_list=(1,), repeats=2, compile_=False, peer=False, progress=False,
                         on_row=lambda rs: seen.append(len(rs)))
    except RuntimeError as err:                 # no compiler: the fast candidate cannot be built
        pytest.skip(str(err))
    (row,) = rows
    assert seen == [1]
    assert row["K"] == 16 and row["threads"] == 1 and row["ms_fast"] > 0 and row["ms_torch"] > 0
    assert row["ms_pytorch_mppi"] is None and row["speedup_fast_vs_pytorch_mppi"] is None
    assert 0 < row["percent_of_bound_fast"] < 100 and row["cpu_ms_fast"] > 0
    assert abs(row["flop_bound_ms"] / row["ms_fast"] * 100 - row["percent_of_bound_fast"]) < 0.5 * row["percent_of_bound_fast"]
    assert fast_table(rows)[-1].startswith("| 1 | 16 | 3 |")
