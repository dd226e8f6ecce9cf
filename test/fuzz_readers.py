"""Seeded fuzzing of the bag reader and the model loader: truncations, bit flips, huge declared lengths.

Run as ``python test/fuzz_readers.py bag|model SEED CASES BUDGET_S`` (the tests do, in a subprocess
under a memory cap and a timeout, so a hang or a big allocation fails the test instead of the
machine).  Every case must end in the package's own error type (:class:`~dpm_ros.bag.BagError`,
:class:`~dpm_ros.models.io.ModelFileError`) or a successful read; anything else is printed as a
failure.  The last line is a JSON summary.
"""

from __future__ import annotations

import json
import random
import shutil
import struct
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / "bags" / "sample" / "000_zigzag_mu0.60"
MODEL = ROOT / "dpm_ros" / "models" / "default" / "dpm.pt"
HUGE = (2**64 - 1, 2**63 - 1, 2**62, 2**40, 2**32 - 1, 2**31, 10**9)


def _fields_bag(data: bytes) -> list[tuple[int, str]]:
    """Offsets of declared lengths in an MCAP file: every record length, and each chunk's sizes."""
    from dpm_ros.faults.hostile import CHUNK, records

    out = []
    for op, off, _ in records(data):
        out.append((off + 1, "<Q"))
        if op == CHUNK:  # chunk: start, end, uncompressed size, crc, compression length, name, data length
            out += [(off + 9 + 16, "<Q"), (off + 9 + 28, "<I")]
            name_len = struct.unpack_from("<I", data, off + 9 + 28)[0]
            out.append((off + 9 + 32 + name_len, "<Q"))
    return out


def _fields_zip(data: bytes) -> list[tuple[int, str]]:
    """Offsets of the sizes in a zip's local and central headers (a torch file is a zip)."""
    out = []
    for sig, fields in ((b"PK\x03\x04", (18, 22, 26, 28)), (b"PK\x01\x02", (20, 24, 28, 30, 42)),
                        (b"PK\x05\x06", (10, 12, 16)), (b"PK\x06\x06", (24, 32, 40, 48))):
        at = data.find(sig)
        while at >= 0:
            out += [(at + f, "<I") for f in fields]
            at = data.find(sig, at + 1)
    return out


def mutate(rng: random.Random, data: bytes, fields: list[tuple[int, str]]) -> tuple[str, bytes]:
    kind = rng.choice(("truncate", "flip", "huge", "huge", "zeros"))
    b = bytearray(data)
    if kind == "truncate":
        return kind, bytes(b[:rng.randrange(len(b))])
    if kind == "flip":
        for _ in range(rng.randint(1, 12)):
            b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
        return kind, bytes(b)
    if kind == "zeros":
        at = rng.randrange(len(b))
        n = min(rng.randint(1, 4096), len(b) - at)
        b[at:at + n] = bytes(n)
        return kind, bytes(b)
    off, fmt = rng.choice(fields) if fields and rng.random() < 0.8 else (rng.randrange(len(b) - 8), "<Q")
    value = rng.choice(HUGE) % (2 ** (8 * struct.calcsize(fmt)))
    if off + struct.calcsize(fmt) <= len(b):
        struct.pack_into(fmt, b, off, value)
    return kind, bytes(b)


def _read_bag(path: Path) -> str:
    from dpm_ros.bag import BagError, BagReader

    try:
        with BagReader(path) as bag:
            seen: dict[str, int] = {}
            for m in bag.messages():
                if seen.get(m.topic, 0) < 2:          # decode a couple per topic from the bag's own schema
                    seen[m.topic] = seen.get(m.topic, 0) + 1
                    try:
                        bag.decode(m)
                    except BagError:
                        pass
        return "read"
    except BagError:
        return "BagError"


def _load_model(path: Path) -> str:
    from dpm_ros.models.io import ModelFileError, load_model

    try:
        load_model(path)
        return "read"
    except ModelFileError:
        return "ModelFileError"


def run(target: str, seed: int, cases: int, budget_s: float) -> dict:
    rng = random.Random(seed)
    work = Path(tempfile.mkdtemp(prefix=f"fuzz_{target}_"))
    if target == "bag":
        mcap = next(BAG.glob("*.mcap"))
        originals = {"mcap": mcap.read_bytes(), "yaml": (BAG / "metadata.yaml").read_bytes()}
        fields = _fields_bag(originals["mcap"])
    else:
        originals = {"model": MODEL.read_bytes()}
        fields = _fields_zip(originals["model"])
    outcomes: dict[str, int] = {}
    failures: list[str] = []
    t0 = time.monotonic()
    done = 0
    try:
        for i in range(cases):
            if time.monotonic() - t0 > budget_s:
                break
            if target == "bag":
                bag = work / f"c{i}"
                shutil.copytree(BAG, bag)
                which = "yaml" if rng.random() < 0.15 else "mcap"
                dst = bag / "metadata.yaml" if which == "yaml" else bag / mcap.name
                kind, data = mutate(rng, originals[which], fields if which == "mcap" else [])
                dst.write_bytes(data)
                reader, arg = _read_bag, bag
            else:
                which, dst = "model", work / f"c{i}.pt"
                kind, data = mutate(rng, originals["model"], fields)
                dst.write_bytes(data)
                reader, arg = _load_model, dst
            try:
                result = reader(arg)
            except BaseException as err:  # noqa: BLE001 - what the test is looking for
                result = "OTHER"
                failures.append(f"case {i} ({which} {kind}): {type(err).__name__}: {' '.join(str(err).split())[:200]}")
            outcomes[f"{kind}:{result}"] = outcomes.get(f"{kind}:{result}", 0) + 1
            done += 1
            shutil.rmtree(arg, ignore_errors=True) if arg.is_dir() else arg.unlink()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return {"target": target, "seed": seed, "done": done, "seconds": round(time.monotonic() - t0, 1),
            "outcomes": outcomes, "failures": failures}


if __name__ == "__main__":
    summary = run(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4]))
    for line in summary["failures"]:
        print(line)
    print(json.dumps(summary))
