"""The controller's model step compiled ahead of time (AOTInductor), one package per call signature.

A cached ``torch.compile`` still re-traces its graphs with dynamo on every start (≈ 21 s of a
26 s restart on a 2-core machine).  Here each distinct call of the step (the K-sample rollout's
first and later steps, the one-sample rollout of the published path) is exported once with
``torch.export`` and compiled by ``torch._inductor.aoti_compile_and_package`` into a ``.pt2``
package in the model's cache folder (:mod:`dpm_ros.compile_cache`); a later start only loads the
package's shared library (a fraction of a second, no tracing).

A call's signature is the structure of its arguments (``None`` slots included) and, per tensor,
shape, strides, dtype and device, plus torch's thread count (inductor bakes it into the CPU
kernels).  A call with a signature that has no package compiles one when ``compile_missing`` is
set (the first start's warm-up), else goes to ``fallback`` (the lazily compiled ``torch.compile``
step); a signature whose export, compile or load fails goes to ``fallback`` for good (one WARN
line for the first such failure).  ``TORCH_COMPILE_DISABLE=1``, torch's own switch, sends every
call to ``fallback`` (which torch then runs eager).
"""

from __future__ import annotations

import hashlib
import logging
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from torch.utils import _pytree as pytree

log = logging.getLogger("dpm_ros")


def signature(obj: Any) -> Any:
    """A hashable description of a call's arguments (structure, tensor shapes/strides/dtypes/devices)."""
    if isinstance(obj, torch.Tensor):
        return (tuple(obj.shape), obj.stride(), obj.dtype, obj.device.type, obj.device.index)
    if obj is None:
        return None
    if isinstance(obj, (tuple, list)):
        return (type(obj).__name__, *(signature(o) for o in obj))
    raise TypeError(f"AOT step: cannot key an argument of type {type(obj).__name__}")


class _Call(torch.nn.Module):
    """``fn(*args)`` as a module owning ``owner`` (so export lifts its parameters and buffers)."""

    def __init__(self, owner: torch.nn.Module, fn: Callable) -> None:
        super().__init__()
        self.owner = owner
        self.fn = fn

    def forward(self, *args):
        return self.fn(*args)


def lazy_compile(fn: Callable, options: dict | None = None) -> Callable:
    """``torch.compile(fn)``, made on the first call: importing dynamo and inductor costs ≈ 2 s of a
    quiet start (13 s at a load of 12), which a start that only loads packages never needs."""
    compiled: list[Callable] = []

    def call(*args):
        if not compiled:
            import torch._dynamo

            # one graph per (K, first/later step): several controllers in one process (the benchmark,
            # the experiments' jobs) would pass dynamo's default of 8 and fall back to eager
            torch._dynamo.config.recompile_limit = max(torch._dynamo.config.recompile_limit, 64)
            compiled.append(torch.compile(fn, dynamic=False, options=options))
        return compiled[0](*args)

    return call


class _Runner:
    """A loaded package, called without re-reading its pytree specs on every call (AOTICompiledModel does).

    The loader is the one ``torch._inductor.aoti_load_package`` makes, made directly: the Python
    wrapper imports inductor and dynamo (see :func:`lazy_compile`); a torch whose loader differs
    raises here, and the step takes the fallback.
    """

    def __init__(self, path: Path) -> None:
        self.loader = torch._C._aoti.AOTIModelPackageLoader(str(path), "model", False, 1, -1)
        self.out_spec = pytree.treespec_loads(self.loader.get_call_spec()[1])

    def __call__(self, *args):
        flat = [x for x in pytree.tree_leaves(args) if isinstance(x, torch.Tensor)]
        return pytree.tree_unflatten(self.loader.boxed_run(flat), self.out_spec)


class AOTStep:
    """``fn`` of ``owner``, served by AOTInductor packages under ``folder`` (see the module docstring)."""

    def __init__(self, owner: torch.nn.Module, fn: Callable, folder: Path, fallback: Callable,
                 options: dict | None = None, compile_missing: bool = True) -> None:
        self.owner, self.fn, self.folder, self.fallback = owner, fn, Path(folder), fallback
        self.options = dict(options or {})
        self.compile_missing = compile_missing
        self.runners: dict[Any, Callable] = {}
        self.loaded: list[Path] = []          # packages loaded from disk
        self.compiled: list[Path] = []        # packages compiled by this process
        self.warned = False

    def package(self, key: Any) -> Path:
        """The package file of a call signature (``key`` includes the thread count)."""
        return self.folder / f"step-{hashlib.sha256(repr(key).encode()).hexdigest()[:16]}.pt2"

    def __call__(self, *args):
        key = (signature(args), torch.get_num_threads())
        runner = self.runners.get(key)
        if runner is None:
            runner = self.runners[key] = self._runner(key, args)
        return runner(*args)

    def _runner(self, key: Any, args: tuple) -> Callable:
        if os.environ.get("TORCH_COMPILE_DISABLE") == "1":   # torch's switch (e.g. tests): no compiled step
            return self.fallback
        path = self.package(key)
        try:
            if not path.is_file():
                if not self.compile_missing:
                    return self.fallback
                self._compile(path, args)
                self.compiled.append(path)
            else:
                self.loaded.append(path)
            return _Runner(path)
        except Exception as err:  # noqa: BLE001 - any export/compile/load failure: torch.compile instead
            if not self.warned:            # one line, however many shapes fail
                self.warned = True
                log.warning("AOTInductor step failed (%s); torch.compile for this shape",
                            str(err).strip().splitlines()[0][:200] if str(err).strip() else type(err).__name__)
            return self.fallback

    def _compile(self, path: Path, args: tuple) -> None:
        """Export ``fn`` at ``args`` and compile it into ``path`` (written under a temporary name, then renamed)."""
        import torch._inductor
        import torch.export

        with torch.no_grad():
            ep = torch.export.export(_Call(self.owner, self.fn), args, strict=False)
            self.folder.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f".{path.stem}.{os.getpid()}.pt2")
            try:
                torch._inductor.aoti_compile_and_package(ep, package_path=str(tmp), inductor_configs=self.options)
                os.replace(tmp, path)
            finally:
                tmp.unlink(missing_ok=True)
