"""The unbuffered file under every MCAP file this package writes (the writer's and the repair's).

Its own module so the repair does not reach into the writer's private parts.
"""

from __future__ import annotations

from pathlib import Path

DEFAULT_CHUNK_SIZE = 1024 * 1024


class Sink:
    """Unbuffered file for mcap's Writer: every record group it flushes reaches the OS at once."""

    def __init__(self, path: Path) -> None:
        self._file = open(path, "xb", buffering=0)  # noqa: SIM115 - closed in close()
        self._pos = 0

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data)
        while view:
            n = self._file.write(view)
            if n is None:  # pragma: no cover - only for non-blocking files
                continue
            view = view[n:]
            self._pos += n
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()
