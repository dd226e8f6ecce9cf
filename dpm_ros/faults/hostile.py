"""Hostile inputs an attacker (or a broken disk) hands the readers: bags and model files.

Each builder writes into a folder of the caller's and returns the path to give a command.  They
start from real files (a small recorded bag, the shipped model) and change exactly one thing, so a
reader that refuses them refuses the attack and nothing else.  Used by ``dpm-ros bench faults`` and
by the tests.
"""

from __future__ import annotations

import os
import shutil
import struct
from pathlib import Path

CHUNK, HEADER_LEN = 0x06, 9                 # MCAP chunk opcode; opcode u8 + length u64
GIB = 1 << 30


def sample_bag() -> Path:
    """A small real bag recorded by ``dpm-ros collect`` (bags/sample of a source checkout)."""
    bag = Path(__file__).resolve().parents[2] / "bags" / "sample" / "000_zigzag_mu0.60"
    if not (bag / "metadata.yaml").is_file():
        raise FileNotFoundError(f"the sample bag {bag} is missing (the fault cases run from a source checkout)")
    return bag


def copy_bag(dst: Path) -> tuple[Path, Path]:
    """Copy of the sample bag at ``dst``; returns (bag folder, its .mcap)."""
    shutil.copytree(sample_bag(), dst)
    mcap = next(dst.glob("*.mcap"))
    return dst, mcap


def _records(data: bytes) -> list[tuple[int, int, int]]:
    """(opcode, offset, length) of the top-level records after the magic."""
    out, off = [], 8
    while off + HEADER_LEN <= len(data):
        op, length = struct.unpack_from("<BQ", data, off)
        out.append((op, off, length))
        off += HEADER_LEN + length
    return out


def _first_chunk(data: bytes) -> tuple[int, int]:
    for op, off, length in _records(data):
        if op == CHUNK:
            return off, length
    raise ValueError("no chunk in the sample bag")


def _zstd_zeros(n_mib: int) -> bytes:
    import zstandard

    co = zstandard.ZstdCompressor(level=19).compressobj()
    zeros = b"\0" * (1 << 20)
    return b"".join([co.compress(zeros) for _ in range(n_mib)] + [co.flush()])


def chunk_bomb_bag(dst: Path, declared: int = 8 * GIB, inflated_mib: int = 512) -> Path:
    """A bag whose first chunk is ~16 kB of zstd that inflates to ``inflated_mib`` MiB of zero bytes
    (zero-length records when parsed) and declares ``declared`` bytes uncompressed; the file ends
    after that chunk (no summary: the reader has to scan it, as after a crash)."""
    bag, mcap = copy_bag(dst)
    data = mcap.read_bytes()
    off, length = _first_chunk(data)
    start, end = struct.unpack_from("<QQ", data, off + HEADER_LEN)
    records = _zstd_zeros(inflated_mib)
    body = (struct.pack("<QQQI", start, end, declared, 0) + struct.pack("<I", 4) + b"zstd"
            + struct.pack("<Q", len(records)) + records)
    mcap.write_bytes(data[:off] + struct.pack("<BQ", CHUNK, len(body)) + body)
    return bag


def declared_size_bag(dst: Path, declared: int = 1 << 62) -> Path:
    """A bag whose first chunk declares ``declared`` bytes uncompressed; nothing else changed."""
    bag, mcap = copy_bag(dst)
    data = bytearray(mcap.read_bytes())
    off, _ = _first_chunk(bytes(data))
    struct.pack_into("<Q", data, off + HEADER_LEN + 16, declared)
    mcap.write_bytes(bytes(data))
    return bag


def corrupt_chunk_bag(dst: Path) -> Path:
    """A bag with 64 bytes in the middle of its largest chunk's compressed data overwritten."""
    bag, mcap = copy_bag(dst)
    data = bytearray(mcap.read_bytes())
    off, length = max(((o, n) for op, o, n in _records(bytes(data)) if op == CHUNK), key=lambda t: t[1])
    mid = off + HEADER_LEN + length // 2
    data[mid:mid + 64] = bytes((b ^ 0x5A) for b in data[mid:mid + 64])
    mcap.write_bytes(bytes(data))
    return bag


def yaml_alias_bag(dst: Path, levels: int = 9) -> Path:
    """A bag whose metadata.yaml carries a 'billion laughs' of YAML aliases in custom_data."""
    bag, _ = copy_bag(dst)
    meta = bag / "metadata.yaml"
    lines = ['  custom_data:', '    a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, levels + 1):
        refs = ", ".join([f"*a{i - 1}"] * 9)
        lines.append(f"    a{i}: &a{i} [{refs}]")
    text = meta.read_text()
    if "custom_data:" in text:
        text = "\n".join(ln for ln in text.splitlines() if not ln.strip().startswith("custom_data:"))
    meta.write_text(text.rstrip("\n") + "\n" + "\n".join(lines) + "\n")
    return bag


def fifo_bag(dst: Path) -> Path:
    """A bag folder whose .mcap is a named pipe nobody writes to (a read blocks forever)."""
    bag, mcap = copy_bag(dst)
    mcap.unlink()
    os.mkfifo(mcap)
    return bag


def urandom_link_bag(dst: Path) -> Path:
    """A bag folder whose .mcap is a symlink to /dev/urandom (endless bytes)."""
    bag, mcap = copy_bag(dst)
    mcap.unlink()
    mcap.symlink_to("/dev/urandom")
    return bag


# ---- model files ----------------------------------------------------------------------------------
def shipped_model(kind: str = "dpm") -> Path:
    from dpm_ros.models.defaults import default_model_path

    return default_model_path(kind)


def _rewrite_config(src: Path, dst: Path, **changes) -> Path:
    """``src`` with config fields changed and the checksum recomputed (a checksum is not authentication)."""
    import torch

    from dpm_ros.models.io import _checksum

    payload = torch.load(src, map_location="cpu", weights_only=True)
    payload["config"] = {**payload["config"], **changes}
    payload["checksum"] = _checksum(payload["config"], payload["state_dict"])
    torch.save(payload, dst)
    return dst


def huge_hidden_model(dst: Path) -> Path:
    """The shipped DPM with ``hidden: [60000, 60000]`` (weights unchanged, checksum recomputed)."""
    return _rewrite_config(shipped_model(), dst, hidden=[60000, 60000])


def huge_history_model(dst: Path) -> Path:
    """The shipped DPM with ``history: 10**7``."""
    return _rewrite_config(shipped_model(), dst, history=10 ** 7)


def truncated_model(dst: Path) -> Path:
    """The first half of the shipped DPM's bytes."""
    data = shipped_model().read_bytes()
    dst.write_bytes(data[: len(data) // 2])
    return dst
