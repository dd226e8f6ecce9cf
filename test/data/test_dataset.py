"""Dataset windows: alignment, no window across a gap or a segment, 7:3 by segment, seeded, cached."""

from __future__ import annotations

import numpy as np
import pytest

from dpm_ros.data import DatasetSettings, Episode, build_dataset

DT = 100_000_000


def episode(name, n=600, gap_at=None, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n, dtype=np.int64) * DT
    if gap_at is not None:
        t[gap_at:] += 5 * DT  # a reset/gap: 0.5 s missing
    state = np.cumsum(rng.normal(size=(n, 3)), axis=0)
    action = rng.normal(size=(n, 2))
    truth = {"fy_front": rng.normal(size=n), "mu_min": np.full(n, 0.7)}
    return Episode(name=name, t_ns=t, state=state, action=action, truth=truth)


def test_history_is_newest_first_and_target_is_next_residual():
    ep = episode("a", 100)
    d = build_dataset([ep], DatasetSettings(test_fraction=0.01, segment_s=1000.0))
    s = d.train
    i = 10
    k = int(s.row[i])
    np.testing.assert_array_equal(s.history[i, 0, :3], ep.state[k])
    np.testing.assert_array_equal(s.history[i, 0, 3:], ep.action[k])
    np.testing.assert_array_equal(s.history[i, 3, :3], ep.state[k - 3])
    np.testing.assert_array_equal(s.target[i], ep.state[k + 1] - ep.state[k])
    assert s.truth["fy_front"][i] == ep.truth["fy_front"][k]
    # ground truth is never part of the model input
    assert s.history.shape[-1] == 5


def test_no_window_crosses_a_gap():
    ep = episode("g", 200, gap_at=100)
    d = build_dataset([ep], DatasetSettings(test_fraction=0.01, segment_s=1000.0))
    rows = np.concatenate([d.train.row, d.test.row])
    # windows k-3..k+1 must not contain the jump between rows 99 and 100
    assert not np.any((rows - 3 <= 99) & (rows + 1 >= 100))
    assert len(rows) == (200 - 1 - 3) - 4  # 4 windows lost around the gap


def test_split_is_by_segment_about_30_percent_and_seeded():
    eps = [episode(f"e{i}", 1200, seed=i) for i in range(6)]
    s = DatasetSettings(segment_s=20.0, seed=3)
    d = build_dataset(eps, s)
    frac = len(d.test) / (len(d.train) + len(d.test))
    assert 0.15 < frac < 0.45
    seg = 200  # 20 s at 10 Hz
    for split in (d.train, d.test):
        # every window stays inside one segment
        assert np.all((split.row - 3) // seg == (split.row + 1) // seg)
    train_segs = set(zip(d.train.episode, d.train.row // seg))
    test_segs = set(zip(d.test.episode, d.test.row // seg))
    assert not train_segs & test_segs
    again = build_dataset(eps, s)
    np.testing.assert_array_equal(again.test.row, d.test.row)
    other = build_dataset(eps, DatasetSettings(segment_s=20.0, seed=4))
    assert not np.array_equal(other.test.row, d.test.row) or len(other.test) != len(d.test)


def test_cache_round_trip(tmp_path):
    eps = [episode("c", 400)]
    a = build_dataset(eps, cache_dir=tmp_path)
    assert list(tmp_path.glob("dataset_*.npz"))
    b = build_dataset(eps, cache_dir=tmp_path)
    np.testing.assert_array_equal(a.train.history, b.train.history)
    np.testing.assert_array_equal(a.test.truth["fy_front"], b.test.truth["fy_front"])
    assert a.content_hash == b.content_hash
    eps[0].state[5, 0] += 1.0  # different content -> different cache entry
    c = build_dataset(eps, cache_dir=tmp_path)
    assert c.content_hash != a.content_hash


def test_bad_input():
    with pytest.raises(ValueError, match="stamps must increase"):
        Episode("x", t_ns=[0, 0], state=np.zeros((2, 3)), action=np.zeros((2, 2)))
    with pytest.raises(ValueError, match="unique"):
        build_dataset([episode("d", 50), episode("d", 50)])
    ep = episode("nan", 100)
    ep.state[50, 1] = np.nan
    d = build_dataset([ep], DatasetSettings(test_fraction=0.01, segment_s=1000.0))
    rows = np.concatenate([d.train.row, d.test.row])
    assert not np.any((rows - 3 <= 50) & (rows + 1 >= 50))
