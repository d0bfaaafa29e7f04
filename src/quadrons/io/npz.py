"""Our packing ``.npz`` (DESIGN.md's format), read and checked (:mod:`quadrons.io` describes the format)."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ..checks import one_line
from ._read import Read

__all__ = ["REQUIRED_KEYS", "read_npz"]


#: Keys a packing ``.npz`` must have.
REQUIRED_KEYS = ("positions", "radii", "box")


# ---------------------------------------------------------------------- readers
def read_npz(path: Path) -> Read:
    """Our packing ``.npz`` at ``path`` as :class:`Read` (the format: :mod:`quadrons.io`).

    The arrays are read as stored (no pickles); ``metadata`` is parsed from its JSON string (absent: ``{}``),
    ``tilt`` (absent: 0) and ``periodic`` (absent: both) are checked for shape and type. The arrays themselves are
    checked by :class:`~quadrons.packing.Packing`.

    Parameters
    ----------
    path : Path
        The ``.npz`` file.

    Returns
    -------
    Read
        ``positions``, ``radii``, ``box``, ``contacts`` and ``forces`` (None where absent), ``metadata``, ``tilt``,
        ``periodic``; ``where`` is ``"packing file 'PATH'"``.

    Raises
    ------
    ValueError
        One line: a key of :data:`REQUIRED_KEYS` missing, ``forces`` without ``contacts``, a truncated or corrupt
        archive, or a bad ``metadata``, ``tilt`` or ``periodic``.
    """
    where = f"packing file {str(path)!r}"
    try:
        with np.load(path, allow_pickle=False) as data:
            keys = set(data.files)
            missing = [k for k in REQUIRED_KEYS if k not in keys]
            if missing:
                raise ValueError(f"{where} lacks {', '.join(repr(k) for k in missing)}")
            if "forces" in keys and "contacts" not in keys:
                raise ValueError(f"{where} has 'forces' but no 'contacts'")
            arrays = {k: data[k] for k in ("positions", "radii", "box", "contacts", "forces", "metadata", "tilt",
                                           "periodic") if k in keys}
    except ValueError as exc:
        msg = one_line(exc)
        if msg.startswith(where):
            raise ValueError(msg) from None
        raise ValueError(f"{where} is truncated or corrupt: {msg}") from None
    except (OSError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise ValueError(f"{where} is truncated or corrupt: {one_line(exc)}") from None

    metadata: dict[str, Any] = {}
    if "metadata" in arrays:
        raw = arrays["metadata"]
        if raw.dtype.kind not in "US" or raw.shape != ():
            raise ValueError(f"{where}: 'metadata' must be a JSON string")
        text = raw.item()
        if isinstance(text, bytes):
            text = text.decode("utf-8")
        try:
            metadata = json.loads(text) if text else {}
        except json.JSONDecodeError as exc:
            raise ValueError(f"{where}: 'metadata' is not valid JSON ({one_line(exc)})") from None
        if not isinstance(metadata, dict):
            raise ValueError(f"{where}: 'metadata' must be a JSON object")
    tilt = 0.0
    if "tilt" in arrays:
        raw = arrays["tilt"]
        if raw.shape not in ((), (1,)) or raw.dtype.kind not in "fiu":
            raise ValueError(f"{where}: 'tilt' must be one number (the box's xy tilt); got {raw.dtype} {raw.shape}")
        tilt = float(raw.reshape(()))
    periodic = (True, True)
    if "periodic" in arrays:
        raw = arrays["periodic"]
        if raw.shape != (2,) or raw.dtype.kind != "b":
            raise ValueError(f"{where}: 'periodic' must be two booleans (x, y); got {raw.dtype} {raw.shape}")
        periodic = (bool(raw[0]), bool(raw[1]))
    return Read(dict(
        positions=arrays["positions"],
        radii=arrays["radii"],
        box=arrays["box"],
        contacts=arrays.get("contacts"),
        forces=arrays.get("forces"),
        metadata=metadata,
        tilt=tilt,
        periodic=periodic,
    ), where)
