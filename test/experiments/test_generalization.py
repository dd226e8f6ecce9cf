"""Issue [I]'s pipeline on tiny data: nested episode subsets, identical data for both models, rows, resume, report."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dpm_ros.data.episodes import Episode
from dpm_ros.experiments import generalization as g
from dpm_ros.experiments import generalization_report as rep
from dpm_ros.experiments.generalization_studies import StudyContext, closed_loop_quality, data_efficiency
from dpm_ros.models.training_config import load_training_config
from dpm_ros.vehicle.chassis import load_chassis

ROW_KEYS = {"experiment", "model", "seed", "data_minutes", "train_mu", "eval", "metric", "value"}


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _fake(name: str, maneuver: str, mu: float, n: int = 750) -> Episode:
    t = np.arange(n, dtype=np.int64) * 100_000_000
    return Episode(name, t, np.zeros((n, 3)), np.zeros((n, 2)), meta={"maneuver": maneuver, "mu": mu})


def test_subsets_are_nested_stratified_and_seeded():
    eps = [_fake(f"{i:03d}_{m}_mu{mu}", m, mu) for i, (mu, m) in enumerate(
        (mu, m) for mu in (0.4, 0.7, 1.0) for m in ("zigzag", "high_speed", "slide", "random"))]
    order = g.nested_order(eps, seed=0)
    assert sorted(e.name for e in order) == sorted(e.name for e in eps)          # a permutation
    assert {e.meta["maneuver"] for e in order[:4]} == {"zigzag", "high_speed", "slide", "random"}
    five, ten = g.prefix_minutes(order, 5.0), g.prefix_minutes(order, 10.0)
    assert len(five) == 4 and len(ten) == 8 and ten[:4] == five                   # 75 s episodes, nested
    assert [e.name for e in g.nested_order(eps, seed=0)] == [e.name for e in order]
    assert [e.name for e in g.nested_order(eps, seed=1)] != [e.name for e in order]
    assert [e.meta["mu"] for e in g.filter_episodes(eps, mu_min=0.7)] == [0.7] * 4 + [1.0] * 4
    specs = g.specs_for("c", five, seed=3)
    assert [s.kind for s in specs] == ["ffnn", "dpm"] and specs[0].episodes == specs[1].episodes


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """8 in-process episodes of 15 s (μ 0.6 and 1.0, four maneuvers), a 30 s validation drive."""
    train = g.in_process_drive([0.6, 1.0], minutes=2.0, seed=3)
    for e in train:
        e.name = e.name.replace("eval/", "train/")
    val = g.in_process_drive([1.0], minutes=0.5, seed=4, maneuvers=["zigzag"])
    cfg = g.with_epochs(load_training_config(None), 2)
    work = tmp_path_factory.mktemp("work")
    return train, val, cfg, work


def _ctx(tiny, resume=True):
    train, val, cfg, work = tiny
    return StudyContext(train, val, cfg, load_chassis(None).model_constants(), work, [0, 1, 2], {"command": "test"},
                        resume=resume, minutes=[1.0, 2.0], progress=False,
                        controller_overrides={"compile": False, "samples": 16})


@pytest.mark.long
def test_data_efficiency_rows_same_episodes_and_resume(tiny):
    ctx = _ctx(tiny)
    rows = data_efficiency(ctx)
    assert rows and all(ROW_KEYS <= set(r) for r in rows)
    assert {r["seed"] for r in rows} == {0, 1, 2} and {r["data_minutes"] for r in rows} == {1.0, 2.0}
    for metric in ("rmse_vy", "open_loop_3s_vy"):
        assert {r["model"] for r in rows if r["metric"] == metric and r["eval"] == "validation"} == {"ffnn", "dpm"}
    assert any(r["metric"] == "latent_fy_rear_nrmse" and r["model"] == "dpm" for r in rows)
    assert not any(r["metric"].startswith("latent") and r["model"] == "ffnn" for r in rows)
    logs = {p.stem: json.loads(p.read_text()) for p in (ctx.work / "models").glob("*.json")}
    for seed in (0, 1, 2):
        small = logs[f"all_1min_order{seed}_ffnn_seed{seed}"]["episodes"]
        big = logs[f"all_2min_order{seed}_ffnn_seed{seed}"]["episodes"]
        assert big[:len(small)] == small and len(big) > len(small)                  # nested
        assert logs[f"all_1min_order{seed}_dpm_seed{seed}"]["episodes"] == small     # same data for both models
    stamp = {p.name: p.stat().st_mtime_ns for p in (ctx.work / "models").glob("*.pt")}
    again = data_efficiency(ctx)                                                    # resume: nothing retrained
    assert again == rows
    assert {p.name: p.stat().st_mtime_ns for p in (ctx.work / "models").glob("*.pt")} == stamp
    doc = rep.merge_rows({"rows": []}, "data-efficiency", rows, {"command": "dpm-ros generalization ..."})
    out = ctx.work / "report"
    readme = rep.write_report(out, doc, "settings").read_text()
    assert "## 1. Data efficiency" in readme and "**Verdict.**" in readme
    assert (out / "data_efficiency.png").stat().st_size > 1000


@pytest.mark.long
def test_closed_loop_quality_compares_models_on_smppi_samples(tiny):
    ctx = _ctx(tiny)
    data_efficiency(ctx)
    rows = closed_loop_quality(ctx, mus=[0.8], steps=40, samples_per_state=2)
    vals = {(r["condition"], r["model"], r["seed"]): r["value"] for r in rows if r["metric"] == "sampled_pos_1s"}
    assert len(vals) == 12 and all(np.isfinite(v) and v >= 0 for v in vals.values())
    assert len(set(vals.values())) > 1                                              # models differ


def test_cli_report_only_rebuilds_readme(tmp_path: Path):
    from dpm_ros.cli.main import main

    rows = [{"experiment": "data-efficiency", "model": k, "seed": s, "data_minutes": m, "train_mu": "0.4-1",
             "eval": "validation", "metric": "rmse_vy", "value": v * (1 + s / 10), "condition": f"all_{m}min"}
            for k, v in (("ffnn", 0.004), ("dpm", 0.007)) for s in (0, 1, 2) for m in (5.0, 70.0)]
    (tmp_path / "results.json").write_text(json.dumps({"rows": rows, "studies": {"data-efficiency": {"command": "x"}}}))
    assert main(["generalization", "--study", "data-efficiency", "--out", str(tmp_path), "--report-only"]) == 0
    text = (tmp_path / "README.md").read_text()
    assert "the DPM is lower at no size" in text                                    # FF-NN wins here, said so


def test_speed_capped_keeps_only_slow_stretches():
    """The speed study's training set: contiguous stretches with vx ≤ the cap, long enough, truth cut alike."""
    n = 400
    vx = np.full(n, 5.0)
    vx[100:150] = 11.0                      # a fast stretch splits the episode
    vx[300:305] = 11.0                      # leaves 305..400 (9.5 s), shorter than min_s
    state = np.stack([vx, np.zeros(n), np.zeros(n)], axis=1)
    ep = Episode("e", np.arange(n, dtype=np.int64) * 100_000_000, state, np.zeros((n, 2)),
                 truth={"mu_min": np.arange(n, dtype=float)}, meta={"maneuver": "random", "mu": 0.5})
    cut = g.speed_capped([ep], 30 / 3.6, min_s=10.0)
    assert [c.name for c in cut] == ["e@0", "e@150"]                              # 305..400 is 9.5 s: dropped
    assert [len(c) for c in cut] == [100, 150]
    assert all(c.state[:, 0].max() <= 30 / 3.6 for c in cut)
    assert cut[1].truth["mu_min"][0] == 150 and cut[1].meta["maneuver"] == "random"
    assert g.specs_for("v<=30kmh_x", cut, 0)[0].key == "vle30kmh_x_ffnn_seed0"


def test_extrapolation_report_tables_bars_and_laps(tmp_path: Path):
    """Friction section from rows: per-eval table, two-panel bars, closed-loop laps summed over seeds."""
    rows = []
    for s in (0, 1, 2):
        for k, v in (("ffnn", 0.004), ("dpm", 0.006)):
            for cond in ("mu>=0.7", "all_70min_order%d" % s):
                for ev in ("validation", "drive_mu0.4"):
                    for met in ("rmse_vy", "open_loop_3s_vy"):
                        rows.append({"experiment": "friction", "model": k, "seed": s, "data_minutes": 40.0,
                                     "train_mu": "0.7-1", "eval": ev, "metric": met, "value": v, "condition": cond})
        for c, laps in (("ffnn", 0), ("dpm", 3), ("dpmr", 3)):
            for met, val in (("laps_completed", laps), ("laps_total", 3), ("left_track", laps == 0), ("rmse", 0.3),
                             ("mean_speed", 7.0), ("mean_speed_ratio", 0.7)):
                rows.append({"experiment": "friction", "model": c, "seed": s, "data_minutes": 40.0, "train_mu": "0.7-1",
                             "eval": "circle_mu0.5", "metric": met, "value": float(val), "condition": "mu>=0.7"})
    text = rep.extrapolation_section({"rows": rows}, tmp_path, "friction")
    assert "| drive_mu0.4 | mu>=0.7 | ffnn | – | 0.0040 ± 0.0000 |" in text
    assert "| 0.5 | ffnn | 0/9 | 0/3 |" in text and "| 0.5 | dpmr | 9/9 | 3/3 |" in text
    assert "drive_mu0.4 rmse_vy: FF-NN lower" in text                              # the FF-NN's win is said
    assert (tmp_path / "friction_bars.png").stat().st_size > 1000
    assert (tmp_path / "friction_closed_loop_laps.png").stat().st_size > 1000


def test_friction_trains_every_seed_before_driving_and_drives_only_the_chosen_seeds(monkeypatch, tmp_path):
    """Open-loop rows of all seeds come first (kept if the circle runs are cut short); --closed-loop-seeds."""
    from dpm_ros.experiments import generalization_studies as gs

    calls = []
    monkeypatch.setattr(gs, "validation_sets", lambda ctx: [])
    monkeypatch.setattr(gs, "_train_and_eval", lambda ctx, study, cond, eps, seed, sets:
                        (calls.append(("train", cond.split("_order")[0], seed)) or [], {"seed": seed}))
    monkeypatch.setattr(gs, "_closed_loop_rows", lambda ctx, study, trained, seed, mus:
                        calls.append(("drive", trained["seed"], tuple(mus))) or [])
    eps = [_fake(f"{i:03d}_zigzag", "zigzag", mu) for i, mu in enumerate((0.5, 0.7, 1.0))]
    ctx = StudyContext(eps, eps, load_training_config(None), None, tmp_path, [0, 1, 2], {}, progress=False,
                       closed_loop_seeds=[1])
    gs.friction(ctx, low_mu_drive=eps)
    assert [c for c in calls if c[0] == "drive"] == [("drive", 1, (0.6, 0.5, 0.45))]
    assert calls[-1][0] == "drive" and sum(c[0] == "train" for c in calls) == 6
    calls.clear()
    ctx.closed_loop_seeds = None
    gs.speed(ctx)
    assert [c[1] for c in calls if c[0] == "drive"] == [0, 1, 2] and calls[6][0] == "drive"
