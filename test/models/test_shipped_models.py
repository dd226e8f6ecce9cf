"""The models shipped in the package: provenance, and the DPM's risk signal on a fresh validation drive.

The drive is simulated here (in-process, seeded) on the six-corner track with corner μ 0.45…0.95, so
the test does not need the uncommitted validation bags.
"""

from __future__ import annotations

import numpy as np
import pytest

from dpm_ros.data import DatasetSettings, all_windows, episode_from_drive_log
from dpm_ros.driving.campaign import validation_campaign
from dpm_ros.evaluation.estimation import latent, predict, stiffness_by_friction
from dpm_ros.experiments.maneuver_drive import run_episode
from dpm_ros.models.defaults import default_model_path, load_default_model


@pytest.fixture(scope="module")
def drive():
    ep = validation_campaign(minutes=2.0, seed=7, maneuvers=("high_speed",))[0]   # past the μ 0.45 and 0.55 corners
    log = run_episode(ep)
    return all_windows([episode_from_drive_log(log, "val", {})], DatasetSettings())


@pytest.mark.parametrize("kind", ["ffnn", "dpm"])
def test_shipped_model_has_provenance(kind):
    model, meta = load_default_model(kind)
    assert model.config.kind == kind
    assert meta["command"].startswith("dpm-ros train") and meta["git"] and meta["data_hash"]
    assert default_model_path(kind).stat().st_size < 200_000          # "small"


def test_shipped_models_predict_the_fresh_drive(drive):
    zero = np.sqrt(np.mean(drive.target ** 2, axis=0))
    for kind in ("ffnn", "dpm"):
        err = np.sqrt(np.mean((predict(load_default_model(kind)[0], drive) - drive.target) ** 2, axis=0))
        assert np.all(err < 0.5 * zero), (kind, err, zero)


def test_cornering_stiffness_drops_on_low_mu_corners_and_recovers(drive):
    model, _ = load_default_model("dpm")
    lat = latent(model, drive)
    res = stiffness_by_friction(lat, drive.truth["mu_min"], drive.episode)
    assert len(res["patches"]) >= 2, res                      # the μ 0.45 and 0.55 corners were driven
    assert res["drop"] < 0.9, res                             # every low-μ corner: p10 < 0.9 × dry median
    slipperiest = min(res["patches"], key=lambda p: p["mu"])
    assert slipperiest["mu"] == pytest.approx(0.45) and slipperiest["low_p10"] < 0.7 * res["dry_median"], res
    assert res["recovery"] > 0.85, res                        # back up on the dry road after each one
