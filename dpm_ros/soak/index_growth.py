"""How much memory an open MCAP file's chunk index holds: the recorder's RSS growth over a soak.

``mcap``'s Writer keeps one ChunkIndex per written chunk (with a channel -> offset dict) until the
file is closed, because the summary section at the end of the file lists them all.  The recorder
writes a chunk at least every ``flush_period`` (1 s), so over an hour the index grows linearly
with time and the number of recorded channels -- not a leak (it is freed when the file closes or
splits, ``max_bag_duration``), but growth the soak's RSS line sees.

``python -m dpm_ros.soak.index_growth --channels 20 --chunks 3600`` prints the traced bytes.
"""

from __future__ import annotations

import argparse
import gc
import tempfile
import tracemalloc


def index_bytes(channels: int, chunks: int, messages_per_channel: int = 1) -> int:
    """Bytes Python holds after ``chunks`` chunks of ``channels`` channels were written (file open)."""
    from mcap.writer import CompressionType, Writer

    if channels < 1 or chunks < 1:
        raise ValueError("channels and chunks must be >= 1")
    with tempfile.TemporaryFile() as f:
        w = Writer(f, chunk_size=1 << 30, compression=CompressionType.NONE)
        w.start(profile="ros2")
        sid = w.register_schema("s", "ros2msg", b"")
        ids = [w.register_channel(f"/t{i}", "cdr", sid) for i in range(channels)]
        gc.collect()
        was_tracing = tracemalloc.is_tracing()
        if not was_tracing:
            tracemalloc.start()
        before = tracemalloc.get_traced_memory()[0]
        for k in range(chunks):
            for c in ids:
                for _ in range(messages_per_channel):
                    w.add_message(c, log_time=k, data=b"\0" * 16, publish_time=k)
            w.flush()        # ends the chunk in progress, as the recorder's flush timer does (dpm_ros.bag.writer)
        gc.collect()
        grown = tracemalloc.get_traced_memory()[0] - before
        if not was_tracing:
            tracemalloc.stop()
        w.finish()
    return grown


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--channels", type=int, default=20, help="recorded topics (up --record: 20)")
    ap.add_argument("--chunks", type=int, default=3600, help="chunks written (one a second for an hour)")
    a = ap.parse_args(argv)
    try:
        n = index_bytes(a.channels, a.chunks)
    except ValueError as err:
        print(f"index_growth: {err}")
        return 2
    print(f"{a.channels} channels, {a.chunks} chunks: {n / 2**20:.2f} MB held by the open file's index "
          f"({n / a.chunks:.0f} B per chunk)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
