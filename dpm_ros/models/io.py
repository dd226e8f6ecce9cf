"""Save and load models safely: ``torch.load(weights_only=True)`` plus format, version and checksum.

A model file is a dict of plain types and tensors: ``format``, ``version``, ``config`` (the
:class:`ModelConfig` as primitives), ``state_dict`` (weights and normalization statistics),
``meta`` (free-form provenance: command, data hash, metrics) and ``checksum`` (SHA-256 over config
and tensors).  Nothing in it is executed on load; a pickled object, an unknown format or version, a
shape mismatch, non-finite weights or a checksum mismatch are refused with :class:`ModelFileError`.
A checksum is no authentication (anyone can recompute it), so the config is also held to the
bounds of :mod:`dpm_ros.limits` and to the file's own tensor shapes before a model is built.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import torch
from torch import nn

from dpm_ros.limits import MAX_MODEL_FILE_BYTES
from dpm_ros.models.config import ModelConfig
from dpm_ros.models.dpm import DeepPacejkaModel
from dpm_ros.models.ffnn import FeedForwardModel
from dpm_ros.userfiles import open_regular

FORMAT = "dpm_ros.model"
VERSION = 1


class ModelFileError(ValueError):
    """A model file is missing, unreadable, from an unknown source or tampered with."""


def build_model(config: ModelConfig) -> nn.Module:
    return DeepPacejkaModel(config) if config.kind == "dpm" else FeedForwardModel(config)


def shape_mismatch(config: ModelConfig, state: dict[str, torch.Tensor]) -> str:
    """Why ``state`` cannot be the weights of ``config`` ('' when it can), found on the meta
    device: the model is laid out without allocating, so a config that claims layers of 60000
    units against a file of 64-unit tensors costs nothing before it is refused."""
    try:
        with torch.device("meta"):
            expected = build_model(config).state_dict()
    except (ValueError, TypeError) as err:
        return f"cannot build it: {err}"
    missing = sorted(set(expected) - set(state))
    if missing:
        return f"missing {missing[0]}" + (f" and {len(missing) - 1} more" if len(missing) > 1 else "")
    extra = sorted(set(state) - set(expected))
    if extra:
        return f"unexpected {extra[0]}" + (f" and {len(extra) - 1} more" if len(extra) > 1 else "")
    for key, want in expected.items():
        if tuple(state[key].shape) != tuple(want.shape):
            return f"{key} is {tuple(state[key].shape)} in the file, {tuple(want.shape)} for the config"
    return ""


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
    try:
        fh = open_regular(path, ModelFileError, max_bytes=MAX_MODEL_FILE_BYTES)
    except FileNotFoundError:
        raise ModelFileError(f"model file {path} does not exist") from None
    except OSError as err:
        raise ModelFileError(f"cannot read model file {path}: {err.strerror or err}") from None
    try:
        with fh:
            payload = torch.load(fh, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - a damaged zip/pickle raises anything (OSError when truncated)
        first = " ".join(str(err).split()) or type(err).__name__
        if isinstance(err, OSError):
            first = f"truncated or damaged: {first}"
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
    except (KeyError, TypeError, ValueError, OverflowError) as err:
        raise ModelFileError(f"{path}: invalid model config ({' '.join(str(err).split())[:200]})") from None
    try:
        checksum = _checksum(payload["config"], state)
    except (TypeError, ValueError, RuntimeError, AttributeError) as err:  # a dtype numpy cannot take, int keys
        raise ModelFileError(f"{path}: unreadable tensors ({' '.join(str(err).split())[:160]})") from None
    if payload.get("checksum") != checksum:
        raise ModelFileError(f"{path}: checksum mismatch — the file was modified after it was saved")
    for k, v in state.items():
        if v.is_floating_point() and not bool(torch.isfinite(v).all()):
            raise ModelFileError(f"{path}: non-finite values in {k}")
    mismatch = shape_mismatch(config, state)
    if mismatch:
        raise ModelFileError(f"{path}: weights do not match the config ({mismatch})")
    model = build_model(config)
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as err:
        raise ModelFileError(f"{path}: weights do not match the config ({str(err).splitlines()[0]})") from None
    meta = payload.get("meta")
    return model.to(device).eval(), dict(meta) if isinstance(meta, dict) else {}


