"""``dpm-ros train`` and ``dpm-ros evaluate`` end to end on the shipped sample bags (few epochs)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from dpm_ros.cli.main import main
from dpm_ros.models import load_model

SAMPLE = Path(__file__).resolve().parents[2] / "bags" / "sample"


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    rc = main(["train", "--model", "ffnn,dpm", "--data", str(SAMPLE), "--out", str(out), "--seeds", "0,1",
               "--epochs", "2", "--threads", "1", "--cache-dir", ""])
    assert rc == 0
    return out


def test_train_writes_models_logs_and_curves(trained):
    for kind in ("ffnn", "dpm"):
        for seed in (0, 1):
            model, meta = load_model(trained / f"{kind}_seed{seed}.pt")
            assert model.config.kind == kind and meta["seed"] == seed
            assert meta["command"].startswith("dpm-ros train --model ffnn,dpm")
            assert meta["data_hash"] and meta["dataset"]["history"] == 4
            log = json.loads((trained / f"{kind}_seed{seed}.json").read_text())
            assert len(log["curve"]) == 2 and set(log["curve"][0]["test_rmse"]) == {"vx", "vy", "r"}
    # same settings for both models, except the DPM's physics block
    f, d = load_model(trained / "ffnn_seed0.pt")[1], load_model(trained / "dpm_seed0.pt")[1]
    assert f["train"] == d["train"] and f["dataset"] == d["dataset"]
    assert (trained / "learning_curves.png").stat().st_size > 10_000


def test_train_a_labelled_variant(tmp_path):
    assert main(["train", "--model", "dpm", "--label", "dpm_paper", "--steering", "command", "--substeps", "1",
                 "--relaxation", "off", "--data", str(SAMPLE), "--out", str(tmp_path), "--epochs", "1",
                 "--cache-dir", ""]) == 0
    model, meta = load_model(tmp_path / "dpm_paper_seed0.pt")
    assert meta["label"] == "dpm_paper" and not model.config.relaxation and model.config.substeps == 1
    assert main(["train", "--model", "dpm", "--label", "dpm_fs", "--tire-model", "friction_scaled", "--data", str(SAMPLE),
                 "--out", str(tmp_path), "--epochs", "1", "--cache-dir", ""]) == 0
    assert load_model(tmp_path / "dpm_fs_seed0.pt")[0].config.tire_model == "friction_scaled"
    assert main(["train", "--model", "ffnn,dpm", "--label", "x", "--data", str(SAMPLE), "--out", str(tmp_path)]) == 2


def test_train_single_file_and_bad_settings(tmp_path, capsys):
    out = tmp_path / "m" / "dpm.pt"
    assert main(["train", "--model", "dpm", "--data", str(SAMPLE), "--out", str(out), "--epochs", "1",
                 "--substeps", "2", "--steering", "command", "--cache-dir", ""]) == 0
    model, _ = load_model(out)
    assert model.config.substeps == 2 and model.config.steering == "command"
    assert main(["train", "--model", "dpm", "--data", str(SAMPLE), "--out", str(out), "--substeps", "0"]) == 2
    assert "substeps" in capsys.readouterr().err
    assert main(["train", "--model", "dpm", "--data", str(tmp_path / "nope"), "--out", str(out)]) == 2


def test_evaluate_writes_the_result_contract(trained, tmp_path):
    res_dir = tmp_path / "results"
    models = sorted(str(p) for p in trained.glob("*.pt"))
    assert main(["evaluate", "--models", *models, "--test", str(SAMPLE), "--validation", str(SAMPLE),
                 "--out", str(res_dir), "--cache-dir", ""]) == 0
    res = json.loads((res_dir / "results.json").read_text())
    for split in ("test", "validation"):
        for kind in ("ffnn", "dpm"):
            for s in ("vx", "vy", "r"):
                v = res[split][kind][s]
                assert v["rmse"] > 0 and v["emax"] >= v["rmse"] and len(v["rmse_per_seed"]) == 2
    for axle in ("front", "rear"):
        assert set(res["latent_fy"][axle]) >= {"nrmse", "r2"}
    assert res["command"].startswith("dpm-ros evaluate") and res["git"]
    assert set(res["open_loop"]["dpm"]) == {"1s", "2s", "3s"}
    by_mu = res["validation_by_friction"]
    assert set(by_mu) == {"ffnn", "dpm", "dpm+true_tires"}
    assert by_mu["dpm"]["all"]["vy"] == pytest.approx(res["validation"]["dpm"]["vy"]["rmse"])
    assert by_mu["dpm+true_tires"]["all"]["vy"] != by_mu["dpm"]["all"]["vy"]
    readme = (res_dir / "README.md").read_text()
    assert "Table II" in readme and f"{res['test']['dpm']['vy']['rmse']:.4f}" in readme
    assert "DPM + true tires" in readme
    for png in ("learning_curves.png", "latent_forces.png", "cornering_stiffness.png", "open_loop.png"):
        assert (res_dir / png).stat().st_size > 10_000


def test_evaluate_refuses_a_malicious_model_file(tmp_path, capsys):
    import pickle

    class Evil:
        def __reduce__(self):
            return (print, ("pwned",))

    bad = tmp_path / "evil.pt"
    with open(bad, "wb") as fh:
        pickle.dump({"format": "dpm_ros.model", "x": Evil()}, fh)
    assert main(["evaluate", "--models", str(bad), "--test", str(SAMPLE), "--validation", str(SAMPLE),
                 "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr()
    assert "not a safe dpm_ros model file" in err.err and "pwned" not in err.out
    assert torch.get_num_threads() >= 1


def test_empty_cache_dir_disables_the_cache(tmp_path, monkeypatch):
    """``--cache-dir ''`` writes no dataset cache (argparse's Path('') would be the current folder)."""
    from dpm_ros.cli.common import DATASET_CACHE

    monkeypatch.chdir(tmp_path)
    out = tmp_path / "m.pt"
    assert main(["train", "--model", "ffnn", "--data", str(SAMPLE), "--out", str(out), "--epochs", "1",
                 "--threads", "1", "--cache-dir", ""]) == 0
    assert out.is_file() and not list(tmp_path.glob("*.npz")) and not (tmp_path / DATASET_CACHE).exists()
    assert main(["train", "--model", "ffnn", "--data", str(SAMPLE), "--out", str(tmp_path / "n.pt"), "--epochs", "1",
                 "--threads", "1"]) == 0
    assert list((tmp_path / DATASET_CACHE).glob("bags_*.npz"))          # the default caches
