"""experiment sensing's pieces: the separation measure, the run plan, the CLI's refusals."""

from __future__ import annotations

import numpy as np
import pytest

from dpm_ros.experiments.sensing_experiment import (
    SensingRun,
    auc,
    floor_trade_off,
    floored,
    plan,
    reusable_row,
    sensed_episode,
    v_ref_series,
)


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


def test_plan_drives_both_remedies_together_and_names_them():
    runs = plan(["ideal", "consumer_ins"], (0.4,), 10, 0, 1.0, remedy_presets=["consumer_ins"], remedy_floor=8000.0)
    assert [(r.preset, r.filter_tau, r.risk_floor) for r in runs] == [
        ("ideal", 0.0, 0.0), ("consumer_ins", 0.0, 0.0), ("consumer_ins", 1.0, 8000.0)]
    assert runs[0].label == "ideal_circle_mu0.4_tau0"                 # no floor: the name it always had
    assert runs[2].label == "consumer_ins_circle_mu0.4_tau1_floor8000"
    floor_only = plan(["consumer_ins"], (0.4,), 10, 0, 0.0, remedy_floor=5000.0)
    assert [(r.filter_tau, r.risk_floor) for r in floor_only] == [(0.0, 0.0), (0.0, 5000.0)]
    assert len(plan(["consumer_ins"], (0.4,), 10, 0, 0.0)) == 1          # no remedy given: none driven


def test_resume_reuses_only_a_run_of_the_same_laps_and_seed(tmp_path):
    import json

    run = SensingRun("consumer_ins", "circle", 0.4, 10, 1.0, 0, 8000.0)
    assert reusable_row(run, tmp_path) is None
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / f"{run.label}.json").write_text(json.dumps({"laps_total": 10, "seed": 0, "rmse": 0.3}))
    assert reusable_row(run, tmp_path) is None                           # its log is missing
    (tmp_path / "runs" / f"{run.label}.csv").write_text("t\n")
    assert reusable_row(run, tmp_path)["rmse"] == 0.3
    assert reusable_row(SensingRun("consumer_ins", "circle", 0.4, 1, 1.0, 0, 8000.0), tmp_path) is None
    assert reusable_row(SensingRun("consumer_ins", "circle", 0.4, 10, 1.0, 1, 8000.0), tmp_path) is None


def test_the_floor_trade_off_counts_false_alarms_and_missed_risk():
    from dpm_ros.mppi.risk import RiskSpeedLaw

    assert list(floored(np.array([-1.0, 100.0, 4999.0, 5000.0, 9e4]), 5000.0)) == [0.0, 0.0, 0.0, 5000.0, 9e4]
    dry = np.array([0.0, 3000.0, 3000.0, 12000.0])          # noise (3000) and one real spike on dry road
    low = np.array([3000.0, 20000.0, 30000.0, 40000.0])
    every = np.ones(4, dtype=bool)
    off = floor_trade_off(dry, low, every, every, 0.0, RiskSpeedLaw())
    on = floor_trade_off(dry, low, every, every, 5000.0, RiskSpeedLaw())
    assert (off["dry_alarm"], off["low_missed"]) == (0.75, 0.0)
    assert (on["dry_alarm"], on["low_missed"]) == (0.25, 0.25)          # fewer false alarms, one risk missed
    assert on["mean_v_ref_dry"] > off["mean_v_ref_dry"]
    v = v_ref_series(np.array([0.0, 10000.0, 0.0, 0.0]), RiskSpeedLaw())
    assert v[1] == RiskSpeedLaw()(10000.0) and v[2] == pytest.approx(v[1] + 0.02)   # falls at once, climbs 0.2 m/s²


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
    (["experiment", "sensing", "--in-process", "--remedy-tau", "0"], "without a remedy"),
    (["experiment", "sensing", "--in-process", "--remedy-floor", "-1"], "--remedy-floor >= 0"),
])
def test_cli_refuses_in_one_line(argv, msg, capsys):
    from dpm_ros.cli.main import main

    assert main(argv) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and msg in err[0]


def test_compare_models_parses_and_refuses_in_one_line(tmp_path, capsys):
    from dpm_ros.cli.main import main
    from dpm_ros.experiments.sensing_training import parse_models

    f = tmp_path / "m.pt"
    f.write_bytes(b"")
    assert parse_models(f"ideal={f}, consumer_ins={f}") == {"ideal": str(f), "consumer_ins": str(f)}
    for bad, msg in ((f"ideal:{f}", "LABEL=MODEL_FILE"), ("ideal=/nope.pt", "does not exist"), ("", "no models")):
        with pytest.raises(ValueError, match=msg):
            parse_models(bad)
    assert main(["experiment", "sensing", "--in-process", "--compare-models", "x=/nope.pt"]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "does not exist" in err[0]


def test_compare_models_report_holds_every_row(tmp_path):
    from dpm_ros.experiments.sensing_training import write

    fy = {"nrmse": 0.05, "r2": 0.9}
    res = {"models": {"ideal": {"file": "a.pt", "threshold": 1e5}, "consumer_ins": {"file": "b.pt", "threshold": 9e4}},
           "estimation": {f"{m}/{p}": {"model": m, "preset": p, "latent_fy": {"front": fy, "rear": fy}, "auc": 0.8,
                                       "dry_false_alarm": 0.3, "low_detect": 0.7}
                          for m in ("ideal", "consumer_ins") for p in ("ideal", "consumer_ins")},
           "closed_loop": [{"model_label": "consumer_ins", "preset": "consumer_ins", "mu": 0.4, "laps_completed": 1,
                            "laps_total": 1, "left_track": False, "rmse": 0.4, "mean_speed": 6.5,
                            "mean_speed_ratio": 0.73}],
           "settings": {"presets": ["ideal", "consumer_ins"], "mu": [0.4], "laps": 1, "seed": 0}}
    write(res, tmp_path)
    text = (tmp_path / "README.md").read_text()
    assert text.count("| ideal | consumer_ins |") == 1 and text.count("| consumer_ins | ideal |") == 1
    assert "| consumer_ins | consumer_ins | 0.4 | 1/1 | 0.400 | 6.50 (73 %) |" in text
