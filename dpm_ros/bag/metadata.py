"""``metadata.yaml`` of a rosbag2 bag directory, version 9: dataclasses, writing, reading, repair.

The file has one top-level key, ``rosbag2_bagfile_information``; the same map without that key is
what the MCAP ``rosbag2`` metadata record holds (``serialized_metadata``).  Written with fresh
dicts, so PyYAML emits no anchors (``&id001``), which rosbag2's yaml-cpp reader would not expect.

Chunk compression inside the MCAP files is not "compression" in rosbag2's sense: like rosbag2's
own ``zstd_fast`` storage preset, the bag keeps ``compression_format: ''`` and
``compression_mode: ''`` (a non-empty mode would make readers decompress whole files).
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from dpm_ros.bag.errors import BagError
from dpm_ros.bag.qos import (
    QosProfile,
    _yaml_dump,
    _yaml_load,
    parse_profiles,
    profiles_to_list,
)
from dpm_ros.limits import MAX_METADATA_BYTES
from dpm_ros.userfiles import read_regular

METADATA_FILE = "metadata.yaml"
TOP_KEY = "rosbag2_bagfile_information"
VERSION = 9
STORAGE_ID = "mcap"
ROS_DISTRO = "jazzy"
#: rosbag2's starting time of a bag without messages (time_point::max()).
NO_START_NS = 2**63 - 1
_SPLIT_NAME = re.compile(r"_(\d+)\.mcap$")


@dataclass
class TopicInfo:
    """One topic of a bag: ``topic_metadata`` and ``message_count``."""

    name: str
    type: str
    offered_qos_profiles: list[QosProfile] = field(default_factory=list)
    type_description_hash: str = ""
    serialization_format: str = "cdr"
    message_count: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "topic_metadata": {
                "name": self.name,
                "type": self.type,
                "serialization_format": self.serialization_format,
                "offered_qos_profiles": profiles_to_list(self.offered_qos_profiles),
                "type_description_hash": self.type_description_hash,
            },
            "message_count": int(self.message_count),
        }


@dataclass
class FileInfo:
    """One storage file: relative path, first log time, log-time span and message count."""

    path: str
    starting_time_ns: int = NO_START_NS
    duration_ns: int = 0
    message_count: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "path": self.path,
            "starting_time": {"nanoseconds_since_epoch": int(self.starting_time_ns)},
            "duration": {"nanoseconds": int(self.duration_ns)},
            "message_count": int(self.message_count),
        }


@dataclass
class BagMetadata:
    """The fields of ``rosbag2_bagfile_information`` (version 9)."""

    topics: list[TopicInfo] = field(default_factory=list)
    files: list[FileInfo] = field(default_factory=list)
    starting_time_ns: int = NO_START_NS
    duration_ns: int = 0
    message_count: int = 0
    version: int = VERSION
    storage_identifier: str = STORAGE_ID
    compression_format: str = ""
    compression_mode: str = ""
    custom_data: dict[str, str] = field(default_factory=dict)
    ros_distro: str = ROS_DISTRO

    @property
    def relative_file_paths(self) -> list[str]:
        return [f.path for f in self.files]

    @property
    def end_time_ns(self) -> int:
        return self.starting_time_ns + self.duration_ns if self.message_count else 0

    def topic(self, name: str) -> TopicInfo | None:
        for t in self.topics:
            if t.name == name:
                return t
        return None

    def to_dict(self) -> dict[str, Any]:
        """The map under ``rosbag2_bagfile_information`` in rosbag2's key order (fresh objects)."""
        return {
            "version": int(self.version),
            "storage_identifier": self.storage_identifier,
            "duration": {"nanoseconds": int(self.duration_ns)},
            "starting_time": {"nanoseconds_since_epoch": int(self.starting_time_ns)},
            "message_count": int(self.message_count),
            "topics_with_message_count": [t.to_dict() for t in self.topics],
            "compression_format": self.compression_format,
            "compression_mode": self.compression_mode,
            "relative_file_paths": list(self.relative_file_paths),
            "files": [f.to_dict() for f in self.files],
            "custom_data": dict(self.custom_data),
            "ros_distro": self.ros_distro,
        }


def _dump(data: Any) -> str:
    return _yaml_dump(data, default_flow_style=False, sort_keys=False, allow_unicode=True)


def dump_metadata(meta: BagMetadata) -> str:
    """Text of ``metadata.yaml``."""
    return _dump({TOP_KEY: meta.to_dict()})


def serialized_metadata(meta: BagMetadata) -> str:
    """Text of the MCAP ``rosbag2`` metadata record (the map without the top-level key)."""
    return _dump(meta.to_dict())


def write_metadata(bag_dir: str | os.PathLike[str], meta: BagMetadata) -> Path:
    """Write ``<bag_dir>/metadata.yaml`` atomically (temporary file, then rename)."""
    path = Path(bag_dir) / METADATA_FILE
    tmp = path.with_name(f".{METADATA_FILE}.tmp")
    tmp.write_text(dump_metadata(meta), encoding="utf-8")
    os.replace(tmp, path)
    return path


def _get(d: Mapping[str, Any], key: str, where: str) -> Any:
    if not isinstance(d, Mapping) or key not in d:
        raise BagError(f"{where} lacks {key!r}")
    return d[key]


def _int(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise BagError(f"{where} must be an integer, got {value!r}")
    try:
        return int(value)
    except ValueError:
        raise BagError(f"{where} must be an integer, got {value!r}") from None


def metadata_from_dict(info: Mapping[str, Any], where: str = METADATA_FILE) -> BagMetadata:
    """BagMetadata from the map under ``rosbag2_bagfile_information`` (versions 4 to 9)."""
    if not isinstance(info, Mapping):
        raise BagError(f"{where}: expected a map, got {type(info).__name__}")
    version = _int(_get(info, "version", where), f"{where}: version")
    if version < 4 or version > VERSION:
        raise BagError(f"{where}: bag version {version} is not supported (4 to {VERSION})")
    topics = []
    for i, item in enumerate(_get(info, "topics_with_message_count", where) or []):
        tw = f"{where}: topics_with_message_count[{i}]"
        tm = _get(item, "topic_metadata", tw)
        topics.append(TopicInfo(
            name=str(_get(tm, "name", tw)),
            type=str(_get(tm, "type", tw)),
            serialization_format=str(tm.get("serialization_format", "cdr")),
            offered_qos_profiles=parse_profiles(tm.get("offered_qos_profiles")),
            type_description_hash=str(tm.get("type_description_hash") or ""),
            message_count=_int(item.get("message_count", 0), f"{tw}: message_count"),
        ))
    rel = [str(p) for p in (_get(info, "relative_file_paths", where) or [])]
    files = []
    for i, f in enumerate(info.get("files") or []):
        fw = f"{where}: files[{i}]"
        files.append(FileInfo(
            path=str(_get(f, "path", fw)),
            starting_time_ns=_int(_get(_get(f, "starting_time", fw), "nanoseconds_since_epoch", fw), fw),
            duration_ns=_int(_get(_get(f, "duration", fw), "nanoseconds", fw), fw),
            message_count=_int(f.get("message_count", 0), fw),
        ))
    if not files:  # versions before 5 list only the paths
        files = [FileInfo(path=p) for p in rel]
    elif [f.path for f in files] != rel:
        raise BagError(f"{where}: relative_file_paths {rel} do not match files {[f.path for f in files]}")
    custom = info.get("custom_data") or {}
    if not isinstance(custom, Mapping):
        raise BagError(f"{where}: custom_data must be a map")
    return BagMetadata(
        topics=topics,
        files=files,
        starting_time_ns=_int(_get(_get(info, "starting_time", where), "nanoseconds_since_epoch", where),
                              f"{where}: starting_time"),
        duration_ns=_int(_get(_get(info, "duration", where), "nanoseconds", where), f"{where}: duration"),
        message_count=_int(_get(info, "message_count", where), f"{where}: message_count"),
        version=version,
        storage_identifier=str(_get(info, "storage_identifier", where)),
        compression_format=str(info.get("compression_format") or ""),
        compression_mode=str(info.get("compression_mode") or ""),
        custom_data={str(k): str(v) for k, v in custom.items()},
        ros_distro=str(info.get("ros_distro") or ""),
    )


def parse_metadata(text: str, where: str = METADATA_FILE, *, require_top_key: bool = False) -> BagMetadata:
    """BagMetadata from the text of ``metadata.yaml`` or of a ``rosbag2`` record (which lacks the
    top-level key; ``require_top_key`` insists on it)."""
    try:
        data = _yaml_load(text)
    except yaml.YAMLError as err:
        first = " ".join(str(err).split())[:200]
        raise BagError(f"{where} is not valid YAML: {first}") from None
    if isinstance(data, Mapping) and TOP_KEY in data:
        data = data[TOP_KEY]
    elif require_top_key:
        data = None
    if not isinstance(data, Mapping):
        raise BagError(f"{where} has no {TOP_KEY} map")
    try:
        return metadata_from_dict(data, where)
    except (TypeError, AttributeError, OverflowError, RecursionError) as err:  # a list where a map belongs ...
        raise BagError(f"{where}: malformed ({type(err).__name__}: {' '.join(str(err).split())[:120]})") from None


def read_metadata(bag_dir: str | os.PathLike[str]) -> BagMetadata:
    """Read ``<bag_dir>/metadata.yaml``; BagError with a one-line reason when missing or invalid."""
    path = Path(bag_dir) / METADATA_FILE
    try:
        raw = read_regular(path, BagError, inside=Path(bag_dir), max_bytes=MAX_METADATA_BYTES)
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise BagError(f"{path} is not UTF-8 text (byte {err.start})") from None
    except FileNotFoundError:
        raise BagError(f"{bag_dir} has no {METADATA_FILE}; if the recording was killed, "
                       f"`dpm-ros bag repair {bag_dir}` rebuilds it") from None
    except OSError as err:
        raise BagError(f"cannot read {path}: {err.strerror or err}") from None
    meta = parse_metadata(text, str(path), require_top_key=True)
    if meta.storage_identifier != STORAGE_ID:
        raise BagError(f"{path}: storage {meta.storage_identifier!r} is not supported (only mcap)")
    if meta.compression_mode and meta.compression_mode.lower() not in ("none",):
        raise BagError(f"{path}: rosbag2 {meta.compression_mode}-mode compression "
                       f"({meta.compression_format}) is not supported; only MCAP chunk compression")
    return meta


def split_index(path: str | os.PathLike[str]) -> int:
    """The split number of ``<name>_<n>.mcap`` (files without one sort first)."""
    m = _SPLIT_NAME.search(os.fspath(path))
    return int(m.group(1)) if m else -1


def storage_file_name(bag_dir: str | os.PathLike[str], index: int) -> str:
    """rosbag2's name of split ``index`` of a bag directory: ``<dirname>_<index>.mcap``."""
    name = Path(os.path.abspath(os.fspath(bag_dir))).name
    return f"{name}_{index}.mcap"
