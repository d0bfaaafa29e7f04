"""Damaged cache files moved aside: kept for inspection, never read again, never deleted.

A cache entry (a packing, a checkpoint) that cannot be read, or that holds another run than its name says, is
renamed beside itself to ``<name>.bad-<UTC time>`` (e.g. ``packings/<key>.npz.bad-20250101T120000Z``), so the
next run neither trips over it again nor throws away what someone may want to look at; the caller then recomputes.
Nothing that lists ``*.npz`` or ``*.ckpt`` sees the renamed file.

Every reader of a cache entry follows one pattern, :func:`read_or_set_aside`: no file, nothing to read (None); a
file that reads and checks, its content; one that does not, moved aside with a one-line RuntimeWarning naming it,
what is wrong and what happens next (None: the caller recomputes).

Ground floor: imports nothing of the package.
"""

from __future__ import annotations

import os
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

__all__ = ["move_aside", "read_or_set_aside", "same_file", "set_aside"]

T = TypeVar("T")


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


def set_aside(path: str | os.PathLike, seen: os.stat_result | None, what: str, reason: object, then: str, *,
              stacklevel: int = 1) -> Path | None:
    """Move the damaged entry ``path`` aside (:func:`move_aside`) and warn in one line.

    The warning reads ``ignoring <what>: <reason>; moved aside to <name>; <then>`` (without the middle part when the
    file was not moved: gone, replaced meanwhile, or a read-only cache).

    Parameters
    ----------
    path : path-like
        The damaged file.
    seen : os.stat_result or None
        The file as it was read (see :func:`move_aside`).
    what : str
        The entry as the reader should know it (``"checkpoint runs/x.ckpt"``).
    reason : object
        What is wrong with it (an exception or a phrase).
    then : str
        What happens next (``"recomputing"``).
    stacklevel : int
        Whose line the warning names, counted from the caller of this function (1: the caller).

    Returns
    -------
    pathlib.Path or None
        Where the file went (:func:`move_aside`).
    """
    moved = move_aside(path, seen)
    where = f"moved aside to {moved.name}; " if moved is not None else ""
    warnings.warn(f"ignoring {what}: {reason}; {where}{then}", RuntimeWarning, stacklevel=stacklevel + 1)
    return moved


def read_or_set_aside(path: str | os.PathLike, read: Callable[[Path], T], what: str, then: str, *,
                      errors: tuple[type[BaseException], ...] = (ValueError,),
                      reason: Callable[[BaseException], object] = str, stacklevel: int = 1) -> T | None:
    """``read(path)``, or None when there is no file or it fails: then it is set aside (:func:`set_aside`).

    Parameters
    ----------
    path : path-like
        The cache entry.
    read : callable
        ``read(path) -> T``: reads the file and checks it is the entry asked for, raising one of ``errors`` if not.
    what, then : str
        For the warning (:func:`set_aside`).
    errors : tuple of exception types
        What ``read`` raises for a damaged or foreign file (default ValueError); anything else propagates.
    reason : callable
        The warning's account of the error (default ``str``).
    stacklevel : int
        Whose line the warning names, counted from the caller of this function (1: the caller).

    Returns
    -------
    object or None
        What ``read`` returned; None if the file is absent or was set aside.
    """
    path = Path(path)
    try:
        seen = path.stat()
    except FileNotFoundError:
        return None
    try:
        return read(path)
    except errors as exc:
        set_aside(path, seen, what, reason(exc), then, stacklevel=stacklevel + 1)
        return None
