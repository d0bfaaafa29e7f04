"""The :class:`Packing`: an assembly of discs in a periodic (or partly bounded) box, ours or another code's.

Ground floor of the package: imports nothing of ``quadrons``.

File formats (stable; DESIGN.md "File formats")
-----------------------------------------------
Our ``.npz``:
    ``positions`` (N, 2) float64 in [0, Lx) x [0, Ly); ``radii`` (N,); ``box`` (2,) = (Lx, Ly); optional ``tilt``
    (a 0-d float, the xy tilt of a sheared box: the lattice is spanned by (Lx, 0) and (tilt, Ly); written only when
    non-zero, absent = 0; positions then lie in that parallelogram); optional ``periodic`` (2,) bool, the periodic
    axes (written only for a bounded box, absent = both periodic; positions along a bounded axis lie in [0, L]);
    ``contacts`` (M, 2) int64 with i < j, force-carrying; ``forces`` (M, 2), the force on grain i from grain j;
    ``metadata`` a JSON string (a 0-d unicode array). ``contacts`` and ``forces`` may be absent: a file without
    ``contacts`` gets them from geometry (overlap > -tol, :func:`quadrons.network.contacts_from_geometry`).
A 2D LAMMPS ``dump custom`` text file, plain or gzip-compressed:
    ``ITEM: TIMESTEP`` / ``ITEM: NUMBER OF ATOMS`` / ``ITEM: BOX BOUNDS pp pp pp`` (orthogonal, periodic in x and
    y) or ``ITEM: BOX BOUNDS xy xz yz pp pp pp`` (triclinic: a sheared, Lees-Edwards box; its bounds lines are the
    bounding box and the tilts, and only ``xy`` may be non-zero, as in any 2D LAMMPS run) / ``ITEM: ATOMS id ...
    x y ... radius`` (or ``diameter``; coordinates ``x y``, ``xu yu``, scaled ``xs ys`` or ``xsu ysu``). The file is
    streamed frame by frame: the last frame is used unless another is asked for (:meth:`Packing.load`'s
    ``frame``; :func:`lammps_frames` yields each); a non-periodic axis (``ff``, ``fs``, ``sm``, ...: walls or a
    shrink-wrapped box) is read as bounded (:attr:`Packing.periodic`); positions are shifted to the box origin and
    wrapped along the periodic axes; grains are
    ordered by atom id. A ``z`` column (or ``zu``, ``zs``, ``zsu``) must be constant (a 2D run). A LAMMPS dump
    carries no contacts.
A LAMMPS data file (``write_data``; plain or gzip) of ``atom_style sphere``:
    a title line, a header with ``N atoms`` and the ``xlo xhi`` / ``ylo yhi`` bounds (an ``xy xz yz`` line may
    give an xy tilt; xz and yz must be zero), and an ``Atoms`` section ``id type diameter density x y z
    [ix iy iz]`` (other sections are skipped). A data file does not record the boundary conditions: the box is
    read as periodic in x and y (``quadrons analyze --boundary`` says otherwise).

Every problem with a file or with the arrays raises a one-line :class:`ValueError` naming it.
"""

from __future__ import annotations

import collections
import gzip
import json
import math
import os
import re
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from .atomic import atomic_write

__all__ = ["Packing", "load_packing", "lammps_frames", "canonical_tilt", "minimum_image_vectors", "wrap_into_box",
           "lattice_images"]

#: Keys a packing ``.npz`` must have.
REQUIRED_KEYS = ("positions", "radii", "box")


def _one_line(exc: BaseException) -> str:
    """First line of an exception's message (our errors are one line long)."""
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]


def _float_array(value: Any, name: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be an array of numbers ({_one_line(exc)})") from None
    return arr


def _first_bad(mask: np.ndarray) -> int:
    """Index of the first grain (row) where ``mask`` is true."""
    rows = np.flatnonzero(mask.reshape(mask.shape[0], -1).any(axis=1))
    return int(rows[0])


def _json_default(obj: Any) -> Any:
    """Let numpy scalars and arrays (and paths) through ``json.dumps``."""
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON-serialisable")


def canonical_tilt(tilt: float, lx: float) -> float:
    """The tilt of the same lattice in [-Lx/2, Lx/2).

    The periodic lattice of a box with lengths (Lx, Ly) and tilt xy is spanned by a = (Lx, 0) and b = (xy, Ly);
    b + k a spans the same lattice for any integer k, so xy and xy + k Lx describe one periodic packing (LAMMPS
    "flips" its box the same way). A tilt already in the range is returned unchanged, bit for bit.
    """
    t = float(tilt)
    if -0.5 * lx <= t < 0.5 * lx:
        return t + 0.0  # -0.0 -> 0.0
    return t - lx * math.floor(t / lx + 0.5) + 0.0


def minimum_image_vectors(d: np.ndarray, box: np.ndarray, tilt: float = 0.0,
                          periodic: tuple[bool, bool] = (True, True)) -> np.ndarray:
    """Minimum-image separation vectors in a periodic box, orthogonal or tilted.

    Parameters
    ----------
    d : ndarray, shape (..., 2)
        Raw separations :math:`x_j - x_i` (length units).
    box : ndarray, shape (2,)
        Periodic lengths (Lx, Ly).
    tilt : float
        The box's tilt xy (length units; the lattice is spanned by (Lx, 0) and (xy, Ly)); 0 for an orthogonal box.
    periodic : (bool, bool)
        Which axes are periodic; a separation along a non-periodic (bounded) axis is left as it is.

    Returns
    -------
    ndarray, shape (..., 2)
        For an orthogonal box :math:`d - L\\,\\mathrm{round}(d/L)`, each component in [-L/2, L/2]. For a tilted
        one, the y component is reduced first (by multiples of (xy, Ly)), then x (by multiples of (Lx, 0)), as
        LAMMPS does: the result is the shortest image of every separation shorter than min(Lx, Ly)/2, which
        includes every contact of a valid :class:`Packing`.
    """
    box = np.asarray(box, dtype=np.float64)
    d = np.asarray(d, dtype=np.float64)
    if not (periodic[0] and periodic[1]):
        out = np.array(d, dtype=np.float64, copy=True)
        for a in (0, 1):
            if periodic[a]:
                out[..., a] -= box[a] * np.round(out[..., a] / box[a])
        return out
    if tilt == 0.0:
        return d - box * np.round(d / box)
    out = np.array(d, dtype=np.float64, copy=True)
    ny = np.round(out[..., 1] / box[1])
    out[..., 0] -= ny * tilt
    out[..., 1] -= ny * box[1]
    out[..., 0] -= box[0] * np.round(out[..., 0] / box[0])
    return out


def wrap_into_box(points: np.ndarray, box: np.ndarray, tilt: float = 0.0,
                  periodic: tuple[bool, bool] = (True, True)) -> np.ndarray:
    """Points mapped into the periodic cell by lattice translations.

    Parameters
    ----------
    points : ndarray, shape (..., 2)
    box : ndarray, shape (2,)
        Periodic lengths (Lx, Ly).
    tilt : float
        The box's tilt xy; 0 for an orthogonal box.
    periodic : (bool, bool)
        Which axes are periodic; coordinates along a non-periodic axis are left as they are.

    Returns
    -------
    ndarray, shape (..., 2)
        Orthogonal box: each periodic component in [0, L). Tilted: in the parallelogram
        :math:`\\{s\\,a + t\\,b:\\ s, t \\in [0, 1)\\}`, a = (Lx, 0), b = (xy, Ly) (up to one rounding of the
        fractional x coordinate). Points already inside are returned unchanged, bit for bit.
    """
    box = np.asarray(box, dtype=np.float64)
    p = np.array(points, dtype=np.float64, copy=True)
    if tilt == 0.0:
        # fmod is exact, so points already inside are untouched; a tiny negative coordinate can round to exactly
        # L, which is mapped to 0.
        outside = ((p < 0) | (p >= box)) & np.asarray(periodic, dtype=bool)
        if outside.any():
            wrapped = np.mod(p, box)
            wrapped = np.where(wrapped >= box, wrapped - box, wrapped)
            p = np.where(outside, wrapped, p)
        return p
    lx, ly = float(box[0]), float(box[1])

    def frac_x(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return (x - tilt * (y / ly)) / lx

    x, y = p[..., 0], p[..., 1]
    outside = (y < 0) | (y >= ly)
    sx = frac_x(x, y)
    outside |= (sx < 0) | (sx >= 1)
    if not outside.any():
        return p
    xo, yo = x[outside], y[outside]
    ny = np.floor(yo / ly)
    yo = yo - ny * ly
    under, over = yo < 0, yo >= ly  # rounding at the edges
    yo = np.where(under, yo + ly, np.where(over, yo - ly, yo))
    ny = ny - under + over
    yo = np.where(yo < 0, 0.0, yo)
    xo = xo - ny * tilt
    nx = np.floor(frac_x(xo, yo))
    xo = xo - nx * lx
    sx = frac_x(xo, yo)
    xo = np.where(sx < 0, xo + lx, np.where(sx >= 1, xo - lx, xo))
    x[outside], y[outside] = xo, yo
    return p


def lattice_images(points: np.ndarray, box: np.ndarray, tilt: float,
                   margin: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The points of a periodic cell and their images that lie within ``margin`` of it.

    Parameters
    ----------
    points : ndarray, shape (N, 2)
        Points in the cell (wrapped).
    box, tilt
        The cell: a = (Lx, 0), b = (tilt, Ly).
    margin : float or ndarray, shape (N,)
        Distance from the cell within which an image is kept (one for all points or one per point).

    Returns
    -------
    images : ndarray, shape (K, 2)
        The N points first, then their images x + m a + n b, (m, n) in {-1, 0, 1}^2 without (0, 0), in that
        loop order, kept where the image's fractional coordinates (s, t) are within the margin of [0, 1]^2 (in
        fractional units margin |b| / (Lx Ly) across the edges along b, margin / Ly across those along a).
    owner : ndarray, shape (K,), int
        The point each row is an image of.
    """
    lx, ly = float(box[0]), float(box[1])
    t = points[:, 1] / ly
    s = (points[:, 0] - tilt * t) / lx
    ms = margin * np.hypot(tilt, ly) / (lx * ly)
    mt = margin / ly
    lattice = np.array([[lx, 0.0], [tilt, ly]])
    images, owner = [points], [np.arange(points.shape[0])]
    for m in (-1, 0, 1):
        for n in (-1, 0, 1):
            if m == 0 and n == 0:
                continue
            keep = np.flatnonzero((s + m > -ms) & (s + m < 1 + ms) & (t + n > -mt) & (t + n < 1 + mt))
            images.append(points[keep] + m * lattice[0] + n * lattice[1])
            owner.append(keep)
    return np.concatenate(images), np.concatenate(owner)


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
        Periodic lengths (Lx, Ly). Each must exceed 4 x the largest radius (twice the largest diameter), so that a
        pair of discs has a unique minimum image within contact distance.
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
            i = _first_bad(bad)
            raise ValueError(f"radii must be finite; grain {i} has {float(radii[i])!r}")
        bad = radii <= 0
        if bad.any():
            i = _first_bad(bad)
            raise ValueError(f"radii must be positive; grain {i} has {float(radii[i])!r}")

        positions = _float_array(self.positions, "positions")
        if positions.shape != (n, 2):
            raise ValueError(f"positions must have shape (N, 2) = ({n}, 2) to match radii; got {positions.shape}")
        bad = ~np.isfinite(positions)
        if bad.any():
            i = _first_bad(bad)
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
                    i = _first_bad(bad)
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
                    k = _first_bad(bad)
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
                k = _first_bad(bad)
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
    def box_area(self) -> float:
        """Lx Ly (a tilt does not change the area of the periodic cell)."""
        return float(self.box[0] * self.box[1])

    @property
    def lattice(self) -> np.ndarray:
        """The periodic lattice's basis as rows, shape (2, 2): a = (Lx, 0), b = (tilt, Ly)."""
        return np.array([[self.box[0], 0.0], [self.tilt, self.box[1]]])

    @property
    def doubly_periodic(self) -> bool:
        """Periodic in x and y (a torus), the case of the paper and of our DEM."""
        return self.periodic == (True, True)

    def minimum_image(self, d: np.ndarray) -> np.ndarray:
        """:func:`minimum_image_vectors` of separations ``d`` (shape (..., 2)) in this packing's box."""
        return minimum_image_vectors(d, self.box, self.tilt, self.periodic)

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
            raise ValueError(f"metadata is not JSON-serialisable: {_one_line(exc)}") from None

    def replicate(self, nx: int, ny: int) -> "Packing":
        """The same periodic packing tiled ``nx`` x ``ny`` times (a packing of nx ny N grains in an nx Lx x ny Ly box).

        Grain ``k`` of copy ``(a, b)`` is grain ``(a ny + b) N + k``, at ``x_k + a (Lx, 0) + b (tilt, Ly)``; a tilted
        box's replica has the tilt ``ny tilt`` (reduced as always). Each contact
        (i, j) of copy (a, b) joins i to the copy of j that holds its minimum image, so the contact network (and
        every structure statistic) of the replica is the original's, repeated. Forces are repeated; metadata
        gains ``replicated_from`` = (nx, ny).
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
            column, non-finite values, non-positive radius, box too small, non-periodic or out-of-plane tilted
            LAMMPS box, 3D dump,
            a frame the file does not have.
        """
        if frame is not None and (isinstance(frame, bool) or not isinstance(frame, (int, np.integer))):
            raise ValueError(f"frame must be an integer; got {frame!r}")
        path = Path(path)
        kind = _file_kind(path)
        if kind in ("npz", "lammps-data"):
            if frame not in (None, 0, -1):
                what = "an .npz" if kind == "npz" else "a LAMMPS data file"
                raise ValueError(f"packing file {str(path)!r} is {what}, which holds one packing: frame {frame} "
                                 f"does not exist")
            return _load_npz(path) if kind == "npz" else _load_lammps_data(path)
        return _load_lammps_dump(path, frame)


def _file_kind(path: Path) -> str:
    """"npz" or "lammps" (plain or gzip) from the first bytes of ``path``; a one-line ValueError otherwise."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(4)
        if head.startswith(b"\x1f\x8b"):  # gzip (LAMMPS writes dump.gz compressed): a compressed dump
            try:
                with gzip.open(path, "rb") as fh:
                    inner = fh.read(4)
            except (OSError, EOFError, zlib.error) as exc:
                raise ValueError(f"gzip file {str(path)!r} is truncated or corrupt: {_one_line(exc)}") from None
            if inner.startswith(b"ITEM"):
                return "lammps"
            if _looks_like_lammps_data(path, gzip.open):
                return "lammps-data"
            raise ValueError(f"gzip file {str(path)!r} holds neither a LAMMPS dump (which starts with 'ITEM:') nor "
                             f"a LAMMPS data file")
    except FileNotFoundError:
        raise ValueError(f"packing file {str(path)!r} does not exist") from None
    except IsADirectoryError:
        raise ValueError(f"packing file {str(path)!r} is a directory") from None
    except OSError as exc:
        raise ValueError(f"cannot read packing file {str(path)!r}: {_one_line(exc)}") from None
    if head.startswith(b"PK"):
        return "npz"
    if head.startswith(b"ITEM"):
        return "lammps"
    if not head:
        raise ValueError(f"packing file {str(path)!r} is empty")
    if _looks_like_lammps_data(path, open):
        return "lammps-data"
    raise ValueError(
        f"packing file {str(path)!r} is neither a .npz archive, nor a LAMMPS dump (which starts with 'ITEM:'), nor a "
        f"LAMMPS data file (a title line, then a header with 'N atoms')"
    )


def _looks_like_lammps_data(path: Path, opener) -> bool:
    """Whether the start of ``path`` reads as a LAMMPS data file: after the title line, a header line 'N atoms'."""
    try:
        with opener(path, "rb") as fh:
            head = fh.read(8192)
    except (OSError, EOFError, zlib.error):
        return False
    lines = head.decode("utf-8", errors="replace").splitlines()[1:60]
    return any(_DATA_ATOMS.match(line.split("#", 1)[0].strip()) for line in lines)


def load_packing(path: str | os.PathLike, frame: int | None = None) -> Packing:
    """Read a packing file; see :meth:`Packing.load`."""
    return Packing.load(path, frame)


def lammps_frames(path: str | os.PathLike) -> Iterator[Packing]:
    """Every frame of a LAMMPS dump (plain or gzip), in file order, one at a time (the file is streamed: a
    trajectory larger than memory is fine). An ``.npz`` yields its one packing. Each packing's metadata has
    ``timestep`` and ``frame`` (0-based). A bad frame raises its one-line ValueError when it is reached, after the
    frames before it were yielded."""
    path = Path(path)
    kind = _file_kind(path)
    if kind in ("npz", "lammps-data"):
        yield _load_npz(path) if kind == "npz" else _load_lammps_data(path)
        return
    where = f"LAMMPS dump {str(path)!r}"
    for index, (first, lines) in enumerate(_lammps_chunks(path, where)):
        yield _parse_lammps_frame(path, where, lines, first, index, f"frame {index}")


# ---------------------------------------------------------------------- readers
def _load_npz(path: Path) -> Packing:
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
        msg = _one_line(exc)
        if msg.startswith(where):
            raise ValueError(msg) from None
        raise ValueError(f"{where} is truncated or corrupt: {msg}") from None
    except (OSError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise ValueError(f"{where} is truncated or corrupt: {_one_line(exc)}") from None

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
            raise ValueError(f"{where}: 'metadata' is not valid JSON ({_one_line(exc)})") from None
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
    try:
        return Packing(
            positions=arrays["positions"],
            radii=arrays["radii"],
            box=arrays["box"],
            contacts=arrays.get("contacts"),
            forces=arrays.get("forces"),
            metadata=metadata,
            tilt=tilt,
            periodic=periodic,
        )
    except ValueError as exc:
        raise ValueError(f"{where}: {_one_line(exc)}") from None


def _by_atom_id(table: np.ndarray, id_col: int, where: str) -> tuple[np.ndarray, np.ndarray]:
    """The rows of ``table`` in ascending atom id, and the sorted ids; repeated ids are an error."""
    order = np.argsort(table[:, id_col], kind="stable")
    table = table[order]
    ids = table[:, id_col]
    if np.any(ids[1:] == ids[:-1]):
        raise ValueError(f"{where}: atom ids repeat")
    return table, ids


def _require_2d(z: np.ndarray, name: str, tol: float, ids: np.ndarray, where: str) -> None:
    """A 2D LAMMPS run keeps every z at one value: a spread above ``tol`` means a 3D system."""
    if not np.all(np.isfinite(z)):
        raise ValueError(f"{where}: the '{name}' column has non-finite values (atom id "
                         f"{int(ids[_first_bad(~np.isfinite(z))])})")
    spread = float(np.max(z) - np.min(z))
    if spread > tol:
        raise ValueError(f"{where}: the '{name}' column varies (spread {spread!r}): this is not a 2D packing")


_DATA_ATOMS = re.compile(r"^(\d+)\s+atoms$")
_DATA_BOUNDS = {"xlo xhi": 0, "ylo yhi": 1, "zlo zhi": 2}


def _load_lammps_data(path: Path) -> Packing:
    """A LAMMPS data file (``write_data``, or one written for ``read_data``) of ``atom_style sphere``: the header's
    atom count and box, the ``Atoms`` section ``id type diameter density x y z [ix iy iz]``. A data file does not
    record the boundary conditions (the input script does): the box is read as periodic in x and y."""
    where = f"LAMMPS data file {str(path)!r}"
    opener = gzip.open if _is_gzip(path) else open
    try:
        with opener(path, "rt", encoding="utf-8", errors="strict") as fh:
            lines = fh.read().splitlines()
    except (EOFError, zlib.error, gzip.BadGzipFile) as exc:
        raise ValueError(f"{where} is truncated or corrupt: {_one_line(exc)}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read {where}: {_one_line(exc)}") from None

    def content(line: str) -> str:
        return line.split("#", 1)[0].strip()

    def numeric(text: str) -> bool:
        try:
            float(text.split()[0])
        except (ValueError, IndexError):
            return False
        return True

    n = None
    bounds: dict[int, tuple[float, float]] = {}
    tilts = (0.0, 0.0, 0.0)
    k = 1  # line 0 is the title
    while k < len(lines):
        text = content(lines[k])
        if text and not numeric(text):
            break  # the first section
        if text:
            parts = text.split()
            key = " ".join(p for p in parts if not numeric(p))
            vals = [p for p in parts if numeric(p)]
            try:
                if key == "atoms":
                    n = int(vals[0])
                elif key in _DATA_BOUNDS:
                    lo, hi = float(vals[0]), float(vals[1])
                    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
                        raise ValueError
                    bounds[_DATA_BOUNDS[key]] = (lo, hi)
                elif key == "xy xz yz":
                    tilts = tuple(float(v) for v in vals[:3])
            except (ValueError, IndexError):
                raise ValueError(f"{where}: bad header line {k + 1}: {lines[k].strip()!r}") from None
        k += 1
    if n is None:
        raise ValueError(f"{where} has no 'N atoms' line in its header")
    if n < 1:
        raise ValueError(f"{where} has {n} atoms")
    for a, name in enumerate(("xlo xhi", "ylo yhi")):
        if a not in bounds:
            raise ValueError(f"{where} has no '{name}' line in its header")
    if len(tilts) != 3 or not all(math.isfinite(t) for t in tilts):
        raise ValueError(f"{where}: bad 'xy xz yz' line (three finite tilts needed); got {tilts!r}")
    if tilts[1] != 0.0 or tilts[2] != 0.0:
        raise ValueError(f"{where}: the box is tilted out of the xy plane (xy xz yz = "
                         f"{' '.join(repr(t) for t in tilts)}); a 2D box can only have an xy tilt")
    xy = float(tilts[0])

    # sections: a title line (not a number), then its numeric lines
    atoms_at, style = None, None
    while k < len(lines):
        text = content(lines[k])
        if text and not numeric(text):
            if text == "Atoms":
                atoms_at = k
                comment = lines[k].split("#", 1)[1].strip() if "#" in lines[k] else ""
                style = comment.split()[0] if comment else None
                break
        k += 1
    if atoms_at is None:
        raise ValueError(f"{where} has no 'Atoms' section")
    if style is not None and style != "sphere":
        raise ValueError(f"{where}: its Atoms section is of atom style {style!r}; only 'sphere' (id type diameter "
                         f"density x y z) carries the radii this reader needs")
    rows: list[list[str]] = []
    k = atoms_at + 1
    while k < len(lines) and len(rows) < n:
        text = content(lines[k])
        if text:
            if not numeric(text):
                break
            rows.append(text.split())
        k += 1
    if len(rows) < n:
        raise ValueError(f"{where} is truncated: its Atoms section lists {len(rows)} of {n} atoms")
    ncol = {len(r) for r in rows}
    if ncol - {7, 10}:
        bad = next(i for i, r in enumerate(rows) if len(r) not in (7, 10))
        raise ValueError(f"{where}: Atoms line {bad + 1} has {len(rows[bad])} values; atom style sphere has 7 (id type "
                         f"diameter density x y z) or 10 (with image flags)")
    try:
        table = np.array([r[:7] for r in rows], dtype=np.float64)
    except ValueError as exc:
        raise ValueError(f"{where}: non-numeric atom data ({_one_line(exc)})") from None
    table, ids = _by_atom_id(table, 0, where)
    (xlo, xhi), (ylo, yhi) = bounds[0], bounds[1]
    _require_2d(table[:, 6], "z", 1e-9 * max(xhi - xlo, yhi - ylo), ids, where)
    metadata = {
        "source": "lammps-data",
        "file": str(path),
        "box_origin": [xlo, ylo],
        "boundary": "read as periodic in x and y (a data file does not record the boundary)",
        "coordinate_digits": _significant_digits([r[c] for r in rows[:2000] for c in (4, 5)]),
        "atom_ids": ids.astype(np.int64).tolist(),
    }
    if xy != 0.0:
        metadata["box_tilt_xy"] = xy
    try:
        return Packing(positions=np.column_stack([table[:, 4] - xlo, table[:, 5] - ylo]), radii=0.5 * table[:, 2],
                       box=np.array([xhi - xlo, yhi - ylo]), metadata=metadata, tilt=xy)
    except ValueError as exc:
        raise ValueError(f"{where}: {_one_line(exc)}") from None


def _significant_digits(texts: list[str]) -> int:
    """The most significant digits any of ``texts`` (numbers as printed) carries: the precision of the format that
    wrote them (LAMMPS' default dump format ``%g`` prints 6)."""
    best = 0
    for t in texts:
        mant = t.lstrip("+-").split("e")[0].split("E")[0].replace(".", "").lstrip("0")
        best = max(best, len(mant.rstrip("0")) if "." not in t.split("e")[0].split("E")[0] else len(mant))
    return best


#: Coordinate columns of a LAMMPS dump, in order of preference: (x name, y name, scaled?).
_LAMMPS_COORDS = (("x", "y", False), ("xu", "yu", False), ("xs", "ys", True), ("xsu", "ysu", True))


_FRAME_ITEMS = ("ITEM: UNITS", "ITEM: TIME", "ITEM: TIMESTEP")


def _lammps_chunks(path: Path, where: str) -> Iterator[tuple[int, list[str]]]:
    """The frames of a dump as (index of its first line in the file, its lines), streamed. A frame begins at its
    first header item (``ITEM: UNITS`` and ``ITEM: TIME`` of dump_modify, or ``ITEM: TIMESTEP``) once the frame
    before has had its ``ITEM: TIMESTEP``."""
    opener = gzip.open if _is_gzip(path) else open
    current: list[str] = []
    first = 0
    has_timestep = False
    try:
        with opener(path, "rt", encoding="utf-8", errors="strict", newline=None) as fh:
            for number, line in enumerate(fh):
                line = line.rstrip("\n")
                item = line.strip()
                if has_timestep and item in _FRAME_ITEMS:
                    yield first, current
                    current, first, has_timestep = [], number, False
                current.append(line)
                if item == "ITEM: TIMESTEP":
                    has_timestep = True
    except (EOFError, zlib.error, gzip.BadGzipFile) as exc:
        raise ValueError(f"{where} is truncated or corrupt: {_one_line(exc)}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read {where}: {_one_line(exc)}") from None
    if current:
        yield first, current


def _is_gzip(path: Path) -> bool:
    with open(path, "rb") as fh:
        return fh.read(2) == b"\x1f\x8b"


def _load_lammps_dump(path: Path, frame: int | None = None) -> Packing:
    """Frame ``frame`` (0-based, negative from the end; None: the last) of the LAMMPS dump at ``path``."""
    where = f"LAMMPS dump {str(path)!r}"
    chunks = _lammps_chunks(path, where)
    if frame is not None and frame >= 0:
        count = 0
        for first, lines in chunks:
            if count == frame:
                return _parse_lammps_frame(path, where, lines, first, count, f"frame {count}")
            count += 1
        raise ValueError(f"{where} has {count} frames; frame {frame} does not exist")
    keep = 1 if frame is None else -frame
    last: collections.deque = collections.deque(maxlen=keep)
    count = 0
    for chunk in chunks:
        last.append(chunk)
        count += 1
    if len(last) < keep:
        raise ValueError(f"{where} has {count} frames; frame {frame} does not exist")
    first, lines = last[0]
    index = count - keep
    return _parse_lammps_frame(path, where, lines, first, index, "the last frame" if keep == 1 else f"frame {index}")


def _parse_lammps_frame(path: Path, where: str, lines: list[str], first: int, index: int, label: str) -> Packing:
    """One frame's lines (from its first header item to the next frame's) as a Packing; ``first`` is the index of
    its first line in the file (for messages), ``label`` how messages name it ("the last frame", "frame 3")."""
    starts = [k for k, line in enumerate(lines) if line.strip() == "ITEM: TIMESTEP"]
    if not starts:
        raise ValueError(f"{where} has no 'ITEM: TIMESTEP' line")
    k = starts[-1]
    end = len(lines)

    def need(idx: int, what: str) -> str:
        if idx >= end:
            raise ValueError(f"{where} is truncated: {label} ends before {what}")
        return lines[idx]

    def at(idx: int) -> int:  # 1-based line number in the file
        return first + idx + 1

    try:
        timestep = int(need(k + 1, "its timestep").split()[0])
    except (ValueError, IndexError):
        if k + 1 >= end:
            raise
        raise ValueError(f"{where}: bad timestep line {lines[k + 1]!r}") from None
    if not need(k + 2, "'ITEM: NUMBER OF ATOMS'").startswith("ITEM: NUMBER OF ATOMS"):
        raise ValueError(f"{where}: expected 'ITEM: NUMBER OF ATOMS' at line {at(k + 2)}, got {lines[k + 2]!r}")
    try:
        n = int(need(k + 3, "the number of atoms").split()[0])
    except (ValueError, IndexError):
        if k + 3 >= end:
            raise
        raise ValueError(f"{where}: bad number of atoms {lines[k + 3]!r}") from None
    if n < 1:
        raise ValueError(f"{where}: {label} has {n} atoms")

    bounds_line = need(k + 4, "'ITEM: BOX BOUNDS'")
    if not bounds_line.startswith("ITEM: BOX BOUNDS"):
        raise ValueError(f"{where}: expected 'ITEM: BOX BOUNDS' at line {at(k + 4)}, got {bounds_line!r}")
    flags = bounds_line[len("ITEM: BOX BOUNDS"):].split()
    # a triclinic box ("xy xz yz pp pp pp", each bounds line "lo_bound hi_bound tilt")
    triclinic = flags[:3] == ["xy", "xz", "yz"]
    if flags[:2] == ["abc", "origin"]:
        raise ValueError(f"{where}: a general triclinic box ('abc origin', dump_modify triclinic/general yes) is not "
                         f"read; write the dump without triclinic/general (LAMMPS' restricted form, 'xy xz yz')")
    if triclinic:
        flags = flags[3:]
    elif any(f in ("xy", "xz", "yz") for f in flags):
        raise ValueError(f"{where}: unreadable box header {bounds_line.strip()!r}")
    known = {a + b for a in "fsm" for b in "fsm"} | {"pp"}
    for f in flags[:2]:
        if f not in known:
            raise ValueError(f"{where}: unknown boundary {f!r} in {bounds_line.strip()!r} (LAMMPS writes pp, or two of "
                             f"f s m, per axis)")
    periodic = tuple(f == "pp" for f in flags[:2]) if len(flags) >= 2 else (True, True)
    lo_hi = []
    tilts = []
    for a in range(3 if triclinic else 2):
        line = need(k + 5 + a, "the box bounds")
        parts = line.split()
        try:
            lo, hi = float(parts[0]), float(parts[1])
            if triclinic:
                tilts.append(float(parts[2]))
        except (ValueError, IndexError):
            what = " (a triclinic box needs 'lo hi tilt')" if triclinic else ""
            raise ValueError(f"{where}: bad box bounds line {line!r}{what}") from None
        if len(parts) > (3 if triclinic else 2):
            raise ValueError(f"{where}: bad box bounds line {line!r} (too many values)")
        if a == 2:
            break  # the z line of a triclinic box: only its tilt (yz) matters
        if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
            raise ValueError(f"{where}: box bounds must be finite with hi > lo; got {line.strip()!r}")
        lo_hi.append((lo, hi))
    xy = 0.0
    if triclinic:
        xy, xz, yz = tilts
        if xz != 0.0 or yz != 0.0 or not math.isfinite(xy):
            raise ValueError(f"{where}: the box is tilted out of the xy plane (xy, xz, yz = "
                             f"{', '.join(repr(t) for t in tilts)}); a 2D box can only have an xy tilt")
        # a triclinic dump gives the bounding box of the tilted cell (LAMMPS "Triclinic (non-orthogonal)
        # simulation boxes"): xlo = xlo_bound - min(0, xy), xhi = xhi_bound - max(0, xy)
        (blo, bhi) = lo_hi[0]
        lo_hi[0] = (blo - min(0.0, xy), bhi - max(0.0, xy))
        if not lo_hi[0][1] > lo_hi[0][0]:
            raise ValueError(f"{where}: box bounds {blo!r} {bhi!r} leave no room for the tilt xy = {xy!r}")
    atoms_idx = k + 5 + 3
    atoms_line = need(atoms_idx, "'ITEM: ATOMS'")
    if not atoms_line.startswith("ITEM: ATOMS"):
        raise ValueError(f"{where}: expected 'ITEM: ATOMS' at line {at(atoms_idx)}, got {atoms_line!r}")
    columns = atoms_line[len("ITEM: ATOMS"):].split()
    col = {name: c for c, name in enumerate(columns)}
    if "id" not in col:
        raise ValueError(f"{where} has no 'id' column")
    coord = next(((cx, cy, s) for cx, cy, s in _LAMMPS_COORDS if cx in col and cy in col), None)
    if coord is None:
        raise ValueError(f"{where} has no coordinate columns (x y, xu yu, xs ys or xsu ysu)")
    if "radius" in col:
        size_col, size_factor = col["radius"], 1.0
    elif "diameter" in col:
        size_col, size_factor = col["diameter"], 0.5
    else:
        raise ValueError(f"{where} has neither a 'radius' nor a 'diameter' column")

    body = lines[atoms_idx + 1: atoms_idx + 1 + n]
    if len(body) < n:
        raise ValueError(f"{where} is truncated: {label} lists {len(body)} of {n} atoms")
    trailing = [line for line in lines[atoms_idx + 1 + n:] if line.strip()]
    if trailing:
        raise ValueError(f"{where}: {len(trailing)} unexpected lines after the {n} atoms of {label}")
    rows = [line.split() for line in body]
    ncol = len(columns)
    for r, row in enumerate(rows):
        if len(row) != ncol:
            raise ValueError(
                f"{where}: atom line {at(atoms_idx + 1 + r)} has {len(row)} values for {ncol} columns (truncated or "
                f"garbled)"
            )
    try:
        table = np.array(rows, dtype=np.float64)
    except ValueError as exc:
        raise ValueError(f"{where}: non-numeric atom data ({_one_line(exc)})") from None

    table, ids = _by_atom_id(table, col["id"], f"{where} ({label})")
    (xlo, xhi), (ylo, yhi) = lo_hi
    box = np.array([xhi - xlo, yhi - ylo])
    cx, cy, scaled = coord
    x = table[:, col[cx]]
    y = table[:, col[cy]]
    if scaled:  # x = xlo + xs Lx + ys xy, y = ylo + ys Ly
        positions = np.column_stack([x * box[0] + y * xy, y * box[1]])
    else:
        positions = np.column_stack([x - xlo, y - ylo])
    radii = table[:, size_col] * size_factor
    zname = next((c for c in ("z", "zu", "zs", "zsu") if c in col), None)
    if zname is not None:
        tol = 1e-9 if zname.startswith("zs") else 1e-9 * float(max(box))  # scaled: a fraction of the z length
        _require_2d(table[:, col[zname]], zname, tol, ids, where)
    metadata = {
        "source": "lammps-dump",
        "file": str(path),
        "timestep": timestep,
        "frame": index,
        "coordinate_digits": _significant_digits([row[col[c]] for row in rows[:2000] for c in (cx, cy)]),
        "box_origin": [xlo, ylo],
        "atom_ids": ids.astype(np.int64).tolist(),
    }
    if xy != 0.0:
        metadata["box_tilt_xy"] = xy
    if periodic != (True, True):
        metadata["boundary"] = " ".join(flags[:2])
    try:
        return Packing(positions=positions, radii=radii, box=box, metadata=metadata, tilt=xy, periodic=periodic)
    except ValueError as exc:
        which = "" if label == "the last frame" else f" ({label})"
        raise ValueError(f"{where}{which}: {_one_line(exc)}") from None
