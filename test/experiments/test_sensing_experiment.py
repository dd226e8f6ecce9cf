"""experiment sensing's pieces: the separation measure, the run plan, the CLI's refusals."""

from __future__ import annotations

import numpy as np
import pytest

from dpm_ros.experiments.sensing_experiment import auc, plan, sensed_episode


def test_auc_is_the_probability_of_a_higher_low_mu_value():
    assert auc(np.array([3.0, 4.0]), np.array([1.0, 2.0])) == 1.0
    assert auc(np.array([1.0, 2.0]), np.array([3.0, 4.0])) == 0.0
    assert auc(np.zeros(5), np.zeros(7)) == 0.5                      # ties count half (ΔCα = 0 on both roads)
    rng = np.random.default_rng(0)
    a, b = rng.normal(1, 1, 2000), rng.normal(0, 1, 2000)
    assert auc(a, b) == pytest.approx(np.mean(a[:, None] > b[None, :]), abs=1e-9)


def test_plan_lowest_mu_first_remedy_where_asked_race_last():
    runs = plan(["ideal", "consumer_ins"], (0.5, 0.4), 2, 1, 1.0, remedy_presets=["consumer_ins"])
    assert [(r.preset, r.mu, r.filter_tau) for r in runs[:3]] == [("ideal", 0.4, 0.0), ("consumer_ins", 0.4, 0.0),
                                                                 ("consumer_ins", 0.4, 1.0)]
    assert [r.track for r in runs[-3:]] == ["racetrack_790"] * 3 and all(r.laps == 2 for r in runs[:6])


def test_sensed_episode_changes_the_odometry_only():
    from dpm_ros.data.episodes import Episode

    n = 50
    ep = Episode("e", np.arange(n) * 100_000_000, np.tile([8.0, 0.1, 0.3], (n, 1)), np.zeros((n, 2)),
                 truth={"fy_rear": np.ones(n)})
    s = sensed_episode(ep, "consumer_ins", 0)
    assert np.array_equal(s.truth["fy_rear"], ep.truth["fy_rear"]) and np.array_equal(s.t_ns, ep.t_ns)
    assert 0.02 < np.std(s.state[:, 1] - 0.1) < 0.2 and len(s) == n        # every message kept, vy noisy


@pytest.mark.parametrize("argv, msg", [
    (["experiment", "sensing"], "runs in-process"),
    (["experiment", "sensing", "--in-process", "--presets", "ideal,nope"], "unknown sensing preset 'nope'"),
    (["experiment", "sensing", "--in-process", "--remedy-tau", "0"], "--remedy-tau > 0"),
])
def test_cli_refuses_in_one_line(argv, msg, capsys):
    from dpm_ros.cli.main import main

    assert main(argv) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and msg in err[0]
