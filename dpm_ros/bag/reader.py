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
import os
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, BinaryIO, NamedTuple

from mcap.records import (
    Message,
    Schema,
)

from dpm_ros.bag.errors import BagError
from dpm_ros.bag.metadata import (
    METADATA_FILE,
    BagMetadata,
    TopicInfo,
    read_metadata,
)
from dpm_ros.bag.scan import (
    NO_SUMMARY,
    ChunkRef,
    FileScan,
    metadata_from_scans,
    read_chunk_at,
    scan_directory,
    scan_file,
)
from dpm_ros.userfiles import open_regular


class BagMessage(NamedTuple):
    """One message: topic, type (``pkg/msg/Type``), times in ns, and the CDR bytes."""

    topic: str
    type: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes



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


__all__ = ["BagMessage", "BagReader", "open_bag"]
