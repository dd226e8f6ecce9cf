"""The H-step (state, action) history the models take, kept from a stream of control steps.

Row k of a dataset is (x_k, u_k) with u_k the command that answered x_k; a controller at t_k
knows x_k and the H−1 full steps before it.  ``window(x_k)`` returns that (H, 5) array, newest
first, with u_k's slot filled by the last command (the controller overwrites it with its plan).
A repeated stamp is ignored (the first one counts); a gap in the stamps or a step back in time (a
reset, lost messages) or a non-finite value restarts the history: missing
rows are filled with the current state and the last command, never with stale or invalid data.
"""

from __future__ import annotations

from collections import deque

import numpy as np


class StateHistory:
    def __init__(self, length: int = 4, dt: float = 0.1, tolerance: float = 0.25) -> None:
        if length < 1 or dt <= 0:
            raise ValueError("history length must be ≥ 1 and dt > 0")
        self.length, self.dt, self.tolerance = int(length), float(dt), float(tolerance)
        self._rows: deque[tuple[int, np.ndarray]] = deque(maxlen=self.length - 1 if length > 1 else 1)
        self.last_action = np.zeros(2)
        self.restarts = 0

    def reset(self) -> None:
        self._rows.clear()
        self.restarts += 1

    def push(self, stamp_ns: int, state, action) -> None:
        """Record (x_k, u_k): the state at ``stamp_ns`` and the command that answered it."""
        row = np.concatenate([np.asarray(state, dtype=np.float64)[:3], np.asarray(action, dtype=np.float64)[:2]])
        if not np.all(np.isfinite(row)):
            self.reset()
            return
        if self._rows:
            if stamp_ns == self._rows[-1][0]:       # the same step again (a resend): keep the first
                return
            gap = (stamp_ns - self._rows[-1][0]) * 1e-9
            if gap <= 0 or abs(gap - self.dt) > self.tolerance * self.dt:
                self.reset()
        self._rows.append((int(stamp_ns), row))
        self.last_action = row[3:5].copy()

    def is_contiguous_with(self, stamp_ns: int) -> bool:
        """Whether a state at ``stamp_ns`` directly follows the last recorded step."""
        if not self._rows:
            return False
        gap = (stamp_ns - self._rows[-1][0]) * 1e-9
        return gap > 0 and abs(gap - self.dt) <= self.tolerance * self.dt

    def window(self, stamp_ns: int, state) -> np.ndarray:
        """(H, 5) newest first for the current state; padded with it where history is missing."""
        x = np.asarray(state, dtype=np.float64)[:3]
        newest = np.concatenate([x, self.last_action])
        rows = [r for _, r in reversed(self._rows)] if self.is_contiguous_with(stamp_ns) else []
        out = [newest] + rows
        while len(out) < self.length:
            out.append(out[-1].copy() if rows else newest.copy())
        return np.stack(out[: self.length])

    @property
    def full(self) -> bool:
        return len(self._rows) >= self.length - 1
