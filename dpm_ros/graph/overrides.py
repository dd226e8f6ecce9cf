"""Per-node parameter overrides from the command line (``--set node.param=value``) or an overlay
file (``--params-file``, the ROS params-file layout ``node: {ros__parameters: {...}}``).

Why: a user calibrating DPM-R for another car, or a smaller K for a slow machine, must not have to
edit the installed config YAMLs (that works only in an editable install).  Names and values are
checked against each node's declared parameters before any node starts, so a typo is a one-line
error, not a parameter the node silently ignores.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml

#: the nodes ``dpm-ros up`` starts -> the module declaring their parameters (``SPECS``)
NODES = {"vehicle_simulator": "vehicle_simulator", "pi_controller": "pi_controller",
         "dpm_estimator": "dpm_estimator", "smppi_controller": "smppi_controller", "bag_recorder": "bag_recorder"}


def _value(text: str) -> Any:
    """YAML scalar as ROS's ``-p name:=value`` reads it (0.5 float, 512 int, true bool, else string)."""
    try:
        v = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    return text if v is None or isinstance(v, (dict, list)) else v


def parse_set(items: list[str] | None) -> dict[str, dict[str, Any]]:
    """``["smppi_controller.samples=512", ...]`` -> ``{"smppi_controller": {"samples": 512}}``."""
    out: dict[str, dict[str, Any]] = {}
    for item in items or []:
        key, sep, text = item.partition("=")
        node, dot, name = key.strip().partition(".")
        if not sep or not dot or not node or not name:
            raise ValueError(f"--set {item!r}: expected node.param=value (e.g. smppi_controller.samples=512)")
        out.setdefault(node, {})[name] = _value(text.strip())
    return out


def load_overlay(path: str | Path) -> dict[str, dict[str, Any]]:
    """A params overlay file: ``<node>: {ros__parameters: {name: value}}`` for any of :data:`NODES`."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"params file {path} does not exist")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ValueError(f"params file {path}: not valid YAML ({str(err).splitlines()[0]})") from None
    if not isinstance(doc, dict):
        raise ValueError(f"params file {path}: expected '<node>: {{ros__parameters: {{...}}}}'")
    out: dict[str, dict[str, Any]] = {}
    for node, block in doc.items():
        params = block.get("ros__parameters") if isinstance(block, dict) else None
        if not isinstance(params, dict):
            raise ValueError(f"params file {path}: {node!r} needs a 'ros__parameters' mapping")
        out[str(node)] = dict(params)
    return out


def merge(*layers: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Later layers win per parameter (the overlay file first, then ``--set``)."""
    out: dict[str, dict[str, Any]] = {}
    for layer in layers:
        for node, params in layer.items():
            out.setdefault(node, {}).update(params)
    return out


def check(overrides: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Every node and parameter must exist and every value pass the node's own check; returns the
    checked values (as the node will read them)."""
    import importlib

    out: dict[str, dict[str, Any]] = {}
    for node, params in overrides.items():
        if node not in NODES:
            raise ValueError(f"unknown node {node!r} in a parameter override (nodes: {', '.join(NODES)})")
        specs = {s.name: s for s in importlib.import_module(f"dpm_ros.nodes.{NODES[node]}").SPECS}
        for name, value in params.items():
            if name == "use_sim_time":
                raise ValueError(f"{node}.use_sim_time follows the simulator (interface file external.use_sim_time)")
            if name not in specs:
                raise ValueError(f"{node} has no parameter {name!r} (it has: {', '.join(sorted(specs))})")
            spec = specs[name]
            if isinstance(value, str) and value.lower() in ("nan", ".nan") and isinstance(spec.default, float):
                value = math.nan               # YAML reads a bare `nan` as a string
            checked, err = spec.check(value)
            if err:
                raise ValueError(f"{node}.{name}={value!r}: {err}")
            out.setdefault(node, {})[name] = checked
    return out
