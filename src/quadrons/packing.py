"""The :class:`Packing`: an assembly of discs in a periodic (or partly bounded) box, ours or another code's.

Ground floor of the package: imports only :mod:`quadrons.atomic`, :mod:`quadrons.checks`, the box geometry
(:mod:`quadrons.box`) and the file readers (:mod:`quadrons.io`, whose docstring describes the file formats: our
``.npz``, LAMMPS dumps and data files). Every problem with a file or with the arrays raises a one-line
:class:`ValueError` naming it.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from . import io
from .atomic import atomic_write
from .box import Box, canonical_tilt, lattice_images, minimum_image_vectors, wrap_into_box  # re-exported
from .checks import first_bad_row, one_line

__all__ = ["Packing", "load_packing", "lammps_frames", "canonical_tilt", "minimum_image_vectors", "wrap_into_box",
           "lattice_images"]


def _float_array(value: Any, name: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be an array of numbers ({one_line(exc)})") from None
    return arr


def _json_default(obj: Any) -> Any:
    """Let numpy scalars and arrays (and paths) through ``json.dumps``."""
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON-serialisable")


@dataclass(frozen=True, eq=False)
class Packing:
    """A packing of discs in a doubly periodic box (orthogonal or tilted: sheared, Lees-Edwards), or in a box
    bounded along one or both axes (walls, an experiment's field of view; :attr:`periodic`).

    Construction validates every array and wraps the positions into the box (a position outside
    is mapped back by the periodicity rather than rejected). The stored arrays are private,
    read-only copies.

    Attributes
    ----------
    positions : ndarray, shape (N, 2), float64
        Disc centres, wrapped into [0, Lx) x [0, Ly) (length units, D0 = 1); in a tilted box into the parallelogram
        spanned by (Lx, 0) and (tilt, Ly).
    radii : ndarray, shape (N,), float64
        Disc radii (length units), all > 0.
    box : ndarray, shape (2,), float64
        Box lengths (Lx, Ly). Each periodic one must exceed 4 x the largest radius (twice the largest diameter), so
        that a pair of discs has a unique minimum image within contact distance.
    contacts : ndarray, shape (M, 2), int64, or None
        Force-carrying contacts (i, j) with 0 <= i < j < N, no pair listed twice; None if unknown (then derived
        from geometry by :mod:`quadrons.network`).
    forces : ndarray, shape (M, 2), float64, or None
        Contact force on grain i from grain j (force units, kn = 1), aligned with ``contacts``. Requires ``contacts``.
    metadata : dict
        JSON-serialisable provenance: protocol parameters, seed, model version, convergence figures.
    tilt : float
        The box's tilt xy (length units; LAMMPS' ``xy``): the periodic lattice is spanned by a = (Lx, 0) and
        b = (tilt, Ly). 0 (default) for an orthogonal box. A sheared (Lees-Edwards) periodic packing has one. Stored
        reduced into [-Lx/2, Lx/2) (:func:`canonical_tilt`: the same lattice). Our DEM makes orthogonal boxes only;
        the analysis (network, tessellation, statistics) takes either.
    periodic : (bool, bool)
        Which axes are periodic; (True, True) by default. A non-periodic (bounded) axis is a container wall or the
        edge of an experiment's field of view: positions along it must lie in [0, L] and are not wrapped, no
        contact crosses it, and :func:`quadrons.tessellate` drops the outer face(s) of the network and flags the
        cells along them. A tilted box must be periodic in both.

    Raises
    ------
    ValueError
        One line naming the first problem found: wrong shape, non-finite value, non-positive radius (with the grain
        index), box too small, contact out of range or not i < j, duplicate contact, forces misaligned.
    """

    positions: np.ndarray
    radii: np.ndarray
    box: np.ndarray
    contacts: np.ndarray | None = None
    forces: np.ndarray | None = None
    metadata: dict[str, Any] = field(default_factory=dict)
    tilt: float = 0.0
    periodic: tuple[bool, bool] = (True, True)

    def __post_init__(self) -> None:
        set_ = object.__setattr__

        radii = _float_array(self.radii, "radii")
        if radii.ndim != 1:
            raise ValueError(f"radii must have shape (N,); got {radii.shape}")
        n = radii.shape[0]
        if n == 0:
            raise ValueError("packing has no grains")
        bad = ~np.isfinite(radii)
        if bad.any():
            i = first_bad_row(bad)
            raise ValueError(f"radii must be finite; grain {i} has {float(radii[i])!r}")
        bad = radii <= 0
        if bad.any():
            i = first_bad_row(bad)
            raise ValueError(f"radii must be positive; grain {i} has {float(radii[i])!r}")

        positions = _float_array(self.positions, "positions")
        if positions.shape != (n, 2):
            raise ValueError(f"positions must have shape (N, 2) = ({n}, 2) to match radii; got {positions.shape}")
        bad = ~np.isfinite(positions)
        if bad.any():
            i = first_bad_row(bad)
            raise ValueError(f"positions must be finite; grain {i} has {positions[i].tolist()}")

        box = _float_array(self.box, "box")
        if box.shape != (2,):
            raise ValueError(f"box must have shape (2,) = (Lx, Ly); got {box.shape}")
        if not np.all(np.isfinite(box)) or np.any(box <= 0):
            raise ValueError(f"box lengths must be positive and finite; got {box.tolist()}")
        periodic = self.periodic
        try:
            flags = tuple(periodic)
        except TypeError:
            flags = ()
        if len(flags) != 2 or not all(isinstance(f, (bool, np.bool_)) for f in flags):
            raise ValueError(f"periodic must be two booleans (x, y); got {periodic!r}")
        periodic = (bool(flags[0]), bool(flags[1]))
        rmax = float(radii.max())
        if any(box[a] <= 4.0 * rmax for a in (0, 1) if periodic[a]):
            raise ValueError(
                f"box {box.tolist()} is too small: each periodic length must exceed 4 x the largest radius "
                f"({4.0 * rmax!r}) for a unique minimum image"
            )
        for a, name in ((0, "x"), (1, "y")):
            if not periodic[a]:
                bad = (positions[:, a] < 0) | (positions[:, a] > box[a])
                if bad.any():
                    i = first_bad_row(bad)
                    raise ValueError(f"grain {i} at {name} = {float(positions[i, a])!r} lies outside [0, "
                                     f"{float(box[a])!r}], the box along the non-periodic {name} axis")

        tilt = self.tilt
        if isinstance(tilt, (bool, np.bool_)) or not isinstance(tilt, (int, float, np.integer, np.floating)):
            raise ValueError(f"tilt must be a number (the box's xy tilt); got {tilt!r}")
        tilt = float(tilt)
        if not math.isfinite(tilt):
            raise ValueError(f"tilt must be finite; got {tilt!r}")
        if tilt != 0.0 and not all(periodic):
            raise ValueError(f"a tilted box (tilt {tilt!r}) must be periodic in x and y; got periodic = {periodic}")
        tilt = canonical_tilt(tilt, float(box[0]))

        # Wrap into the box; positions already inside are untouched bit for bit.
        positions = wrap_into_box(positions, box, tilt, periodic)

        contacts = self.contacts
        forces = self.forces
        if contacts is not None:
            try:
                raw = np.asarray(contacts)
            except (TypeError, ValueError):
                raise ValueError("contacts must be an (M, 2) array of grain indices") from None
            if raw.size == 0:
                raw = raw.reshape(0, 2)
            if raw.ndim != 2 or raw.shape[1] != 2:
                raise ValueError(f"contacts must have shape (M, 2); got {raw.shape}")
            if raw.dtype.kind == "f":
                if not np.all(np.isfinite(raw)) or np.any(raw != np.round(raw)):
                    raise ValueError("contacts must hold integer grain indices")
            elif raw.dtype.kind not in "iu" and raw.size:
                raise ValueError(f"contacts must hold integer grain indices; got dtype {raw.dtype}")
            contacts = np.array(raw, dtype=np.int64, copy=True)
            if contacts.size:
                bad = (contacts < 0) | (contacts >= n)
                if bad.any():
                    k = first_bad_row(bad)
                    raise ValueError(f"contact {k} {contacts[k].tolist()} refers to a grain outside 0..{n - 1}")
                bad = contacts[:, 0] >= contacts[:, 1]
                if bad.any():
                    k = int(np.flatnonzero(bad)[0])
                    raise ValueError(f"contacts must be listed as (i, j) with i < j; contact {k} is {contacts[k].tolist()}")
                code = contacts[:, 0] * n + contacts[:, 1]
                order = np.argsort(code, kind="stable")
                dup = np.flatnonzero(code[order][1:] == code[order][:-1])
                if dup.size:
                    k = int(order[dup[0] + 1])
                    raise ValueError(f"contact {k} {contacts[k].tolist()} is listed twice")
        if forces is not None:
            if contacts is None:
                raise ValueError("forces given without contacts")
            forces = _float_array(forces, "forces")
            if forces.size == 0 and contacts.shape[0] == 0:
                forces = forces.reshape(0, 2)
            if forces.shape != contacts.shape:
                raise ValueError(f"forces must have shape {contacts.shape} to match contacts; got {forces.shape}")
            bad = ~np.isfinite(forces)
            if bad.any():
                k = first_bad_row(bad)
                raise ValueError(f"forces must be finite; contact {k} has {forces[k].tolist()}")

        metadata = self.metadata
        if metadata is None:
            metadata = {}
        if not isinstance(metadata, dict):
            raise ValueError(f"metadata must be a dict; got {type(metadata).__name__}")

        for arr in (positions, radii, box, contacts, forces):
            if arr is not None:
                arr.setflags(write=False)
        set_(self, "positions", positions)
        set_(self, "radii", radii)
        set_(self, "box", box)
        set_(self, "contacts", contacts)
        set_(self, "forces", forces)
        set_(self, "metadata", dict(metadata))
        set_(self, "tilt", tilt)
        set_(self, "periodic", periodic)

    # ------------------------------------------------------------------ properties
    @property
    def n_grains(self) -> int:
        return int(self.radii.shape[0])

    @property
    def periodic_box(self) -> Box:
        """The box as one value (:class:`quadrons.box.Box`: lengths, tilt, periodic axes), with its operations
        (minimum image, wrap, lattice images); ``box``, ``tilt`` and ``periodic`` are its stored parts."""
        return Box(float(self.box[0]), float(self.box[1]), self.tilt, self.periodic)

    @property
    def box_area(self) -> float:
        """Lx Ly (a tilt does not change the area of the periodic cell)."""
        return self.periodic_box.area

    @property
    def lattice(self) -> np.ndarray:
        """The periodic lattice's basis as rows, shape (2, 2): a = (Lx, 0), b = (tilt, Ly)."""
        return self.periodic_box.lattice

    @property
    def doubly_periodic(self) -> bool:
        """Periodic in x and y (a torus), the case of the paper and of our DEM."""
        return self.periodic_box.doubly_periodic

    def minimum_image(self, d: np.ndarray) -> np.ndarray:
        """:func:`~quadrons.box.minimum_image_vectors` of separations ``d`` (shape (..., 2)) in this packing's box.

        Parameters
        ----------
        d : array_like, shape (..., 2)
            Raw separations :math:`x_j - x_i` (length units).

        Returns
        -------
        ndarray, shape (..., 2)
            The minimum-image separations (length units).
        """
        return self.periodic_box.minimum_image(d)

    @property
    def phi(self) -> float:
        """Packing fraction: total disc area / box area."""
        return float(np.pi * np.sum(self.radii**2) / self.box_area)

    # ------------------------------------------------------------------ I/O
    def metadata_json(self) -> str:
        """The metadata as a canonical JSON string (sorted keys; numpy scalars become numbers)."""
        try:
            return json.dumps(self.metadata, sort_keys=True, default=_json_default, allow_nan=True)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"metadata is not JSON-serialisable: {one_line(exc)}") from None

    def replicate(self, nx: int, ny: int) -> "Packing":
        """The same periodic packing tiled ``nx`` x ``ny`` times (a packing of nx ny N grains in an nx Lx x ny Ly box).

        Grain ``k`` of copy ``(a, b)`` is grain ``(a ny + b) N + k``, at ``x_k + a (Lx, 0) + b (tilt, Ly)``; a tilted
        box's replica has the tilt ``ny tilt`` (reduced as always). Each contact
        (i, j) of copy (a, b) joins i to the copy of j that holds its minimum image, so the contact network (and
        every structure statistic) of the replica is the original's, repeated. Forces are repeated; metadata
        gains ``replicated_from`` = (nx, ny).

        Parameters
        ----------
        nx, ny : int
            Copies along a = (Lx, 0) and along b = (tilt, Ly) (>= 1 each).

        Returns
        -------
        Packing
            The replica, in a box (nx Lx, ny Ly); contacts listed as (i, j) with i < j again (the force sign
            flipped where a pair was swapped).

        Raises
        ------
        ValueError
            ``nx`` or ``ny`` not a positive integer, or a box that is not doubly periodic.

        Examples
        --------
        >>> import numpy as np
        >>> p = Packing(positions=np.array([[0.5, 0.5], [1.5, 0.5]]), radii=np.array([0.5, 0.5]),
        ...             box=np.array([4.0, 2.5]), contacts=np.array([[0, 1]]), forces=np.array([[-1.0, 0.0]]))
        >>> r = p.replicate(2, 3)
        >>> r.n_grains, r.box.tolist(), r.contacts.shape, r.metadata["replicated_from"]
        (12, [8.0, 7.5], (6, 2), [2, 3])
        """
        for name, k in (("nx", nx), ("ny", ny)):
            if isinstance(k, bool) or int(k) != k or k < 1:
                raise ValueError(f"{name} must be a positive integer; got {k!r}")
        if not self.doubly_periodic:
            raise ValueError(f"only a doubly periodic packing can be replicated; this one has periodic = "
                             f"{self.periodic}")
        nx, ny = int(nx), int(ny)
        n = self.n_grains
        shifts = np.array([(a, b) for a in range(nx) for b in range(ny)], dtype=np.float64)
        positions = (self.positions[None, :, :] + (shifts @ self.lattice)[:, None, :]).reshape(-1, 2)
        radii = np.tile(self.radii, nx * ny)
        contacts = forces = None
        if self.contacts is not None:
            c = self.contacts
            d = self.positions[c[:, 1]] - self.positions[c[:, 0]]
            # d - its minimum image = jump_x a + jump_y b: j's minimum image lies in the copy (a, b) - jump
            jump = self._lattice_coordinates(d - self.minimum_image(d))
            blocks = []
            for a in range(nx):
                for b in range(ny):
                    ta = (a - jump[:, 0]) % nx
                    tb = (b - jump[:, 1]) % ny
                    blocks.append(np.column_stack([(a * ny + b) * n + c[:, 0], (ta * ny + tb) * n + c[:, 1]]))
            contacts = np.vstack(blocks) if blocks else np.zeros((0, 2), np.int64)
            forces = None if self.forces is None else np.tile(self.forces, (nx * ny, 1))
            swap = contacts[:, 0] > contacts[:, 1]
            contacts[swap] = contacts[swap][:, ::-1]
            if forces is not None:
                forces[swap] = -forces[swap]  # the force on the new first grain
        meta = dict(self.metadata)
        meta["replicated_from"] = [nx, ny]
        return Packing(
            positions=positions,
            radii=radii,
            box=self.box * np.array([nx, ny]),
            contacts=contacts,
            forces=forces,
            metadata=meta,
            tilt=ny * self.tilt,
        )

    def _lattice_coordinates(self, v: np.ndarray) -> np.ndarray:
        """Integer (m, n) of lattice vectors v = m a + n b, shape (..., 2) -> (..., 2) int64."""
        n = np.round(v[..., 1] / self.box[1])
        m = np.round((v[..., 0] - n * self.tilt) / self.box[0])
        return np.stack([m, n], axis=-1).astype(np.int64)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the packing ``.npz`` of DESIGN.md to ``path``, atomically.

        The file is written to a temporary file in the same folder and moved onto ``path`` with
        :func:`os.replace`, so ``path`` is either the complete new file or untouched; concurrent writers of the
        same path each produce a complete file. ``path`` is used as given (no ``.npz`` is appended).

        ``tilt`` is written only for a tilted box, ``periodic`` only for a bounded one, ``contacts`` and ``forces``
        only where known.

        Parameters
        ----------
        path : path-like
            The file to write.

        Returns
        -------
        pathlib.Path
            The path written.
        """
        path = Path(path)
        meta = self.metadata_json()
        arrays: dict[str, np.ndarray] = {
            "positions": self.positions,
            "radii": self.radii,
            "box": self.box,
            "metadata": np.array(meta),
        }
        if self.tilt != 0.0:  # written only for a tilted box: an orthogonal box's file is as before
            arrays["tilt"] = np.array(self.tilt)
        if not self.doubly_periodic:  # written only for a bounded box
            arrays["periodic"] = np.array(self.periodic, dtype=bool)
        if self.contacts is not None:
            arrays["contacts"] = self.contacts
        if self.forces is not None:
            arrays["forces"] = self.forces
        with atomic_write(path, "wb") as fh:
            np.savez(fh, **arrays)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike, frame: int | None = None) -> "Packing":
        """Read a packing: our ``.npz`` (with or without contacts), a 2D LAMMPS ``dump custom`` file or a LAMMPS data
        file (plain or gzip).

        The format is recognised from the file's content, not its name.

        Parameters
        ----------
        path : path-like
        frame : int, optional
            Which frame of a LAMMPS dump: 0-based, negative counts from the end; default the last. An ``.npz``
            holds one packing (frame 0 or -1). :func:`lammps_frames` iterates over all of them.

        Raises
        ------
        ValueError
            One line naming the problem: missing file, unknown format, truncated or corrupt file, missing key or
            column, non-finite values, non-positive radius, box too small, an unknown LAMMPS boundary, a tilted
            box with a bounded axis, an out-of-plane tilted LAMMPS box, 3D dump, a frame the file does not have.
        """
        return _build(io.read(path, frame))


def load_packing(path: str | os.PathLike, frame: int | None = None) -> Packing:
    """Read a packing file; see :meth:`Packing.load`.

    Parameters
    ----------
    path : path-like
        Our ``.npz``, a 2D LAMMPS dump or a LAMMPS data file (plain or gzip); the format is told by the content.
    frame : int, optional
        Which frame of a LAMMPS dump (0-based, negative from the end); default the last.

    Returns
    -------
    Packing
    """
    return Packing.load(path, frame)


def lammps_frames(path: str | os.PathLike) -> Iterator[Packing]:
    """Every frame of a LAMMPS dump (plain or gzip), in file order, one at a time (the file is streamed: a
    trajectory larger than memory is fine). An ``.npz`` yields its one packing. Each packing's metadata has
    ``timestep`` and ``frame`` (0-based). A bad frame raises its one-line ValueError when it is reached, after the
    frames before it were yielded.

    Parameters
    ----------
    path : path-like
        A LAMMPS dump; an ``.npz`` or LAMMPS data file yields its one packing.

    Yields
    ------
    Packing
        Each frame, checked.
    """
    for read in io.frames(path):
        yield _build(read)


def _build(read: io.Read) -> Packing:
    """The Packing of what a reader read; a failed check is named with the file (and frame) it came from."""
    try:
        return Packing(**read.fields)
    except ValueError as exc:
        raise ValueError(f"{read.where}: {one_line(exc)}") from None
