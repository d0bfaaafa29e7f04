"""Atomic file writes: a file is either complete or absent (or still the old version), never half-written.

Ground floor: imports nothing of the package. Every file the package writes goes through :func:`atomic_write`.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import IO, Iterator

__all__ = ["atomic_write"]


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "wb", **open_kwargs) -> Iterator[IO]:
    """Open a temporary file beside ``path``; on a clean exit, fsync it and move it onto ``path``.

    The temporary file lives in the same folder (so :func:`os.replace` is atomic on POSIX), is named
    ``.<name>.<random>.tmp``, and is removed if the block raises (KeyboardInterrupt included); ``path`` is then
    untouched. Concurrent writers of one path each leave a complete file.

    Parameters
    ----------
    path : path-like
        The destination, used as given.
    mode : {"wb", "w"}
        Binary or text.
    **open_kwargs
        Passed to :func:`os.fdopen` (e.g. ``encoding="utf-8", newline=""`` for text).
    """
    if mode not in ("wb", "w"):
        raise ValueError(f"mode must be 'wb' or 'w'; got {mode!r}")
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode, **open_kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
