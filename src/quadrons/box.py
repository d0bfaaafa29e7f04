"""The periodic box of a packing: minimum images, wrapping, lattice images, the canonical tilt.

A box has lengths :math:`(L_x, L_y)`, an xy tilt (its periodic lattice is spanned by :math:`a = (L_x, 0)` and
:math:`b = (xy, L_y)`; 0 for an orthogonal box) and periodic axes (a bounded axis: walls, or an experiment's field
of view). :class:`Box` holds the three together, as freud's ``Box`` does, with the operations every module needs;
the functions below are the same operations on the bare arrays, as the file format stores them
(:attr:`quadrons.packing.Packing.box`, ``tilt``, ``periodic``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Box", "canonical_tilt", "minimum_image_vectors", "wrap_into_box", "lattice_images"]


@dataclass(frozen=True)
class Box:
    """A 2D box: lengths, tilt and periodic axes (immutable).

    Parameters
    ----------
    lx, ly : float
        The box lengths (length units, finite, > 0).
    tilt : float
        The xy tilt (length units, finite): the lattice is spanned by (Lx, 0) and (tilt, Ly). 0: orthogonal.
    periodic : (bool, bool)
        Which axes are periodic (default both: a torus).

    Examples
    --------
    >>> b = Box(4.0, 2.0)
    >>> b.area, b.minimum_image([3.5, -1.5]).tolist()
    (8.0, [-0.5, 0.5])
    >>> Box(4.0, 2.0, tilt=1.0).wrap([[0.5, 2.5]]).tolist()
    [[3.5, 0.5]]
    """

    lx: float
    ly: float
    tilt: float = 0.0
    periodic: tuple[bool, bool] = (True, True)

    def __post_init__(self) -> None:
        for name in ("lx", "ly"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                    or not math.isfinite(value) or value <= 0:
                raise ValueError(f"box length {name} must be finite and > 0; got {value!r}")
            object.__setattr__(self, name, float(value))
        if isinstance(self.tilt, bool) or not isinstance(self.tilt, (int, float, np.integer, np.floating)) \
                or not math.isfinite(self.tilt):
            raise ValueError(f"box tilt must be a finite number; got {self.tilt!r}")
        object.__setattr__(self, "tilt", float(self.tilt))
        try:
            px, py = self.periodic
        except (TypeError, ValueError):
            raise ValueError(f"periodic must be two booleans (x, y); got {self.periodic!r}") from None
        if not all(isinstance(f, (bool, np.bool_)) for f in (px, py)):
            raise ValueError(f"periodic must be two booleans (x, y); got {self.periodic!r}")
        object.__setattr__(self, "periodic", (bool(px), bool(py)))

    @classmethod
    def of(cls, obj: Any) -> "Box":
        """The box of anything that carries one: ``obj.box`` (lengths, shape (2,)), ``obj.tilt`` (default 0) and
        ``obj.periodic`` (default both), e.g. a :class:`~quadrons.packing.Packing` or a
        :class:`~quadrons.tessellation.Tessellation`.

        Parameters
        ----------
        obj : object
            Anything with a ``box`` attribute (Lx, Ly) and optionally ``tilt`` and ``periodic``.

        Returns
        -------
        Box
            Validated as any :class:`Box` is (ValueError for a bad length, tilt or ``periodic``).
        """
        lx, ly = (float(v) for v in np.asarray(obj.box, dtype=np.float64))
        return cls(lx, ly, float(getattr(obj, "tilt", 0.0)), tuple(getattr(obj, "periodic", (True, True))))

    @property
    def lengths(self) -> np.ndarray:
        """(Lx, Ly), shape (2,), float64 (a new array)."""
        return np.array([self.lx, self.ly])

    @property
    def area(self) -> float:
        """Lx Ly (the tilt does not change it)."""
        return self.lx * self.ly

    @property
    def lattice(self) -> np.ndarray:
        """The lattice vectors as rows, shape (2, 2): a = (Lx, 0), b = (tilt, Ly)."""
        return np.array([[self.lx, 0.0], [self.tilt, self.ly]])

    @property
    def doubly_periodic(self) -> bool:
        """Both axes periodic (a torus)."""
        return self.periodic == (True, True)

    def minimum_image(self, d: Any) -> np.ndarray:
        """Minimum-image separations of raw separations ``d`` (shape (..., 2)): :func:`minimum_image_vectors`.

        Parameters
        ----------
        d : array_like, shape (..., 2)
            Raw separations :math:`x_j - x_i` (length units).

        Returns
        -------
        ndarray, shape (..., 2)
            The minimum-image separations, float64.
        """
        return minimum_image_vectors(d, self.lengths, self.tilt, self.periodic)

    def wrap(self, points: Any) -> np.ndarray:
        """``points`` (shape (..., 2)) mapped into the box by lattice translations: :func:`wrap_into_box`.

        Parameters
        ----------
        points : array_like, shape (..., 2)
            Positions (length units).

        Returns
        -------
        ndarray, shape (..., 2)
            The wrapped positions, float64 (a new array).
        """
        return wrap_into_box(points, self.lengths, self.tilt, self.periodic)

    def images(self, points: np.ndarray, margin: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The points (shape (N, 2), wrapped) and their images within ``margin`` of a doubly periodic box, with the
        index of the point each row is an image of: :func:`lattice_images`. ValueError for a bounded box.

        Parameters
        ----------
        points : ndarray, shape (N, 2)
            Points in the box, already wrapped (length units).
        margin : float or ndarray, shape (N,)
            Distance from the box within which an image is kept (length units; one for all or one per point).

        Returns
        -------
        images : ndarray, shape (K, 2)
            The N points first, then their kept images.
        owner : ndarray, shape (K,), int
            The point each row is an image of.
        """
        if not self.doubly_periodic:
            raise ValueError(f"lattice images need a doubly periodic box; this one has periodic={self.periodic}")
        return lattice_images(np.asarray(points, dtype=np.float64), self.lengths, self.tilt, margin)


def canonical_tilt(tilt: float, lx: float) -> float:
    """The tilt of the same lattice in [-Lx/2, Lx/2).

    The periodic lattice of a box with lengths (Lx, Ly) and tilt xy is spanned by a = (Lx, 0) and b = (xy, Ly);
    b + k a spans the same lattice for any integer k, so xy and xy + k Lx describe one periodic packing (LAMMPS
    "flips" its box the same way). A tilt already in the range is returned unchanged, bit for bit.

    Parameters
    ----------
    tilt : float
        The tilt xy (length units).
    lx : float
        The box length Lx (length units, > 0).

    Returns
    -------
    float
        :math:`xy - L_x \\lfloor xy/L_x + 1/2 \\rfloor`; ``-0.0`` is returned as ``0.0``.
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
    box : ndarray, shape (2,)
        The cell's lengths (Lx, Ly).
    tilt : float
        The cell's tilt xy: a = (Lx, 0), b = (tilt, Ly).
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
