"""One fault case's record, and the report files (JSON rows + a Markdown table)."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any


@dataclass
class FaultResult:
    case: str
    group: str                       # files | nodes | stamps | supervisor | controller
    expected: str
    observed: str
    passed: bool
    wall_s: float
    peak_rss_mb: float
    counts: dict[str, Any] = field(default_factory=dict)   # published / received / written, where they apply

    def row(self) -> dict[str, Any]:
        return asdict(self)


def write_json(results: list[FaultResult], path: Path, extra: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {**extra, "passed": sum(r.passed for r in results), "cases": len(results),
           "results": [r.row() for r in results]}
    path.write_text(json.dumps(doc, indent=1) + "\n")


def _cell(text: str) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def write_markdown(results: list[FaultResult], path: Path, extra: dict[str, Any]) -> None:
    lines = ["# Fault report (issue [F])", "",
             "Produced by the command below; `faults.json` holds every row. Do not edit by hand.", "",
             "```", str(extra.get("command", "")), "```", "",
             f"git: `{extra.get('git', '')}` · {sum(r.passed for r in results)}/{len(results)} cases pass", "",
             "| case | group | expected | observed | counts | wall [s] | peak RSS [MB] | pass |",
             "|---|---|---|---|---|---|---|---|"]
    for r in results:
        counts = ", ".join(f"{k} {v}" for k, v in r.counts.items())
        lines.append(f"| {r.case} | {r.group} | {_cell(r.expected)} | {_cell(r.observed)} | {_cell(counts)} | "
                     f"{r.wall_s:.1f} | {r.peak_rss_mb:.0f} | {'yes' if r.passed else '**no**'} |")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
