"""Message definitions for MCAP ``ros2msg`` schemas, built from the installed ``.msg`` files.

rosbag2 (``LocalMessageDefinitionSource``) stores, per topic type, the root ``.msg`` file verbatim and
then, for every dependency it references (each once, depth-first, dependencies of one file in sorted
order), a block::

    ================================================================================
    MSG: geometry_msgs/PoseWithCovariance
    <text of geometry_msgs/msg/PoseWithCovariance.msg>

with the dependency named as written in the referencing file (``pkg/Type``, no ``/msg/``; a bare
``Type`` means the referencing file's package).  ``mcap_ros2``, ``rosbags`` and Foxglove decode
messages from this text alone, so a bag stays readable where the types are not installed.

The ``.msg`` files are looked up in ``<prefix>/share/<pkg>/msg/`` for every prefix of
``AMENT_PREFIX_PATH`` and ``sys.prefix`` (where the PyPI wheels of the interfaces put them).
No ROS import here.
"""

from __future__ import annotations

import os
import re
import sys
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

from dpm_ros.bag.errors import BagError

#: Field types that are not messages (``wstring`` too, although rosbag2's list lacks it).
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
})
DELIMITER = "=" * 80
_TYPE_NAME = re.compile(r"^([A-Za-z0-9_]+)/(?:msg/)?([A-Za-z0-9_]+)$")
_FIELD_TYPE = re.compile(r"^([A-Za-z0-9_/]+)(?:\[[^\]]*\])?(?:<=\d+)?$")
MAX_DEPTH = 50

#: ``loader(package, type) -> text`` (the .msg file), raising BagError when there is none.
Loader = Callable[[str, str], str]


def split_type(type_name: str) -> tuple[str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> (``pkg``, ``Type``); BagError for anything else."""
    m = _TYPE_NAME.match(type_name)
    if not m:
        raise BagError(f"message type {type_name!r} is not of the form pkg/msg/Type")
    return m.group(1), m.group(2)


def full_type_name(type_name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type`` (the name ROS 2 graphs and bags use)."""
    pkg, name = split_type(type_name)
    return f"{pkg}/msg/{name}"


def share_prefixes() -> list[Path]:
    """Install prefixes to search, in order: ``AMENT_PREFIX_PATH`` entries, then ``sys.prefix``."""
    out: list[Path] = []
    for entry in [*os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep), sys.prefix]:
        if entry and Path(entry) not in out:
            out.append(Path(entry))
    return out


def find_msg_file(type_name: str, prefixes: Sequence[str | os.PathLike[str]] | None = None) -> Path:
    """Path of the installed ``.msg`` file of ``type_name``; BagError naming the prefixes searched."""
    pkg, name = split_type(type_name)
    roots = [Path(p) for p in (share_prefixes() if prefixes is None else prefixes)]
    for root in roots:
        path = root / "share" / pkg / "msg" / f"{name}.msg"
        if path.is_file():
            return path
    where = ", ".join(str(r / "share" / pkg / "msg") for r in roots) or "no prefixes"
    raise BagError(f"no message definition for {pkg}/msg/{name}: {name}.msg not found in {where}")


def file_loader(prefixes: Sequence[str | os.PathLike[str]] | None = None) -> Loader:
    """A loader reading ``.msg`` files from ``prefixes`` (default :func:`share_prefixes`)."""

    def load(pkg: str, name: str) -> str:
        path = find_msg_file(f"{pkg}/{name}", prefixes)
        try:
            return path.read_text(encoding="utf-8")
        except OSError as err:
            raise BagError(f"cannot read {path}: {err.strerror or err}") from None

    return load


def field_types(text: str) -> list[str]:
    """The type token of every field and constant line of a ``.msg`` text (arrays and bounds stripped)."""
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        token = line.split()[0]
        m = _FIELD_TYPE.match(token)
        if m:
            out.append(m.group(1))
    return out


def dependencies(text: str, package: str) -> list[str]:
    """Message types a ``.msg`` text references, as written (bare names get ``package/``), sorted."""
    deps = set()
    for t in field_types(text):
        base = t.split("<=", 1)[0]
        if base in PRIMITIVE_TYPES:
            continue
        deps.add(base if "/" in base else f"{package}/{base}")
    return sorted(deps)


def message_definition(type_name: str, loader: Loader | None = None) -> str:
    """The full ``ros2msg`` schema text of ``type_name`` (root text, then dependency blocks).

    ``loader`` (default: the installed ``.msg`` files) maps (package, type) to the file text.
    Raises BagError when the root or any dependency has no definition.
    """
    load = loader or file_loader()
    root_pkg, root_name = split_type(type_name)
    seen: set[str] = set()

    def expand(pkg: str, name: str, depth: int) -> str:
        if depth > MAX_DEPTH:
            raise BagError(f"message definition of {type_name} nests deeper than {MAX_DEPTH} levels")
        text = load(pkg, name)
        parts = [text]
        for dep in dependencies(text, pkg):
            if dep in seen:
                continue
            seen.add(dep)
            dep_pkg, dep_name = split_type(dep)
            try:
                body = expand(dep_pkg, dep_name, depth + 1)
            except BagError as err:
                raise BagError(f"{type_name}: {err}") from None
            parts.append(f"\n{DELIMITER}\nMSG: {dep}\n{body}")
        return "".join(parts)

    return expand(root_pkg, root_name, 1)


def definition_blocks(text: str) -> dict[str, str]:
    """Split a schema text into ``{type: text}`` (the root's text under key ``""``)."""
    parts = text.split(f"\n{DELIMITER}\n")
    blocks = {"": parts[0]}
    for part in parts[1:]:
        head, _, body = part.partition("\n")
        if not head.startswith("MSG: "):
            raise BagError(f"schema block does not start with 'MSG: <type>': {head[:60]!r}")
        blocks[head[5:].strip()] = body
    return blocks


def message_definitions(type_names: Iterable[str], loader: Loader | None = None) -> dict[str, str]:
    """``{type: schema text}`` for several types, sharing one loader cache."""
    cache: dict[tuple[str, str], str] = {}
    base = loader or file_loader()

    def cached(pkg: str, name: str) -> str:
        key = (pkg, name)
        if key not in cache:
            cache[key] = base(pkg, name)
        return cache[key]

    return {t: message_definition(t, cached) for t in type_names}


def type_hash(type_name: str, prefixes: Sequence[str | os.PathLike[str]] | None = None) -> str:
    """``RIHS01_...`` of an installed type, from the ``<Type>.json`` type description rosidl installs
    next to the ``.msg`` file; "" when there is none."""
    import json

    try:
        pkg, name = split_type(type_name)
    except BagError:
        return ""
    full = f"{pkg}/msg/{name}"
    for root in [Path(p) for p in (share_prefixes() if prefixes is None else prefixes)]:
        path = root / "share" / pkg / "msg" / f"{name}.json"
        if not path.is_file():
            continue
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return ""
        for entry in doc.get("type_hashes", []):
            if entry.get("type_name") == full:
                return str(entry.get("hash_string", ""))
        return ""
    return ""
