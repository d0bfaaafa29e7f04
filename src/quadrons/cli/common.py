"""What the commands share: argument types, the write check before a computation, JSON-safe values, and the
output folder of a command that writes a folder as a whole (``analyze``, ``fcm``).
"""

from __future__ import annotations

import argparse
import math
import os
from typing import Sequence


def finite_float(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"must be finite; got {text!r}")
    return x


def integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None


def json_safe(value):
    """JSON has no NaN or infinity: write them as null; numpy scalars as Python numbers."""
    import numpy as np

    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def check_writable(folder, shown) -> None:
    """Check, before any computation, that files can be made in ``folder``: create and remove a temporary file there.

    Raises OSError ``cannot write SHOWN: reason`` (``SHOWN``: the user's path, ``--out`` or the cache file). A
    probe, not a permission-bit test: it sees read-only file systems, ACLs and root alike (root ignores the bits).
    It cannot foresee a disk that fills up during the run; that write error names ``SHOWN`` too.
    """
    import tempfile

    from ..atomic import write_error

    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".quadrons-write-check.", suffix=".tmp")
    except OSError as exc:
        raise write_error(exc, shown) from None
    os.close(fd)
    os.unlink(probe)


def nearest_existing(path):
    """``path`` or its nearest ancestor that exists (where a folder to be created would be made)."""
    from pathlib import Path

    path = Path(os.path.abspath(path))
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


#: The files one analysis writes into its folder.
ANALYSIS_FILES = ("quadrons.csv", "cells.csv", "grains.csv", "summary.json")


#: The files ``quadrons fcm`` writes into its folder.
FCM_FILES = ("quadrons.csv", "summary.json")


def output_folder(path: str, files: Sequence[str] = ANALYSIS_FILES, batches: bool = True):
    """``--out DIR`` as a Path: an existing folder, or a new one whose parent exists; checked before any computation.

    DIR is written as a whole (:func:`quadrons.atomic.atomic_folder`: built in a temporary sibling, then swapped
    in), so an existing DIR's earlier results (``files``; with ``batches``, also a batch's ``summary.csv`` and
    subfolders holding ``files``) and our hidden temporary files are replaced; anything else in it (the user's own
    files, the packing itself) is carried over into the new folder unchanged (hard links). The parent must be
    writable (the temporary sibling and the swap are made there).

    Returns
    -------
    out : Path
    keep : list of str
        The entries of an existing DIR that are not this command's results, for ``atomic_folder(out, keep)``.
    """
    from pathlib import Path

    out = Path(path)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} exists and is not a folder")
    if not out.exists() and not out.parent.is_dir():
        raise ValueError(f"the parent of --out {str(out)!r} does not exist")
    if out.is_dir():
        if out.resolve() == Path.cwd().resolve() or out.resolve() == out.resolve().parent:
            raise ValueError(f"--out {str(out)!r} is the current folder (or /): the output folder is replaced as a "
                             f"whole; name a folder of its own")

        def ours(entry, names, sub: bool) -> bool:
            if entry.name.startswith(".") and entry.name.endswith(".tmp"):
                return True
            if entry.is_file() and not entry.is_symlink():
                return entry.name in names or (sub and entry.name == "summary.csv")
            return sub and entry.is_dir() and not entry.is_symlink() and all(ours(e, names, False)
                                                                                for e in entry.iterdir())

        keep = sorted(e.name for e in out.iterdir() if not ours(e, files, batches))
    else:
        keep = []
    check_writable(out.resolve().parent if out.is_symlink() else (out.parent if str(out.parent) else "."), path)
    return out, keep


#: ``--boundary`` values: the periodicity of x and y, p periodic, f bounded.
BOUNDARIES = ("pp", "pf", "fp", "ff")
