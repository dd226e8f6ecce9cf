"""The campaign over the real graph: bags per episode that equal the in-process drive, read back
into training episodes and datasets."""

from __future__ import annotations

import numpy as np
import pytest

from dpm_ros.control.pi import load_pi_gains
from dpm_ros.data import DatasetSettings, build_dataset, episode_from_drive_log
from dpm_ros.data.from_bags import episodes_from_folder
from dpm_ros.driving.campaign import training_campaign
from dpm_ros.experiments.collect import CollectError, collect
from dpm_ros.experiments.maneuver_drive import run_episode


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    plan = [ep for ep in training_campaign(minutes=4.0, max_episode=6.0, seed=7)
            if ep.maneuver in ("high_speed", "slide")][:2]
    out = tmp_path_factory.mktemp("collect") / "bags"
    collect(plan, out, progress=False, command="test")
    return plan, out


def test_recorded_episodes_equal_the_in_process_drive(campaign):
    plan, out = campaign
    episodes = episodes_from_folder(out)
    assert [e.name for e in episodes] == [p.name for p in plan]
    for ep, p in zip(episodes, plan):
        ref = episode_from_drive_log(run_episode(p, gains=load_pi_gains()), p.name)
        assert len(ep) >= len(ref) == p.ticks
        n = len(ref)
        np.testing.assert_array_equal(ep.t_ns[:n], ref.t_ns)
        np.testing.assert_array_equal(ep.state[:n], ref.state)
        np.testing.assert_array_equal(ep.action[:n], ref.action)
        np.testing.assert_array_equal(ep.truth["fy_rear"][:n], ref.truth["fy_rear"])
        assert ep.meta["maneuver"] == p.maneuver and ep.meta["seed"] == p.seed


def test_bags_open_in_rosbags(campaign):
    from rosbags.highlevel import AnyReader

    plan, out = campaign
    for p in plan:
        with AnyReader([out / p.name]) as reader:
            odom = [c for c in reader.connections if c.topic == "/vehicle/odom"]
            msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=odom)]
            stamps = {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs}
            assert len(stamps) == p.ticks + 1  # t_0 ... t_N, every step (resends share a stamp)


def test_dataset_from_the_bags(campaign):
    _, out = campaign
    data = build_dataset(episodes_from_folder(out), DatasetSettings(segment_s=2.0, seed=0))
    assert len(data.train) > 0 and len(data.test) > 0
    assert data.train.history.shape[1:] == (4, 5) and "fy_front" in data.train.truth


def test_collect_refuses_a_non_empty_folder(tmp_path):
    (tmp_path / "x").write_text("keep me")
    with pytest.raises(CollectError, match="not empty"):
        collect(training_campaign(minutes=1.0)[:1], tmp_path, progress=False)
    assert (tmp_path / "x").read_text() == "keep me"
