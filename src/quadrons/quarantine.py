"""Damaged cache files moved aside: kept for inspection, never read again, never deleted.

A cache entry (a packing, a checkpoint) that cannot be read, or that holds another run than its name says, is
renamed beside itself to ``<name>.bad-<UTC time>`` (e.g. ``packings/<key>.npz.bad-20250101T120000Z``), so the
next run neither trips over it again nor throws away what someone may want to look at; the caller then recomputes.
Nothing that lists ``*.npz`` or ``*.ckpt`` sees the renamed file.

Ground floor: imports nothing of the package.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

__all__ = ["move_aside", "same_file"]


def same_file(path: str | os.PathLike, seen: os.stat_result | None) -> bool:
    """Whether ``path`` is still the file ``seen`` described (inode, device, size, modification time): a concurrent
    writer may have replaced a damaged entry with a good one since it was read.

    Parameters
    ----------
    path : path-like
        The file now.
    seen : os.stat_result or None
        Its ``os.stat`` when it was read; None: not compared (True).

    Returns
    -------
    bool
        False also if ``path`` cannot be stat'ed (gone).
    """
    if seen is None:
        return True
    try:
        now = os.stat(path)
    except OSError:
        return False
    return (now.st_ino, now.st_dev, now.st_size, now.st_mtime_ns) == (
        seen.st_ino, seen.st_dev, seen.st_size, seen.st_mtime_ns)


def move_aside(path: str | os.PathLike, seen: os.stat_result | None = None) -> Path | None:
    """Rename the damaged file ``path`` to ``<path>.bad-<UTC time>`` (a free name) and return the new path.

    Parameters
    ----------
    path : path-like
    seen : os.stat_result, optional
        The file as it was when it was found damaged: if ``path`` is another file now (a concurrent run wrote the
        entry afresh), it is left alone.

    Returns
    -------
    pathlib.Path or None
        Where the file went; None if it is gone, was replaced meanwhile, or cannot be renamed (a read-only cache:
        the caller recomputes all the same).
    """
    path = Path(path)
    if not same_file(path, seen):
        return None
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    target = path.with_name(f"{path.name}.bad-{stamp}")
    n = 1
    while target.exists():
        n += 1
        target = path.with_name(f"{path.name}.bad-{stamp}-{n}")
    try:
        os.rename(path, target)
    except OSError:
        return None
    return target
