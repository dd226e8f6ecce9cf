"""A recorded drive: per-control-step arrays, CSV export and the summary the CLI prints."""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

COLUMNS = ("t", "x", "y", "yaw", "vx", "vy", "r", "steer_cmd", "v_des", "throttle_cmd", "brake_cmd",
           "steer", "gear", "engine_rpm", "fy_front", "fy_rear", "alpha_front", "alpha_rear",
           "mu_min")


@dataclass
class DriveLog:
    """Rows of :data:`COLUMNS`, one per control step (the state at t and the command sent at t)."""

    rows: list[tuple[float, ...]] = field(default_factory=list)

    def append(self, **values: float) -> None:
        self.rows.append(tuple(float(values[c]) for c in COLUMNS))

    def __len__(self) -> int:
        return len(self.rows)

    def column(self, name: str) -> np.ndarray:
        i = COLUMNS.index(name)
        return np.array([r[i] for r in self.rows], dtype=np.float64)

    def write_csv(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(COLUMNS)
            w.writerows([[repr(v) for v in r] for r in self.rows])
        return path

    def summary(self) -> dict[str, float]:
        """Distance, speeds, speed-tracking error of the PI and gears used."""
        if not self.rows:
            return {"steps": 0}
        x, y, vx, vdes = (self.column(c) for c in ("x", "y", "vx", "v_des"))
        gear = self.column("gear").astype(int)
        dist = float(np.sum(np.hypot(np.diff(x), np.diff(y))))
        # speed error one step after each command (the PI acts over the following period)
        err = vx[1:] - vdes[:-1]
        return {
            "steps": len(self.rows),
            "duration_s": float(self.column("t")[-1] - self.column("t")[0]),
            "distance_m": dist,
            "max_speed_mps": float(vx.max()),
            "mean_speed_mps": float(vx.mean()),
            "speed_rmse_mps": float(np.sqrt(np.mean(err**2))) if err.size else 0.0,
            "max_gear": int(gear.max()),
            "max_abs_fy_front_N": float(np.abs(self.column("fy_front")).max()),
            "max_abs_fy_rear_N": float(np.abs(self.column("fy_rear")).max()),
        }


def compare_logs(a: DriveLog, b: DriveLog, yaw_atol: float = 1e-12) -> tuple[bool, str]:
    """Exact comparison of two logs, except yaw (a quaternion round trip on the graph).

    Returns (same, reason).
    """
    if len(a) != len(b):
        return False, f"{len(a)} vs {len(b)} steps"
    yaw = COLUMNS.index("yaw")
    for k, (ra, rb) in enumerate(zip(a.rows, b.rows)):
        for i, (va, vb) in enumerate(zip(ra, rb)):
            if va != vb and not (i == yaw and abs(va - vb) <= yaw_atol):
                return False, f"step {k} column {COLUMNS[i]}: {va!r} != {vb!r}"
    return True, "identical"


def format_summary(summary: dict[str, float]) -> str:
    width = max(len(k) for k in summary)
    return "\n".join(f"  {k:<{width}}  {v:.3f}" if isinstance(v, float) else f"  {k:<{width}}  {v}"
                     for k, v in summary.items())
