"""Markdown tables of soak results (``dpm-ros bench soak-plot ... --table``), no ROS.

Besides the pass lines it states the machine's load in the two drift windows (mean of the per-sample
1-minute load average and CPU busy share): on a shared machine a p99 that drifts with the load is not
the stack's drift, and a reader can only tell the two apart when both are written next to each other.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise
from typing import Any


def _mean(values: Sequence[float]) -> float | None:
    return round(sum(values) / len(values), 2) if values else None


def window_load(result: dict[str, Any]) -> dict[str, dict[str, float | None]]:
    """Mean 1-min load average and machine busy % of the samples inside the first and last drift window.

    A sample's load average and busy share describe the time before it, so the first window's are
    the samples at t in (0, w] and the last window's those at t in (end - w, end]."""
    w, end = result["windows"]["drift_window_s"], result["duration_s"]
    out = {}
    cost = controller_ms_per_cycle(result["samples"])
    for name, lo, hi in (("first", 0.0, w), ("last", end - w, end + 1.0)):
        inside = [s for s in result["samples"] if lo < s["t_s"] <= hi]
        out[name] = {"load_avg_1min": _mean([s["load_avg_1_5_15"][0] for s in inside if s.get("load_avg_1_5_15")]),
                     "busy_pct": _mean([s["machine_busy_pct"] for s in inside if s.get("machine_busy_pct") is not None]),
                     "controller_cpu_ms_per_cycle": _mean([c for t, c in cost if lo < t <= hi]),
                     "samples": len(inside)}
    return out


def controller_ms_per_cycle(samples: Sequence[dict[str, Any]]) -> list[tuple[float, float]]:
    """(t, CPU ms the controller process used per planning cycle) over each sample period: the work a
    cycle costs, apart from the waiting for a CPU that stretches its wall time on a loaded machine."""
    out = []
    for a, b in pairwise(samples):
        c = b["nodes"].get("smppi_controller", {})
        if c.get("cpu_pct") is not None and b.get("cycles"):
            out.append((b["t_s"], round(c["cpu_pct"] / 100.0 * (b["t_s"] - a["t_s"]) * 1000.0 / b["cycles"], 2)))
    return out


def _ok(flag: bool) -> str:
    return "pass" if flag else "**FAIL**"


def tables(results: Sequence[dict[str, Any]]) -> str:
    """One summary table (a column per soak) and one RSS table (a row per node)."""
    head = "| | " + " | ".join(r["config"]["mode"] for r in results) + " |"
    rule = "|---|" + "---|" * len(results)
    rows = [head, rule]

    def row(name: str, cells: Sequence[object]) -> None:
        rows.append(f"| {name} | " + " | ".join(str(c) for c in cells) + " |")

    loads = [window_load(r) for r in results]
    row("duration [min]", [f"{r['duration_s'] / 60:.1f}" for r in results])
    row("verdict", ["PASS" if r["pass"]["all"] else "**FAIL**" for r in results])
    row("RSS growth ≤ 5 % (worst node)", [
        f"{_ok(r['pass']['rss'])}: {max((v['growth_pct'] for v in r['rss'].values() if v['growth_pct'] is not None), default=None)} %"
        for r in results])
    row("cycle p99 first / last window [ms]", [
        f"{r['cycle_drift']['first_p99_ms']} / {r['cycle_drift']['last_p99_ms']}" for r in results])
    row("cycle p99 drift ≤ 10 %", [f"{_ok(r['pass']['cycle_p99'])}: {r['cycle_drift']['drift_pct']} %" for r in results])
    row("load avg (1 min) first / last window", [f"{ld['first']['load_avg_1min']} / {ld['last']['load_avg_1min']}"
                                                for ld in loads])
    row("machine busy first / last window [%]", [f"{ld['first']['busy_pct']} / {ld['last']['busy_pct']}" for ld in loads])
    row("controller CPU per cycle first / last window [ms]", [
        f"{ld['first']['controller_cpu_ms_per_cycle']} / {ld['last']['controller_cpu_ms_per_cycle']}" for ld in loads])
    row("cycle p50 / p99 over the run [ms]", [f"{r['cycle_all']['p50_ms']} / {r['cycle_all']['p99_ms']}" for r in results])
    row("deadline misses / overruns", [f"{r['deadline_misses']} / {r['overruns']}" for r in results])
    row("messages published / in bag / after stop / lost", [
        "{published} / {in_bag} / {after_stop} / {lost}".format(**r["messages"]["total"]) for r in results])
    row("bag holds every message", [_ok(r["pass"]["messages"]) for r in results])
    row("laps", [r["samples"][-1].get("laps") if r["samples"] else None for r in results])
    row("ran (exit 0, no respawn)", [f"{_ok(r['pass']['ran'])} (exit {r['up_exit']})" for r in results])
    out = "\n".join(rows)
    nodes = sorted({k for r in results for k in r["rss"]})
    rss = [head.replace("| |", "| RSS [MB] from warm-up → end (growth) |", 1), rule]
    for node in nodes:
        cells = []
        for r in results:
            v = r["rss"].get(node)
            cells.append(f"{v['from_mb']} → {v['to_mb']} ({v['growth_pct']} %)" if v else "")
        rss.append(f"| {node} | " + " | ".join(cells) + " |")
    return out + "\n\n" + "\n".join(rss) + "\n"
