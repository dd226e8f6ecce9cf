"""BagReader: read a rosbag2 MCAP bag (directory or single ``.mcap`` file), tolerant of a crash.

    with BagReader("bags/run1") as bag:
        for msg in bag.messages(topics=["/vehicle/odom"]):
            odom = bag.decode(msg)          # mcap_ros2's decoder, built from the bag's schema
            print(msg.log_time_ns, odom.pose.pose.position.x)

Messages come in log-time order across all chunks and split files (ties: file order, then write
order).  A file whose summary is intact is indexed from its summary; one without (a recording that
was killed) is scanned record by record, and everything up to its last complete chunk is read; the
damage is listed in :attr:`BagReader.problems` (one line each) rather than raised.  Anything that
leaves nothing to read - a wrong path, a directory that is no bag, a file that is no MCAP - raises
:class:`~dpm_ros.bag.errors.BagError` with a one-line message.  A missing ``metadata.yaml`` is a
problem, not an error: the ``.mcap`` files of the directory are read directly.
"""

from __future__ import annotations

import heapq
import io
import os
import struct
from collections import defaultdict
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, NamedTuple

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    Footer,
    Header,
    Message,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
)
from dpm_ros.bag.chunk import HEAD_PROBE, ChunkDamage, chunk_head, chunk_records
from dpm_ros.bag.errors import BagError
from dpm_ros.bag.metadata import (
    METADATA_FILE,
    NO_START_NS,
    ROS_DISTRO,
    BagMetadata,
    FileInfo,
    FileRepair,
    TopicInfo,
    parse_metadata,
    read_metadata,
    serialized_metadata,
    split_index,
)
from dpm_ros.bag.qos import parse_profiles
from dpm_ros.limits import MAX_EMPTY_RECORDS
from dpm_ros.userfiles import open_regular

MAGIC = b"\x89MCAP0\r\n"
_FOOTER_LEN = 1 + 8 + 20  # opcode, length, summary_start, summary_offset_start, summary_crc
NO_SUMMARY = "has no usable summary"


class BagMessage(NamedTuple):
    """One message: topic, type (``pkg/msg/Type``), times in ns, and the CDR bytes."""

    topic: str
    type: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


@dataclass(frozen=True)
class ChunkRef:
    """Where one chunk record starts in its file, and its log-time range."""

    offset: int
    length: int
    start_ns: int
    end_ns: int
    message_count: int = -1


@dataclass
class FileScan:
    """What one MCAP file holds, from its summary or a record-by-record scan."""

    path: Path
    size: int
    complete: bool = False
    profile: str = ""
    library: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    chunks: list[ChunkRef] = field(default_factory=list)
    loose: list[Message] = field(default_factory=list)  # messages outside chunks (unchunked files)
    counts: dict[int, int] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None
    metadata: list[Metadata] = field(default_factory=list)
    compression: str = ""
    problem: str = ""
    skipped: list[str] = field(default_factory=list)  # damaged chunks a repair scan stepped over
    damaged: bool = False  # data lost to damage, not just the tail of a killed recording

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    def topic_type(self, channel_id: int) -> str:
        ch = self.channels.get(channel_id)
        sc = self.schemas.get(ch.schema_id) if ch is not None else None
        return sc.name if sc is not None else ""

    def note(self, log_time: int) -> None:
        self.start_ns = log_time if self.start_ns is None else min(self.start_ns, log_time)
        self.end_ns = log_time if self.end_ns is None else max(self.end_ns, log_time)

    def info(self) -> FileInfo:
        if not self.message_count or self.start_ns is None or self.end_ns is None:
            return FileInfo(path=self.path.name)
        return FileInfo(self.path.name, self.start_ns, self.end_ns - self.start_ns, self.message_count)

    def rosbag2_metadata(self) -> BagMetadata | None:
        """The last parsable ``rosbag2`` metadata record (rosbag2 writes one at open and close)."""
        for rec in reversed(self.metadata):
            if rec.name == "rosbag2" and "serialized_metadata" in rec.metadata:
                try:
                    return parse_metadata(rec.metadata["serialized_metadata"], f"{self.path.name}: rosbag2 record")
                except BagError:
                    continue
        return None


# ---- low-level record access ----------------------------------------------------------------------
def _read_record(f: BinaryIO, limit: int) -> tuple[int, int, bytes] | None:
    """(opcode, offset, body) of the record at the current position, None at a clean end, and
    BagError(``truncated``) when the record does not fit before ``limit``."""
    offset = f.tell()
    head = f.read(9)
    if not head:
        return None
    if len(head) < 9:
        raise _Truncated(offset)
    opcode, length = struct.unpack("<BQ", head)
    if offset + 9 + length > limit:
        raise _Truncated(offset)
    body = f.read(length)
    if len(body) < length:
        raise _Truncated(offset)
    return opcode, offset, body


class _Truncated(Exception):
    def __init__(self, offset: int) -> None:
        super().__init__(offset)
        self.offset = offset


def _stream(body: bytes) -> ReadDataStream:
    return ReadDataStream(io.BytesIO(body))


def _chunk(body: bytes, where: str) -> tuple[Chunk, list[Any]]:
    """(chunk, its Schema/Channel/Message records), CRC-checked and within the limits; BagError when damaged."""
    try:
        return chunk_records(body)
    except ChunkDamage as err:
        raise BagError(f"{where}: damaged chunk ({' '.join(str(err).split())[:200]})") from None


def _chunk_records(body: bytes, where: str) -> list[Any]:
    return _chunk(body, where)[1]


def read_chunk_at(f: BinaryIO, ref: ChunkRef, where: str) -> list[Any]:
    f.seek(ref.offset)
    head = f.read(9)
    if len(head) < 9:
        raise BagError(f"{where}: chunk at byte {ref.offset} is cut off")
    opcode, length = struct.unpack("<BQ", head)
    if opcode != Opcode.CHUNK:
        raise BagError(f"{where}: no chunk at byte {ref.offset}")
    if length > os.fstat(f.fileno()).st_size - ref.offset - 9:
        raise BagError(f"{where}: chunk at byte {ref.offset} declares {length} bytes, beyond the end of the file")
    body = f.read(length)
    if len(body) < length:
        raise BagError(f"{where}: chunk at byte {ref.offset} is cut off")
    return _chunk_records(body, where)


def _open_mcap(path: Path, inside: Path | None = None) -> tuple[BinaryIO, int, Header]:
    """Open an MCAP file (a regular file; with ``inside``, not a symlink out of that folder)."""
    try:
        f = open_regular(path, BagError, inside=inside)
    except FileNotFoundError:
        raise BagError(f"{path} does not exist") from None
    except OSError as err:
        raise BagError(f"cannot open {path}: {err.strerror or err}") from None
    try:
        size = os.fstat(f.fileno()).st_size
        magic = f.read(8)
        if not magic:
            raise BagError(f"{path} is empty")
        if magic != MAGIC:
            raise BagError(f"{path} is not an MCAP file (bad magic)")
        try:
            rec = _read_record(f, size)
        except _Truncated:
            rec = None
        if rec is None or rec[0] != Opcode.HEADER:
            raise BagError(f"{path} is not an MCAP file (no header record)")
        header = Header.read(_stream(rec[2]))
        return f, size, header
    except BaseException:
        f.close()
        raise


# ---- scanning ---------------------------------------------------------------------------------------
def _scan_summary(f: BinaryIO, size: int, scan: FileScan, *, check_chunks: bool = True) -> bool:
    """Fill ``scan`` from the summary section; False when there is no usable summary (or, with
    ``check_chunks``, when an indexed chunk's head is not sound)."""
    if size < 8 + 9 + _FOOTER_LEN + 8:
        return False
    f.seek(size - 8 - _FOOTER_LEN)
    tail = f.read(_FOOTER_LEN + 8)
    if tail[-8:] != MAGIC or tail[0] != Opcode.FOOTER:
        return False
    footer = Footer.read(_stream(tail[9:9 + 20]))
    footer_start = size - 8 - _FOOTER_LEN
    if not footer.summary_start or not 8 <= footer.summary_start <= footer_start:
        return False
    f.seek(footer.summary_start)
    stats: Statistics | None = None
    metadata_indexes: list[MetadataIndex] = []
    try:
        while f.tell() < footer_start:
            rec = _read_record(f, footer_start)
            if rec is None:
                break
            opcode, _, body = rec
            s = _stream(body)
            if opcode == Opcode.SCHEMA:
                sc = Schema.read(s)
                scan.schemas[sc.id] = sc
            elif opcode == Opcode.CHANNEL:
                ch = Channel.read(s)
                scan.channels[ch.id] = ch
            elif opcode == Opcode.STATISTICS:
                stats = Statistics.read(s)
            elif opcode == Opcode.CHUNK_INDEX:
                ci = ChunkIndex.read(s)
                scan.chunks.append(ChunkRef(ci.chunk_start_offset, ci.chunk_length, ci.message_start_time,
                                            ci.message_end_time))
                scan.compression = scan.compression or ci.compression
            elif opcode == Opcode.METADATA_INDEX:
                metadata_indexes.append(MetadataIndex.read(s))
    except Exception:  # noqa: BLE001 - any oddity in the summary: fall back to a scan
        return False
    if stats is None or (stats.message_count and not scan.chunks) or (stats.channel_count and not scan.channels):
        return False
    if any(ch.schema_id and ch.schema_id not in scan.schemas for ch in scan.channels.values()):
        return False
    if check_chunks and not _chunk_heads_sound(f, size, scan):
        return False
    scan.counts = {int(k): int(v) for k, v in stats.channel_message_counts.items() if v}
    if stats.message_count:
        scan.start_ns, scan.end_ns = stats.message_start_time, stats.message_end_time
    for mi in metadata_indexes:
        try:
            f.seek(mi.offset)
            rec = _read_record(f, footer_start)
            if rec is not None and rec[0] == Opcode.METADATA:
                scan.metadata.append(Metadata.read(_stream(rec[2])))
        except Exception:  # noqa: BLE001 - metadata is optional
            continue
    scan.complete = True
    return True


def _chunk_heads_sound(f: BinaryIO, size: int, scan: FileScan) -> bool:
    """Every indexed chunk is a chunk record inside the file whose declared sizes are within the
    limits (a few bytes read per chunk).  Otherwise the file is scanned, which names the damage."""
    for ref in scan.chunks:
        f.seek(ref.offset)
        probe = f.read(9 + HEAD_PROBE)
        if len(probe) < 9:
            return False
        opcode, length = struct.unpack_from("<BQ", probe)
        if opcode != Opcode.CHUNK or length > size - ref.offset - 9:
            return False
        try:
            chunk_head(probe[9:], length)
        except ChunkDamage:
            return False
    return True


def _ends_with_magic(f: BinaryIO, size: int) -> bool:
    at = f.tell()
    f.seek(max(size - 8, 0))
    closed = size >= 16 and f.read(8) == MAGIC
    f.seek(at)
    return closed


def _scan_records(f: BinaryIO, size: int, scan: FileScan, *, keep: list[Any] | None = None,
                  skip_damaged: bool = False) -> None:
    """Walk the data section record by record from just after the header.

    Stops at DataEnd/Footer (complete), at the end of the file, or at the first truncated or
    damaged record (``scan.problem`` says which).  ``keep`` collects the intact records in order
    (chunks broken up), for rewriting a damaged file; ``skip_damaged`` steps over a damaged chunk
    whose record framing is intact (listed in ``scan.skipped``) instead of stopping there.
    """
    scan.schemas.clear()
    scan.channels.clear()
    scan.chunks.clear()
    scan.loose.clear()
    scan.counts = defaultdict(int)
    scan.metadata.clear()
    scan.start_ns = scan.end_ns = None
    f.seek(8)
    _read_record(f, size)  # header
    where = scan.path.name
    empty = 0
    while True:
        try:
            rec = _read_record(f, size)
        except _Truncated as t:
            if _ends_with_magic(f, size):  # a closed file: a record reaching past its end is damage
                scan.problem = (f"record at byte {t.offset} declares more bytes than the file holds; "
                                "the rest of the file is lost")
                scan.damaged = True
            else:
                scan.problem = (f"truncated at byte {t.offset} of {size}: the last, incomplete chunk "
                                "is lost (the recording was probably killed)")
            break
        if rec is None:
            scan.problem = "ends without a summary (the recording was probably killed)"
            break
        opcode, offset, body = rec
        if opcode in (Opcode.DATA_END, Opcode.FOOTER):
            scan.complete = True
            break
        if opcode == 0:
            scan.problem = (f"reserved opcode 0 at byte {offset} (zero-filled or garbage from there on); "
                            "the rest of the file is lost")
            scan.damaged = True
            break
        empty += not body
        if empty > MAX_EMPTY_RECORDS:
            scan.problem = (f"more than {MAX_EMPTY_RECORDS} empty records by byte {offset} (garbage); "
                            "the rest of the file is lost")
            scan.damaged = True
            break
        try:
            if opcode == Opcode.CHUNK:
                try:
                    chunk, records = _chunk(body, where)
                except BagError as err:
                    if not skip_damaged:
                        raise
                    scan.skipped.append(f"{str(err).removeprefix(where + ': ')} at byte {offset}")
                    continue
                n = 0
                for r in records:
                    if isinstance(r, Message):
                        n += 1
                        scan.counts[r.channel_id] += 1
                        scan.note(r.log_time)
                    elif isinstance(r, Schema):
                        scan.schemas[r.id] = r
                    elif isinstance(r, Channel):
                        scan.channels[r.id] = r
                scan.compression = scan.compression or chunk.compression
                if n:
                    scan.chunks.append(ChunkRef(offset, len(body) + 9, chunk.message_start_time,
                                                chunk.message_end_time, n))
                if keep is not None:
                    keep.extend(records)
            elif opcode == Opcode.SCHEMA:
                sc = Schema.read(_stream(body))
                scan.schemas[sc.id] = sc
                if keep is not None:
                    keep.append(sc)
            elif opcode == Opcode.CHANNEL:
                ch = Channel.read(_stream(body))
                scan.channels[ch.id] = ch
                if keep is not None:
                    keep.append(ch)
            elif opcode == Opcode.MESSAGE:
                msg = Message.read(_stream(body), len(body))
                scan.loose.append(msg)
                scan.counts[msg.channel_id] += 1
                scan.note(msg.log_time)
                if keep is not None:
                    keep.append(msg)
            elif opcode == Opcode.METADATA:
                md = Metadata.read(_stream(body))
                scan.metadata.append(md)
                if keep is not None:
                    keep.append(md)
        except BagError as err:
            scan.problem = f"{str(err).removeprefix(where + ': ')} at byte {offset}; the rest of the file is lost"
            scan.damaged = True
            break
        except Exception as err:  # noqa: BLE001 - a record that does not parse
            scan.problem = f"unreadable record at byte {offset} ({type(err).__name__}); the rest of the file is lost"
            scan.damaged = True
            break
    scan.counts = {k: v for k, v in scan.counts.items() if v}
    if scan.complete:  # all data intact, but no usable summary (readable; a repair adds one)
        scan.complete = False
        scan.problem = NO_SUMMARY


def scan_file(path: str | os.PathLike[str], inside: Path | None = None) -> FileScan:
    """Index one MCAP file (BagError when it is not an MCAP file at all, or not a regular file;
    with ``inside``, also when it is a symlink out of that folder)."""
    path = Path(path)
    f, size, header = _open_mcap(path, inside)
    with f:
        scan = FileScan(path=path, size=size, profile=header.profile, library=header.library)
        if not _scan_summary(f, size, scan):
            scan = FileScan(path=path, size=size, profile=header.profile, library=header.library)
            _scan_records(f, size, scan)
    return scan


def scan_directory(bag_dir: str | os.PathLike[str]) -> list[Path]:
    """The ``.mcap`` entries of a bag directory in split order (``_0``, ``_1``, ...).

    Everything named ``*.mcap`` but a directory, so that a FIFO or device there is refused by
    :func:`scan_file` (with the reason) rather than skipped in silence.
    """
    d = Path(bag_dir)
    files = [p for p in d.iterdir() if p.suffix == ".mcap" and not p.is_dir()]
    return sorted(files, key=lambda p: (split_index(p), p.name))


# ---- metadata from files ----------------------------------------------------------------------------
def metadata_from_scans(scans: Sequence[FileScan], previous: BagMetadata | None = None) -> BagMetadata:
    """BagMetadata rebuilt from what the files hold (topics from channels, counts from messages)."""
    topics: dict[str, TopicInfo] = {}
    for scan in scans:
        for cid, ch in scan.channels.items():
            t = topics.get(ch.topic)
            if t is None:
                try:
                    qos = parse_profiles(ch.metadata.get("offered_qos_profiles", ""))
                except BagError:
                    qos = []
                t = topics[ch.topic] = TopicInfo(
                    name=ch.topic, type=scan.topic_type(cid), offered_qos_profiles=qos,
                    type_description_hash=ch.metadata.get("topic_type_hash", ""),
                    serialization_format=ch.message_encoding or "cdr")
            t.message_count += scan.counts.get(cid, 0)
    files = [s.info() for s in scans]
    with_msgs = [f for f in files if f.message_count]
    start = min((f.starting_time_ns for f in with_msgs), default=NO_START_NS)
    end = max((f.starting_time_ns + f.duration_ns for f in with_msgs), default=start)
    record = next((m for s in reversed(scans) if (m := s.rosbag2_metadata()) is not None), None)
    source = previous or record
    return BagMetadata(
        topics=list(topics.values()),
        files=files,
        starting_time_ns=start,
        duration_ns=end - start if with_msgs else 0,
        message_count=sum(f.message_count for f in files),
        custom_data=dict(source.custom_data) if source else {},
        ros_distro=(source.ros_distro if source and source.ros_distro else ROS_DISTRO),
    )


def rebuild_metadata(bag_dir: str | os.PathLike[str], paths: Sequence[Path],
                     previous: BagMetadata | None = None) -> BagMetadata:
    scans = []
    for p in paths:
        try:
            scans.append(scan_file(p, Path(bag_dir)))
        except BagError:
            continue
    if not scans:
        raise BagError(f"{bag_dir}: none of its .mcap files is readable")
    return metadata_from_scans(scans, previous)


def _chunks_verify(f: BinaryIO, scan: FileScan) -> str | None:
    """None when every chunk of ``scan`` reads (CRC, limits) and the counts add up, else why not."""
    n = 0
    for ref in sorted(scan.chunks, key=lambda r: r.offset):
        try:
            n += sum(isinstance(r, Message) for r in read_chunk_at(f, ref, scan.path.name))
        except BagError as err:
            return str(err)
    if n != scan.message_count:
        return f"{scan.path.name}: its chunks hold {n} messages, its summary says {scan.message_count}"
    return None


def _verify_rewrite(tmp: Path, path: Path, kept: int) -> None:
    """Read the rewritten file back before it replaces the original: summary, every chunk, the count."""
    try:
        f, size, _ = _open_mcap(tmp)
        with f:
            scan = FileScan(path=tmp, size=size)
            why = (_chunks_verify(f, scan) if _scan_summary(f, size, scan) else "it has no summary")
    except BagError as err:
        why = str(err)
    if why is None and scan.message_count != kept:
        why = f"it holds {scan.message_count} messages, {kept} were written"
    if why is not None:
        raise BagError(f"{path}: the repaired file does not read back ({why}); the original is left as it was")


def recover_file(path: str | os.PathLike[str]) -> FileRepair | None:
    """Rewrite a damaged or summary-less MCAP file from its intact records; None when it is fine.

    Returns a :class:`~dpm_ros.bag.metadata.FileRepair`.  The new file is written next to the old
    one and renamed over it only when complete.
    """
    from mcap.writer import CompressionType, Writer

    from dpm_ros.bag.writer import DEFAULT_CHUNK_SIZE, _Sink

    path = Path(path)
    f, size, header = _open_mcap(path, path.parent)
    with f:
        scan = FileScan(path=path, size=size, profile=header.profile, library=header.library)
        summary = _scan_summary(f, size, scan, check_chunks=False)  # every chunk is read next
        if summary and _chunks_verify(f, scan) is None:
            return None
        # a sound summary lists every schema and channel: the messages of later chunks are kept
        # even when the chunk that first defined their channel is the damaged one
        records: list[Any] = [*scan.schemas.values(), *scan.channels.values()] if summary else []
        scan = FileScan(path=path, size=size, profile=header.profile, library=header.library)
        _scan_records(f, size, scan, keep=records, skip_damaged=True)
    tmp = path.with_name(f".{path.name}.repair")
    if tmp.exists():
        tmp.unlink()
    compression = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}.get(scan.compression,
                                                                               CompressionType.NONE)
    sink = _Sink(tmp)
    try:
        w = Writer(sink, chunk_size=DEFAULT_CHUNK_SIZE, compression=compression, enable_crcs=True)
        w.start(profile=header.profile, library=header.library)
        schema_map: dict[int, int] = {}
        channel_map: dict[int, int] = {}
        kept = 0
        for r in records:
            if isinstance(r, Schema):
                if r.id not in schema_map:
                    schema_map[r.id] = w.register_schema(r.name, r.encoding, r.data)
            elif isinstance(r, Channel):
                if r.id not in channel_map:
                    channel_map[r.id] = w.register_channel(r.topic, r.message_encoding,
                                                           schema_map.get(r.schema_id, 0), dict(r.metadata))
            elif isinstance(r, Message):
                if r.channel_id in channel_map:
                    w.add_message(channel_map[r.channel_id], r.log_time, r.data, r.publish_time, r.sequence)
                    kept += 1
            elif isinstance(r, Metadata):
                w.add_metadata(r.name, dict(r.metadata))
        w.finish()
        sink.close()
        _verify_rewrite(tmp, path, kept)
    except BaseException:
        sink.close()
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, path)
    dropped = "; ".join(scan.skipped + ([scan.problem] if scan.problem and scan.problem != NO_SUMMARY else []))
    return FileRepair(path=path, messages_kept=kept, chunks_kept=len(scan.chunks) + (1 if scan.loose else 0),
                      dropped=dropped)


# ---- the reader -------------------------------------------------------------------------------------
class BagReader:
    """Reads a bag directory (``metadata.yaml`` + ``.mcap`` files) or one ``.mcap`` file.

    A context manager; every accessor raises BagError while the reader is not open.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self._open = False
        self._scans: list[FileScan] = []
        self._metadata: BagMetadata | None = None
        self._from_yaml = False
        self._problems: list[str] = []
        self._topics: dict[str, TopicInfo] = {}
        self._schemas: dict[str, Schema] = {}
        self._decoders: dict[str, Any] = {}
        self._handles: dict[int, BinaryIO] = {}
        self._damage: list[str] = []

    # ---- lifetime -----------------------------------------------------------------------------
    def open(self) -> BagReader:
        path = self.path
        if not path.exists():
            raise BagError(f"no bag at {path}: no such file or directory")
        if not path.is_dir():  # a file: regular or not (a FIFO .mcap is refused by scan_file)
            if path.name == METADATA_FILE:
                path = self.path = path.parent
            elif path.suffix == ".mcap":
                self._scans = [scan_file(path)]
                self._bag_dir = path.parent
                self._finish_open(None)
                return self
            else:
                raise BagError(f"{path} is not a bag (expected a bag directory or an .mcap file)")
        self._bag_dir = path
        meta: BagMetadata | None = None
        if (path / METADATA_FILE).exists():
            meta = read_metadata(path)
            files = [path / Path(p).name for p in meta.relative_file_paths]
            missing = [p for p in files if not os.path.lexists(p)]
            for p in missing:
                self._problems.append(f"{p.name}, listed in {METADATA_FILE}, is missing")
            files = [p for p in files if os.path.lexists(p)]
            if not files:
                raise BagError(f"{path}: none of the files listed in {METADATA_FILE} exists")
        else:
            files = scan_directory(path)
            if not files:
                raise BagError(f"{path} is not a bag: no {METADATA_FILE} and no .mcap files")
            self._problems.append(f"{path} has no {METADATA_FILE} (was the recording killed?); "
                                  f"reading its .mcap files directly; `dpm-ros bag repair {path}` rebuilds it")
        errors = []
        for p in files:
            try:
                self._scans.append(scan_file(p, path))
            except BagError as err:
                errors.append(str(err))
        if not self._scans:
            raise BagError(errors[0] if len(errors) == 1 else f"{path}: no readable .mcap file ({errors[0]})")
        self._problems.extend(errors)
        self._damage.extend(errors)
        self._finish_open(meta)
        return self

    def _finish_open(self, meta: BagMetadata | None) -> None:
        for scan in self._scans:
            if scan.problem == NO_SUMMARY:
                self._problems.append(f"{scan.path.name} has no summary (the recording was probably "
                                      f"killed) but all its data is intact; `dpm-ros bag repair "
                                      f"{self._bag_dir}` adds it")
            elif scan.problem:
                self._problems.append(f"{scan.path.name} is damaged: {scan.problem}; "
                                      f"{scan.message_count} messages are readable; "
                                      f"`dpm-ros bag repair {self._bag_dir}` keeps them and fixes the file")
                if scan.damaged:
                    self._damage.append(self._problems[-1])
            if scan.profile != "ros2":
                self._problems.append(f"{scan.path.name}: MCAP profile is {scan.profile!r}, not 'ros2'")
        rebuilt = metadata_from_scans(self._scans, meta)
        if meta is not None:
            self._from_yaml = True
            counted = rebuilt.message_count
            if meta.message_count != counted and not any("damaged" in p or "missing" in p for p in self._problems):
                self._problems.append(f"{METADATA_FILE} lists {meta.message_count} messages but the files "
                                      f"hold {counted}; `dpm-ros bag repair {self._bag_dir}` rebuilds it")
            # QoS and hashes from metadata.yaml, counts from what is actually readable
            by_name = {t.name: t for t in meta.topics}
            for t in rebuilt.topics:
                known = by_name.get(t.name)
                if known is not None:
                    t.offered_qos_profiles = t.offered_qos_profiles or list(known.offered_qos_profiles)
                    t.type_description_hash = t.type_description_hash or known.type_description_hash
                    t.type = t.type or known.type
        self._metadata = meta if meta is not None else rebuilt
        self._readable = rebuilt
        self._topics = {t.name: t for t in rebuilt.topics}
        for scan in self._scans:
            for ch in scan.channels.values():
                sc = scan.schemas.get(ch.schema_id)
                if sc is not None and ch.topic not in self._schemas:
                    self._schemas[ch.topic] = sc
        self._open = True

    def close(self) -> None:
        for h in self._handles.values():
            h.close()
        self._handles.clear()
        self._open = False

    def __enter__(self) -> BagReader:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _check(self) -> None:
        if not self._open:
            raise BagError(f"bag reader for {self.path} is not open")

    # ---- what the bag holds -------------------------------------------------------------------
    @property
    def metadata(self) -> BagMetadata:
        """``metadata.yaml`` as written, or (without one) rebuilt from the files."""
        self._check()
        assert self._metadata is not None
        return self._metadata

    @property
    def readable(self) -> BagMetadata:
        """Metadata of what the files actually hold (counts of the readable messages)."""
        self._check()
        return self._readable

    @property
    def has_metadata_file(self) -> bool:
        self._check()
        return self._from_yaml

    @property
    def problems(self) -> list[str]:
        """One line per problem found (truncated file, missing metadata.yaml ...); empty when sound."""
        self._check()
        return list(self._problems)

    @property
    def damage(self) -> list[str]:
        """The problems of files that lost data to damage (a damaged chunk, garbage, a file that is
        not MCAP) rather than to a killed recording's missing tail or summary; empty when none."""
        self._check()
        return list(self._damage)

    @property
    def files(self) -> list[Path]:
        self._check()
        return [s.path for s in self._scans]

    @property
    def scans(self) -> list[FileScan]:
        self._check()
        return list(self._scans)

    def topics(self) -> dict[str, TopicInfo]:
        """Topic name -> TopicInfo (type, offered QoS, type hash, readable message count)."""
        self._check()
        return dict(self._topics)

    @property
    def message_count(self) -> int:
        self._check()
        return self._readable.message_count

    def schema(self, topic: str) -> Schema:
        """The MCAP schema record of ``topic`` (name, encoding, data)."""
        self._check()
        sc = self._schemas.get(topic)
        if sc is None:
            if topic not in self._topics:
                raise BagError(f"topic {topic} is not in {self.path}")
            raise BagError(f"topic {topic} has no schema in {self.path}; it cannot be decoded")
        return sc

    # ---- messages -----------------------------------------------------------------------------
    def _handle(self, index: int) -> BinaryIO:
        h = self._handles.get(index)
        if h is None:
            try:
                h = self._handles[index] = open_regular(self._scans[index].path, BagError)
            except OSError as err:
                raise BagError(f"cannot open {self._scans[index].path}: {err.strerror or err}") from None
        return h

    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None,
                 stop_ns: int | None = None) -> Iterator[BagMessage]:
        """Messages of ``topics`` (default all) with ``start_ns <= log_time < stop_ns``, in log-time order."""
        self._check()
        wanted = None if topics is None else set(topics)
        if wanted is not None:
            unknown = sorted(wanted - set(self._topics))
            if unknown:
                raise BagError(f"topic {unknown[0]} is not in {self.path} (it has: "
                               f"{', '.join(sorted(self._topics)) or 'no topics'})")
        lo = -1 if start_ns is None else int(start_ns)
        hi = 2**64 if stop_ns is None else int(stop_ns)
        channel_topic: dict[tuple[int, int], tuple[str, str]] = {}
        for i, scan in enumerate(self._scans):
            for cid, ch in scan.channels.items():
                if wanted is None or ch.topic in wanted:
                    channel_topic[(i, cid)] = (ch.topic, scan.topic_type(cid))
        sources: list[tuple[int, int, int, int, ChunkRef | None]] = []  # (start, file, order, end, ref)
        for i, scan in enumerate(self._scans):
            for k, ref in enumerate(sorted(scan.chunks, key=lambda r: r.offset)):
                if ref.end_ns < lo or ref.start_ns >= hi:
                    continue
                sources.append((ref.start_ns, i, k, ref.end_ns, ref))
            if scan.loose:
                sources.append((min(m.log_time for m in scan.loose), i, -1, 0, None))
        sources.sort(key=lambda s: (s[0], s[1], s[2]))
        heap: list[tuple[int, int, int, int, BagMessage]] = []
        next_src = 0
        while next_src < len(sources) or heap:
            while next_src < len(sources) and (not heap or sources[next_src][0] <= heap[0][0]):
                _, i, k, _, ref = sources[next_src]
                next_src += 1
                if ref is None:
                    records = self._scans[i].loose
                else:
                    records = read_chunk_at(self._handle(i), ref, self._scans[i].path.name)
                pos = 0
                for r in records:
                    if not isinstance(r, Message) or not lo <= r.log_time < hi:
                        continue
                    tt = channel_topic.get((i, r.channel_id))
                    if tt is None:
                        continue
                    pos += 1
                    heapq.heappush(heap, (r.log_time, i, k, pos,
                                          BagMessage(tt[0], tt[1], r.log_time, r.publish_time, r.data)))
            if heap:
                yield heapq.heappop(heap)[4]

    # ---- decoding -----------------------------------------------------------------------------
    def decode(self, message: BagMessage | str, data: bytes | None = None) -> Any:
        """Decode a message (or ``(topic, cdr_bytes)``) with mcap_ros2 from the bag's own schema;
        works without the type being installed.  BagError when the schema cannot decode it."""
        self._check()
        if isinstance(message, BagMessage):
            topic, payload = message.topic, message.data
        else:
            if data is None:
                raise BagError("decode(topic, data) needs the message bytes")
            topic, payload = message, data
        decoder = self._decoders.get(topic)
        if decoder is None:
            decoder = self._decoders[topic] = self._make_decoder(topic)
        try:
            return decoder(payload)
        except Exception as err:  # noqa: BLE001 - struct/index errors of a payload that does not fit
            raise BagError(f"cannot decode a message of {topic} as {self._topics[topic].type}: "
                           f"{type(err).__name__}: {' '.join(str(err).split())[:160]}") from None

    def _make_decoder(self, topic: str) -> Any:
        from mcap_ros2.decoder import DecoderFactory

        sc = self.schema(topic)
        ch_encoding = self._topics[topic].serialization_format
        if sc.encoding != "ros2msg":
            raise BagError(f"topic {topic}: schema encoding {sc.encoding!r} is not supported (ros2msg only)")
        try:
            decoder = DecoderFactory().decoder_for(ch_encoding, sc)
        except Exception as err:  # noqa: BLE001 - mcap_ros2 raises several types on bad schema text
            raise BagError(f"topic {topic}: the schema of {sc.name} cannot be parsed: "
                           f"{' '.join(str(err).split())[:160]}") from None
        if decoder is None:
            raise BagError(f"topic {topic}: message encoding {ch_encoding!r} is not supported (cdr only)")
        return decoder

    def __repr__(self) -> str:
        state = "open" if self._open else "closed"
        return f"BagReader({str(self.path)!r}, {state})"


def open_bag(path: str | os.PathLike[str]) -> BagReader:
    """Open a bag for reading (the reader must be closed; prefer ``with BagReader(path) as bag``)."""
    return BagReader(path).open()


__all__ = ["BagMessage", "BagReader", "ChunkRef", "FileScan", "open_bag", "rebuild_metadata",
           "recover_file", "scan_directory", "scan_file", "serialized_metadata"]
