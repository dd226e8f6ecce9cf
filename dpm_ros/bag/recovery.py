"""Repair of a bag whose recording was killed: rewrite damaged files from their intact records.

Above the scan and the reader (it reads every repaired file back); the writer's unbuffered
:class:`~dpm_ros.bag.sink.Sink` writes the new files.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

from mcap.records import Channel, Message, Metadata, Schema
from mcap.writer import CompressionType, Writer

from dpm_ros.bag.errors import BagError
from dpm_ros.bag.metadata import (
    METADATA_FILE,
    BagMetadata,
    read_metadata,
    write_metadata,
)
from dpm_ros.bag.reader import BagReader
from dpm_ros.bag.scan import (
    NO_SUMMARY,
    FileScan,
    open_mcap,
    read_chunk_at,
    rebuild_metadata,
    scan_directory,
    scan_records,
    scan_summary,
)
from dpm_ros.bag.sink import DEFAULT_CHUNK_SIZE, Sink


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
        f, size, _ = open_mcap(tmp)
        with f:
            scan = FileScan(path=tmp, size=size)
            why = (_chunks_verify(f, scan) if scan_summary(f, size, scan) else "it has no summary")
    except BagError as err:
        why = str(err)
    if why is None and scan.message_count != kept:
        why = f"it holds {scan.message_count} messages, {kept} were written"
    if why is not None:
        raise BagError(f"{path}: the repaired file does not read back ({why}); the original is left as it was")


def recover_file(path: str | os.PathLike[str]) -> FileRepair | None:
    """Rewrite a damaged or summary-less MCAP file from its intact records; None when it is fine.

    Returns a :class:`FileRepair`.  The new file is written next to the old
    one and renamed over it only when complete.
    """
    path = Path(path)
    f, size, header = open_mcap(path, path.parent)
    with f:
        scan = FileScan(path=path, size=size, profile=header.profile, library=header.library)
        summary = scan_summary(f, size, scan, check_chunks=False)  # every chunk is read next
        if summary and _chunks_verify(f, scan) is None:
            return None
        # a sound summary lists every schema and channel: the messages of later chunks are kept
        # even when the chunk that first defined their channel is the damaged one
        records: list[Any] = [*scan.schemas.values(), *scan.channels.values()] if summary else []
        scan = FileScan(path=path, size=size, profile=header.profile, library=header.library)
        scan_records(f, size, scan, keep=records, skip_damaged=True)
    tmp = path.with_name(f".{path.name}.repair")
    if tmp.exists():
        tmp.unlink()
    compression = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}.get(scan.compression,
                                                                               CompressionType.NONE)
    sink = Sink(tmp)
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


def repair(bag_dir: str | os.PathLike[str]) -> RepairReport:
    """Make a bag whose recording was killed readable again.

    Every ``.mcap`` file without a valid summary, or with a chunk that does not read (CRC, limits),
    is rewritten from its intact records (a truncated last chunk and damaged chunks are dropped and
    reported); the new file is read back in full before it replaces the old one.  Then
    ``metadata.yaml`` is rebuilt from the files, and the bag must open without a problem.  A bag
    that needs nothing is left alone apart from a fresh ``metadata.yaml``.
    """
    bag_dir = Path(bag_dir)
    if not bag_dir.exists():
        raise BagError(f"no bag at {bag_dir}: no such directory")
    if not bag_dir.is_dir():
        raise BagError(f"{bag_dir} is not a bag directory")
    paths = scan_directory(bag_dir)
    if not paths:
        raise BagError(f"{bag_dir} is not a bag: it holds no .mcap files")
    old: BagMetadata | None = None
    try:
        old = read_metadata(bag_dir)
    except BagError:
        old = None
    report = RepairReport(bag_dir=bag_dir)
    for path in paths:
        result = recover_file(path)
        if result is not None:
            report.rewritten.append(result)
    meta = rebuild_metadata(bag_dir, paths, previous=old)
    write_metadata(bag_dir, meta)
    report.metadata = meta
    _check_repaired(bag_dir)
    return report


def _check_repaired(bag_dir: Path) -> None:
    """A repair only reports success on a bag that now opens without a problem."""
    with BagReader(bag_dir) as bag:
        damaged = [f"{s.path.name}: {s.problem}" for s in bag.scans if s.problem]
    if damaged:
        raise BagError(f"{bag_dir}: still damaged after the repair: {damaged[0]}")


@dataclass
class FileRepair:
    """What :func:`repair` did to one file."""

    path: Path
    messages_kept: int
    chunks_kept: int
    dropped: str  # why the tail was dropped ("" when the file only lacked its summary)


@dataclass
class RepairReport:
    bag_dir: Path
    rewritten: list[FileRepair] = field(default_factory=list)
    metadata: BagMetadata | None = None

    def lines(self) -> list[str]:
        out = []
        for r in self.rewritten:
            tail = f"; dropped {r.dropped}" if r.dropped else ""
            out.append(f"{r.path.name}: rewritten with {r.messages_kept} messages in "
                       f"{r.chunks_kept} chunks{tail}")
        if self.metadata is not None:
            m = self.metadata
            out.append(f"{self.bag_dir / METADATA_FILE}: {m.message_count} messages, "
                       f"{len(m.topics)} topics, {len(m.files)} files")
        return out
