"""Open a file a user handed us without hanging: regular files only, optionally inside one folder.

A FIFO blocks ``open()`` until a writer comes and a device (``/dev/urandom``, ``/dev/zero``)
never ends; a symlink can point anywhere.  The file is opened non-blocking and checked with
``fstat`` on the open descriptor (no race between the check and the read).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import BinaryIO


def _kind(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISDIR(mode):
        return "a directory"
    return "not a regular file"


def outside(path: Path, folder: Path) -> bool:
    """True when ``path`` (symlinks resolved) lies outside ``folder``."""
    try:
        Path(os.path.realpath(path)).relative_to(os.path.realpath(folder))
    except ValueError:
        return True
    return False


def open_regular(path: str | os.PathLike[str], error: type[Exception], *, inside: Path | None = None,
                 max_bytes: int | None = None) -> BinaryIO:
    """``open(path, "rb")`` of a regular file; ``error(one line)`` for anything else.

    ``inside``: refuse a symlink that leads out of this folder.  ``max_bytes``: refuse a larger file.
    Missing files raise ``FileNotFoundError`` (callers word that one themselves).
    """
    path = Path(path)
    if inside is not None and outside(path, inside):
        raise error(f"{path} is a symlink out of {inside} (to {os.path.realpath(path)}); refused")
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise error(f"{path} is {_kind(st.st_mode)}, not a regular file; refused")
        if max_bytes is not None and st.st_size > max_bytes:
            raise error(f"{path} is {st.st_size} bytes, more than the {max_bytes} a file of its kind may have")
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_regular(path: str | os.PathLike[str], error: type[Exception], *, inside: Path | None = None,
                 max_bytes: int | None = None) -> bytes:
    """The bytes of a regular file (see :func:`open_regular`), at most ``max_bytes``."""
    with open_regular(path, error, inside=inside, max_bytes=max_bytes) as f:
        data = f.read() if max_bytes is None else f.read(max_bytes + 1)
    if max_bytes is not None and len(data) > max_bytes:
        raise error(f"{path} grew past the {max_bytes} bytes a file of its kind may have while it was read")
    return data
