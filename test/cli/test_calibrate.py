"""``dpm-ros calibrate``: C_α,th from the fitted DPM's own Cα,r on dry-road data, written next to the
model, and the estimator node's one source of C_α,th (parameter > calibration file > model file)."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from dpm_ros.graph.env import apply_isolated_env

ROS_ENV = apply_isolated_env()
ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "bags" / "sample"


@pytest.fixture()
def model_copy(tmp_path):
    from dpm_ros.models.defaults import default_model_path

    path = tmp_path / "car" / "dpm_seed0.pt"
    path.parent.mkdir()
    shutil.copy(default_model_path("dpm"), path)
    return path


def test_rule_is_the_stated_quantile_of_the_models_stiffness(model_copy):
    from dpm_ros.data.dataset import all_windows
    from dpm_ros.data.recordings import episodes_from_folders
    from dpm_ros.models.calibration import CalibrationRule, calibrate
    from dpm_ros.models.io import load_model

    model, _ = load_model(model_copy)
    hist = all_windows(episodes_from_folders(SAMPLE)).history
    import torch

    with torch.no_grad():
        lat = model.latent(torch.as_tensor(hist, dtype=torch.float32))
    c, a = lat.c_alpha_rear.double().numpy(), np.abs(lat.alpha_rear.double().numpy())
    pick = (a >= 0.01) & (a <= 0.05) & (hist[:, 0, 0] >= 3.0)
    doc = calibrate(model, hist, CalibrationRule(quantile=0.2))
    assert doc["windows_used"] == int(pick.sum()) > 50
    assert math.isclose(doc["c_alpha_threshold"], np.quantile(c[pick], 0.2), abs_tol=0.1)
    assert abs(doc["share_with_delta_c_alpha_zero"] - 0.8) < 0.02
    with pytest.raises(ValueError, match="record more cornering"):
        calibrate(model, hist[:20])
    with pytest.raises(ValueError, match="quantile"):
        CalibrationRule(quantile=1.5)


def test_cli_writes_the_rule_and_numbers_next_to_the_model(model_copy, dpm_ros):
    res = dpm_ros("calibrate", "--model", str(model_copy), "--data", str(SAMPLE), "--quantile", "0.1")
    assert res.returncode == 0, res.stderr
    side = model_copy.with_name("dpm_seed0.calibration.yaml")
    doc = yaml.safe_load(side.read_text())
    assert doc["quantile"] == 0.1 and doc["rule"].startswith("C_α,th = the q-quantile")
    assert f"{doc['c_alpha_threshold']:.0f} N/rad" in res.stdout
    assert doc["c_alpha_rear"]["p05"] <= doc["c_alpha_threshold"] <= doc["c_alpha_rear"]["median"]
    assert doc["data"] == [str(SAMPLE)] and "calibrate" in doc["command"]
    for argv, match in ((["--model", str(model_copy.with_name("nope.pt")), "--data", str(SAMPLE)], "does not exist"),
                        (["--model", str(model_copy), "--data", str(SAMPLE), "--quantile", "2"], "quantile"),
                        (["--model", str(model_copy), "--data", str(model_copy.parent / "none")], "no such bag")):
        bad = dpm_ros("calibrate", *argv)
        assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and match in bad.stderr, bad.stderr


def test_estimator_takes_calibration_then_parameter(model_copy, context):
    from rclpy.parameter import Parameter

    from dpm_ros.models.calibration import calibration_path
    from dpm_ros.nodes.dpm_estimator import DpmEstimatorNode

    def threshold(**params) -> float:
        node = DpmEstimatorNode(context=context, parameter_overrides=[
            Parameter(k, value=v) for k, v in {"model": str(model_copy), **params}.items()])
        try:
            return node.core.c_alpha_threshold
        finally:
            node.destroy_node()

    assert threshold() == 60000.0                     # no calibration: the model file's own value
    calibration_path(model_copy).write_text("c_alpha_threshold: 81234.5\nrule: test\n")
    assert threshold() == 81234.5                     # the calibration next to the model
    assert threshold(c_alpha_threshold=95000.0) == 95000.0   # a parameter overrides it
    calibration_path(model_copy).write_text("c_alpha_threshold: -3\n")
    from dpm_ros.nodes.errors import NodeConfigError

    with pytest.raises(NodeConfigError, match="c_alpha_threshold must be a number"):
        threshold()
