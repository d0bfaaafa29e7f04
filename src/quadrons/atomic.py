"""Atomic file writes: a file is either complete or absent (or still the old version), never half-written.

Ground floor: imports nothing of the package. Every file the package writes goes through :func:`atomic_write`;
a folder of files that belong together (``quadrons analyze --out DIR``) goes through :func:`atomic_folder`.

**Permissions.** A temporary file from :func:`tempfile.mkstemp` is mode 0600 and a temporary folder from
:func:`tempfile.mkdtemp` 0700 whatever the umask. Both are given the permissions a plain ``open()`` or
``mkdir()`` would give, ``0o666 & ~umask`` for a file and ``0o777 & ~umask`` for a folder, before they are renamed
into place, so a cache or an output folder shared with colleagues or Dask workers is readable by them as the
umask intends. The umask is read from ``/proc/self/status`` (Linux >= 4.7) without changing it; elsewhere it is
read by setting it to 022 and back under a lock (:func:`os.umask` has no read-only form; a thread of another library
creating a file at that instant would see 022, the common default).

**Errors.** An :class:`OSError` of the write (no space left, permission denied, a missing folder, a name that is a
folder) is raised again with the destination in its message, ``cannot write PATH: reason`` (``PATH`` as the caller
gave it, never the temporary file), keeping its ``errno`` and hence its subclass (:class:`PermissionError`, ...);
the destination is also its ``destination`` attribute. An :class:`OSError` raised inside the ``with`` block that
names a file of its own (its ``filename`` is set: a file being *read*) is not about this write and passes
unchanged.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import threading
from pathlib import Path
from typing import IO, Iterable, Iterator

__all__ = ["atomic_write", "atomic_folder", "current_umask", "write_error"]

_PROC_STATUS = "/proc/self/status"
_UMASK_LOCK = threading.Lock()


def current_umask() -> int:
    """The process's umask (e.g. ``0o022``), read without changing it where the system allows (Linux)."""
    try:
        with open(_PROC_STATUS, encoding="ascii", errors="replace") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8) & 0o777
    except (OSError, ValueError, IndexError):
        pass
    with _UMASK_LOCK:  # no read-only call: set a common value for an instant and put the old one back
        mask = os.umask(0o022)
        os.umask(mask)
    return mask & 0o777


def write_error(exc: OSError, destination: str | os.PathLike) -> OSError:
    """``exc`` as ``OSError(errno, "cannot write DESTINATION: reason")`` (same errno, so the same subclass).

    Parameters
    ----------
    exc : OSError
        The error a write raised. One that already names its destination (an ``exc.destination`` attribute set,
        i.e. one this function made) is returned as it is.
    destination : path-like
        The file being written, named in the message.

    Returns
    -------
    OSError
        A new error, its ``destination`` attribute set to ``os.fspath(destination)``; the reason is
        ``exc.strerror``, else ``str(exc)``, else the exception's class name. Without an errno on ``exc``, a plain
        ``OSError(message)``.
    """
    if getattr(exc, "destination", None) is not None:
        return exc
    dest = os.fspath(destination)
    reason = exc.strerror or str(exc) or type(exc).__name__
    err = OSError(exc.errno, f"cannot write {dest}: {reason}") if exc.errno is not None else \
        OSError(f"cannot write {dest}: {reason}")
    err.destination = dest
    return err


def _ours(exc: OSError, *temporaries) -> bool:
    """Whether an OSError raised during a write is about the write itself (no file named, or a temporary one)."""
    return exc.filename is None or str(exc.filename) in {str(t) for t in temporaries}


def _chmod(fd_or_path, mode: int) -> None:
    if isinstance(fd_or_path, int) and hasattr(os, "fchmod"):
        os.fchmod(fd_or_path, mode)
    else:
        os.chmod(fd_or_path, mode)


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "wb", **open_kwargs) -> Iterator[IO]:
    """Open a temporary file beside ``path``; on a clean exit, fsync it and move it onto ``path``.

    The temporary file lives in the same folder (so :func:`os.replace` is atomic on POSIX), is named
    ``.<name>.<random>.tmp``, gets the umask's permissions (``0o666 & ~umask``, as a plain ``open()`` would give a
    new file), and is removed if the block raises (KeyboardInterrupt included); ``path`` is then untouched.
    Concurrent writers of one path each leave a complete file.

    Parameters
    ----------
    path : path-like
        The destination, used as given.
    mode : {"wb", "w"}
        Binary or text.
    **open_kwargs
        Passed to :func:`os.fdopen` (e.g. ``encoding="utf-8", newline=""`` for text).

    Raises
    ------
    OSError
        The write failed (``cannot write PATH: reason``, the errno kept); ``path`` is untouched and no temporary
        file is left.
    """
    if mode not in ("wb", "w"):
        raise ValueError(f"mode must be 'wb' or 'w'; got {mode!r}")
    given = path
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise write_error(exc, given) from exc
    try:
        try:
            _chmod(fd, 0o666 & ~current_umask())
            fh = os.fdopen(fd, mode, **open_kwargs)
        except BaseException:
            os.close(fd)
            raise
        with fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and _ours(exc, tmp, path):
            raise write_error(exc, given) from exc
        raise


def _link_or_copy(src: str, dst: str) -> None:
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def _carry(src: Path, dst: Path) -> None:
    """``src`` (a file, a link or a folder of the old folder) into the new folder at ``dst``, unless the new one
    already has that name."""
    if dst.exists() or dst.is_symlink() or not (src.exists() or src.is_symlink()):
        return
    if src.is_symlink():
        os.symlink(os.readlink(src), dst)
    elif src.is_dir():
        shutil.copytree(src, dst, symlinks=True, copy_function=_link_or_copy)
    else:
        _link_or_copy(str(src), str(dst))


@contextlib.contextmanager
def atomic_folder(path: str | os.PathLike, keep: Iterable[str] = ()) -> Iterator[Path]:
    """Build a folder in a temporary sibling, then swap it in as a whole for ``path``.

    The block writes into the yielded temporary folder (``.<name>.<random>.tmp`` beside ``path``, with the umask's
    permissions ``0o777 & ~umask``). On a clean exit the old ``path``, if any, is renamed aside
    (``.<name>.<random>.old``), the new folder renamed onto ``path``, and the old one removed: ``path`` is then
    exactly what the block wrote, plus the old folder's entries named in ``keep`` that the block did not write
    (carried over as hard links, subfolders link by link, before the swap: the same files, not copies; everything
    else the old folder held is gone). If the block or
    the swap fails (an exception, KeyboardInterrupt included), the temporary folder is removed and ``path`` is left
    as it was. Between the two renames ``path`` is briefly absent; a crash there (SIGKILL, power loss) leaves the
    old folder complete under its ``.old`` name.

    Parameters
    ----------
    path : path-like
        The folder to replace (or create).
    keep : iterable of str
        Names of entries of the old folder that are not the block's to replace (a user's own files beside the
        results): they stay, by hard link (a copy where the file system refuses links).

    Raises
    ------
    OSError
        A write failed: ``cannot write P: reason`` with ``P`` under ``path`` as given (never the temporary
        folder), the errno kept; ``path`` is as it was.
    """
    given = os.fspath(path)
    keep = tuple(keep)
    path = Path(os.path.realpath(path)) if os.path.islink(path) else Path(path)  # a link: swap its target
    parent = path.parent if str(path.parent) else Path(".")
    try:
        tmp = Path(tempfile.mkdtemp(dir=parent, prefix=f".{path.name}.", suffix=".tmp"))
    except OSError as exc:
        raise write_error(exc, given) from exc
    try:
        try:
            _chmod(tmp, 0o777 & ~current_umask())
            yield tmp
        except OSError as exc:
            dest = getattr(exc, "destination", None)
            if dest is not None:  # a file written into the temporary folder: name it under ``path``
                try:
                    rel = Path(dest).resolve().relative_to(tmp.resolve())
                except ValueError:
                    raise exc from None
                cause = exc.__cause__ if isinstance(exc.__cause__, OSError) else exc
                raise write_error(cause, os.path.join(given, rel)) from cause
            if _ours(exc, tmp):
                raise write_error(exc, given) from exc
            raise
        try:
            if path.is_dir() and not path.is_symlink():
                for name in keep:
                    _carry(path / name, tmp / name)
                old = Path(tempfile.mkdtemp(dir=parent, prefix=f".{path.name}.", suffix=".old"))
                os.replace(path, old)  # onto the empty placeholder just made: atomic, and its name is ours
                try:
                    os.rename(tmp, path)
                except BaseException:
                    os.replace(old, path)
                    raise
                shutil.rmtree(old, ignore_errors=True)
            else:
                os.rename(tmp, path)
        except OSError as exc:
            raise write_error(exc, given) from exc
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
