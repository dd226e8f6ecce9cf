"""The bring-your-own-vehicle commands as a user types them (the ``dpm-ros`` executable in a subprocess).

``collect --external`` once crashed on every call (even ``--dry-run``) while the Python API tests
passed: these run the installed command line.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from dpm_ros.graph.env import apply_isolated_env

ROS_ENV = apply_isolated_env()
SAMPLE = Path(__file__).resolve().parents[2] / "bags" / "sample"


def test_collect_external_dry_run_prints_the_plan(tmp_path, dpm_ros):
    res = dpm_ros("collect", "--external", "--dry-run", "--out", str(tmp_path / "bags"), "--minutes", "2",
                  "--surface", "wet")
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    lines = res.stdout.splitlines()
    assert "2 episodes, 2.0 minutes" in lines[0]
    assert lines[1].split()[0] == "000_slide_wet" and lines[2].split()[0] == "001_random_wet"
    assert not (tmp_path / "bags").exists()
    plain = dpm_ros("collect", "--external", "--dry-run", "--out", str(tmp_path / "b"), "--minutes", "1")
    assert plain.returncode == 0 and "000_slide_ext" in plain.stdout, plain.stderr


@pytest.mark.parametrize("argv,match", [
    (["collect", "--external", "--dry-run", "--surface", "dry road", "--out", "x"], "surface"),
    (["collect", "--dry-run", "--surface", "dry", "--out", "x"], "--surface"),
    (["collect", "--external", "--dry-run", "--mu-levels", "0.5", "--out", "x"], "friction"),
])
def test_collect_bad_input_one_line(argv, match, tmp_path, dpm_ros):
    res = dpm_ros(*argv)
    assert res.returncode == 2
    err = res.stderr.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err and match in err, err


def test_train_reads_several_recordings(tmp_path, dpm_ros):
    for name, bags in (("dry", ["000_zigzag_mu0.60", "001_high_speed_mu0.60"]), ("wet", ["002_slide_mu0.60"])):
        for b in bags:
            shutil.copytree(SAMPLE / b, tmp_path / name / b)
    out = tmp_path / "dpm.pt"
    res = dpm_ros("train", "--model", "dpm", "--data", str(tmp_path / "dry"), str(tmp_path / "wet"),
                  "--out", str(out), "--epochs", "1", "--threads", "1", "--cache-dir", "", timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "from 3 episodes" in res.stdout and out.is_file()
    same = dpm_ros("train", "--model", "dpm", "--data", str(tmp_path / "dry"), str(tmp_path / "dry"),
                   "--out", str(tmp_path / "x.pt"), "--epochs", "1", "--cache-dir", "")
    assert same.returncode == 2 and "twice" in same.stderr and "Traceback" not in same.stderr
