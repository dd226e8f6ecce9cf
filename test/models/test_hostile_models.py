"""Issue [F] part 5: hostile model files (config out of bounds with the checksum recomputed, a
truncated file, a FIFO) are refused in one line before anything big is built, through the real
``dpm-ros evaluate`` under a memory cap; the shipped models stay inside the stated bounds."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import hostile  # noqa: E402  (test/hostile.py)

from dpm_ros.limits import MAX_HIDDEN_LAYERS, MAX_HIDDEN_WIDTH, MAX_HISTORY  # noqa: E402
from dpm_ros.models.io import ModelFileError, load_model, shape_mismatch  # noqa: E402

SAMPLE = str(hostile.SAMPLE_BAG.parent)


def _evaluate(model: Path, tmp_path: Path) -> hostile.Outcome:
    return hostile.run_cli("evaluate", "--models", str(model), "--test", SAMPLE, "--validation", SAMPLE,
                           "--out", str(tmp_path / "out"), "--cache-dir", "")


@pytest.mark.parametrize("change, reason", [({"hidden": [60000, 60000]}, "hidden must be"),
                                            ({"history": 10**7}, "history must be")])
def test_config_beyond_the_bounds_is_refused_by_evaluate(tmp_path, change, reason):
    model = hostile.rewrite_config(tmp_path / "m.pt", **change)
    assert model.stat().st_size < 60_000                         # the 47 kB file
    out = _evaluate(model, tmp_path)
    hostile.assert_one_line_error(out, "evaluate", "m.pt", reason)


def test_truncated_model_file_is_one_line(tmp_path):
    model = hostile.truncated_model(tmp_path / "half.pt")
    with pytest.raises(ModelFileError, match="truncated or damaged"):
        load_model(model)
    hostile.assert_one_line_error(_evaluate(model, tmp_path), "evaluate", "half.pt", "truncated or damaged")


def test_config_within_bounds_but_not_the_files_tensors_is_refused_before_building(tmp_path, monkeypatch):
    from dpm_ros.models import io

    model = hostile.rewrite_config(tmp_path / "m.pt", hidden=[MAX_HIDDEN_WIDTH] * 3)
    built = []
    monkeypatch.setattr(io, "build_model", lambda c, _real=io.build_model: built.append(
        torch.empty(0).device.type) or _real(c))
    t0 = time.monotonic()
    with pytest.raises(ModelFileError, match=r"weights do not match the config \(trunk.hidden.0.weight is \(64, 20\)"):
        load_model(model)
    assert time.monotonic() - t0 < 5
    assert built == ["meta"]                                     # laid out on the meta device only


def test_bounds_hold_the_shipped_models():
    for kind in ("dpm", "ffnn"):
        model, _ = load_model(hostile.shipped_model(kind))
        c = model.config
        assert c.history <= MAX_HISTORY and len(c.hidden) <= MAX_HIDDEN_LAYERS and max(c.hidden) <= MAX_HIDDEN_WIDTH
        assert shape_mismatch(c, model.state_dict()) == ""


def test_extra_or_missing_tensors_are_named(tmp_path):
    payload = torch.load(hostile.shipped_model(), map_location="cpu", weights_only=True)
    state = dict(payload["state_dict"])
    from dpm_ros.models.config import ModelConfig

    config = ModelConfig.from_dict(payload["config"])
    assert shape_mismatch(config, {**state, "x": torch.zeros(1)}) == "unexpected x"
    del state["trunk.out.bias"]
    assert shape_mismatch(config, state) == "missing trunk.out.bias"


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_model_path_that_is_a_fifo_or_device_is_refused(tmp_path):
    os.mkfifo(tmp_path / "pipe.pt")
    with pytest.raises(ModelFileError, match="is a FIFO"):
        load_model(tmp_path / "pipe.pt")
    with pytest.raises(ModelFileError, match="is a device"):
        load_model("/dev/zero")
