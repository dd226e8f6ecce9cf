"""A persistent compile cache for the controller's model step, under the user's cache folder.

The first start of a controller compiles the model step (AOTInductor packages, one per call
shape, :mod:`dpm_ros.compile_aot`: a few minutes on a quiet 2-core machine); the next starts load
them.  Torch's own caches live in ``/tmp/torchinductor_<user>`` by default, which a reboot, a
container or a private /tmp empties.  Here each model gets its own cache folder (the packages in
``aot/``, inductor's caches for the ``torch.compile`` fallback in ``inductor/``)::

    $DPM_ROS_CACHE_DIR                      (if set)
    $XDG_CACHE_HOME/dpm_ros/compile/<model>-<key>   (default ~/.cache/dpm_ros/compile/...)

``<key>`` hashes what the compiled code depends on: the model's class, configuration and weights,
the torch and Python versions, the machine, the device and dtype, and the compile options.  A new
model, torch or device therefore compiles into a new folder; inside one, torch checks its own keys
(graph, inputs, config) as usual.  ``compiled.json`` marks a folder whose compile finished, so
the node can say in advance whether this start compiles ("first start") or loads.  Only the
:data:`KEEP` most recently used folders are kept.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import re
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: environment variable naming the cache root (replaces $XDG_CACHE_HOME/dpm_ros/compile)
ENV_DIR = "DPM_ROS_CACHE_DIR"
#: folders (models × torch versions × devices) kept; older ones are removed after a compile
KEEP = 8
MARKER = "compiled.json"
FOLDER = re.compile(r"[a-z0-9_]+-[0-9a-f]{16}")


def cache_root() -> Path:
    """Where the per-model compile caches live (``$DPM_ROS_CACHE_DIR`` or the XDG cache folder)."""
    explicit = os.environ.get(ENV_DIR)
    if explicit:
        return Path(explicit).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "dpm_ros" / "compile"


def model_digest(model: Any) -> str:
    """sha256 of the model's class, its ``config`` and every parameter and buffer (dtype, shape, bytes)."""
    import torch

    h = hashlib.sha256()
    h.update(f"{type(model).__module__}.{type(model).__qualname__}".encode())
    h.update(repr(getattr(model, "config", None)).encode())
    for name, tensor in sorted(model.state_dict().items()):
        t = tensor.detach().to("cpu").contiguous()
        h.update(f"{name}|{t.dtype}|{tuple(t.shape)}".encode())
        h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    return h.hexdigest()


def key_parts(model: Any, device: str, dtype: str, options: dict | None = None) -> dict[str, str]:
    """Everything the compiled model step depends on besides torch's own cache keys."""
    import torch

    from dpm_ros import __version__ as dpm_version

    return {
        "model": model_digest(model),
        "torch": torch.__version__,
        "python": platform.python_version(),
        "machine": f"{platform.system()}-{platform.machine()}",
        "device": str(device),
        "dtype": str(dtype),
        "options": json.dumps(options or {}, sort_keys=True),
        "dpm_ros": dpm_version,
    }


@dataclass(frozen=True)
class CompileCache:
    """One model's compile cache folder."""

    path: Path
    parts: dict[str, str]

    @property
    def warm(self) -> bool:
        """A compile into this folder finished before (this start loads instead of compiling)."""
        return (self.path / MARKER).is_file()

    def activate(self) -> bool:
        """Point inductor's caches (FX graph, AOTAutograd, compiled kernels) at this folder.

        Call before the first compiled call; torch reads TORCHINDUCTOR_CACHE_DIR when it looks up
        or writes an entry, so a later model in the same process gets its own folder too.  False
        (torch's default cache folder stays) when the folder cannot be made, e.g. a read-only home.
        """
        import sys

        try:
            (self.path / "inductor").mkdir(parents=True, exist_ok=True)
        except OSError:
            return False
        os.environ["TORCHINDUCTOR_CACHE_DIR"] = str(self.path / "inductor")
        # the configs read these at import; importing them here (inductor, dynamo) would cost a start
        # that only loads AOT packages seconds, so set them directly only where already imported
        os.environ["TORCHINDUCTOR_FX_GRAPH_CACHE"] = os.environ["TORCHINDUCTOR_AUTOGRAD_CACHE"] = "1"
        if "torch._inductor.config" in sys.modules:
            setattr(sys.modules["torch._inductor.config"], "fx_graph_cache", True)
        if "torch._functorch.config" in sys.modules:
            setattr(sys.modules["torch._functorch.config"], "enable_autograd_cache", True)
        return True

    def mark_compiled(self, seconds: float) -> None:
        """Record a finished compile (the first one's time is kept) and prune old folders."""
        marker = self.path / MARKER
        try:
            before = json.loads(marker.read_text())
        except (OSError, ValueError):
            before = {}
        info = {**self.parts, "seconds": round(float(seconds), 2),
                "first_seconds": before.get("first_seconds", round(float(seconds), 2)),
                "time": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        tmp = self.path / f".{MARKER}.{os.getpid()}"
        try:
            tmp.write_text(json.dumps(info, indent=1) + "\n")
            os.replace(tmp, marker)
            prune(self.path.parent, keep=KEEP, current=self.path)
        except OSError:
            pass  # no cache folder (activate() failed): nothing to record


def for_model(model: Any, device: str = "cpu", dtype: str = "float32",
              options: dict | None = None, root: Path | None = None) -> CompileCache:
    """The cache folder of ``model`` on ``device`` (not created until :meth:`CompileCache.activate`)."""
    parts = key_parts(model, device, dtype, options)
    key = hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:16]
    name = f"{type(model).__name__.lower()}-{key}"
    return CompileCache((root or cache_root()) / name, parts)


def prune(root: Path, keep: int = KEEP, current: Path | None = None) -> list[Path]:
    """Remove all but the ``keep`` most recently compiled folders under ``root`` (never ``current``)."""
    if not root.is_dir():
        return []
    entries = []
    for d in root.iterdir():
        marker = d / MARKER
        # only folders this module made (``<model>-<16 hex>`` holding inductor/): the root may be
        # a folder of the user's choosing ($DPM_ROS_CACHE_DIR)
        ours = FOLDER.fullmatch(d.name) is not None and (d / "inductor").is_dir()
        if ours and d.is_dir() and d != current:
            entries.append((marker.stat().st_mtime if marker.is_file() else d.stat().st_mtime, d))
    entries.sort(reverse=True)
    removed = []
    for _, d in entries[max(0, keep - 1 if current is not None else keep):]:
        shutil.rmtree(d, ignore_errors=True)
        removed.append(d)
    return removed


def describe(cache: CompileCache) -> str:
    """The node's start-up line about this compile."""
    if cache.warm:
        return f"loading the compiled model step from the cache {cache.path} (compiled before) ..."
    return (f"compiling the model step (AOTInductor, one package per call shape) ... (first start for this model and torch "
            f"{cache.parts['torch']}: a minute or more; cached for the next starts in {cache.path})")

