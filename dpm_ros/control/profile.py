"""Scripted driving profile: time -> (steering angle, desired speed), piecewise linear.

Used by the ``profile_driver`` node and by in-process runs to drive the simulator through the PI
loop before a closed-loop controller exists, and by tests that need a repeatable input sequence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml


@dataclass(frozen=True)
class ScriptedProfile:
    """Breakpoints ``t`` [s] (strictly increasing) with ``steer`` [rad] and ``v_des`` [m/s].

    Between breakpoints values are linearly interpolated; before the first and after the last they
    are held.  ``duration`` is the last breakpoint time.
    """

    t: tuple[float, ...]
    steer: tuple[float, ...]
    v_des: tuple[float, ...]
    name: str = "profile"

    def __post_init__(self) -> None:
        n = len(self.t)
        if n == 0 or len(self.steer) != n or len(self.v_des) != n:
            raise ValueError(f"profile {self.name!r}: t, steer and v_des need the same non-zero length")
        vals = (*self.t, *self.steer, *self.v_des)
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"profile {self.name!r}: all values must be finite")
        if any(b <= a for a, b in zip(self.t, self.t[1:])):
            raise ValueError(f"profile {self.name!r}: t must be strictly increasing")
        if any(v < 0 for v in self.v_des):
            raise ValueError(f"profile {self.name!r}: v_des must be >= 0")

    @property
    def duration(self) -> float:
        return self.t[-1]

    def __call__(self, t: float) -> tuple[float, float]:
        """(steer, v_des) at time ``t`` since the start of the profile."""
        return (float(np.interp(t, self.t, self.steer)), float(np.interp(t, self.t, self.v_des)))


def load_profile(path: str | Path | None = None) -> ScriptedProfile:
    """Load a profile YAML: ``{name, points: [[t, steer, v_des], ...]}``; default: the demo profile."""
    if path is None:
        from dpm_ros.paths import config_file

        path = config_file("profiles", "demo.yaml")
    path = Path(path)
    if not path.is_file() and not path.suffix:
        from dpm_ros.paths import config_file

        path = config_file("profiles", f"{path}.yaml")
    try:
        with open(path, encoding="utf-8") as fh:
            doc: Any = yaml.safe_load(fh)
    except OSError as err:
        raise ValueError(f"cannot read profile {path}: {err.strerror}") from None
    try:
        pts = doc["points"]
        t, steer, v = zip(*[(float(p[0]), float(p[1]), float(p[2])) for p in pts])
    except (KeyError, TypeError, ValueError, IndexError):
        raise ValueError(f"profile {path}: expected 'points: [[t, steer, v_des], ...]'") from None
    return ScriptedProfile(t=t, steer=steer, v_des=v, name=str(doc.get("name", path.stem)))
