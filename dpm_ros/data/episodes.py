"""An episode: one uninterrupted drive at one friction level, as aligned 10 Hz arrays.

Alignment (what applies over which interval): row k holds the state x_k = (vx, vy, r) measured at
stamp t_k and the action u_k = (δ_k, v_des_k) that answered that state — the command the simulator
held constant over [t_k, t_k+1).  The training target of row k is x_{k+1} − x_k.  This is exactly
the lockstep stamp protocol (msg_docs/lockstep.md), so bags and in-process runs align the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

STATE_COLUMNS = ("vx", "vy", "r")
ACTION_COLUMNS = ("steer_cmd", "v_des")


@dataclass
class Episode:
    """Aligned arrays of one episode.

    Attributes:
        name: unique name (e.g. ``"train/ep0003_slide_mu0.5"``).
        t_ns: (N,) int64 stamps.
        state: (N, 3) vx, vy, r.
        action: (N, 2) δ, v_des.
        truth: ground-truth channels (N,) each, for evaluation only (never model inputs).
        meta: maneuver, track, friction level, seed, ...
    """

    name: str
    t_ns: np.ndarray
    state: np.ndarray
    action: np.ndarray
    truth: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.t_ns = np.asarray(self.t_ns, dtype=np.int64)
        self.state = np.asarray(self.state, dtype=np.float64).reshape(-1, 3)
        self.action = np.asarray(self.action, dtype=np.float64).reshape(-1, 2)
        n = self.t_ns.shape[0]
        if self.state.shape[0] != n or self.action.shape[0] != n:
            raise ValueError(f"episode {self.name}: t_ns, state and action lengths differ")
        if n > 1 and np.any(np.diff(self.t_ns) <= 0):
            raise ValueError(f"episode {self.name}: stamps must increase")
        for k, v in self.truth.items():
            self.truth[k] = np.asarray(v, dtype=np.float64)
            if self.truth[k].shape[0] != n:
                raise ValueError(f"episode {self.name}: truth channel {k} has the wrong length")

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])


def episode_from_drive_log(log, name: str, meta: dict | None = None) -> Episode:
    """An :class:`Episode` from an in-process or graph :class:`~dpm_ros.experiments.drive_log.DriveLog`."""
    t_ns = np.round(log.column("t") * 1e9).astype(np.int64)
    state = np.stack([log.column(c) for c in STATE_COLUMNS], axis=1)
    action = np.stack([log.column(c) for c in ACTION_COLUMNS], axis=1)
    truth = {k: log.column(k) for k in ("fy_front", "fy_rear", "alpha_front", "alpha_rear", "mu_min",
                                        "steer", "x", "y")}
    return Episode(name=name, t_ns=t_ns, state=state, action=action, truth=truth, meta=dict(meta or {}))
