"""Episodes -> (history, target) arrays, split 7:3 by episode segment, cached by content hash.

A sample at row k of an episode has the history H_k = [x_k, u_k, x_{k−1}, u_{k−1}, …] (newest first,
paper eq. 4) and the target x_{k+1} − x_k.  A sample exists only if rows k−H+1 … k+1 are
consecutive control periods (stamp step within ``step_tolerance``·dt of dt: exact in lockstep bags,
jittered in a realtime simulator's wall-time bags): no window crosses a gap, a reset or an
episode boundary (episodes never mix friction levels).  Each episode is cut into segments of
``segment_s`` seconds; whole segments go to train or test (seeded), and windows that would cross a
segment boundary are dropped, so neighbouring, nearly identical samples never straddle the split.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from dpm_ros.data.episodes import Episode


@dataclass(frozen=True)
class DatasetSettings:
    history: int = 4
    dt: float = 0.1
    test_fraction: float = 0.3
    segment_s: float = 20.0
    seed: int = 0
    step_tolerance: float = 0.25    # a stamp step counts as one period within ±this fraction of dt

    def __post_init__(self) -> None:
        if (self.history < 1 or not 0.0 < self.test_fraction < 1.0 or self.segment_s <= 0 or self.dt <= 0
                or not 0.0 <= self.step_tolerance < 0.5):
            raise ValueError(f"invalid dataset settings {self}")


@dataclass
class SplitArrays:
    """One split: histories (M, H, 5), targets (M, 3), ground truth (M,) per channel, sample origin."""

    history: np.ndarray
    target: np.ndarray
    truth: dict[str, np.ndarray]
    episode: np.ndarray   # (M,) index into TrainTestData.episode_names
    row: np.ndarray       # (M,) row k within its episode

    def __len__(self) -> int:
        return int(self.target.shape[0])


@dataclass
class TrainTestData:
    train: SplitArrays
    test: SplitArrays
    episode_names: list[str]
    settings: DatasetSettings
    content_hash: str


def _windows(ep: Episode, settings: DatasetSettings, seg_id: np.ndarray) -> np.ndarray:
    """Rows k whose window k−H+1 … k+1 is contiguous in time and inside one segment."""
    n, h = len(ep), settings.history
    if n < h + 1:
        return np.zeros(0, dtype=np.int64)
    dt_ns = int(round(settings.dt * 1e9))
    tol_ns = int(round(settings.step_tolerance * dt_ns))
    ok_step = np.abs(np.diff(ep.t_ns) - dt_ns) <= tol_ns      # step k -> k+1 is one period
    finite = np.all(np.isfinite(ep.state), axis=1) & np.all(np.isfinite(ep.action), axis=1)
    rows = []
    for k in range(h - 1, n - 1):
        lo = k - h + 1
        if ok_step[lo:k + 1].all() and finite[lo:k + 2].all() and seg_id[lo] == seg_id[k + 1]:
            rows.append(k)
    return np.asarray(rows, dtype=np.int64)


def _stack(episodes: list[Episode], picks: list[tuple[int, np.ndarray]], h: int) -> SplitArrays:
    hist, targ, ep_idx, row_idx = [], [], [], []
    truth: dict[str, list[np.ndarray]] = {}
    keys = set.intersection(*(set(e.truth) for e in episodes)) if episodes else set()
    for i, rows in picks:
        if rows.size == 0:
            continue
        ep = episodes[i]
        feats = np.concatenate([ep.state, ep.action], axis=1)            # (N, 5)
        idx = rows[:, None] - np.arange(h)[None, :]                       # newest first
        hist.append(feats[idx])
        targ.append(ep.state[rows + 1] - ep.state[rows])
        ep_idx.append(np.full(rows.size, i))
        row_idx.append(rows)
        for k in keys:
            truth.setdefault(k, []).append(ep.truth[k][rows])
    if not hist:
        empty = np.zeros((0,))
        return SplitArrays(np.zeros((0, h, 5)), np.zeros((0, 3)), {k: empty for k in keys},
                           empty.astype(np.int64), empty.astype(np.int64))
    return SplitArrays(np.concatenate(hist), np.concatenate(targ),
                       {k: np.concatenate(v) for k, v in truth.items()},
                       np.concatenate(ep_idx), np.concatenate(row_idx))


def content_hash(episodes: list[Episode], settings: DatasetSettings) -> str:
    h = hashlib.sha256(json.dumps(asdict(settings), sort_keys=True).encode())
    for ep in episodes:
        h.update(ep.name.encode())
        for arr in (ep.t_ns, ep.state, ep.action):
            h.update(np.ascontiguousarray(arr).tobytes())
        for k in sorted(ep.truth):
            h.update(k.encode())
            h.update(np.ascontiguousarray(ep.truth[k]).tobytes())
    return h.hexdigest()


def build_dataset(episodes: list[Episode], settings: DatasetSettings | None = None,
                  cache_dir: str | Path | None = None) -> TrainTestData:
    """Windows of every episode, split by segment; reuses ``cache_dir/<hash>.npz`` when present."""
    settings = settings or DatasetSettings()
    names = [e.name for e in episodes]
    if len(set(names)) != len(names):
        raise ValueError("episode names must be unique")
    digest = content_hash(episodes, settings)
    cache = Path(cache_dir) / f"dataset_{digest[:16]}.npz" if cache_dir else None
    if cache is not None and cache.is_file():
        return _load_cache(cache, names, settings, digest)
    rng = np.random.default_rng(settings.seed)
    seg_len = max(settings.history + 1, int(round(settings.segment_s / settings.dt)))
    train_picks, test_picks = [], []
    for i, ep in enumerate(episodes):
        seg_id = np.arange(len(ep)) // seg_len
        rows = _windows(ep, settings, seg_id)
        n_seg = int(seg_id.max()) + 1 if len(ep) else 0
        is_test = rng.random(n_seg) < settings.test_fraction
        mask = is_test[seg_id[rows]] if rows.size else np.zeros(0, dtype=bool)
        train_picks.append((i, rows[~mask]))
        test_picks.append((i, rows[mask]))
    data = TrainTestData(_stack(episodes, train_picks, settings.history),
                         _stack(episodes, test_picks, settings.history), names, settings, digest)
    if cache is not None:
        _save_cache(cache, data)
    return data


def all_windows(episodes: list[Episode], settings: DatasetSettings | None = None) -> SplitArrays:
    """Every valid window of every episode, in time order, without a split (validation drives)."""
    settings = settings or DatasetSettings()
    picks = [(i, _windows(ep, settings, np.zeros(len(ep), dtype=np.int64))) for i, ep in enumerate(episodes)]
    return _stack(episodes, picks, settings.history)


def save_cached(path: Path, data: TrainTestData) -> None:
    """Write ``data`` (arrays, episode names, content hash) to an ``.npz`` cache file."""
    _save_cache(path, data)


def load_cached(path: Path, settings: DatasetSettings) -> TrainTestData | None:
    """The cached dataset at ``path``, or None when there is none (or it is unreadable)."""
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            names = [str(n) for n in z["episode_names"]]
            digest = str(z["content_hash"])
        return _load_cache(path, names, settings, digest)
    except (OSError, KeyError, ValueError):
        return None


def _save_cache(path: Path, data: TrainTestData) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {"episode_names": np.array(data.episode_names), "content_hash": np.array(data.content_hash)}
    for split in ("train", "test"):
        s: SplitArrays = getattr(data, split)
        arrays.update({f"{split}/history": s.history, f"{split}/target": s.target,
                       f"{split}/episode": s.episode, f"{split}/row": s.row})
        arrays.update({f"{split}/truth/{k}": v for k, v in s.truth.items()})
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, **arrays)  # type: ignore[arg-type]  # numpy's stub types **kwds like allow_pickle
    tmp.replace(path)


def _load_cache(path: Path, names: list[str], settings: DatasetSettings, digest: str) -> TrainTestData:
    with np.load(path, allow_pickle=False) as z:
        def split(name: str) -> SplitArrays:
            truth = {k.split("/", 2)[2]: z[k] for k in z.files if k.startswith(f"{name}/truth/")}
            return SplitArrays(z[f"{name}/history"], z[f"{name}/target"], truth, z[f"{name}/episode"],
                               z[f"{name}/row"])

        return TrainTestData(split("train"), split("test"), names, settings, digest)
