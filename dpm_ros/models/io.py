"""Save and load models safely: ``torch.load(weights_only=True)`` plus format, version and checksum.

A model file is a dict of plain types and tensors: ``format``, ``version``, ``config`` (the
:class:`ModelConfig` as primitives), ``state_dict`` (weights and normalization statistics),
``meta`` (free-form provenance: command, data hash, metrics) and ``checksum`` (SHA-256 over config
and tensors).  Nothing in it is executed on load; a pickled object, an unknown format or version, a
shape mismatch, non-finite weights or a checksum mismatch are refused with :class:`ModelFileError`.
"""

from __future__ import annotations

import hashlib
import json
import pickle
import zipfile
from pathlib import Path
from typing import Any

import torch
from torch import nn

from dpm_ros.models.config import ModelConfig
from dpm_ros.models.dpm import DeepPacejkaModel
from dpm_ros.models.ffnn import FeedForwardModel

FORMAT = "dpm_ros.model"
VERSION = 1


class ModelFileError(ValueError):
    """A model file is missing, unreadable, from an unknown source or tampered with."""


def build_model(config: ModelConfig) -> nn.Module:
    return DeepPacejkaModel(config) if config.kind == "dpm" else FeedForwardModel(config)


def _checksum(config: dict[str, Any], state: dict[str, torch.Tensor]) -> str:
    h = hashlib.sha256(json.dumps(config, sort_keys=True).encode())
    for key in sorted(state):
        t = state[key].detach().cpu().contiguous()
        h.update(key.encode())
        h.update(str(tuple(t.shape)).encode())
        h.update(t.numpy().tobytes())
    return h.hexdigest()


def save_model(model: nn.Module, path: str | Path, meta: dict[str, Any] | None = None) -> Path:
    """Write ``model`` (FF-NN or DPM) with its config and ``meta`` to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    config = model.config.to_dict()
    state = {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}
    payload = {"format": FORMAT, "version": VERSION, "config": config, "state_dict": state,
               "meta": _plain(meta or {}), "checksum": _checksum(config, state)}
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)
    return path


def _plain(meta: dict[str, Any]) -> dict[str, Any]:
    """``meta`` as JSON types only, so the file stays loadable with ``weights_only=True``."""
    return json.loads(json.dumps(meta, default=str))


def load_model(path: str | Path, device: str | torch.device = "cpu") -> tuple[nn.Module, dict[str, Any]]:
    """Load a model file; returns (model in eval mode on ``device``, meta).

    Raises:
        ModelFileError: with a one-line reason for anything but a genuine dpm_ros model file.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"model file {path} does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, zipfile.BadZipFile, ValueError,
            AttributeError, TypeError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ModelFileError(f"{path} is not a safe dpm_ros model file (refused to load: {first[:200]})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise ModelFileError(f"{path} is not a dpm_ros model file (format {payload.get('format') if isinstance(payload, dict) else type(payload).__name__!r})")
    if payload.get("version") != VERSION:
        raise ModelFileError(f"{path}: model file version {payload.get('version')!r} is not supported (expected {VERSION})")
    try:
        config = ModelConfig.from_dict(payload["config"])
        state = payload["state_dict"]
        if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
            raise TypeError("state_dict must map names to tensors")
    except (KeyError, TypeError, ValueError) as err:
        raise ModelFileError(f"{path}: invalid model config ({err})") from None
    if payload.get("checksum") != _checksum(payload["config"], state):
        raise ModelFileError(f"{path}: checksum mismatch — the file was modified after it was saved")
    for k, v in state.items():
        if v.is_floating_point() and not bool(torch.isfinite(v).all()):
            raise ModelFileError(f"{path}: non-finite values in {k}")
    model = build_model(config)
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as err:
        raise ModelFileError(f"{path}: weights do not match the config ({str(err).splitlines()[0]})") from None
    meta = payload.get("meta") or {}
    return model.to(device).eval(), dict(meta)


