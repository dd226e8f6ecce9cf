"""Realistic odometry: what a car's state estimator reports instead of the exact state — no ROS.

A real car's odometry comes from a state estimator (GNSS-INS, wheel/IMU fusion): each channel
(x, y, yaw, vx, vy, r) carries white noise and a slowly drifting bias, the message arrives late
(a fixed latency plus jitter), and some messages are lost.  :class:`SensingModel` turns the
simulator's exact states into those messages, seeded, the same way for the simulator node and the
in-process experiments (so the lockstep graph and in-process runs give the same floats).

* **Noise.**  Per channel: ``white_std`` (independent per message) plus a first-order Gauss-Markov
  bias ``b_{k+1} = φ·b_k + bias_std·√(1−φ²)·w_k``, φ = exp(−dt/bias_tau): stationary std
  ``bias_std``, correlation time ``bias_tau`` (a long τ is a slow drift; the bias starts from its
  stationary distribution).  Yaw is wrapped to (−π, π].
* **Latency.**  The stamp stays the state's time (as a real estimator stamps it); the message is
  *published* ``latency + U(0, jitter)`` later, on the simulator's step grid: at the step nearest
  to that time (``round``), never before the state's own step.  Messages are published in stamp
  order: when two become due at the same step only the newest is published, the older one counts
  as superseded (a consumer answering the newest state would skip it anyway, and one message per
  step keeps the lockstep graph deterministic).
* **Drops.**  Each message is lost with probability ``drop_rate`` (decided when it is measured).

The random draws per state are always the same (6 white, 6 bias, 1 jitter, 1 drop, in that order),
so a preset's stream does not depend on which of its effects are switched on.  Presets (with their
figures' sources) live in ``config/sensing.yaml``; ``ideal`` is everything off.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from dpm_ros.planar import PLANAR_FIELDS, PlanarState, planar_values

CHANNELS = PLANAR_FIELDS
UNITS = {"x": "m", "y": "m", "yaw": "rad", "vx": "m/s", "vy": "m/s", "r": "rad/s"}
#: latency + jitter must stay below this [s]: the nodes' stamp window (dpm_ros.stamps, 1 s) would
#: call older odometry stale, and the simulator's command_timeout (0.5 s) would brake the car
MAX_DELAY = 0.5


class SensingConfigError(ValueError):
    """A sensing preset or file that cannot be used (one-line message)."""


@dataclass(frozen=True)
class ChannelNoise:
    white_std: float = 0.0      # [unit] std of the independent per-message noise
    bias_std: float = 0.0       # [unit] stationary std of the Gauss-Markov bias
    bias_tau: float = 100.0     # [s] its correlation time

    def __post_init__(self) -> None:
        for k in ("white_std", "bias_std"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v >= 0):
                raise SensingConfigError(f"{k} must be a finite number >= 0, got {v!r}")
        if not (math.isfinite(self.bias_tau) and self.bias_tau > 0):
            raise SensingConfigError(f"bias_tau must be a finite number > 0 s, got {self.bias_tau!r}")

    @property
    def on(self) -> bool:
        return self.white_std > 0 or self.bias_std > 0


@dataclass(frozen=True)
class SensingConfig:
    """One preset: per-channel noise, latency [s], jitter [s] (uniform on [0, jitter]), drop rate."""

    name: str = "ideal"
    noise: dict[str, ChannelNoise] = field(default_factory=dict)
    latency: float = 0.0
    jitter: float = 0.0
    drop_rate: float = 0.0
    description: str = ""

    def __post_init__(self) -> None:
        unknown = sorted(set(self.noise) - set(CHANNELS))
        if unknown:
            raise SensingConfigError(f"sensing {self.name}: unknown channel(s) {', '.join(unknown)} "
                                     f"(known: {', '.join(CHANNELS)})")
        for k in ("latency", "jitter"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v >= 0):
                raise SensingConfigError(f"sensing {self.name}: {k} must be a finite number >= 0 s, got {v!r}")
        if self.latency + self.jitter >= MAX_DELAY:
            raise SensingConfigError(f"sensing {self.name}: latency + jitter = {self.latency + self.jitter:g} s must "
                                     f"stay below {MAX_DELAY:g} s (the command timeout; msg_docs/sensing.md)")
        if not (math.isfinite(self.drop_rate) and 0 <= self.drop_rate < 1):
            raise SensingConfigError(f"sensing {self.name}: drop_rate must be in [0, 1), got {self.drop_rate!r}")

    def channel(self, name: str) -> ChannelNoise:
        return self.noise.get(name, ChannelNoise())

    @property
    def enabled(self) -> bool:
        """False for ``ideal``: the exact state, published at once (the simulator's old behaviour)."""
        return any(c.on for c in self.noise.values()) or self.latency > 0 or self.jitter > 0 or self.drop_rate > 0

    def delay_steps(self, dt: float, u: float) -> int:
        """Steps between a state and its publication for the jitter draw ``u`` in [0, 1)."""
        return max(0, int(math.floor((self.latency + u * self.jitter) / dt + 0.5)))


def _config_from_dict(name: str, d: dict) -> SensingConfig:
    if not isinstance(d, dict):
        raise SensingConfigError(f"sensing preset {name}: expected a mapping, got {type(d).__name__}")
    allowed = {"description", "latency", "jitter", "drop_rate", *CHANNELS}
    unknown = sorted(set(d) - allowed)
    if unknown:
        raise SensingConfigError(f"sensing preset {name}: unknown key(s) {', '.join(unknown)} "
                                 f"(known: {', '.join(sorted(allowed))})")
    noise = {}
    for ch in CHANNELS:
        if ch in d:
            spec = d[ch] or {}
            if not isinstance(spec, dict) or set(spec) - {"white_std", "bias_std", "bias_tau"}:
                raise SensingConfigError(f"sensing preset {name}.{ch}: expected white_std, bias_std, bias_tau")
            try:
                noise[ch] = ChannelNoise(**{k: float(v) for k, v in spec.items()})
            except (TypeError, ValueError) as err:
                raise SensingConfigError(f"sensing preset {name}.{ch}: {err}") from None
    try:
        return SensingConfig(name=name, noise=noise, latency=float(d.get("latency", 0.0)),
                             jitter=float(d.get("jitter", 0.0)), drop_rate=float(d.get("drop_rate", 0.0)),
                             description=str(d.get("description", "")))
    except (TypeError, ValueError) as err:
        raise SensingConfigError(str(err) if isinstance(err, SensingConfigError) else f"sensing preset {name}: {err}") \
            from None


def load_presets(path: str | Path | None = None) -> dict[str, SensingConfig]:
    """Every preset of ``path`` (default ``config/sensing.yaml``), ``ideal`` always included."""
    import yaml

    if path is None:
        from dpm_ros.paths import config_file

        path = config_file("sensing.yaml")
    try:
        doc = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as err:
        raise SensingConfigError(f"sensing file {path}: {str(err).splitlines()[0]}") from None
    presets = doc.get("presets", doc) if isinstance(doc, dict) else None
    if not isinstance(presets, dict):
        raise SensingConfigError(f"sensing file {path}: expected a mapping of presets")
    out = {"ideal": SensingConfig()}
    out.update({str(k): _config_from_dict(str(k), v) for k, v in presets.items()})
    return out


def load_sensing(spec: str | None) -> SensingConfig:
    """A preset by name (``config/sensing.yaml``), or ``file.yaml`` / ``file.yaml:name`` (its presets)."""
    spec = (spec or "ideal").strip() or "ideal"
    path, name = spec, ""
    head, sep, tail = spec.rpartition(":")
    if sep and head.endswith((".yaml", ".yml")):
        path, name = head, tail
    if path.endswith((".yaml", ".yml")):
        presets = load_presets(path)
        names = [n for n in presets if n != "ideal"]
        if not name:
            if len(names) != 1:
                raise SensingConfigError(f"sensing file {path}: name one of its presets as {path}:<name> "
                                         f"({', '.join(names) or 'none'})")
            name = names[0]
    else:
        presets, name = load_presets(), spec
    if name not in presets:
        raise SensingConfigError(f"unknown sensing preset {name!r} (known: {', '.join(presets)})")
    return presets[name]


@dataclass(frozen=True)
class Measurement(PlanarState):
    """One odometry message: the measured channels of the state at ``stamp_ns``."""

    stamp_ns: int
    due_step: int = 0           # the step index at which it is published

    def apply_to(self, obs: Any) -> Any:
        """``obs`` (a VehicleObservation) with the measured channels (the rest stays exact)."""
        return replace(obs, **planar_values(self))


class SensingModel:
    """Exact states in (one per control step, in time order), odometry messages out.

    Per step: :meth:`measure` the state of this step, then :meth:`release` the message to publish
    now (or None).  Counters: ``measured``, ``dropped``, ``superseded``, ``published``.
    """

    def __init__(self, config: SensingConfig | None = None, seed: int = 0, dt: float = 0.1) -> None:
        if not (math.isfinite(dt) and dt > 0):
            raise SensingConfigError(f"sensing: control period must be > 0 s, got {dt!r}")
        self.config = config or SensingConfig()
        self.seed = int(seed)
        self.dt = float(dt)
        self._white = np.array([self.config.channel(c).white_std for c in CHANNELS])
        self._bstd = np.array([self.config.channel(c).bias_std for c in CHANNELS])
        self._phi = np.exp(-self.dt / np.array([self.config.channel(c).bias_tau for c in CHANNELS]))
        self.reset()

    def reset(self) -> None:
        """Start over (the same stream again): a simulator reset or a new run."""
        self.rng = np.random.Generator(np.random.PCG64(self.seed))
        self.bias = self._bstd * self.rng.standard_normal(len(CHANNELS))
        self._queue: deque[Measurement] = deque()
        self._step = 0
        self._last_published: int | None = None
        self.measured = self.dropped = self.superseded = self.published = 0

    def measure(self, stamp_ns: int, x: float, y: float, yaw: float, vx: float, vy: float, r: float) -> None:
        """The exact state of the current step; call once per step, then :meth:`release`."""
        white = self.rng.standard_normal(len(CHANNELS))
        drive = self.rng.standard_normal(len(CHANNELS))
        u_jitter = float(self.rng.random())
        u_drop = float(self.rng.random())
        err = self.bias + self._white * white
        self.bias = self._phi * self.bias + self._bstd * np.sqrt(1.0 - self._phi ** 2) * drive
        self.measured += 1
        if not self.config.enabled:
            err = np.zeros(len(CHANNELS))
        if u_drop < self.config.drop_rate:
            self.dropped += 1
            return
        v = np.array([x, y, yaw, vx, vy, r], dtype=np.float64) + err
        v[2] = math.remainder(float(v[2]), 2.0 * math.pi)
        mx, my, myaw, mvx, mvy, mr = (float(c) for c in v)
        self._queue.append(Measurement(mx, my, myaw, mvx, mvy, mr, stamp_ns=int(stamp_ns),
                                       due_step=self._step + self.config.delay_steps(self.dt, u_jitter)))

    def release(self) -> Measurement | None:
        """The message published at the current step (the newest one due), then the step ends."""
        due = [m for m in self._queue if m.due_step <= self._step]
        self._queue = deque(m for m in self._queue if m.due_step > self._step)
        self._step += 1
        if not due:
            return None
        newest = max(due, key=lambda m: m.stamp_ns)
        self.superseded += len(due) - 1
        if self._last_published is not None and newest.stamp_ns <= self._last_published:
            self.superseded += 1
            return None
        # anything still queued that is older than what goes out now would arrive out of order
        kept = deque(m for m in self._queue if m.stamp_ns > newest.stamp_ns)
        self.superseded += len(self._queue) - len(kept)
        self._queue = kept
        self._last_published = newest.stamp_ns
        self.published += 1
        return newest

    def observe(self, stamp_ns: int, obs: Any) -> Measurement | None:
        """:meth:`measure` the observation ``obs`` (a VehicleObservation), then :meth:`release`."""
        self.measure(stamp_ns, obs.x, obs.y, obs.yaw, obs.vx, obs.vy, obs.r)
        return self.release()

    def counts(self) -> dict[str, int]:
        return {"measured": self.measured, "published": self.published, "dropped": self.dropped,
                "superseded": self.superseded}
