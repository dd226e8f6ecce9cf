"""``dpm-ros up``: the whole graph from one settings file, as processes; a short lockstep run."""

from __future__ import annotations

import yaml

from dpm_ros.bag.reader import BagReader
from dpm_ros.cli.main import main


def test_up_runs_the_closed_loop_and_records(tmp_path):
    cfg = tmp_path / "up.yaml"
    cfg.write_text(yaml.safe_dump({"track": "circle", "mu": 0.6, "controller": "dpmr", "mode": "lockstep",
                                   "record": str(tmp_path / "bag"), "duration": 2.0,
                                   "controller_params": {"samples": 16, "horizon": 5, "compile": False}}))
    assert main(["up", "--config", str(cfg), "--log-dir", str(tmp_path / "logs")]) == 0
    counts = {t: 0 for t in ("/vehicle/odom", "/vehicle/steering_cmd", "/estimator/cornering_stiffness",
                             "/controller/predicted_path")}
    with BagReader(tmp_path / "bag") as reader:
        for m in reader.messages():
            if m.topic in counts:
                counts[m.topic] += 1
    assert all(n >= 15 for n in counts.values()), counts


def test_up_refuses_unknown_settings(tmp_path, capsys):
    cfg = tmp_path / "up.yaml"
    cfg.write_text("controler: dpm\n")
    assert main(["up", "--config", str(cfg)]) == 2
    assert "unknown keys" in capsys.readouterr().err
