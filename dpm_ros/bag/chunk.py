"""Decode one MCAP chunk record with bounds: what a hostile or damaged chunk declares is checked first.

``mcap.stream_reader.breakup_chunk`` trusts the chunk: zstd allocates whatever the frame declares
(2⁶² bytes: ``MemoryError``), a small zstd frame inflates to gigabytes of zeros, and its record
loop then walks them nine bytes at a time (a hang).  Here the declared uncompressed size is capped
(:data:`~dpm_ros.limits.MAX_CHUNK_UNCOMPRESSED`) and bounded by the compressed size
(:data:`~dpm_ros.limits.MAX_COMPRESSION_RATIO`), decompression stops at the declared size, and the
records are walked with each one's length checked against what is left; opcode 0 and floods of
empty records count as damage.  The records themselves are parsed by ``mcap``'s record classes.
"""

from __future__ import annotations

import io
import struct
import zlib
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, Schema

from dpm_ros.limits import MAX_CHUNK_UNCOMPRESSED, MAX_COMPRESSION_RATIO, MAX_EMPTY_RECORDS, RATIO_FLOOR_BYTES

_MESSAGE_HEAD = 2 + 4 + 8 + 8  # channel id, sequence, log time, publish time


class ChunkDamage(Exception):
    """Why a chunk cannot be read (short text; the caller adds file and offset)."""


def _stream(body: bytes | memoryview) -> ReadDataStream:
    return ReadDataStream(io.BytesIO(body))


def allowed_uncompressed(compressed: int) -> int:
    """The largest uncompressed size a chunk of ``compressed`` bytes may declare."""
    return min(MAX_CHUNK_UNCOMPRESSED, max(RATIO_FLOOR_BYTES, MAX_COMPRESSION_RATIO * compressed))


def _decompress(chunk: Chunk) -> bytes:
    size = chunk.uncompressed_size  # within the limits: checked by chunk_head
    if chunk.compression == "":
        return chunk.data
    if chunk.compression == "zstd":
        import zstandard

        reader = zstandard.ZstdDecompressor().stream_reader(io.BytesIO(chunk.data), read_across_frames=True)
        data = reader.read(size + 1)
    elif chunk.compression == "lz4":
        import lz4.frame

        data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=size + 1)
    else:
        raise ChunkDamage(f"unknown compression {chunk.compression[:20]!r}")
    if len(data) != size:
        raise ChunkDamage(f"decompresses to {'more than ' if len(data) > size else ''}"
                          f"{min(len(data), size)} bytes, not the declared {size}")
    return data


#: Bytes of a chunk body that always hold its head (times, sizes, CRC, a compression name of up to 16 bytes).
HEAD_PROBE = 8 + 8 + 8 + 4 + 4 + 16 + 8


def chunk_head(body: bytes, body_length: int) -> tuple[Chunk, int, int]:
    """The chunk's head as a Chunk without data, where its data starts and its length; checked against the
    limits and against ``body_length`` (the record's length); :class:`ChunkDamage` otherwise.
    ``body`` may be just the first :data:`HEAD_PROBE` bytes: the summary check reads no more."""
    try:
        head = _stream(body)
        start, end, size, crc = head.read8(), head.read8(), head.read8(), head.read4()
        compression = head.read_prefixed_string()
        data_length = head.read8()
    except Exception as err:  # noqa: BLE001 - EndOfFile, UnicodeDecodeError: a cut or garbled header
        raise ChunkDamage(f"unreadable chunk header ({type(err).__name__})") from None
    if size > MAX_CHUNK_UNCOMPRESSED:
        raise ChunkDamage(f"declares {size} bytes uncompressed, more than the {MAX_CHUNK_UNCOMPRESSED} "
                          "a chunk may have")
    if data_length > body_length - head.count:
        raise ChunkDamage(f"declares {data_length} bytes of data, {body_length - head.count} present")
    if compression == "" and data_length != size:
        raise ChunkDamage(f"uncompressed chunk holds {data_length} bytes, declares {size}")
    if compression and size > allowed_uncompressed(data_length):
        raise ChunkDamage(f"declares {size} bytes uncompressed from {data_length} compressed "
                          f"(more than {allowed_uncompressed(data_length)} allowed: a decompression bomb?)")
    return Chunk(compression=compression, data=b"", message_start_time=start, message_end_time=end,
                 uncompressed_crc=crc, uncompressed_size=size), head.count, data_length


def chunk_records(body: bytes) -> tuple[Chunk, list[Any]]:
    """(the chunk record, its Schema/Channel/Message records) from a chunk record's body;
    :class:`ChunkDamage` for anything that is not an intact chunk within the limits."""
    head, at, length = chunk_head(body, len(body))
    chunk = Chunk(compression=head.compression, data=bytes(memoryview(body)[at:at + length]),
                  message_start_time=head.message_start_time, message_end_time=head.message_end_time,
                  uncompressed_crc=head.uncompressed_crc, uncompressed_size=head.uncompressed_size)
    try:
        data = _decompress(chunk)
    except ChunkDamage:
        raise
    except Exception as err:  # noqa: BLE001 - zstd/lz4 errors: damaged compressed data
        raise ChunkDamage(f"cannot decompress ({' '.join(str(err).split())[:80] or type(err).__name__})") from None
    crc = chunk.uncompressed_crc
    if crc and zlib.crc32(data) != crc:
        raise ChunkDamage(f"CRC mismatch (expected {crc:#010x}, got {zlib.crc32(data):#010x})")
    return chunk, records_of(data)


def records_of(data: bytes) -> list[Any]:
    """The Schema/Channel/Message records of a chunk's uncompressed bytes (others skipped)."""
    view = memoryview(data)
    out: list[Any] = []
    pos, empty = 0, 0
    while pos < len(data):
        if len(data) - pos < 9:
            raise ChunkDamage(f"{len(data) - pos} stray bytes at the end of the chunk data")
        opcode, length = struct.unpack_from("<BQ", data, pos)
        if opcode == 0:
            raise ChunkDamage(f"reserved opcode 0 at byte {pos} of the chunk data (zero-filled?)")
        if length > len(data) - pos - 9:
            raise ChunkDamage(f"record at byte {pos} of the chunk data declares {length} bytes, "
                              f"{len(data) - pos - 9} left")
        body = view[pos + 9:pos + 9 + length]
        pos += 9 + length
        if length == 0:
            empty += 1
            if empty > MAX_EMPTY_RECORDS:
                raise ChunkDamage(f"more than {MAX_EMPTY_RECORDS} empty records (garbage data)")
            continue
        try:
            if opcode == Opcode.MESSAGE:
                if length < _MESSAGE_HEAD:
                    raise ChunkDamage(f"message record of {length} bytes, less than its {_MESSAGE_HEAD}-byte head")
                out.append(Message.read(_stream(body), length))
            elif opcode == Opcode.SCHEMA:
                out.append(Schema.read(_stream(body)))
            elif opcode == Opcode.CHANNEL:
                out.append(Channel.read(_stream(body)))
        except ChunkDamage:
            raise
        except Exception as err:  # noqa: BLE001 - EndOfFile, UnicodeDecodeError, JSON: a garbled record
            raise ChunkDamage(f"unreadable record {opcode:#04x} ({type(err).__name__})") from None
    return out
