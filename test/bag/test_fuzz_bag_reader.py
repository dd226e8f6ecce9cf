"""Seeded fuzz of the bag reader (test/fuzz_readers.py) over a real recorded bag: truncations, bit
flips, zeroed stretches and huge declared lengths end in BagError or a good read, never another
exception, a hang or a big allocation (the run is under a memory cap and a timeout)."""

from __future__ import annotations

import json
import resource
import subprocess
import sys
from pathlib import Path

FUZZ = Path(__file__).resolve().parents[1] / "fuzz_readers.py"
CAP = 2 << 30


def _cap() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (CAP, CAP))


def fuzz(target: str, seed: int, cases: int, budget_s: float) -> dict:
    p = subprocess.run([sys.executable, str(FUZZ), target, str(seed), str(cases), str(budget_s)],
                       capture_output=True, text=True, timeout=budget_s + 60, preexec_fn=_cap)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_bag_reader_survives_seeded_fuzzing():
    summary = fuzz("bag", seed=5, cases=50, budget_s=120)      # ~10 s on an idle core
    assert not summary["failures"], summary["failures"]
    assert summary["done"] == 50, summary                       # the budget is only a safety net
    kinds = {k.split(":")[0] for k in summary["outcomes"]}
    assert kinds == {"truncate", "flip", "huge", "zeros"}, summary
    assert any(k.endswith(":BagError") for k in summary["outcomes"]), summary
