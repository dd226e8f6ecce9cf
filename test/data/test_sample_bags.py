"""The shipped sample bags (bags/sample, made by the command in their campaign.yaml) stay readable
by our reader and by rosbags, and give a training dataset."""

from __future__ import annotations

from pathlib import Path

import yaml

from dpm_ros.data import DatasetSettings, build_dataset
from dpm_ros.data.from_bags import episodes_from_folder

SAMPLE = Path(__file__).resolve().parents[2] / "bags" / "sample"


def test_sample_is_small_and_documented():
    size = sum(p.stat().st_size for p in SAMPLE.rglob("*") if p.is_file())
    assert size < 5 * 1024 * 1024
    manifest = yaml.safe_load((SAMPLE / "campaign.yaml").read_text())
    assert "dpm-ros collect" in manifest["command"]
    assert {e["maneuver"] for e in manifest["episodes"]} == {"zigzag", "high_speed", "slide", "random"}


def test_sample_gives_a_dataset():
    episodes = episodes_from_folder(SAMPLE)
    assert len(episodes) == 4 and all(e.meta.get("mu") == 0.6 for e in episodes)
    data = build_dataset(episodes, DatasetSettings(segment_s=5.0, seed=0))
    assert len(data.train) > 400 and len(data.test) > 100
    assert set(data.train.truth) >= {"fy_front", "fy_rear", "mu_min"}


def test_sample_reads_in_rosbags():
    from rosbags.highlevel import AnyReader

    bags = sorted(p for p in SAMPLE.iterdir() if p.is_dir())
    with AnyReader(bags) as reader:
        n = 0
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            n += 1
    assert n > 4 * 200 * 8


def test_folder_cache_skips_decoding(tmp_path, monkeypatch):
    from dpm_ros.data import from_bags

    first = from_bags.dataset_from_folder(SAMPLE, DatasetSettings(segment_s=5.0), cache_dir=tmp_path)
    monkeypatch.setattr(from_bags, "episodes_from_folder", lambda *a, **k: (_ for _ in ()).throw(AssertionError("decoded")))
    again = from_bags.dataset_from_folder(SAMPLE, DatasetSettings(segment_s=5.0), cache_dir=tmp_path)
    assert again.episode_names == first.episode_names and again.content_hash == first.content_hash
    assert (again.train.history == first.train.history).all()
