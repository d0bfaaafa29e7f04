"""The free cell model (FCM): cells with geometry and no mechanics (the paper's Section V, Figs. 18-21).

A **free cell of order e** is a closed ring of e discs, disc j touching discs j - 1 and j + 1 (indices mod e) and
no other. Its radii are drawn independently from the packing's size distribution (log-normal diameters,
:func:`quadrons.sizes.lognormal_diameters`). With the side lengths :math:`l_j = r_j + r_{j+1}` of the polygon of
centres, side j (from centre j to centre j + 1) has direction :math:`\\omega_j = \\sum_{k \\le j} \\theta_k`;
:math:`\\theta_j` is the turning angle at centre j. A cell closes when (paper, eqs. fcm01-fcm02)

.. math::  \\sum_{j=1}^{e} \\theta_j = 2\\pi, \\qquad \\sum_{j=1}^{e} l_j (\\cos\\omega_j, \\sin\\omega_j) = 0 .

Three equations fix three of the e angles; e - 3 are free. **Our choices** (the paper says neither how the free
angles are drawn nor which three are solved; NOTES item 13):

* ``angles="simplex"`` (default): draw the whole vector :math:`\\theta = 2\\pi\\,(E_1, \\dots, E_e)/\\sum E_k`
  with :math:`E_k` i.i.d. unit exponentials, i.e. uniform on the simplex :math:`\\sum\\theta = 2\\pi`,
  :math:`\\theta > 0` (the polygon's turning angles with no preferred shape), keep e - 3 of them and let Newton
  re-solve the other three, starting from their drawn values. Alternative ``angles="uniform"``: the free angles
  i.i.d. uniform on (0, π) (each vertex's turning angle anywhere between straight and folded back), Newton
  starting from an equal share of the remainder. Its acceptance collapses with e (about 0.02 at e = 8, 2e-4 at
  e = 12: the free angles alone often exceed 2π), so it is practical up to e of about 8.
* ``solved="consecutive"`` (default): the three solved angles are the last three, at centres e - 2, e - 1, e
  (labels are random, so "last" means "three neighbouring vertices"). Alternative ``solved="spread"``: three
  vertices as far apart as possible (0, ⌊e/3⌋, ⌊2e/3⌋).
* **Newton-Raphson** on two unknowns, the third solved angle being :math:`2\\pi` minus the others so that
  eq. fcm01 holds exactly; analytic Jacobian; a step is capped at 0.5 rad; converged when the closure residual
  is below 1e-14 (x the perimeter); 50 iterations at most. A singular Jacobian or no convergence is a **Newton
  failure** (counted). The root's angles are reduced to (-π, π]; a root whose angles then sum to
  :math:`2\\pi(1 + 2k)`, k ≠ 0 (a polygon winding more than once) is rejected (``winding``).
* **Acceptance** (the paper's): every disc touches its two neighbours (by construction, up to the closure
  residual, required < 1e-12 length units) and no other disc touches or overlaps it (distance between
  non-neighbours > (r_i + r_j)(1 + 1e-10)), and the polygon of centres does not cross itself. Turning angles may
  be negative (non-convex cells), as in a packing.

**Quadrons** of a free cell: contact points :math:`p_j = c_j + r_j (\\cos\\omega_j, \\sin\\omega_j)` (between discs j
and j + 1), cell centroid C = mean of the e contact points, and for disc j the quadron with
:math:`\\vec r = p_{j-1} - p_j` (anticlockwise around the disc, as in :mod:`quadrons.tessellation`) and
:math:`\\vec R = C - G_j`, :math:`V = \\tfrac12 \\vec R \\times \\vec r`. The grain vertex :math:`G_j` is the disc
centre :math:`c_j` (``vertex="centre"``, the paper's choice: the only sensible one for a disc with two contacts)
or the contact-point centroid :math:`(p_{j-1} + p_j)/2` (``vertex="centroid"``, what the DEM analysis uses).
Both are always computed. Volumes are normalised by the **parent** distribution's mean grain area,
:math:`v = |V| / \\bar V_g`, :math:`\\bar V_g = (\\pi/4) e^{2\\sigma^2}` (0.851 for σ = 0.2).

Random numbers come from ``numpy.random.default_rng(seed)`` (PCG64) in fixed-size blocks, consumed in order, so a
seed gives the same cells on every run; the numba kernel itself draws nothing.

Units: lengths in D0 = 1 (median diameter), areas in D0^2, v dimensionless.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..sizes import DEFAULT_SIGMA, parent_mean_grain_area
from ._kernels import (
    RESIDUAL_TOL,
    STATUS,
    STATUS_ACCEPTED,
    STATUS_CROSSING,
    STATUS_NEWTON,
    STATUS_NO_ROOT,
    STATUS_OVERLAP,
    STATUS_RESIDUAL,
    STATUS_WINDING,
    attempt_cells,
    check_cell,
    geometry,
    recompute,
)

__all__ = [
    "FreeCells",
    "free_cells",
    "cell_geometry",
    "polygon_shapes",
    "cell_areas",
    "solve_cell",
    "v_rpc",
    "ANGLE_SCHEMES",
    "SOLVED_SCHEMES",
    "VERTICES",
    "STATUS",
    "STATUS_ACCEPTED",
    "STATUS_NEWTON",
    "STATUS_WINDING",
    "STATUS_OVERLAP",
    "STATUS_CROSSING",
    "STATUS_RESIDUAL",
    "STATUS_NO_ROOT",
    "FCM_MODEL_VERSION",
]

#: Version of the model's numerics (drawing, solving, acceptance). Part of the cache key of
#: :func:`quadrons.ensemble.cached_free_cells`: bump it whenever a change alters the cells a seed gives.
FCM_MODEL_VERSION = "fcm-2"

ANGLE_SCHEMES = ("simplex", "uniform")
SOLVED_SCHEMES = ("consecutive", "spread")
VERTICES = ("centre", "centroid")

#: Attempts drawn and run per call of the kernel (the random numbers are drawn block by block, in order).
_BLOCK = 65536


def v_rpc(e: int | np.ndarray) -> np.ndarray | float:
    """v^RPC(e) = cot(π/e)/π: the quadron volume of a regular e-cell of equal touching discs over the disc area.

    Parameters
    ----------
    e : int or ndarray of int
        Cell order(s), each >= 3.

    Returns
    -------
    float or ndarray
        v^RPC of each order (dimensionless); a float for a scalar ``e``, else an array of its shape.

    Raises
    ------
    ValueError
        An order below 3.
    """
    e_arr = np.asarray(e, dtype=np.float64)
    if np.any(e_arr < 3):
        raise ValueError(f"cell order must be >= 3; got {e!r}")
    out = 1.0 / np.tan(np.pi / e_arr) / np.pi
    return float(out) if np.ndim(out) == 0 else out


def _solved_indices(e: int, solved: str) -> tuple[int, int, int]:
    if solved == "consecutive":
        return e - 3, e - 2, e - 1
    return 0, e // 3, (2 * e) // 3


def cell_areas(radii: np.ndarray, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quadron signed areas (disc-centre and contact-centroid vertices) and closure residuals of given cells.

    The same kernel that :func:`free_cells` applies to each accepted cell, so for an ensemble's own radii and
    angles it returns its ``area_centre``, ``area_centroid`` and ``closure_residual`` bit for bit (the cache
    stores only radii and angles).

    Parameters
    ----------
    radii, angles : ndarray, shape (n, e)
        The cells' disc radii (length units, D0 = 1) and turning angles (radians), as :attr:`FreeCells.radii` and
        :attr:`FreeCells.angles`; e >= 3.

    Returns
    -------
    area_centre : ndarray, shape (n, e)
        Signed quadron areas with the disc centre as the grain vertex (D0^2).
    area_centroid : ndarray, shape (n, e)
        The same with the contact-point centroid as the grain vertex.
    closure_residual : ndarray, shape (n,)
        Distance from the last centre back to the first (length units).
    """
    r = np.ascontiguousarray(radii, dtype=np.float64)
    t = np.ascontiguousarray(angles, dtype=np.float64)
    if r.ndim != 2 or r.shape != t.shape or r.shape[1] < 3:
        raise ValueError(f"radii and angles must be (n, e >= 3) arrays of one shape; got {r.shape} and {t.shape}")
    ac = np.empty_like(r)
    ag = np.empty_like(r)
    res = np.empty(r.shape[0])
    recompute(r, t, ac, ag, res)
    return ac, ag, res


# ---------------------------------------------------------------------------------------------------- results
@dataclass(frozen=True, eq=False)
class FreeCells:
    """An ensemble of accepted free cells of one order.

    Attributes
    ----------
    order : int
        e.
    radii : ndarray, shape (n_cells, e)
        Disc radii (D0 = 1), disc j touching discs j ± 1.
    angles : ndarray, shape (n_cells, e)
        Turning angles θ_j in (-π, π], summing to 2π.
    area_centre : ndarray, shape (n_cells, e)
        Signed quadron areas with the disc centre as the grain vertex (the paper's FCM), D0^2.
    area_centroid : ndarray, shape (n_cells, e)
        The same with the contact-point centroid as the grain vertex (as in the DEM analysis).
    closure_residual : ndarray, shape (n_cells,)
        |Σ_j l_j (cos ω_j, sin ω_j)| of each accepted cell (length units; all < 1e-12).
    n_attempts : int
        Cells generated, accepted or not.
    rejected : dict
        Attempts rejected, by reason: ``no_root`` (the fixed angles admit no closed cell: with consecutive solved
        angles this is decided exactly before Newton runs), ``newton`` (Newton did not converge: the Newton
        failures proper; with ``solved="spread"`` they include the cases without a root), ``winding``,
        ``overlap`` (a non-neighbour disc touches or overlaps), ``crossing`` (self-crossing polygon), ``residual``.
    vertex : str
        The grain vertex of :attr:`v`: "centre" or "centroid".
    mean_grain_area : float
        Parent mean grain area (π/4) D0^2 e^{2σ²} that normalises v.
    parameters : dict
        order, n_cells, seed, sigma, median, angles, solved, vertex.
    """

    order: int
    radii: np.ndarray
    angles: np.ndarray
    area_centre: np.ndarray
    area_centroid: np.ndarray
    closure_residual: np.ndarray
    n_attempts: int
    rejected: dict[str, int]
    vertex: str
    mean_grain_area: float
    parameters: dict[str, Any] = field(default_factory=dict)

    @property
    def n_cells(self) -> int:
        """Number of accepted cells."""
        return int(self.radii.shape[0])

    @property
    def acceptance_rate(self) -> float:
        """Accepted cells over attempts (nan without attempts)."""
        return self.n_cells / self.n_attempts if self.n_attempts else float("nan")

    @property
    def n_newton_failures(self) -> int:
        """Attempts rejected because Newton did not converge (``rejected["newton"]``)."""
        return int(self.rejected.get("newton", 0))

    @property
    def area(self) -> np.ndarray:
        """|V_q| with the chosen vertex, shape (n_cells, e)."""
        return np.abs(self.area_centre if self.vertex == "centre" else self.area_centroid)

    @property
    def v(self) -> np.ndarray:
        """v = |V_q| / parent mean grain area, flattened, shape (n_cells * e,)."""
        return (self.area / self.mean_grain_area).ravel()

    @property
    def v_mean(self) -> float:
        """Mean of :attr:`v`, v̄(e) (nan without cells)."""
        return float(self.v.mean()) if self.n_cells else float("nan")

    @property
    def v_rpc(self) -> float:
        """v^RPC(e) of this order (:func:`v_rpc`)."""
        return float(v_rpc(self.order))

    @property
    def gamma(self) -> float:
        """γ_FCM(e) = v̄(e) / v^RPC(e)."""
        return self.v_mean / self.v_rpc

    def polygons(self, vertex: str | None = None) -> np.ndarray:
        """Each cell's region as a polygon, shape (n_cells, 2e, 2), D0 units, anticlockwise.

        Vertices alternate grain vertex G_j and contact point p_j (the union of the cell's quadrons, as in
        :mod:`quadrons.tessellation`): with ``vertex="centre"`` this is the polygon of disc centres (each p_j
        lies on the side c_j c_{j+1}), with ``"centroid"`` the polygon of contact points. Default: :attr:`vertex`.

        Parameters
        ----------
        vertex : {"centre", "centroid"} or None
            The grain vertex G_j; None: :attr:`vertex`.

        Returns
        -------
        ndarray, shape (n_cells, 2e, 2)
            The polygons' vertices, in order, in each cell's own frame (disc 0's centre at the origin).

        Raises
        ------
        ValueError
            An unknown ``vertex``.
        """
        vertex = self.vertex if vertex is None else _check_choice(vertex, "vertex", VERTICES)
        return _polygons(self.radii, self.angles, vertex)

    def cell_shapes(self, vertex: str | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Area (D0^2) and second-moment aspect ratio of each cell's polygon (:meth:`polygons`), shapes (n_cells,).

        The same construction as :attr:`quadrons.tessellation.Tessellation.aspect_ratio`: the ellipse with the
        polygon's area second moments about its centroid, aspect ratio sqrt(lambda_max / lambda_min). Computed in
        blocks of cells, so memory stays at a few tens of MB whatever the ensemble's size.

        Parameters
        ----------
        vertex : {"centre", "centroid"} or None
            The grain vertex of the polygons; None: :attr:`vertex`.

        Returns
        -------
        area : ndarray, shape (n_cells,)
            Signed area of each cell's polygon (D0^2; positive anticlockwise).
        aspect : ndarray, shape (n_cells,)
            Its second-moment aspect ratio (>= 1; nan if degenerate).

        Raises
        ------
        ValueError
            An unknown ``vertex``.
        """
        vertex = self.vertex if vertex is None else _check_choice(vertex, "vertex", VERTICES)
        n = self.n_cells
        area = np.empty(n)
        aspect = np.empty(n)
        step = max(1, 2_000_000 // max(1, 2 * self.order))
        for lo in range(0, n, step):
            sl = slice(lo, lo + step)
            area[sl], aspect[sl] = polygon_shapes(_polygons(self.radii[sl], self.angles[sl], vertex))
        return area, aspect

    def centres(self, k: int) -> np.ndarray:
        """Disc centres of accepted cell ``k``, shape (e, 2), the first at the origin, side e along +x.

        Parameters
        ----------
        k : int
            Index of the cell, in [0, n_cells).

        Returns
        -------
        ndarray, shape (e, 2)
            The centres c_j (length units, D0 = 1), in ring order.
        """
        return cell_geometry(self.radii[k], self.angles[k])["centres"]

    def summary(self) -> dict[str, Any]:
        """order, n_cells, acceptance_rate, v_mean, v_rpc, gamma, the other vertex's figures and the parameters.

        Returns
        -------
        dict
            ``order``, ``n_cells``, ``n_attempts``, ``acceptance_rate``, ``n_newton_failures``, ``n_no_root``,
            ``rejected``, ``vertex``, ``v_mean``, ``v_rpc``, ``gamma``, ``v_mean_<other>`` and ``gamma_<other>``
            (the other grain vertex's), ``mean_grain_area``, ``max_closure_residual`` and the remaining
            :attr:`parameters`.
        """
        other = "centroid" if self.vertex == "centre" else "centre"
        alt = np.abs(self.area_centroid if other == "centroid" else self.area_centre) / self.mean_grain_area
        v_alt = float(alt.mean()) if self.n_cells else float("nan")
        return {
            "order": self.order,
            "n_cells": self.n_cells,
            "n_attempts": self.n_attempts,
            "acceptance_rate": self.acceptance_rate,
            "n_newton_failures": self.n_newton_failures,
            "n_no_root": int(self.rejected.get("no_root", 0)),
            "rejected": dict(self.rejected),
            "vertex": self.vertex,
            "v_mean": self.v_mean,
            "v_rpc": self.v_rpc,
            "gamma": self.gamma,
            f"v_mean_{other}": v_alt,
            f"gamma_{other}": v_alt / self.v_rpc,
            "mean_grain_area": self.mean_grain_area,
            "max_closure_residual": float(self.closure_residual.max()) if self.n_cells else float("nan"),
            **{k: v for k, v in self.parameters.items() if k not in ("order", "vertex")},
        }


def _polygons(radii: np.ndarray, angles: np.ndarray, vertex: str) -> np.ndarray:
    """Cell polygons (n, 2e, 2) alternating grain vertex and contact point (see :meth:`FreeCells.polygons`)."""
    n, e = radii.shape
    l = radii + np.roll(radii, -1, axis=1)
    w = np.cumsum(angles, axis=1)
    u = np.stack([np.cos(w), np.sin(w)], axis=-1)
    c = np.concatenate([np.zeros((n, 1, 2)), np.cumsum(l[:, :, None] * u, axis=1)[:, :-1]], axis=1)
    p = c + radii[:, :, None] * u
    g = c if vertex == "centre" else 0.5 * (p + np.roll(p, 1, axis=1))
    out = np.empty((n, 2 * e, 2))
    out[:, 0::2] = g
    out[:, 1::2] = p
    return out


def polygon_shapes(poly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed area and second-moment aspect ratio of polygons, vectorised.

    Parameters
    ----------
    poly : ndarray, shape (n, m, 2)
        n polygons of m vertices each, in order.

    Returns
    -------
    area : ndarray, shape (n,)
        Shoelace signed area (positive anticlockwise).
    aspect : ndarray, shape (n,)
        sqrt(lambda_max / lambda_min) of the area second-moment tensor about the area centroid (nan if degenerate).
    """
    poly = np.asarray(poly, dtype=np.float64)
    x0 = poly.mean(axis=1, keepdims=True)
    p = poly - x0  # about the vertex mean, for round-off
    q = np.roll(p, -1, axis=1)
    cr = p[..., 0] * q[..., 1] - q[..., 0] * p[..., 1]
    area = 0.5 * cr.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cx = (cr * (p[..., 0] + q[..., 0])).sum(axis=1) / (6 * area)
        cy = (cr * (p[..., 1] + q[..., 1])).sum(axis=1) / (6 * area)
        sxx = (cr * (p[..., 0] ** 2 + p[..., 0] * q[..., 0] + q[..., 0] ** 2)).sum(axis=1) / 12
        syy = (cr * (p[..., 1] ** 2 + p[..., 1] * q[..., 1] + q[..., 1] ** 2)).sum(axis=1) / 12
        sxy = (cr * (2 * p[..., 0] * p[..., 1] + p[..., 0] * q[..., 1] + q[..., 0] * p[..., 1]
                     + 2 * q[..., 0] * q[..., 1])).sum(axis=1) / 24
        jxx = sxx - area * cx**2
        jyy = syy - area * cy**2
        jxy = sxy - area * cx * cy
        tr = 0.5 * (jxx + jyy)
        disc = np.sqrt(0.25 * (jxx - jyy) ** 2 + jxy**2)
        aspect = np.sqrt((tr + disc) / (tr - disc))
    aspect = np.where((area > 0) & (tr - disc > 0), aspect, np.nan)
    return area, aspect


def _check_choice(value: str, name: str, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(allowed)}; got {value!r}")
    return value


def _check_int(value: Any, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or int(value) < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}; got {value!r}")
    return int(value)


def free_cells(
    order: int,
    n_cells: int,
    seed: int = 0,
    sigma: float = DEFAULT_SIGMA,
    median: float = 1.0,
    angles: str = "simplex",
    solved: str = "consecutive",
    vertex: str = "centre",
    max_attempts: int | None = None,
    progress: bool = False,
) -> FreeCells:
    """Generate ``n_cells`` accepted free cells of order ``order`` (the paper's Section V).

    Parameters
    ----------
    order : int
        Cell order e >= 3.
    n_cells : int
        Accepted cells wanted (>= 1).
    seed : int
        Seed of ``numpy.random.default_rng``; the same arguments give the same cells.
    sigma, median : float
        Log-normal diameters: ln D ~ N(ln median, sigma²) (the packing's: 0.2 and 1).
    angles : {"simplex", "uniform"}
        How the e - 3 free turning angles are drawn (module docstring).
    solved : {"consecutive", "spread"}
        Which three angles Newton solves.
    vertex : {"centre", "centroid"}
        The grain vertex of :attr:`FreeCells.v` (both areas are kept).
    max_attempts : int, optional
        Give up (ValueError) after this many attempts; default 1000 x n_cells + 10^6.
    progress : bool
        tqdm progress bar over accepted cells.

    Returns
    -------
    FreeCells
        Exactly ``n_cells`` accepted cells, their quadron areas for both grain vertices, and the counts of the
        attempts and of the rejections by reason.

    Raises
    ------
    ValueError
        A bad argument, or fewer than ``n_cells`` cells accepted in ``max_attempts`` attempts.

    Examples
    --------
    Two hundred free cells of order 6 from seed 1: each closes (eq. fcm02) and its turning angles sum to 2π
    (eq. fcm01), and the disc-centre quadrons of a cell tile its polygon of centres, so their signed areas add up
    to the polygon's area.

    >>> import numpy as np
    >>> fc = free_cells(6, 200, seed=1)
    >>> fc.order, fc.n_cells, fc.radii.shape, fc.v.shape
    (6, 200, (200, 6), (1200,))
    >>> bool(np.all(fc.closure_residual < 1e-12))
    True
    >>> bool(np.allclose(fc.angles.sum(axis=1), 2 * np.pi, rtol=0, atol=1e-9))
    True
    >>> area, aspect = fc.cell_shapes()
    >>> bool(np.allclose(fc.area_centre.sum(axis=1), area, rtol=1e-9, atol=0))
    True
    >>> round(fc.v_rpc, 4)  # the regular 6-cell: cot(π/6)/π
    0.5513

    Three touching discs always close (the triangle of their side lengths), so no attempt is rejected:

    >>> fc3 = free_cells(3, 100, seed=0)
    >>> sum(fc3.rejected.values()), float(fc3.acceptance_rate)
    (0, 1.0)
    """
    e = _check_int(order, "order (the cell order e)", 3)
    n_cells = _check_int(n_cells, "n_cells", 1)
    seed = _check_int(seed, "seed", 0)
    sigma = float(sigma)
    if not math.isfinite(sigma) or sigma < 0:
        raise ValueError(f"size-distribution sigma must be finite and >= 0; got {sigma!r}")
    median = float(median)
    if not math.isfinite(median) or median <= 0:
        raise ValueError(f"median diameter must be positive and finite; got {median!r}")
    _check_choice(angles, "angles", ANGLE_SCHEMES)
    _check_choice(solved, "solved", SOLVED_SCHEMES)
    _check_choice(vertex, "vertex", VERTICES)
    if max_attempts is None:
        max_attempts = 1000 * n_cells + 1_000_000
    max_attempts = _check_int(max_attempts, "max_attempts", 1)
    ia, ib, ic = _solved_indices(e, solved)

    rng = np.random.default_rng(seed)
    blocks_r, blocks_t, blocks_ac, blocks_ag, blocks_res = [], [], [], [], []
    counts = np.zeros(len(STATUS), dtype=np.int64)
    accepted = 0
    attempts = 0
    bar = None
    if progress:
        from .progress import tqdm

        bar = tqdm(total=n_cells, desc=f"free cells e={e}", unit="cell")
    try:
        while accepted < n_cells:
            if attempts >= max_attempts:
                raise ValueError(
                    f"only {accepted} of {n_cells} free cells of order {e} accepted in {attempts} attempts "
                    f"(acceptance {accepted / attempts:.2e}); raise max_attempts"
                )
            m = min(_BLOCK, max_attempts - attempts)
            radii = 0.5 * median * np.exp(sigma * rng.standard_normal((m, e)))
            draws = rng.random((m, e)) if angles == "uniform" else rng.standard_exponential((m, e))
            theta = np.zeros((m, e))
            ac = np.zeros((m, e))
            ag = np.zeros((m, e))
            res = np.full(m, np.nan)
            status = np.zeros(m, dtype=np.int64)
            attempt_cells(e, radii, draws, angles == "uniform", ia, ib, ic, theta, ac, ag, res, status)
            ok = np.flatnonzero(status == STATUS_ACCEPTED)
            need = n_cells - accepted
            if ok.size > need:  # stop exactly at the n_cells-th acceptance; later attempts are not counted
                last = ok[need - 1]
                ok = ok[:need]
                status = status[: last + 1]
                m = last + 1
            counts += np.bincount(status, minlength=len(STATUS))
            attempts += m
            accepted += ok.size
            blocks_r.append(radii[ok])
            blocks_t.append(theta[ok])
            blocks_ac.append(ac[ok])
            blocks_ag.append(ag[ok])
            blocks_res.append(res[ok])
            if bar is not None:
                bar.update(ok.size)
    finally:
        if bar is not None:
            bar.close()
    names = {v: k for k, v in STATUS.items()}
    rejected = {names[c]: int(counts[c]) for c in range(len(STATUS)) if c != STATUS_ACCEPTED}
    arrays = [np.concatenate(b) for b in (blocks_r, blocks_t, blocks_ac, blocks_ag, blocks_res)]
    for a in arrays:
        a.setflags(write=False)
    return FreeCells(
        order=e,
        radii=arrays[0],
        angles=arrays[1],
        area_centre=arrays[2],
        area_centroid=arrays[3],
        closure_residual=arrays[4],
        n_attempts=attempts,
        rejected=rejected,
        vertex=vertex,
        mean_grain_area=parent_mean_grain_area(sigma, median),
        parameters={"order": e, "n_cells": n_cells, "seed": seed, "sigma": sigma, "median": median,
                    "angles": angles, "solved": solved, "vertex": vertex},
    )


def cell_geometry(radii: Any, angles: Any) -> dict[str, Any]:
    """Geometry and quadrons of one given cell (no solving): centres, contact points, areas, residual, validity.

    Parameters
    ----------
    radii : array_like, shape (e,)
        Disc radii, disc j touching disc j + 1 (mod e).
    angles : array_like, shape (e,)
        Turning angles θ_j (radians); side j has direction Σ_{k<=j} θ_k.

    Returns
    -------
    dict
        ``centres`` (e, 2), ``contact_points`` (e, 2) (point j between discs j and j + 1), ``centroid`` (2,),
        ``area_centre`` and ``area_centroid`` (e,) signed quadron areas, ``closure_residual`` (length units),
        ``angle_sum`` and ``valid`` (closure < 1e-12, angle sum 2π, no extra contact or overlap, no crossing).
    """
    r = np.ascontiguousarray(radii, dtype=np.float64)
    t = np.ascontiguousarray(angles, dtype=np.float64)
    if r.ndim != 1 or r.shape != t.shape:
        raise ValueError(f"radii and angles must be 1-d arrays of one length; got {r.shape} and {t.shape}")
    e = r.shape[0]
    if e < 3:
        raise ValueError(f"a cell needs at least 3 discs; got {e}")
    if not np.all(np.isfinite(r)) or np.any(r <= 0):
        raise ValueError("radii must be positive and finite")
    if not np.all(np.isfinite(t)):
        raise ValueError("angles must be finite")
    cxy = np.empty((e, 2))
    pxy = np.empty((e, 2))
    ac = np.empty(e)
    ag = np.empty(e)
    res = geometry(r, t, e, cxy, pxy, ac, ag)
    status = check_cell(r, cxy, e)
    total = float(t.sum())
    valid = bool(res < RESIDUAL_TOL and abs(total - 2 * math.pi) < 1e-9 and status == STATUS_ACCEPTED)
    return {
        "centres": cxy,
        "contact_points": pxy,
        "centroid": pxy.mean(axis=0),
        "area_centre": ac,
        "area_centroid": ag,
        "closure_residual": float(res),
        "angle_sum": total,
        "valid": valid,
    }


def solve_cell(radii: Any, angles: Any, solved: str = "consecutive") -> tuple[np.ndarray, bool]:
    """Close one cell: keep the free angles of ``angles`` and Newton-solve the three of ``solved``.

    Returns the angles (the free ones as given, the solved ones Newton's root, all reduced to (-π, π]) and whether
    Newton converged. The given solved angles, rescaled to make up 2π with the free ones, are the starting point.
    For e = 3 the angles follow from the radii alone (``angles`` is ignored).

    Parameters
    ----------
    radii : array_like, shape (e,)
        Disc radii (length units, D0 = 1), disc j touching disc j + 1 (mod e); e >= 3.
    angles : array_like, shape (e,)
        Turning angles θ_j (radians): the free ones are kept, the solved ones are Newton's start.
    solved : {"consecutive", "spread"}
        Which three angles Newton solves (module docstring).

    Returns
    -------
    angles : ndarray, shape (e,)
        The cell's turning angles (radians); all zero where Newton failed, no root exists, or the root winds more
        than once (what :func:`free_cells` rejects as ``newton``, ``no_root`` and ``winding``).
    converged : bool
        Whether Newton converged (False also when no root exists, as decided before Newton runs).

    Raises
    ------
    ValueError
        Fewer than 3 radii, angles of another length, or an unknown ``solved``.
    """
    r = np.ascontiguousarray(radii, dtype=np.float64)
    t = np.array(angles, dtype=np.float64)
    e = r.shape[0]
    if e < 3 or t.shape != (e,):
        raise ValueError(f"need e >= 3 radii and e angles; got {r.shape} and {t.shape}")
    _check_choice(solved, "solved", SOLVED_SCHEMES)
    ia, ib, ic = _solved_indices(e, solved)
    theta = np.zeros((1, e))
    ac = np.zeros((1, e))
    ag = np.zeros((1, e))
    res = np.full(1, np.nan)
    status = np.zeros(1, dtype=np.int64)
    # feed the angles as "simplex" draws summing to 2 pi, so theta = draws: the free angles are kept and the solved
    # ones, rescaled to make up the rest of 2 pi, are Newton's starting point
    idx = [ia, ib, ic]
    free = np.delete(np.arange(e), idx)
    rest = 2 * math.pi - float(t[free].sum())
    given = float(t[idx].sum())
    t[idx] = t[idx] * (rest / given) if given != 0 else rest / 3
    draws = t[None, :] / (t.sum() / (2 * math.pi))
    attempt_cells(e, r[None, :], draws, False, ia, ib, ic, theta, ac, ag, res, status)
    converged = status[0] not in (STATUS_NEWTON, STATUS_NO_ROOT)
    return theta[0], bool(converged)
