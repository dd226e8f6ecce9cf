"""Several recordings (one bag folder per road surface) read as one data set, each with its own manifest."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml

from dpm_ros.data.recordings import dataset_from_folders, episodes_from_folders, folders_hash

SAMPLE = Path(__file__).resolve().parents[2] / "bags" / "sample"


def _recording(root: Path, name: str, bags: list[str], topics: dict | None = None) -> Path:
    folder = root / name
    folder.mkdir()
    for b in bags:
        shutil.copytree(SAMPLE / b, folder / b)
    doc = {"episodes": [{"name": b, "surface": name} for b in bags]}
    if topics:
        doc["topics"] = topics
    (folder / "campaign.yaml").write_text(yaml.safe_dump(doc))
    return folder


def test_two_recordings_with_equal_bag_names_become_one_list(tmp_path):
    dry = _recording(tmp_path, "dry", ["000_zigzag_mu0.60", "002_slide_mu0.60"])
    wet = _recording(tmp_path, "wet", ["000_zigzag_mu0.60"])
    eps = episodes_from_folders([dry, wet])
    assert [e.name for e in eps] == ["dry/000_zigzag_mu0.60", "dry/002_slide_mu0.60", "wet/000_zigzag_mu0.60"]
    assert [e.meta["surface"] for e in eps] == ["dry", "dry", "wet"]     # each folder's own manifest
    data = dataset_from_folders([dry, wet], cache_dir=None)
    assert data.episode_names == [e.name for e in eps]
    one = dataset_from_folders(dry, cache_dir=None)
    assert len(one.train) + len(one.test) < len(data.train) + len(data.test)
    assert folders_hash([dry, wet]) != folders_hash([wet, dry]) != folders_hash(dry)


def test_topic_renames_come_from_each_folders_manifest(tmp_path):
    plain = _recording(tmp_path, "plain", ["000_zigzag_mu0.60"])
    renamed = _recording(tmp_path, "renamed", ["002_slide_mu0.60"], topics={"odom": "/other/odom"})
    with pytest.raises(ValueError, match="/other/odom"):       # the second folder's names, not the first's
        episodes_from_folders([plain, renamed])
    assert len(episodes_from_folders([plain])) == 1


def test_clashing_or_repeated_folders_are_refused(tmp_path):
    a = _recording(tmp_path, "dry", ["000_zigzag_mu0.60"])
    (tmp_path / "x").mkdir()
    b = _recording(tmp_path / "x", "dry", ["000_zigzag_mu0.60"])
    with pytest.raises(ValueError, match="distinct names"):
        episodes_from_folders([a, b])
    with pytest.raises(ValueError, match="twice"):
        episodes_from_folders([a, a])
    with pytest.raises(ValueError, match="no bag folder"):
        episodes_from_folders([])
