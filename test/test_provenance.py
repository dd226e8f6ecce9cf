"""Result provenance: the command line and the commit, dirty only for changes outside results/."""

from __future__ import annotations

import subprocess

from dpm_ros.provenance import command_line, git_commit


def git(repo, *args):
    subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True)


def test_dirty_counts_code_not_results(tmp_path):
    repo = tmp_path / "repo"
    (repo / "results" / "x").mkdir(parents=True)
    (repo / "pkg").mkdir()
    (repo / "pkg" / "a.py").write_text("A = 1\n")
    (repo / "results" / "x" / "results.json").write_text("{}\n")
    git(repo, "init", "-q")
    git(repo, "-c", "user.email=t@t", "-c", "user.name=t", "add", ".")
    git(repo, "-c", "user.email=t@t", "-c", "user.name=t", "commit", "-qm", "init")
    clean = git_commit(repo / "pkg")
    assert len(clean) == 40
    (repo / "results" / "x" / "results.json").write_text('{"runs": []}\n')
    assert git_commit(repo / "pkg") == clean                     # a rewritten result: still clean
    (repo / "pkg" / "a.py").write_text("A = 2\n")
    assert git_commit(repo / "pkg") == clean + "+dirty"          # a code change: dirty


def test_command_line_quotes_arguments():
    assert command_line(["experiment", "circular", "--set", "a=b c"]) == "dpm-ros experiment circular --set 'a=b c'"


def test_outside_a_checkout_is_unknown(tmp_path):
    assert git_commit(tmp_path) == "unknown"
