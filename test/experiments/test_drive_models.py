"""``drive``: DPM-R's estimator and controller run the same DPM, also when a model file is given."""

from __future__ import annotations

import torch

from dpm_ros.experiments import closed_loop
from dpm_ros.experiments.control_experiments import Run, drive
from dpm_ros.models import DeepPacejkaModel, ModelConfig, save_model
from dpm_ros.models.defaults import load_default_model


def test_dpmr_estimator_uses_the_controllers_model_file(tmp_path, monkeypatch):
    veh = load_default_model("dpm")[0].config.vehicle
    mine = DeepPacejkaModel(ModelConfig(kind="dpm", vehicle=veh, hidden=(8, 8, 8)))
    path = save_model(mine, tmp_path / "mine.pt")
    seen = {}

    def fake_run(track, controller, estimator, **kw):
        seen["controller"], seen["estimator"] = controller, estimator
        return "ran"

    monkeypatch.setattr(closed_loop, "run_closed_loop", fake_run)
    n = torch.get_num_threads()
    try:
        assert drive(Run("dpmr", "circle", 0.5, 1), True,
                     overrides={"model": str(path), "samples": 32, "horizon": 5, "compile": False}) == "ran"
    finally:
        torch.set_num_threads(n)
    est_model = seen["estimator"].model
    assert est_model.config.hidden == (8, 8, 8)
    for k, v in mine.state_dict().items():
        assert torch.equal(est_model.state_dict()[k], v), k
    assert seen["controller"].smppi.model.config.hidden == (8, 8, 8)
