"""Seeded fuzz of the model loader (test/fuzz_readers.py) over the shipped DPM file: truncations,
bit flips, zeroed stretches and huge zip sizes end in ModelFileError or a good load, never another
exception, a hang or a big allocation (the run is under a memory cap and a timeout)."""

from __future__ import annotations

import json
import resource
import subprocess
import sys
from pathlib import Path

FUZZ = Path(__file__).resolve().parents[1] / "fuzz_readers.py"
CAP = 3 << 30  # torch's own address space is ~1.5 GB


def _cap() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (CAP, CAP))


def test_model_loader_survives_seeded_fuzzing():
    p = subprocess.run([sys.executable, str(FUZZ), "model", "7", "120", "120"], capture_output=True, text=True,
                       timeout=180, preexec_fn=_cap)              # ~8 s on an idle core
    assert p.returncode == 0, p.stderr[-3000:]
    summary = json.loads(p.stdout.strip().splitlines()[-1])
    assert not summary["failures"], summary["failures"]
    assert summary["done"] == 120, summary                      # the budget is only a safety net
    assert any(k.endswith(":ModelFileError") for k in summary["outcomes"]), summary
