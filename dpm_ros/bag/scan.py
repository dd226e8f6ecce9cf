"""The records scan of a bag's MCAP files: what each file holds, from its summary or record by record.

The lowest layer of ``bag/`` above the formats (metadata, QoS, chunk): :class:`FileScan` per file,
chunk access by offset, a killed file scanned up to its last complete record, and the
``metadata.yaml`` a directory's files add up to.  The reader and the repair both stand on it.
"""


from __future__ import annotations

import io
import os
import struct
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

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
    NO_START_NS,
    ROS_DISTRO,
    BagMetadata,
    FileInfo,
    TopicInfo,
    parse_metadata,
    split_index,
)
from dpm_ros.bag.qos import parse_profiles
from dpm_ros.limits import MAX_EMPTY_RECORDS
from dpm_ros.userfiles import open_regular

MAGIC = b"\x89MCAP0\r\n"
_FOOTER_LEN = 1 + 8 + 20  # opcode, length, summary_start, summary_offset_start, summary_crc
NO_SUMMARY = "has no usable summary"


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


def open_mcap(path: Path, inside: Path | None = None) -> tuple[BinaryIO, int, Header]:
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
def scan_summary(f: BinaryIO, size: int, scan: FileScan, *, check_chunks: bool = True) -> bool:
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


def scan_records(f: BinaryIO, size: int, scan: FileScan, *, keep: list[Any] | None = None,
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
    f, size, header = open_mcap(path, inside)
    with f:
        scan = FileScan(path=path, size=size, profile=header.profile, library=header.library)
        if not scan_summary(f, size, scan):
            scan = FileScan(path=path, size=size, profile=header.profile, library=header.library)
            scan_records(f, size, scan)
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
