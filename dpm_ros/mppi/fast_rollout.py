"""The blocked CPU rollout (SMPPI setting ``rollout: fast``): a small C++ kernel, built once per machine.

Why: the torch rollout runs each horizon step over all K samples kernel by kernel, so activations
and physics temporaries go through memory and every step pays op dispatch.  The kernel
(``fast_rollout.cpp`` beside this file) takes a block of samples through the whole MLP and every
physics sub-step, for all T steps, before the next block, with the threads splitting the blocks.

Same equations as the torch models (FF-NN; DPM with the options the shipped models use:
steering command / learned_lag / rate_limited, sub-steps, transient slip, physics guard on or
off, free tire coefficients); ``test/test_fast_rollout.py`` pins both within 1e-5 relative.
Anything else (friction-scaled tires, combined slip, load transfer, another model class, a CUDA
device) is refused by :func:`unsupported`, and SMPPI keeps the torch path and says why.

The shared library is compiled with the system C++ compiler into the compile cache
(``$DPM_ROS_CACHE_DIR`` or ``~/.cache/dpm_ros/compile``, folder ``fast_rollout/``), keyed by the
source, the flags and torch's version (the kernel calls the SLEEF vector functions that
libtorch_cpu exports, the ones torch's own CPU kernels use; absent, it calls libm per lane).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path

import torch

from dpm_ros.mppi.rollout import Trajectories, trajectories

SOURCE = Path(__file__).with_name("fast_rollout.cpp")
#: samples per block: a block's activations (64 × 64 floats) stay in L1 beside one layer's weights
BLOCK = 64
# layout of the parameter block (fast_rollout.cpp: enum P_*, I_*)
(P_DT, P_H, P_LOW, P_LF, P_LR, P_MASS, P_IZ, P_FZF, P_FZR, P_GAIN, P_LIM, P_SIGF, P_SIGR,
 P_CARRY_AF, P_CARRY_AR, P_CARRY_D, P_TSTD0) = range(17)
P_KEEP0 = 19
P_COEF = P_KEEP0 + 64
P_SIZE = P_COEF + 36
I_KIND, I_H, I_NLAYERS, I_SUBSTEPS, I_STEERING, I_RELAX, I_GUARD, I_BLOCK, I_THREADS = range(9)
I_SIZE = 9
STEERING = {"command": 0, "learned_lag": 1, "rate_limited": 2}

_lib = None
_lib_error: str | None = None
_lib_lock = threading.Lock()


class FastRolloutError(RuntimeError):
    """The kernel could not be built or loaded (no compiler, a failed build): the torch path runs."""


def unsupported(model: object, device: str | torch.device = "cpu") -> str | None:
    """Why ``model`` cannot take the fast path (one line), or None when it can."""
    from dpm_ros.models.dpm import DeepPacejkaModel
    from dpm_ros.models.ffnn import FeedForwardModel

    if torch.device(device).type != "cpu":
        return f"the fast rollout is CPU-only (device {device}); the torch rollout is the CUDA path"
    if not isinstance(model, (DeepPacejkaModel, FeedForwardModel)):
        return f"the fast rollout knows the FF-NN and the DPM, not {type(model).__name__}"
    cfg = model.config
    if isinstance(model, DeepPacejkaModel):
        if cfg.tire_model != "free":
            return f"the fast rollout has no tire_model {cfg.tire_model!r}"
        if cfg.combined_slip != "none":
            return f"the fast rollout has no combined_slip {cfg.combined_slip!r}"
        if cfg.load_transfer:
            return "the fast rollout has no load_transfer"
        if cfg.steering not in STEERING:
            return f"the fast rollout has no steering {cfg.steering!r}"
        if cfg.substeps > 64:
            return "the fast rollout takes at most 64 sub-steps"
    if not all(isinstance(m, torch.nn.ReLU) for m in list(model.trunk.hidden)[1::2]):
        return "the fast rollout needs a ReLU trunk"
    return None


def _flags() -> list[str]:
    flags = ["-O3", "-std=c++17", "-ffp-contract=off", "-shared", "-fPIC", "-pthread", "-fno-math-errno"]
    flags += os.environ.get("DPM_ROS_FAST_ROLLOUT_CFLAGS", "").split()   # tuning experiments only
    if torch.backends.cpu.get_cpu_capability() in ("AVX2", "AVX512"):
        flags += ["-mavx2", "-mfma"]
    return flags


def library() -> ctypes.CDLL:
    """The compiled kernel (built on first use, then loaded from the cache); FastRolloutError if it cannot be."""
    global _lib, _lib_error
    with _lib_lock:
        if _lib is not None:
            return _lib
        if _lib_error is not None:
            raise FastRolloutError(_lib_error)
        try:
            _lib = _load()
        except FastRolloutError as err:
            _lib_error = str(err)
            raise
        return _lib


def _load() -> ctypes.CDLL:
    from dpm_ros.compile_cache import cache_root

    torch_lib = Path(torch.__file__).parent / "lib"
    flags = _flags()
    link = [f"-L{torch_lib}", "-Wl,--no-as-needed", "-ltorch_cpu", "-lc10", f"-Wl,-rpath,{torch_lib}"]
    source = SOURCE.read_bytes()
    key = hashlib.sha256(source + repr((flags, link, torch.__version__)).encode()).hexdigest()[:16]
    folder = cache_root() / "fast_rollout"
    path = folder / f"fast_rollout-{key}.so"
    if not path.is_file():
        cxx = os.environ.get("CXX") or shutil.which("g++") or shutil.which("c++")
        if not cxx:
            raise FastRolloutError("no C++ compiler (g++/c++) to build the fast rollout")
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(suffix=".so", dir=folder)
        os.close(fd)
        cmd = [cxx, *flags, str(SOURCE), "-o", tmp, *link]
        try:
            done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
            if done.returncode != 0:
                raise FastRolloutError("building the fast rollout failed: "
                                       + (done.stderr.strip().splitlines() or ["?"])[-1][:300])
            os.replace(tmp, path)
        except (OSError, subprocess.TimeoutExpired) as err:
            raise FastRolloutError(f"building the fast rollout failed: {err}") from None
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as err:
        raise FastRolloutError(f"loading the fast rollout failed: {err}") from None
    sizes = (ctypes.c_int * 4)()
    lib.dpm_fast_layout(sizes)
    if tuple(sizes) != (P_SIZE, I_SIZE, P_KEEP0, P_COEF):
        raise FastRolloutError(f"fast rollout layout mismatch {tuple(sizes)}")
    lib.dpm_fast_rollout.restype = ctypes.c_int
    lib.dpm_fast_rollout.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                                     ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                                     ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int,
                                     ctypes.c_int]
    return lib


def has_sleef() -> bool:
    """Whether the kernel found torch's SLEEF vector functions (else libm per lane, slower)."""
    return bool(library().dpm_fast_has_sleef())


class FastRollout:
    """:func:`dpm_ros.mppi.rollout.rollout` for one model through the C++ kernel (CPU, float32/64).

    The weights are copied at construction: build a new one after the model changes.
    ``threads`` 0: torch's intra-op thread count at each call.
    """

    def __init__(self, model: torch.nn.Module, dtype: torch.dtype = torch.float32, threads: int = 0,
                 block: int = BLOCK) -> None:
        why = unsupported(model)
        if why:
            raise FastRolloutError(why)
        if dtype not in (torch.float32, torch.float64):
            raise FastRolloutError(f"the fast rollout runs float32 or float64, not {dtype}")
        width = 8 if dtype == torch.float32 else 4
        if block < width or block % width:
            raise FastRolloutError(f"block must be a positive multiple of {width}, got {block}")
        self.lib = library()
        self.model, self.dtype, self.threads, self.block = model, dtype, int(threads), int(block)
        cfg = model.config
        self.kind = 1 if hasattr(model, "coefficients") else 0
        with torch.no_grad():
            layers = [m for m in model.trunk.hidden if isinstance(m, torch.nn.Linear)] + [model.trunk.out]
            self._w = [layer.weight.detach().to("cpu", dtype).clone().contiguous() for layer in layers]
            self._b = [layer.bias.detach().to("cpu", dtype).clone().contiguous() for layer in layers]
            self._mean = model.input_norm.mean.detach().to("cpu", dtype).clone().contiguous()
            self._std = model.input_norm.std.detach().to("cpu", dtype).clone().contiguous()
            self._p = torch.zeros(P_SIZE, dtype=torch.float64)
            self._fill_constants(model, cfg)
        widths = [self._w[0].shape[1]] + [w.shape[0] for w in self._w]
        self._widths = (ctypes.c_int * len(widths))(*widths)
        self._wp = (ctypes.c_void_p * len(self._w))(*[w.data_ptr() for w in self._w])
        self._bp = (ctypes.c_void_p * len(self._b))(*[b.data_ptr() for b in self._b])
        opts = [0] * I_SIZE
        opts[I_KIND], opts[I_H], opts[I_NLAYERS] = self.kind, cfg.history, len(self._w)
        opts[I_BLOCK] = self.block
        if self.kind:
            opts[I_SUBSTEPS], opts[I_STEERING] = cfg.substeps, STEERING[cfg.steering]
            opts[I_RELAX], opts[I_GUARD] = int(cfg.relaxation), int(cfg.physics_guard)
        self._opts = torch.tensor(opts, dtype=torch.int32)

    def _fill_constants(self, model, cfg) -> None:
        """The physics constants, computed by the torch model in the run's dtype (the same floats)."""
        p, m = self._p, model
        p[P_DT] = cfg.dt
        if self.kind == 0:
            p[P_TSTD0:P_TSTD0 + 3] = m.target_std.detach().to("cpu", torch.float64)
            return
        veh = cfg.vehicle
        h = cfg.dt / cfg.substeps
        p[P_H], p[P_LOW], p[P_LF], p[P_LR] = h, cfg.low_speed, veh.lf, veh.lr
        p[P_MASS], p[P_IZ], p[P_FZF], p[P_FZR] = veh.mass, veh.yaw_inertia, veh.fz_front, veh.fz_rear
        if cfg.steering == "rate_limited":
            gain, lim = m._actuator_constants(h)
            p[P_GAIN], p[P_LIM] = float(gain), float(lim)
        if cfg.steering == "learned_lag":
            tau = m.steering_time_constant()
            for i in range(cfg.substeps):
                frac = (i + 0.5) / cfg.substeps
                p[P_KEEP0 + i] = float(torch.exp(-frac * cfg.dt / tau))
        if cfg.relaxation:
            sig = m.relaxation_lengths()
            p[P_SIGF], p[P_SIGR] = float(sig[0]), float(sig[1])
        for row, name in enumerate(("coef_base", "coef_span", "coef_scale", "coef_offset")):
            p[P_COEF + 9 * row:P_COEF + 9 * row + 9] = getattr(m, name).to(self.dtype).to(torch.float64)

    def __call__(self, history: torch.Tensor, pose: torch.Tensor, actions: torch.Tensor, dt: float) -> Trajectories:
        """Roll ``actions`` (K, T, 2) out from ``history`` (H, 5) and ``pose``: as rollout() does."""
        k, t_len, _ = actions.shape
        hist = history.to("cpu", self.dtype).contiguous()
        act = actions.to("cpu", self.dtype).contiguous()
        p = self._p
        if self.kind:
            # the carry at t (transient slip, actuator angle) is filtered from the history's older
            # steps only, the same for every sample: the torch model's own, on one sample
            with torch.no_grad():
                carry = self.model.initial_carry(hist[None].to(self.model.trunk.out.weight.dtype))
            for idx, value in zip((P_CARRY_AF, P_CARRY_AR, P_CARRY_D), carry or (None,) * 3):
                p[idx] = 0.0 if value is None else float(value[0])
        out = torch.empty((3, k, t_len + 1), dtype=self.dtype)
        self._opts[I_THREADS] = self.threads or torch.get_num_threads()
        # a small K (the published path: 1) in a block of its own size, not in 64 padded lanes
        width = 8 if self.dtype == torch.float32 else 4
        self._opts[I_BLOCK] = min(self.block, -(-k // width) * width)
        rc = self.lib.dpm_fast_rollout(int(self.dtype == torch.float64), self._opts.data_ptr(), p.data_ptr(),
                                       self._widths, self._wp, self._bp, self._mean.data_ptr(),
                                       self._std.data_ptr(), hist.data_ptr(), act.data_ptr(), out.data_ptr(),
                                       k, t_len)
        if rc != 0:
            raise FastRolloutError(f"fast rollout refused K={k}, T={t_len} (code {rc})")
        return trajectories(out[0], out[1], out[2], pose.to(out), dt)
