"""BagWriter: a rosbag2-compatible bag directory of MCAP files, written with the ``mcap`` library.

    with BagWriter("bags/run1", compression="zstd") as bag:
        bag.add_topic("/vehicle/odom", "nav_msgs/msg/Odometry", offered_qos, type_hash)
        bag.write("/vehicle/odom", cdr_bytes, log_time_ns, publish_time_ns)

Layout and records (what ``ros2 bag``, Foxglove, ``rosbags`` and ``mcap_ros2`` expect): files
``<dir>/<dirname>_<n>.mcap`` with header profile ``ros2``; one ``ros2msg`` schema per type (the full
definition text, see :mod:`dpm_ros.bag.schema`); one ``cdr`` channel per topic with metadata
``offered_qos_profiles`` and ``topic_type_hash``; a ``rosbag2`` metadata record at the start and end
of each file; ``metadata.yaml`` (version 9) at every split and at close.

Crash safety: messages are grouped in chunks (optionally zstd/lz4 compressed).  Each chunk goes to
the file in one unbuffered write as soon as it is complete (``chunk_size`` reached, or
:meth:`BagWriter.flush`), so a process killed with SIGKILL leaves every completed chunk on disk;
:func:`dpm_ros.bag.recovery.repair` then restores the summary and ``metadata.yaml``.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from mcap.writer import CompressionType, Writer

from dpm_ros.bag import schema as schema_mod
from dpm_ros.bag.errors import BagError
from dpm_ros.bag.metadata import (
    NO_START_NS,
    ROS_DISTRO,
    BagMetadata,
    FileInfo,
    TopicInfo,
    serialized_metadata,
    storage_file_name,
    write_metadata,
)
from dpm_ros.bag.qos import QosProfile, dump_profiles, parse_profiles
from dpm_ros.bag.sink import DEFAULT_CHUNK_SIZE, Sink
from dpm_ros.limits import MAX_CHUNK_UNCOMPRESSED

PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
METADATA_RECORD = "rosbag2"
LIBRARY = "dpm_ros.bag"
COMPRESSIONS = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}


@dataclass
class _File:
    """The MCAP file being written and its running statistics."""

    path: Path
    sink: Sink
    writer: Writer
    schema_ids: dict[str, int] = field(default_factory=dict)
    channel_ids: dict[str, int] = field(default_factory=dict)
    sequence: dict[str, int] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None
    message_count: int = 0
    base_bytes: int = 0  # header and first metadata record: not counted for max_bag_size
    registration_bytes: int = 0  # schemas and channels (in the first chunk): not counted either

    def info(self) -> FileInfo:
        if self.start_ns is None or self.end_ns is None:
            return FileInfo(path=self.path.name)
        return FileInfo(self.path.name, self.start_ns, self.end_ns - self.start_ns, self.message_count)


@dataclass
class _Topic:
    info: TopicInfo
    definition: str


class BagWriter:
    """Writes one bag directory.  A context manager; :meth:`close` finalizes files and metadata.

    Args:
        path: the bag directory; created, and refused when it exists and is not empty.
        compression: chunk compression, ``none``, ``zstd`` or ``lz4``.
        chunk_size: uncompressed bytes after which a chunk is written.
        max_bag_size: start a new file once this many bytes of chunks are written (0: never); a
            file can exceed it by up to one chunk plus its header and summary.
        max_bag_duration_ns: start a new file once a message is this much later than the file's
            first one (0: never).
        custom_data: ``custom_data`` of metadata.yaml.
        loader: where message definitions come from (default: the installed ``.msg`` files).
    """

    def __init__(self, path: str | os.PathLike[str], *, compression: str = "none",
                 chunk_size: int = DEFAULT_CHUNK_SIZE, max_bag_size: int = 0, max_bag_duration_ns: int = 0,
                 custom_data: Mapping[str, str] | None = None, ros_distro: str = ROS_DISTRO,
                 loader: schema_mod.Loader | None = None) -> None:
        if compression not in COMPRESSIONS:
            raise BagError(f"compression {compression!r} is not one of {', '.join(COMPRESSIONS)}")
        if not 0 < chunk_size <= MAX_CHUNK_UNCOMPRESSED:
            raise BagError(f"chunk_size must be in 1..{MAX_CHUNK_UNCOMPRESSED} (what readers accept), got {chunk_size}")
        if max_bag_size < 0 or max_bag_duration_ns < 0:
            raise BagError("max_bag_size and max_bag_duration must be >= 0")
        self.path = Path(path)
        self.compression = compression
        self.chunk_size = int(chunk_size)
        self.max_bag_size = int(max_bag_size)
        self.max_bag_duration_ns = int(max_bag_duration_ns)
        self.custom_data = dict(custom_data or {})
        self.ros_distro = ros_distro
        self._loader = loader
        self._definitions: dict[str, str] = {}
        self._topics: dict[str, _Topic] = {}
        self._files: list[FileInfo] = []
        self._file: _File | None = None
        self._opened = False
        self._closed = False
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.message_count = 0

    # ---- lifetime -----------------------------------------------------------------------------
    def open(self) -> BagWriter:
        if self._opened:
            raise BagError(f"bag writer for {self.path} is already open")
        if self.path.exists():
            if not self.path.is_dir():
                raise BagError(f"cannot record to {self.path}: it exists and is not a directory")
            if any(self.path.iterdir()):
                raise BagError(f"cannot record to {self.path}: the directory exists and is not empty")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise BagError(f"cannot create {self.path}: {err.strerror or err}") from None
        self._opened = True
        self._open_file()
        return self

    def __enter__(self) -> BagWriter:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _check_open(self) -> _File:
        if not self._opened or self._closed or self._file is None:
            raise BagError(f"bag writer for {self.path} is not open")
        return self._file

    @property
    def is_open(self) -> bool:
        return self._opened and not self._closed

    def _open_file(self) -> None:
        path = self.path / storage_file_name(self.path, len(self._files))
        try:
            sink = Sink(path)
        except OSError as err:
            raise BagError(f"cannot create {path}: {err.strerror or err}") from None
        writer = Writer(sink, chunk_size=self.chunk_size, compression=COMPRESSIONS[self.compression],
                        enable_crcs=True)
        writer.start(profile=PROFILE, library=LIBRARY)
        self._file = _File(path=path, sink=sink, writer=writer)
        self._files.append(FileInfo(path=path.name))
        writer.add_metadata(METADATA_RECORD, {"serialized_metadata": serialized_metadata(self.metadata())})
        for name in self._topics:
            self._register(self._file, name)
        self._file.base_bytes = sink.tell()

    def _close_file(self) -> None:
        f = self._file
        if f is None:
            return
        self._file = None
        try:
            self._files[-1] = f.info()
            f.writer.add_metadata(METADATA_RECORD, {"serialized_metadata": serialized_metadata(self.metadata())})
            f.writer.finish()
        finally:
            f.sink.close()

    def split(self) -> Path:
        """Close the current file and continue in ``<dirname>_<n+1>.mcap``; returns its path."""
        self._check_open()
        self._close_file()
        write_metadata(self.path, self.metadata())
        self._open_file()
        assert self._file is not None
        return self._file.path

    def flush(self) -> None:
        """Write the chunk in progress now (bounds what a SIGKILL can lose)."""
        f = self._check_open()
        f.writer.flush()

    def close(self) -> None:
        """Finish the current file (summary, footer) and write ``metadata.yaml``.  Idempotent."""
        if not self._opened or self._closed:
            return
        self._closed = True
        try:
            self._close_file()
        finally:
            write_metadata(self.path, self.metadata())

    # ---- topics -------------------------------------------------------------------------------
    def add_topic(self, name: str, type_name: str, offered_qos_profiles: Iterable[QosProfile] | str = (),
                  type_hash: str = "", definition: str | None = None) -> None:
        """Declare a topic (once; a second call with the same type is a no-op).

        ``offered_qos_profiles``: the publishers' offers (profiles or their YAML string);
        ``type_hash``: ``RIHS01_...`` (default: from the installed type description, when the
        definition is also the installed one); ``definition``: the schema text (default: built
        from the installed ``.msg`` files; BagError when there is none).
        """
        f = self._check_open()
        if not name.startswith("/"):
            raise BagError(f"topic names in a bag are absolute; got {name!r}")
        full = schema_mod.full_type_name(type_name)
        if name in self._topics:
            known = self._topics[name].info.type
            if known != full:
                raise BagError(f"topic {name} is already recorded as {known}, not {full}")
            return
        profiles = parse_profiles(offered_qos_profiles) if isinstance(offered_qos_profiles, str) \
            else list(offered_qos_profiles)
        if definition is None:
            definition = self._definitions.get(full)
            if definition is None:
                definition = schema_mod.message_definition(full, self._loader)
            if not type_hash and self._loader is None:
                type_hash = schema_mod.type_hash(full)
        self._definitions.setdefault(full, definition)
        self._topics[name] = _Topic(TopicInfo(name=name, type=full, offered_qos_profiles=profiles,
                                              type_description_hash=type_hash or ""), definition)
        self._register(f, name)

    def _register(self, f: _File, name: str) -> None:
        topic = self._topics[name]
        type_name = topic.info.type
        if type_name not in f.schema_ids:
            f.schema_ids[type_name] = f.writer.register_schema(
                name=type_name, encoding=SCHEMA_ENCODING, data=topic.definition.encode("utf-8"))
            f.registration_bytes += len(topic.definition) + len(type_name)
        metadata = {"offered_qos_profiles": dump_profiles(topic.info.offered_qos_profiles),
                    "topic_type_hash": topic.info.type_description_hash}
        f.registration_bytes += len(name) + sum(len(k) + len(v) for k, v in metadata.items())
        f.channel_ids[name] = f.writer.register_channel(
            topic=name, message_encoding=MESSAGE_ENCODING, schema_id=f.schema_ids[type_name],
            metadata=metadata)
        f.sequence.setdefault(name, 0)

    @property
    def topics(self) -> dict[str, TopicInfo]:
        return {name: t.info for name, t in self._topics.items()}

    # ---- messages -----------------------------------------------------------------------------
    def write(self, topic: str, data: bytes | bytearray | memoryview, log_time_ns: int,
              publish_time_ns: int | None = None, sequence: int | None = None) -> None:
        """Append one serialized (CDR) message of a declared topic.

        ``sequence``: the MCAP record's counter "assigned by the publisher" (the recorder passes the
        DDS publication sequence number, so a reader can find gaps); None: the writer counts per topic."""
        f = self._check_open()
        entry = self._topics.get(topic)
        if entry is None:
            raise BagError(f"topic {topic} was not added to the bag")
        log_time_ns = int(log_time_ns)
        publish_time_ns = log_time_ns if publish_time_ns is None else int(publish_time_ns)
        if log_time_ns < 0 or publish_time_ns < 0:
            raise BagError(f"message times must be >= 0 ns, got {log_time_ns} / {publish_time_ns}")
        if f.message_count and self._should_split(f, log_time_ns):
            self.split()
            f = self._check_open()
        seq = f.sequence[topic] = f.sequence[topic] + 1
        if sequence is not None:
            seq = int(sequence)
        f.writer.add_message(channel_id=f.channel_ids[topic], log_time=log_time_ns,
                             data=bytes(data), publish_time=publish_time_ns, sequence=seq & 0xFFFFFFFF)
        f.message_count += 1
        f.start_ns = log_time_ns if f.start_ns is None else min(f.start_ns, log_time_ns)
        f.end_ns = log_time_ns if f.end_ns is None else max(f.end_ns, log_time_ns)
        self.start_ns = log_time_ns if self.start_ns is None else min(self.start_ns, log_time_ns)
        self.end_ns = log_time_ns if self.end_ns is None else max(self.end_ns, log_time_ns)
        entry.info.message_count += 1
        self.message_count += 1

    def _should_split(self, f: _File, log_time_ns: int) -> bool:
        if self.max_bag_duration_ns and f.start_ns is not None \
                and log_time_ns - f.start_ns >= self.max_bag_duration_ns:
            return True
        used = f.sink.tell() - f.base_bytes - f.registration_bytes
        return bool(self.max_bag_size) and used >= self.max_bag_size

    @property
    def current_file(self) -> Path | None:
        return None if self._file is None else self._file.path

    @property
    def bytes_written(self) -> int:
        """Bytes on disk in the current file (completed chunks only)."""
        return 0 if self._file is None else self._file.sink.tell()

    # ---- metadata -----------------------------------------------------------------------------
    def metadata(self) -> BagMetadata:
        """The bag's metadata as of now (counts of what was written so far)."""
        files = list(self._files)
        if self._file is not None and files:
            files[-1] = self._file.info()
        start = self.start_ns if self.start_ns is not None else NO_START_NS
        duration = (self.end_ns - self.start_ns) if self.start_ns is not None and self.end_ns is not None else 0
        return BagMetadata(
            topics=[TopicInfo(t.info.name, t.info.type, list(t.info.offered_qos_profiles),
                              t.info.type_description_hash, t.info.serialization_format,
                              t.info.message_count) for t in self._topics.values()],
            files=files,
            starting_time_ns=start,
            duration_ns=duration,
            message_count=self.message_count,
            custom_data=dict(self.custom_data),
            ros_distro=self.ros_distro,
        )

    def __repr__(self) -> str:
        state = "open" if self.is_open else "closed"
        return f"BagWriter({str(self.path)!r}, {state}, {self.message_count} messages)"


