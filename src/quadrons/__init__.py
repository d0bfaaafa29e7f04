"""quadrons: a paper-as-code re-derivation of Matsushima & Blumenfeld, PRE 95, 032905 (2017).

Public API (lazily imported, so ``import quadrons`` stays light: numpy only, no numba, scipy or matplotlib):

* :class:`Packing`, :func:`load_packing`, :func:`lammps_frames` (``quadrons.packing``): a periodic disc packing and
  its file formats (every frame of a LAMMPS trajectory, one at a time).
* :func:`pack` (``quadrons.ensemble``): make one static packing with the DEM protocol.
* :class:`ContactNetwork`, :func:`contact_network` (``quadrons.network``): force-carrying contacts, rattlers, z.
* :func:`tessellate`, :class:`Tessellation` (``quadrons.tessellation``): cells and quadrons of any packing.
* :func:`free_cells`, :class:`FreeCells` (``quadrons.freecell``): the free cell model.
* :func:`structures`, :class:`SystemStructure` (``quadrons.structure``): per-assembly records for the chapters.
* :func:`get_preset` (``quadrons.presets``): the named scales ``smoke``, ``default``, ``paper``.
"""

from __future__ import annotations

import importlib
from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version

from .packing import Packing, lammps_frames, load_packing

try:
    __version__ = _version("quadrons")
except PackageNotFoundError:  # pragma: no cover - running from an uninstalled tree
    __version__ = "0+unknown"

_LAZY = {
    "pack": "quadrons.ensemble",
    "ContactNetwork": "quadrons.network",
    "contact_network": "quadrons.network",
    "get_preset": "quadrons.presets",
    "tessellate": "quadrons.tessellation",
    "Tessellation": "quadrons.tessellation",
    "free_cells": "quadrons.freecell",
    "FreeCells": "quadrons.freecell",
    "structures": "quadrons.structure",
    "SystemStructure": "quadrons.structure",
}

__all__ = ["__version__", "Packing", "load_packing", "lammps_frames", *_LAZY]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'quadrons' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
