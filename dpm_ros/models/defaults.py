"""The trained FF-NN and DPM shipped inside the package: what nodes load when given no model file.

They are produced by ``make models`` (see ``results/estimation/README.md``); each file's meta
holds the exact training command and commit.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import torch
from torch import nn

from dpm_ros.models.io import ModelFileError, load_model

KINDS = ("ffnn", "dpm")


def default_model_path(kind: str) -> Path:
    """Path of the shipped model file of ``kind`` ('ffnn' or 'dpm')."""
    if kind not in KINDS:
        raise ValueError(f"model kind must be one of {KINDS}, got {kind!r}")
    return Path(str(resources.files("dpm_ros.models").joinpath("default").joinpath(f"{kind}.pt")))


def load_default_model(kind: str, device: str | torch.device = "cpu") -> tuple[nn.Module, dict]:
    """Load the shipped model of ``kind``; :class:`ModelFileError` if the install lacks it."""
    path = default_model_path(kind)
    if not path.is_file():
        raise ModelFileError(f"the shipped {kind} model is missing from this install ({path}); "
                             "reinstall dpm_ros or pass a model file")
    return load_model(path, device)


def resolve_model(spec: str, device: str | torch.device = "cpu") -> tuple[nn.Module, dict, str]:
    """``spec`` 'ffnn' / 'dpm' (the shipped model) or a model file path → (model, meta, where)."""
    if spec in KINDS:
        model, meta = load_default_model(spec, device)
        return model, meta, f"shipped {spec} ({default_model_path(spec)})"
    model, meta = load_model(spec, device)
    return model, meta, str(spec)
