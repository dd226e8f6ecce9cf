"""Where a node's parameter values come from, read from its ROS arguments — no rclpy.

rcl merges ``-p name:=value``, the params-file sections naming the node and the wildcard sections
(``/**:``) into one set of overrides and forgets which was which.  The nodes need the difference:
a name set for *this* node that it does not declare is a mistake (refused, see
``NodeParams``), while a wildcard section is shared by every node started with the file and may
legitimately carry other nodes' parameters.  This module also checks a params file before
``rclpy.init`` so a missing or malformed file is one line, not rcl's traceback.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: ROS arguments that take a value (the value is skipped when looking for parameters).
_VALUE_FLAGS = {"-r", "--remap", "--log-level", "--log-config-file", "-e", "--enclave", "--log-file-name"}
_PARAMS_KEY = "ros__parameters"


@dataclass
class RosParamArgs:
    """The parameter sources in a command line: params files and ``-p`` names, in order."""

    files: list[str] = field(default_factory=list)
    cli_names: set[str] = field(default_factory=set)
    rules: list[tuple[str, str]] = field(default_factory=list)      # (flag, rule) of every -p and -r
    dangling: str | None = None                                      # a flag at the end that needs a value


def ros_param_args(argv: Sequence[str]) -> RosParamArgs:
    """Params files and ``-p``/``--param`` names inside every ``--ros-args ... [--]`` block of ``argv``."""
    out = RosParamArgs()
    inside = False
    items = list(argv)
    i = 0
    while i < len(items):
        a = items[i]
        nxt = items[i + 1] if i + 1 < len(items) else None
        if a == "--ros-args":
            inside = True
        elif not inside:
            pass
        elif a == "--":
            inside = False
        elif nxt is None and a in ("--params-file", "-p", "--param", *_VALUE_FLAGS):
            out.dangling = a
        elif a == "--params-file" and nxt is not None:
            out.files.append(nxt)
            i += 1
        elif a in ("-p", "--param") and nxt is not None:
            rule = nxt.split(":=", 1)[0]
            out.cli_names.add(rule.rsplit(":", 1)[-1])     # 'node:name:=v' names the node first
            out.rules.append(("-p", nxt))
            i += 1
        elif a in ("-r", "--remap") and nxt is not None:
            out.rules.append(("-r", nxt))
            i += 1
        elif a in _VALUE_FLAGS:
            i += 1
        i += 1
    return out


def rule_error(flag: str, rule: str) -> str | None:
    """Why rcl would refuse a ``-p name:=value`` / ``-r from:=to`` rule (None: it looks fine).

    Checked before ``rclpy.init`` so the reason is one line of ours, not rcl's two.
    """
    import yaml

    name, sep, value = rule.partition(":=")
    what = "parameter" if flag == "-p" else "remap"
    if not sep or not name.strip(":"):
        return f"{what} rule {rule!r}: expected {'name:=value' if flag == '-p' else 'from:=to'}"
    if not value:
        return (f"{what} rule {rule!r}: no value" + (f" (an empty string is {name}:=\"''\")" if flag == "-p" else ""))
    if flag == "-p":
        try:
            yaml.safe_load(value)
        except yaml.YAMLError as err:
            problem = getattr(err, "problem", None) or str(err).splitlines()[0]
            return f"parameter rule {rule!r}: the value is not valid YAML ({problem})"
    return None


def ros_args_error(argv: Sequence[str]) -> str | None:
    """The first reason rcl could not use the ROS arguments in ``argv``: a params file or a rule."""
    args = ros_param_args(argv)
    if args.dangling:
        return f"{args.dangling} needs a value after it"
    for path in args.files:
        reason = params_file_error(path)
        if reason:
            return reason
    for flag, rule in args.rules:
        reason = rule_error(flag, rule)
        if reason:
            return reason
    return None


def _load(path: str) -> Any:
    import yaml

    with open(path, encoding="utf-8") as fh:
        return yaml.safe_load(fh)


def params_file_error(path: str) -> str | None:
    """Why rcl cannot use ``path`` as a params file (None: it looks fine)."""
    import yaml

    p = Path(path)
    if not p.exists():
        return f"params file {path}: no such file"
    if not p.is_file():
        return f"params file {path}: not a file"
    try:
        doc = _load(path)
    except OSError as err:
        return f"params file {path}: cannot read it ({err.strerror or err})"
    except UnicodeDecodeError:
        return f"params file {path}: not UTF-8 text"
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        return f"params file {path}: not valid YAML{where} ({problem})"
    if not isinstance(doc, dict) or not any(True for _ in sections(doc)):
        return (f"params file {path}: no '<node name>: {_PARAMS_KEY}:' section "
                "(see config/*.yaml for the format)")
    return None


def sections(doc: Any, prefix: str = "") -> Iterator[tuple[str, dict[str, Any]]]:
    """(node pattern, flat parameters) of every ``ros__parameters`` block; nested keys are namespaces."""
    if not isinstance(doc, dict):
        return
    for key, value in doc.items():
        if key == _PARAMS_KEY:
            yield (prefix or "/"), (_flatten(value) if isinstance(value, dict) else {})
        elif isinstance(value, dict):
            yield from sections(value, f"{prefix.rstrip('/')}/{str(key).strip('/')}")


def _flatten(params: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in params.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, name + "."))
        else:
            out[name] = v
    return out


def is_wildcard(pattern: str) -> bool:
    """A section pattern with ``*`` / ``**`` is shared by every node it matches."""
    return "*" in pattern


def shared_only(names: Sequence[str], argv: Sequence[str], node_fqn: str) -> set[str]:
    """Those of ``names`` set only by wildcard sections of the params files in ``argv``.

    A name given with ``-p``, or in a section that names ``node_fqn`` itself (``pi_controller:`` or
    ``/ns/pi_controller:``), is not shared: it was meant for this node.
    """
    args = ros_param_args(argv)
    own = set(args.cli_names)
    shared: set[str] = set()
    fqn = "/" + node_fqn.strip("/")
    for path in args.files:
        try:
            doc = _load(path)
        except Exception:  # noqa: BLE001 - rcl read it already; an unreadable file shares nothing
            continue
        for pattern, params in sections(doc):
            if is_wildcard(pattern):
                shared.update(params)
            elif pattern == fqn:
                own.update(params)
    return {n for n in names if n in shared and n not in own}


def node_fqn(argv: Sequence[str], name: str) -> str:
    """The node's fully qualified name after ``-r __node:=`` / ``-r __ns:=`` remaps in ``argv``."""
    ns = "/"
    for flag, rule in ros_param_args(argv).rules:
        src, _, dst = rule.partition(":=")
        src = src.split(":", 1)[1] if ":" in src else src      # 'node:__ns:=' names the node first
        if flag == "-r" and src == "__node" and dst:
            name = dst
        elif flag == "-r" and src == "__ns" and dst:
            ns = dst
    return f"/{ns.strip('/')}/{name}".replace("//", "/")


def names_set_for(argv: Sequence[str], fqn: str) -> set[str]:
    """Parameter names ``argv`` sets for this very node: ``-p`` (unprefixed or prefixed with its name)
    and the params-file sections naming ``fqn`` — not the shared wildcard sections."""
    out: set[str] = set()
    args = ros_param_args(argv)
    base = fqn.rsplit("/", 1)[-1]
    for flag, rule in args.rules:
        if flag != "-p":
            continue
        target = rule.split(":=", 1)[0]
        node, _, pname = target.rpartition(":")
        if not node or node in (base, fqn):
            out.add(pname)
    for path in args.files:
        try:
            doc = _load(path)
        except Exception:  # noqa: BLE001 - checked by params_file_error already
            continue
        for pattern, params in sections(doc):
            if not is_wildcard(pattern) and pattern == fqn:
                out.update(params)
    return out
