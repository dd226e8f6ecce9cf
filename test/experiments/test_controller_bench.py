"""The controller benchmark compares like with like: the peer's dynamics do our rollout's work."""

from __future__ import annotations

import math

import pytest
import torch

from dpm_ros.experiments import controller_bench as bench
from dpm_ros.models.defaults import load_default_model
from dpm_ros.mppi.rollout import rollout


def _rate_limited_dpm():
    """The shipped DPM's weights with the rate-limited steering actuator (its τ, a rate of 0.7 rad/s)."""
    import dataclasses

    from dpm_ros.models.dpm import DeepPacejkaModel

    shipped = load_default_model("dpm")[0]
    veh = dataclasses.replace(shipped.config.vehicle, max_steer_rate=0.7)
    model = DeepPacejkaModel(dataclasses.replace(shipped.config, steering="rate_limited", vehicle=veh))
    model.load_state_dict(shipped.state_dict(), strict=False)
    return model


@pytest.mark.parametrize("kind", ["dpm", "ffnn", "dpm_rate_limited"])
def test_peer_dynamics_predict_what_our_rollout_predicts(kind):
    model = (_rate_limited_dpm() if kind == "dpm_rate_limited" else load_default_model(kind)[0]).float().eval()
    h, pose = bench.bench_history().float(), bench.bench_pose().float()
    h[1:, 3] = torch.tensor([0.2, 0.1, 0.0])     # a steering history the actuator is still following
    g = torch.Generator().manual_seed(1)
    actions = torch.stack([0.1 * torch.randn(8, 10, generator=g), 7.0 + torch.randn(8, 10, generator=g)], -1)
    dyn = bench.peer_dynamics(model)
    with torch.no_grad():
        ours = rollout(model, h, pose, actions, 0.1)
        state = bench.peer_state(model, h, pose)[None].expand(8, -1)
        vx = []
        for i in range(actions.shape[1]):
            state = dyn(state, actions[:, i])
            vx.append(state[:, :3])
    peer = torch.stack(vx, 1)
    torch.testing.assert_close(peer, torch.stack((ours.vx, ours.vy, ours.r), -1), rtol=1e-4, atol=1e-4)


def test_paper_physics_variant_keeps_the_trunk_and_drops_the_extras():
    model = load_default_model("dpm")[0]
    paper = bench.paper_physics(model)
    assert (paper.config.substeps, paper.config.relaxation, paper.config.steering) == (1, False, "command")
    torch.testing.assert_close(paper.trunk.out.weight, model.trunk.out.weight)
    with torch.no_grad():
        out = paper(bench.bench_history().float()[None])
    assert out.shape == (1, 3) and torch.isfinite(out).all()


def test_run_bench_rows_have_every_figure():
    peer = True
    try:
        import pytorch_mppi  # noqa: F401
    except ImportError:
        peer = False
    res = bench.run_bench([32], 4, iters=1, compile_=False, threads=1, peer=peer, progress=False)
    row = res["rows"][0]
    assert row["K"] == 32 and row["T"] == 4 and row["device"] == "cpu"
    for key in ("ms_dpm_ros", "ms_dpm_ros_paper_physics", "flop_bound_ms", "percent_of_flop_bound"):
        assert math.isfinite(row[key]) and row[key] > 0, key
    if peer:
        assert row["ms_pytorch_mppi"] > 0 and row["speedup"] == pytest.approx(row["ms_pytorch_mppi"] / row["ms_dpm_ros"])
        assert row["ms_pytorch_mppi_eager_paper_physics"] > 0
    assert res["estimator_ms"] > 0 and res["machine"]["gemm_gflops"] > 0


def test_report_is_a_table_of_the_measured_figures(tmp_path):
    from dpm_ros.experiments.controller_bench_report import write_controller_report

    res = {"rows": [{"device": "cpu", "K": 2048, "T": 30, "ms_dpm_ros": 40.0, "ms_pytorch_mppi": 80.0, "speedup": 2.0,
                     "ms_pytorch_mppi_eager": 160.0, "ms_dpm_ros_paper_physics": 35.0,
                     "ms_pytorch_mppi_eager_paper_physics": 70.0, "flop_bound_ms": 14.0,
                     "percent_of_flop_bound": 35.0}],
           "estimator_ms": 1.5, "latency": {"K": 2048, "controller_threads": 2, "steps": 190, "p50_ms": 50.0,
                                            "p99_ms": 58.0, "max_ms": 61.0},
           "machine": {"processor": "x86_64", "torch": "2.13.0", "threads": 2, "gemm_gflops": 85.0},
           "command": "dpm-ros bench controller", "git": "abc"}
    text = write_controller_report(res, tmp_path / "README.md", "why it is so").read_text()
    assert "| cpu | 2048 | 30 | 40.0 | 80.0 | 2.0× | 160.0 | 4.0× | 35.0 | 70.0 | 2.0× | 14.0 | 35 % |" in text
    assert "p99 58.0 ms" in text and "why it is so" in text and "dpm-ros bench controller" in text


def test_run_bench_on_an_explicit_device_list_labels_the_rows():
    res = bench.run_bench([16], 3, iters=1, compile_=False, threads=1, peer=False, progress=False, devices=["cpu"])
    assert [r["device"] for r in res["rows"]] == ["cpu"] and set(res["machine"]["gemm_gflops_by_device"]) == {"cpu"}


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device on this machine")
def test_run_bench_on_cuda():
    res = bench.run_bench([64], 4, iters=1, compile_=False, threads=1, peer=False, progress=False,
                          devices=["cpu", "cuda"])
    cuda = [r for r in res["rows"] if r["device"] == "cuda"]
    assert cuda and cuda[0]["ms_dpm_ros"] > 0 and cuda[0]["ms_pytorch_mppi"] is None
