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
