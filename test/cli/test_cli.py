"""The dpm-ros umbrella command: help, an in-process run, clear one-line errors, a benchmark smoke run."""

from __future__ import annotations

import json

import pytest

from dpm_ros.cli.main import main


def test_help_lists_subcommands(capsys):
    assert main([]) == 0
    out = capsys.readouterr().out
    for sub in ("sim", "demo", "bench"):
        assert sub in out
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0


def test_sim_writes_log_and_plot(tmp_path, capsys):
    csv, png = tmp_path / "run.csv", tmp_path / "run.png"
    rc = main(["sim", "--track", "circle", "--mu", "0.6", "--duration", "12", "--csv", str(csv), "--plot", str(png)])
    assert rc == 0
    out = capsys.readouterr().out
    assert "distance_m" in out and "speed_rmse_mps" in out
    lines = csv.read_text().splitlines()
    assert lines[0].startswith("t,x,y") and len(lines) == 121
    assert png.stat().st_size > 10_000


@pytest.mark.parametrize("argv,match", [
    (["sim", "--track", "no_such_track"], "unknown track"),
    (["sim", "--profile", "/nonexistent/profile.yaml"], "cannot read profile"),
    (["sim", "--track", "six_corner", "--corner-mu", "0.5,0.5"], "corner"),
])
def test_bad_input_gives_one_line_error(argv, match, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert match in err.lower()


def test_bench_sim_in_process_smoke(tmp_path, capsys):
    """Runs the benchmark briefly (no timing asserted: this machine is shared) and checks its JSON."""
    out = tmp_path / "bench.json"
    assert main(["bench", "sim", "--seconds", "3", "--skip-graph", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["in_process_rt_factor"] > 0


def test_demo_replaces_only_its_own_output(tmp_path, capsys, monkeypatch):
    """``--out`` holding anything but a previous demo's output (``.``, ``''``, a data folder) is refused,
    before any node starts; a previous demo's output is removed."""
    from dpm_ros.cli import demo

    keep = tmp_path / "mine"
    keep.mkdir()
    (keep / "data.csv").write_text("precious")
    (keep / "drive.csv").write_text("x")
    assert main(["demo", "--out", str(keep)]) == 2
    assert "choose a new or empty folder" in capsys.readouterr().err
    assert (keep / "data.csv").read_text() == "precious"
    monkeypatch.chdir(keep)
    assert main(["demo", "--out", ""]) == 2                 # Path('') is the current folder
    assert (keep / "data.csv").exists()
    old = tmp_path / "old_demo"
    (old / "bag").mkdir(parents=True)
    (old / "trajectory.png").write_bytes(b"png")
    demo._clear_previous_output(old)
    assert not old.exists()


def test_building_the_cli_does_not_import_torch():
    """Every ``dpm-ros`` command builds the whole parser: a subcommand importing torch at module level
    made each one pay seconds (the hostile-file refusals too)."""
    import subprocess
    import sys

    code = "import sys, dpm_ros.cli.main as m; m.build_parser(); print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "False", out.stdout + out.stderr
