"""``dpm-ros experiment``: a one-lap circular run writes the result contract; --report-only rebuilds."""

from __future__ import annotations

import json

from dpm_ros.cli.main import main


def test_circular_experiment_contract(tmp_path):
    out = tmp_path / "circ"
    assert main(["experiment", "circular", "--in-process", "--controllers", "ffnn,dpmr", "--mu", "0.8", "--laps", "1",
                 "--set", "samples=32", "--set", "horizon=10", "--set", "compile=false", "--out", str(out)]) == 0
    doc = json.loads((out / "results.json").read_text())
    assert doc["command"].startswith("dpm-ros experiment circular") and doc["git"]
    assert doc["overrides"] == {"samples": 32, "horizon": 10, "compile": False}
    assert [(r["controller"], r["mu"]) for r in doc["runs"]] == [("ffnn", 0.8), ("dpmr", 0.8)]
    for r in doc["runs"]:
        assert set(r) >= {"laps_completed", "laps_total", "rmse", "mean_speed"}
        assert r["laps_total"] == 1 and r["mean_speed"] > 0
    readme = (out / "README.md").read_text()
    (out / "README.md").unlink()
    assert main(["experiment", "circular", "--report-only", "--out", str(out)]) == 0
    assert (out / "README.md").read_text() == readme
    assert main(["experiment", "circular", "--set", "sample=3", "--out", str(out)]) == 2


def test_oracle_controller_needs_in_process(tmp_path, capsys):
    """The upper bound reads the true μ: over the graph it is refused before anything starts."""
    assert main(["experiment", "circular", "--controllers", "oracle", "--mu", "0.5", "--laps", "1",
                 "--out", str(tmp_path / "o")]) == 2
    assert "in-process" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_estimator_threshold_override_reaches_both_paths(monkeypatch):
    """``--set dpm_estimator.c_alpha_threshold=…`` (issue [F]: rerun Table I at the old C_α,th): the
    in-process estimator and the graph's dpm_estimator get the value; a bare name is still a
    controller setting.  Before, every --set went to the controller settings (unknown name, exit 2)."""
    import dpm_ros.experiments.closed_loop as cl
    import dpm_ros.experiments.graph_closed_loop as gcl
    from dpm_ros.cli.experiment import split_overrides
    from dpm_ros.experiments.control_experiments import Run, drive

    ctrl, est = split_overrides(["samples=32", "smppi_controller.horizon=10",
                                 "dpm_estimator.c_alpha_threshold=110000"], in_process=True)
    assert ctrl == {"samples": 32, "horizon": 10} and est == {"c_alpha_threshold": 110000.0}
    seen = {}
    monkeypatch.setattr(cl, "run_closed_loop", lambda track, ctl, est_, **kw: seen.setdefault("in", est_))
    monkeypatch.setattr(gcl, "run_graph_closed_loop", lambda cfg, progress=False: seen.setdefault("graph", cfg))
    run = Run("dpmr", "circle", 0.5, 1)
    drive(run, True, overrides={"compile": False, **ctrl}, estimator=est)
    assert seen["in"].c_alpha_threshold == 110000.0
    drive(run, False, overrides=ctrl, estimator=est)
    assert seen["graph"].estimator == {"c_alpha_threshold": 110000.0, "model": "dpm"}
    seen.clear()
    drive(run, True, overrides={"compile": False, **ctrl})            # no override: the configured one
    from dpm_ros.models.latent_estimator import configured_threshold
    assert seen["in"].c_alpha_threshold == configured_threshold("dpm")


def test_estimator_override_refusals(tmp_path, capsys):
    """One line, exit 2, before any driving: unknown node, bad value, model (follows the controller),
    a node-only parameter in-process."""
    base = ["experiment", "circular", "--in-process", "--controllers", "dpmr", "--mu", "0.5", "--laps", "1",
            "--out", str(tmp_path / "x")]
    for item, why in (("pi_controller.kp=1", "smppi_controller.* and dpm_estimator.* only"),
                      ("dpm_estimator.c_alpha_threshold=-5", "c_alpha_threshold"),
                      ("dpm_estimator.no_such=1", "has no parameter"),
                      ("dpm_estimator.model=ffnn", "follows the controller"),
                      ("dpm_estimator.threads=2", "--in-process applies")):
        assert main([*base, "--set", item]) == 2, item
        err = capsys.readouterr().err
        assert why in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "x").exists()
