"""The paper's risk-aware reference speed (DPM-R): v_ref = v_max − w1·log(w2·ΔCα + w3), clamped.

``floor`` (the noise floor, issue [L]): a ΔCα below it counts as no risk (0), one at or above it is
used unchanged.  With realistic odometry the estimated ΔCα is noisy on a dry road too (results/sensing);
the floor trades those false alarms against missed small risks.  0 (the default) is the paper's law.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class RiskSpeedLaw:
    """With the defaults, ΔCα = 0 gives v_max exactly (w3 = 1 makes the log vanish)."""

    v_max: float = 11.11        # [m/s] 40 km/h
    v_min: float = 3.0          # [m/s]
    w1: float = 1.0             # [m/s]
    w2: float = 1e-3            # [rad/N]
    w3: float = 1.0
    floor: float = 0.0          # [N/rad] ΔCα below this counts as 0 (noise floor); 0 = off

    def __post_init__(self) -> None:
        for k in ("v_max", "w1", "w2", "w3"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{k} must be > 0, got {v!r}")
        if not (math.isfinite(self.v_min) and 0 <= self.v_min <= self.v_max):
            raise ValueError(f"need 0 ≤ v_min ≤ v_max, got {self.v_min}, {self.v_max}")
        if not (math.isfinite(self.floor) and self.floor >= 0):
            raise ValueError(f"floor must be ≥ 0 N/rad, got {self.floor!r}")

    def __call__(self, delta_c_alpha: float) -> float:
        """v_ref [m/s] for a ΔCα [N/rad]: negative or below ``floor`` counts as 0; NaN (no estimate) gives
        v_min (cautious)."""
        d = float(delta_c_alpha)
        if math.isnan(d):
            return self.v_min
        d = 0.0 if d < self.floor else max(0.0, d)
        v = self.v_max - self.w1 * math.log(self.w2 * d + self.w3)
        return min(self.v_max, max(self.v_min, v))
