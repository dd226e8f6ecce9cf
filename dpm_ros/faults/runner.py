"""Run the fault cases (all, or those whose name contains a filter) and collect their results."""

from __future__ import annotations

import tempfile
import traceback
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path

from dpm_ros.faults.report import FaultResult


def run_cases(cases: Iterable[Callable[[Path, Mapping[str, str]], FaultResult]], env: Mapping[str, str],
              select: str = "", progress: bool = True) -> list[FaultResult]:
    """Each case in a fresh work folder; a case that raises is a failed row, not a crashed report."""
    chosen = [c for c in cases if select.lower() in c.__name__.lower()]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(chosen), desc="faults", unit="case")
    out = []
    with tempfile.TemporaryDirectory(prefix="dpm_ros_faults_") as tmp:
        for i, case in enumerate(chosen):
            work = Path(tmp) / f"{i:03d}"
            work.mkdir()
            try:
                res = case(work, env)
            except Exception as err:  # noqa: BLE001 - the report records it
                last = traceback.format_exception_only(type(err), err)[-1].strip()
                res = FaultResult(case.__name__, "harness", "the case runs", f"harness error: {last}", False, 0.0, 0.0)
            out.append(res)
            if bar is not None:
                bar.set_postfix_str(("ok " if res.passed else "FAIL ") + res.case[:40])
                bar.update(1)
    if bar is not None:
        bar.close()
    return out
