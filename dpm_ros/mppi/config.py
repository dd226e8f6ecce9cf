"""SMPPI settings, validated at construction (the controller node re-validates on parameter change)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

#: how SMPPI rolls its samples out: the torch model step by step, or the blocked CPU kernel
ROLLOUTS = ("torch", "fast")


@dataclass(frozen=True)
class SMPPIConfig:
    """Horizon, sampling and bounds of :class:`~dpm_ros.mppi.smppi.SMPPI`.

    Actions are u = (δ [rad], v_des [m/s]); the sampled variable is their time derivative
    u̇ = (δ̇ [rad/s], v̇_des [m/s²]) (input lifting, Kim et al. 2022).
    """

    samples: int = 1024                   # K
    horizon: int = 30                     # T steps of dt
    dt: float = 0.1                       # [s]
    temperature: float = 10.0             # λ
    noise_std: tuple[float, float] = (0.35, 1.5)     # Σ^½ of u̇ samples: δ̇ [rad/s], v̇_des [m/s²]
    steer_limit: float = 0.5              # |δ| ≤ [rad] (vehicle steering.max_angle)
    steer_rate_limit: float = 0.7         # |δ̇| ≤ [rad/s] (vehicle steering.max_rate)
    speed_min: float = 0.0                # v_des bounds [m/s]
    speed_max: float = 11.11              # 40 km/h
    accel_limit: float = 4.0              # |v̇_des| ≤ [m/s²]
    smoothness: tuple[float, float] = (50.0, 0.5)    # weight on u̇² per step: δ̇, v̇_des
    control_cost: float = 0.0             # λ·ε·Σ⁻¹·V weight of the MPPI importance term (0: off)
    seed: int = 0
    device: str = "cpu"
    dtype: str = "float32"
    threads: int = 0                      # torch intra-op threads (0: leave as is)
    rollout: str = "torch"                # "torch" (any device) or "fast" (CPU kernel, dpm_ros.mppi.fast_rollout)

    def __post_init__(self) -> None:
        def pos(name: str, v: Any) -> None:
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")

        for name in ("samples", "horizon"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        for name in ("dt", "temperature", "steer_limit", "steer_rate_limit", "accel_limit"):
            pos(name, getattr(self, name))
        for name in ("noise_std", "smoothness"):
            v = getattr(self, name)
            if len(v) != 2 or not all(isinstance(x, (int, float)) and math.isfinite(x) and x >= 0 for x in v):
                raise ValueError(f"{name} must be two non-negative numbers, got {v!r}")
        if not all(x > 0 for x in self.noise_std):
            raise ValueError(f"noise_std must be positive, got {self.noise_std!r}")
        if not (math.isfinite(self.speed_min) and math.isfinite(self.speed_max) and 0 <= self.speed_min < self.speed_max):
            raise ValueError(f"need 0 ≤ speed_min < speed_max, got {self.speed_min}, {self.speed_max}")
        if not (math.isfinite(self.control_cost) and self.control_cost >= 0):
            raise ValueError(f"control_cost must be ≥ 0, got {self.control_cost!r}")
        if self.dtype not in ("float32", "float64"):
            raise ValueError(f"dtype must be float32 or float64, got {self.dtype!r}")
        if self.rollout not in ROLLOUTS:
            raise ValueError(f"rollout must be one of {ROLLOUTS}, got {self.rollout!r}")
        if self.rollout == "fast" and not str(self.device).startswith("cpu"):
            raise ValueError(f"rollout 'fast' is CPU-only (device {self.device!r}); use rollout 'torch' there")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SMPPIConfig:
        known = {f.name for f in fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"unknown SMPPI settings {sorted(unknown)}")
        d = dict(d)
        for k in ("noise_std", "smoothness"):
            if k in d:
                d[k] = tuple(float(x) for x in d[k])
        return cls(**d)
