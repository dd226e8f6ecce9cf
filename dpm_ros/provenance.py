"""Where a result came from: the exact command line and the git commit it ran at."""

from __future__ import annotations

import shlex
import subprocess
import sys
from pathlib import Path


def command_line(argv: list[str] | None = None, prog: str = "dpm-ros") -> str:
    """The command as a user would retype it (``dpm-ros <args>``)."""
    args = sys.argv[1:] if argv is None else list(argv)
    return " ".join([prog, *(shlex.quote(a) for a in args)])


def git_commit(cwd: str | Path | None = None) -> str:
    """HEAD of the checkout holding this package (``+dirty`` if it has local changes), or "unknown".

    Changes under ``results/`` do not count: result commands run one after another rewrite those
    tracked files, and that says nothing about the code that produced the next result.
    """
    where = Path(cwd) if cwd else Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=where, capture_output=True, text=True,
                              timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ":(top)",
                                ":(top,exclude)results"], cwd=where,
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")
