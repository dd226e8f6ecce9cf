"""``collect --sensing``: the training campaign recorded with a sensing preset (train on what the car
will see, issue [L]); ground truth stays exact."""

from __future__ import annotations

import numpy as np
import pytest
import yaml


@pytest.mark.parametrize("argv, msg", [
    (["collect", "--out", "OUT", "--sensing", "nope"], "unknown sensing preset 'nope'"),
    (["collect", "--out", "OUT", "--external", "--sensing", "consumer_ins"], "--sensing does not apply"),
])
def test_collect_refuses_a_bad_sensing_in_one_line(argv, msg, tmp_path, capsys):
    from dpm_ros.cli.main import main

    argv = [str(tmp_path / "bags") if a == "OUT" else a for a in argv]
    assert main(argv) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and msg in err[0]
    assert not (tmp_path / "bags").exists()                      # refused before anything was recorded


@pytest.mark.long
def test_a_sensed_campaign_records_the_presets_odometry(tmp_path):
    """Four node processes per episode: the bag's odometry is the preset's (noisy vy), the ground truth
    exact, the manifest names the preset, and the episodes still make a training dataset."""
    from dpm_ros.control.pi import load_pi_gains
    from dpm_ros.data import DatasetSettings, build_dataset, episode_from_drive_log
    from dpm_ros.data.from_bags import episodes_from_folder
    from dpm_ros.driving.campaign import training_campaign
    from dpm_ros.experiments.collect import collect
    from dpm_ros.experiments.maneuver_drive import run_episode

    plan = [ep for ep in training_campaign(minutes=4.0, max_episode=8.0, seed=7) if ep.maneuver == "slide"][:1]
    out = tmp_path / "bags"
    collect(plan, out, progress=False, command="test", sensing="consumer_ins", sensing_seed=3)
    manifest = yaml.safe_load((out / "campaign.yaml").read_text())
    assert manifest["sensing"] == "consumer_ins" and manifest["sensing_seed"] == 3
    ep = episodes_from_folder(out)[0]
    ref = episode_from_drive_log(run_episode(plan[0], gains=load_pi_gains()), plan[0].name)   # exact odometry
    n = min(len(ep), len(ref))
    assert n > 0.8 * plan[0].ticks                                # drops and late messages cost a few steps
    common, ia, ib = np.intersect1d(ep.t_ns, ref.t_ns, return_indices=True)
    dvy = (ep.state[ia, 1] - ref.state[ib, 1])[:20]               # the first 2 s: before the noisy drive diverges
    assert 0.02 < np.std(dvy) < 0.3 and np.all(np.abs(dvy) < 0.5)  # vy noise 0.05 m/s + bias: not the exact state
    assert np.all(np.isfinite(ep.truth["fy_rear"]))
    data = build_dataset([ep], DatasetSettings(segment_s=2.0, seed=0))
    assert len(data.train) > 0
