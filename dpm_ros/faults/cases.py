"""Every fault case, by group."""

from __future__ import annotations

from collections.abc import Sequence

GROUPS = ("files", "nodes", "stamps", "supervisor", "controller")


def all_cases(groups: Sequence[str] | None = None) -> list:
    """The cases of ``groups`` (default: all), in report order."""
    from dpm_ros.faults.file_cases import file_cases, node_cases

    wanted = list(groups or GROUPS)
    unknown = sorted(set(wanted) - set(GROUPS))
    if unknown:
        raise ValueError(f"unknown fault groups {unknown} (known: {', '.join(GROUPS)})")
    out: list = []
    if "files" in wanted:
        out += list(file_cases())
    if "nodes" in wanted:
        out += list(node_cases())
    graph_groups = [g for g in wanted if g in ("stamps", "supervisor", "controller")]
    if graph_groups:
        from dpm_ros.faults.graph_cases import graph_cases

        out += list(graph_cases(graph_groups))
    return out
