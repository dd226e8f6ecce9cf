"""The ``dpm-ros`` edge: a package error, or an OSError/MemoryError from reading a user's file, is one
line ``dpm-ros <command>: error: ...`` and exit status 2; ``DPM_ROS_TRACEBACK=1`` adds the traceback."""

from __future__ import annotations

import pytest

from dpm_ros.cli import main as cli_main


@pytest.fixture()
def failing(monkeypatch):
    def use(err: BaseException) -> None:
        from dpm_ros.cli import sim

        def boom(args):
            raise err

        real = sim.add_parser
        monkeypatch.setattr(sim, "add_parser", lambda sub: real(sub) or sub.choices["sim"].set_defaults(func=boom))
    return use


@pytest.mark.parametrize("err, text", [
    (MemoryError(), "MemoryError (the input asks for more memory than there is)"),
    (FileNotFoundError(2, "No such file or directory", "/x/y.pt"), "/x/y.pt: No such file or directory"),
    (OSError(22, "Invalid argument"), "Invalid argument"),
    (ValueError("bad\nvalue   here"), "bad value here"),
])
def test_errors_are_one_line_with_status_2(failing, capsys, monkeypatch, err, text):
    monkeypatch.delenv("DPM_ROS_TRACEBACK", raising=False)
    failing(err)
    assert cli_main.main(["sim"]) == 2
    captured = capsys.readouterr().err
    assert captured == f"dpm-ros sim: error: {text}\n"


def test_traceback_on_request(failing, capsys, monkeypatch):
    monkeypatch.setenv("DPM_ROS_TRACEBACK", "1")
    failing(MemoryError())
    assert cli_main.main(["sim"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and err.rstrip().endswith("dpm-ros sim: error: MemoryError (the input asks for more memory than there is)")
