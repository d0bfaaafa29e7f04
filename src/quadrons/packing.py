"""The :class:`Packing`: a periodic assembly of discs, ours or another code's.

Ground floor of the package: imports nothing of ``quadrons``.

File format (stable; DESIGN.md "File formats"): a ``.npz`` with
``positions`` (N, 2) float64 in [0, Lx) x [0, Ly); ``radii`` (N,); ``box`` (2,) = (Lx, Ly);
``contacts`` (M, 2) int64 with i < j, force-carrying; ``forces`` (M, 2), the force on grain i from grain j;
``metadata`` a JSON string. A file without ``contacts`` gets them from geometry (overlap > -tol).

NOTE (skeleton): the I/O, validation and LAMMPS import are being completed; the field layout below is fixed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["Packing"]


@dataclass(frozen=True, eq=False)
class Packing:
    """A doubly periodic packing of discs.

    Attributes
    ----------
    positions : ndarray, shape (N, 2), float64
        Disc centres, wrapped into [0, Lx) x [0, Ly) (length units, D0 = 1).
    radii : ndarray, shape (N,), float64
        Disc radii (length units).
    box : ndarray, shape (2,), float64
        Periodic lengths (Lx, Ly).
    contacts : ndarray, shape (M, 2), int64, or None
        Force-carrying contacts (i, j) with i < j; None if unknown (then derived from geometry).
    forces : ndarray, shape (M, 2), float64, or None
        Contact force on grain i from grain j (force units, kn = 1), aligned with ``contacts``.
    metadata : dict
        JSON-serialisable provenance: protocol parameters, seed, model version, convergence figures.
    """

    positions: np.ndarray
    radii: np.ndarray
    box: np.ndarray
    contacts: np.ndarray | None = None
    forces: np.ndarray | None = None
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def n_grains(self) -> int:
        return int(self.radii.shape[0])

    @property
    def box_area(self) -> float:
        return float(self.box[0] * self.box[1])

    @property
    def phi(self) -> float:
        """Packing fraction: total disc area / box area."""
        return float(np.pi * np.sum(self.radii**2) / self.box_area)
