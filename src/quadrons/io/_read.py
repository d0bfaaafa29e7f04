"""What a reader returns: the arguments of a :class:`~quadrons.packing.Packing`, and how errors name their source."""

from __future__ import annotations

from typing import Any, NamedTuple

__all__ = ["Read"]


class Read(NamedTuple):
    """One packing as read from a file, before it is checked.

    Attributes
    ----------
    fields : dict
        The keyword arguments of :class:`~quadrons.packing.Packing` (``positions``, ``radii``, ``box``, and any of
        ``contacts``, ``forces``, ``metadata``, ``tilt``, ``periodic``).
    where : str
        How a message names the source, e.g. ``"LAMMPS dump 'run.dump' (frame 3)"``: a packing that fails its
        checks raises ``ValueError("<where>: <problem>")``.
    """

    fields: dict[str, Any]
    where: str
