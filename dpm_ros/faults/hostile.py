"""Hostile inputs an attacker (or a broken disk) hands the readers: bags and model files.

Each builder writes into a folder of the caller's and returns the path to give a command.  They
start from real files (a sample bag recorded by ``dpm-ros collect``, the shipped DPM) and change
exactly one thing, so a reader that refuses them refuses the attack and nothing else.  Used by
``dpm-ros bench faults`` and by the reader tests.
"""

from __future__ import annotations

import os
import shutil
import struct
from pathlib import Path

CHUNK = 0x06          # MCAP chunk opcode
GIB = 1 << 30


def sample_bag() -> Path:
    """A small real bag recorded by ``dpm-ros collect`` (bags/sample of a source checkout)."""
    bag = Path(__file__).resolve().parents[2] / "bags" / "sample" / "000_zigzag_mu0.60"
    if not (bag / "metadata.yaml").is_file():
        raise FileNotFoundError(f"the sample bag {bag} is missing (hostile files are built from a source checkout)")
    return bag


def copy_bag(dst: Path) -> tuple[Path, Path]:
    """A copy of the sample bag at ``dst``: (bag folder, its .mcap)."""
    shutil.copytree(sample_bag(), dst)
    return dst, next(dst.glob("*.mcap"))


def records(data: bytes) -> list[tuple[int, int, int]]:
    """(opcode, offset, length) of the top-level MCAP records after the magic."""
    out, off = [], 8
    while off + 9 <= len(data):
        op, length = struct.unpack_from("<BQ", data, off)
        out.append((op, off, length))
        off += 9 + length
    return out


def chunks(data: bytes) -> list[tuple[int, int]]:
    return [(off, length) for op, off, length in records(data) if op == CHUNK]


def zstd_zeros(mib: int) -> bytes:
    """A zstd stream (no content size in its header) of ``mib`` MiB of zero bytes: ~30 bytes per MiB."""
    import zstandard

    co = zstandard.ZstdCompressor(level=3).compressobj()
    block = bytes(1 << 20)
    return b"".join([co.compress(block) for _ in range(mib)] + [co.flush()])


def chunk_bomb_bag(dst: Path, declared: int = 8 * GIB, inflated_mib: int = 512) -> Path:
    """The issue's 16 kB bag: its first chunk is zstd of ``inflated_mib`` MiB of zeros (zero-length
    records once inflated) declaring ``declared`` bytes; the file ends there (no summary)."""
    bag, mcap = copy_bag(dst)
    data = mcap.read_bytes()
    off, _ = chunks(data)[0]
    start, end = struct.unpack_from("<QQ", data, off + 9)
    payload = zstd_zeros(inflated_mib)
    body = struct.pack("<QQQI", start, end, declared, 0) + struct.pack("<I", 4) + b"zstd"
    body += struct.pack("<Q", len(payload)) + payload
    mcap.write_bytes(data[:off] + struct.pack("<BQ", CHUNK, len(body)) + body)
    return bag


def zstd_bag(dst: Path) -> tuple[Path, Path]:
    """The sample bag rewritten with zstd chunks of 64 KiB (the sample's own chunks are uncompressed)."""
    from dpm_ros.bag import BagReader, BagWriter

    with BagReader(sample_bag()) as src, BagWriter(dst, compression="zstd", chunk_size=64 << 10) as w:
        for t in src.topics().values():
            w.add_topic(t.name, t.type, t.offered_qos_profiles, t.type_description_hash,
                        src.schema(t.name).data.decode())
        for m in src.messages():
            w.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
    return dst, next(dst.glob("*.mcap"))


def declared_size_bag(dst: Path, declared: int = 1 << 62) -> Path:
    """A zstd bag (summary intact) whose first chunk declares ``declared`` bytes uncompressed."""
    bag, mcap = zstd_bag(dst)
    data = bytearray(mcap.read_bytes())
    off, _ = chunks(bytes(data))[0]
    struct.pack_into("<Q", data, off + 9 + 16, declared)
    mcap.write_bytes(bytes(data))
    return bag


def long_record_bag(dst: Path, declared: int = 1 << 62) -> Path:
    """The sample bag (summary intact) whose first chunk *record* declares ``declared`` bytes."""
    bag, mcap = copy_bag(dst)
    data = bytearray(mcap.read_bytes())
    off, _ = chunks(bytes(data))[0]
    struct.pack_into("<Q", data, off + 1, declared)
    mcap.write_bytes(bytes(data))
    return bag


def corrupt_chunk_bag(dst: Path) -> Path:
    """The sample bag with 64 bytes in the middle of its largest chunk's compressed data flipped."""
    bag, mcap = copy_bag(dst)
    data = bytearray(mcap.read_bytes())
    off, length = max(chunks(bytes(data)), key=lambda c: c[1])
    mid = off + 9 + length // 2
    data[mid:mid + 64] = bytes(b ^ 0x5A for b in data[mid:mid + 64])
    mcap.write_bytes(bytes(data))
    return bag


def yaml_alias_bag(dst: Path, levels: int = 9) -> Path:
    """The sample bag whose metadata.yaml has a 'billion laughs' of aliases in custom_data."""
    bag, _ = copy_bag(dst)
    meta = bag / "metadata.yaml"
    lines = ["  custom_data:", "    a0: &a0 [" + ", ".join(['"lol"'] * 9) + "]"]
    lines += [f"    a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, levels + 1)]
    text = "\n".join(ln for ln in meta.read_text().splitlines() if not ln.strip().startswith("custom_data:"))
    meta.write_text(text + "\n" + "\n".join(lines) + "\n")
    return bag


def fifo_bag(dst: Path) -> Path:
    """The sample bag whose .mcap is a named pipe nobody writes to."""
    bag, mcap = copy_bag(dst)
    mcap.unlink()
    os.mkfifo(mcap)
    return bag


def urandom_link_bag(dst: Path) -> Path:
    """The sample bag whose .mcap is a symlink to /dev/urandom."""
    bag, mcap = copy_bag(dst)
    mcap.unlink()
    mcap.symlink_to("/dev/urandom")
    return bag


# ---- model files ------------------------------------------------------------------------------------
def shipped_model(kind: str = "dpm") -> Path:
    from dpm_ros.models.defaults import default_model_path

    return default_model_path(kind)


def rewrite_config(dst: Path, src: Path | None = None, **changes) -> Path:
    """The shipped DPM with config fields changed and the checksum recomputed as models/io.py forms
    it (SHA-256 over the config JSON and the tensors): a checksum is no authentication."""
    import torch

    from dpm_ros.models.io import _checksum

    payload = torch.load(src or shipped_model(), map_location="cpu", weights_only=True)
    payload["config"] = {**payload["config"], **changes}
    payload["checksum"] = _checksum(payload["config"], payload["state_dict"])
    torch.save(payload, dst)
    return dst


def truncated_model(dst: Path) -> Path:
    data = shipped_model().read_bytes()
    dst.write_bytes(data[: len(data) // 2])
    return dst


def huge_hidden_model(dst: Path) -> Path:
    """The shipped DPM with ``hidden: [60000, 60000]`` (weights unchanged, checksum recomputed)."""
    return rewrite_config(dst, hidden=[60000, 60000])


def huge_history_model(dst: Path) -> Path:
    """The shipped DPM with ``history: 10**7``."""
    return rewrite_config(dst, history=10 ** 7)
