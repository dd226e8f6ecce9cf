"""The ``dpm-ros`` executable as a user runs it, for the CLI tests of this folder."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest


def run_dpm_ros(*argv: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    """Run the installed ``dpm-ros`` (next to this Python) in a subprocess, like a shell would."""
    exe = Path(sys.executable).with_name("dpm-ros")
    cmd = [str(exe)] if exe.is_file() else [sys.executable, "-m", "dpm_ros.cli.main"]
    return subprocess.run([*cmd, *argv], env=dict(os.environ), capture_output=True, text=True, timeout=timeout)


@pytest.fixture()
def dpm_ros():
    return run_dpm_ros
