"""Keep numba's on-disk cache of the DEM kernels consistent with their sources.

Numba (``cache=True``) invalidates a cached function when *its own* source file changes, not when a function it
calls or inlines from another module does: after an edit of ``forces.py`` a cached ``integrate.run_chunk`` would
go on running the old force law, silently (it happened while this engine was being written). The kernels of
``quadrons.dem`` call each other across modules, so on import of the package :func:`check` hashes the sources of
all of them and, when the hash differs from the stamp left by the last check, removes the package's cache files
(``*.nbi``, ``*.nbc``) before any kernel is loaded; numba then recompiles. A fresh checkout compiles anyway; this
matters to anyone who edits the engine.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

_HERE = Path(__file__).resolve().parent
_STAMP = "quadrons-dem-sources.sha256"


def _cache_dirs() -> list[Path]:
    dirs = [_HERE / "__pycache__"]
    root = os.environ.get("NUMBA_CACHE_DIR")
    if root:  # numba mirrors the source folder's absolute path under NUMBA_CACHE_DIR
        dirs.append(Path(root) / str(_HERE).lstrip(os.sep))
    return dirs


def sources_hash() -> str:
    """SHA-256 of every ``quadrons/dem/*.py`` source (names and contents, in name order)."""
    h = hashlib.sha256()
    for path in sorted(_HERE.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def check() -> None:
    """Remove stale numba cache files of the DEM kernels (see the module docstring). Never raises."""
    try:
        digest = sources_hash()
    except OSError:
        return
    for folder in _cache_dirs():
        stamp = folder / _STAMP
        try:
            if stamp.read_text() == digest:
                continue
        except OSError:
            pass
        if not folder.is_dir():
            continue
        try:
            for f in folder.iterdir():
                if f.suffix in (".nbi", ".nbc"):
                    f.unlink(missing_ok=True)
            tmp = folder / f"{_STAMP}.{os.getpid()}.tmp"
            tmp.write_text(digest)
            os.replace(tmp, stamp)
        except OSError:  # a read-only install: numba cannot cache there either
            pass
