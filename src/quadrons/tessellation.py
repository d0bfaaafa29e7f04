"""The quadron tessellation of a disc packing: periodic, sheared or bounded box (the paper's Section II, Fig. 1).

Analysis side: works on any :class:`~quadrons.packing.Packing` and knows nothing of the DEM.

Construction (DESIGN.md "Quadrons"; the paper's steps (i)-(v) of Section II):

1. **The network.** Force-carrying contacts (the packing's list, or geometry: overlap > -tol), rattlers removed
   iteratively (:mod:`quadrons.network`). Of the remaining graph only the *largest connected component* is
   tessellated; any other component is an **island** (a cluster that touches nothing of the spanning network),
   dropped and counted (``n_islands``, ``n_island_grains``). In a static packing an island carries no force, so
   islands only appear with geometric contacts; dropping them keeps every cell a topological disc.
2. **Contact points** on the line of centres at :math:`x_i + (r_i - \\delta/2)\\,n_{ij}`; **grain centroid**
   :math:`\\bar x_g` = mean of the grain's contact points in the network.
3. **Cells** are the faces of the contact graph on the torus. Each contact (i, j) gives two half-edges,
   i -> j and j -> i, with the minimum-image branch vector. At every grain the outgoing half-edges are sorted by
   angle; the face to the *left* of a half-edge u -> g continues with the half-edge of g that comes next
   *clockwise* from g -> u. Following that permutation visits every face once, anticlockwise. The **cell order**
   e is the number of half-edges of the face = the number of grain visits: a grain met twice (a bridge, or a
   grain joining two loops) counts twice. **Cell centroid** = mean of the e contact points met around the face
   (one per visit; a bridge's contact point, met from both sides, counts twice).
4. **Quadrons.** Each half-edge h = (u -> g) is one quadron of grain g in the cell to its left: the two
   angularly consecutive contacts of g that bound the cell are a = (u, g) and b = next(h) = (g, w).
   :math:`\\vec r^q = p_a - p_b` circulates the grain **anticlockwise** (the paper's Fig. 1 caption; its text
   says clockwise, a slip: NOTES item 7) and therefore the cell clockwise;
   :math:`\\vec R^q = \\bar x_c - \\bar x_g`. The structure tensor :math:`C^q = (\\epsilon\\cdot\\vec r^q)\\otimes\\vec R^q`
   with the paper's :math:`\\epsilon = ((0, 1), (-1, 0))` (eq. C) has
   :math:`\\tfrac12\\mathrm{Tr}\\,C^q = \\tfrac12 (\\vec R^q \\times \\vec r^q)`, the **signed area** of the quadron
   (eq. Vq), positive for a convex cell; with this orientation the signed areas sum to **+ the box area**
   exactly (the quadrons tile the torus). :math:`V_q = |\\,\\cdot\\,|` enters the statistics.

Exact identities (tested): Σ signed V_q = box area; V - E + F = 0 on the torus when every cell is contractible,
so ē = 2 z̄/(z̄ - 2) with z̄ = 2E/V of the tessellated network (NOTES item 8); the number of quadrons is 2E = V z̄.

A face whose boundary walk adds up to a non-zero lattice vector (it winds around the torus: the network does not
span the box in some direction) has no well-defined centroid; such cells are flagged (``wraps``), kept in the
tables, and excluded from :attr:`Tessellation.valid`. A spanning network of a jammed packing has none.

A bounded packing (``Packing.periodic`` not (True, True): walls, an experiment's field of view) lives on a plane
(both axes bounded) or a cylinder (one). Its network has an **outer face**, the one whose walk runs clockwise
(negative signed area) or, on a cylinder, the two that wind around the periodic axis (the edges of a band that
spans it): they are not cells and are dropped with their half-edges, so V - E + F = 2 - (outer faces) over the
cells, 1 on a plane and 0 for a band (checked: contacts that cross each other give another value and are
refused). A cell with a grain on an outer face is a **boundary cell** (``boundary``; left out of ``valid``): its
grains miss their contacts with the wall or with the grains beyond the field of view. Every other cell is the
cell the same grains make in the bulk (tested on windows cut out of periodic packings). The signed areas then sum
to the area inside the outer boundary, not to the box's.

A tilted (sheared, Lees-Edwards) box, ``Packing.tilt`` = xy, changes nothing of the construction: the torus is
the plane modulo the lattice spanned by (Lx, 0) and (xy, Ly); branch vectors are minimum images in that lattice,
a face's walk closes on a lattice vector m (Lx, 0) + n (xy, Ly), the signed areas sum to Lx Ly, and points are
wrapped into the parallelogram.

Cell shape (beyond the paper; the "cell shape analysis" it defers): each cell's region is the polygon of its
quadrons, whose vertices alternate contact points and grain centroids around the cell. Its area second-moment
tensor about its area centroid, :math:`J = \\int (x - \\bar x)\\otimes(x - \\bar x)\\,dA`, defines the ellipse of the
same second moments; the **aspect ratio** is :math:`\\sqrt{\\lambda_{max}/\\lambda_{min}}` of J (1 for a regular
polygon, a/b for an ellipse of semi-axes a >= b).

Units: lengths in the packing's units, areas in the same units squared. No Python loop runs over grains or
quadrons: one numba kernel walks the faces (O(E)); the rest is vectorised numpy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba as nb
import numpy as np

from .box import Box
from .network import ContactNetwork, contact_geometry, contact_network, grain_centroids
from .packing import Packing

__all__ = ["Tessellation", "tessellate", "EPSILON", "DEFAULT_MAX_OVERLAP"]

#: Largest relative overlap delta/(r_i + r_j) accepted by :func:`tessellate`. Our packings overlap by about 1e-5;
#: 10% is far beyond any packing of (nearly) hard discs and catches radii given as diameters (100% overlaps).
DEFAULT_MAX_OVERLAP = 0.1

#: The paper's antisymmetric matrix of eq. (C): C^q = (EPSILON . r^q) (x) R^q.
EPSILON = np.array([[0.0, 1.0], [-1.0, 0.0]])


@nb.njit(cache=True)
def _walk_faces(next_he, vec):
    """Cycles of the face permutation ``next_he``.

    Returns face id per half-edge, the half-edges grouped by face in traversal order, the face pointer array
    (CSR), and for each half-edge the displacement of its target grain from the source grain of the face's
    first half-edge, summed along the walk (so a contractible face closes with a zero sum).
    """
    n_he = next_he.shape[0]
    face = np.full(n_he, -1, dtype=np.int64)
    order = np.empty(n_he, dtype=np.int64)
    offset = np.empty((n_he, 2), dtype=np.float64)
    ptr = np.empty(n_he + 1, dtype=np.int64)
    nf = 0
    k = 0
    for h0 in range(n_he):
        if face[h0] >= 0:
            continue
        ptr[nf] = k
        h = h0
        ox = 0.0
        oy = 0.0
        while True:
            if face[h] >= 0:
                return face, order, offset, ptr[: nf + 1], -1  # not a permutation: caller raises
            face[h] = nf
            ox += vec[h, 0]
            oy += vec[h, 1]
            offset[h, 0] = ox
            offset[h, 1] = oy
            order[k] = h
            k += 1
            h = next_he[h]
            if h == h0:
                break
        nf += 1
    ptr[nf] = k
    return face, order, offset, ptr[: nf + 1], nf


@nb.njit(cache=True)
def _sort_by_angle(by_src, start, angle):
    """Sort each grain's slice of ``by_src`` by angle in place (insertion sort: degrees are small).

    Returns the first grain with two half-edges of equal angle, or -1.
    """
    n = start.shape[0] - 1
    for g in range(n):
        lo = start[g]
        hi = start[g + 1]
        for k in range(lo + 1, hi):
            h = by_src[k]
            a = angle[h]
            m = k - 1
            while m >= lo and angle[by_src[m]] > a:
                by_src[m + 1] = by_src[m]
                m -= 1
            by_src[m + 1] = h
        for k in range(lo + 1, hi):
            if angle[by_src[k]] == angle[by_src[k - 1]]:
                return g
    return -1


@nb.njit(cache=True)
def _next_half_edge(by_src, start, src, dst):
    """The face permutation: after u -> g comes the half-edge of g next clockwise from g -> u (face on the left)."""
    n_he = by_src.shape[0]
    pos = np.empty(n_he, dtype=np.int64)
    for k in range(n_he):
        h = by_src[k]
        pos[h] = k - start[src[h]]
    nxt = np.empty(n_he, dtype=np.int64)
    for h in range(n_he):
        g = dst[h]
        d = start[g + 1] - start[g]
        p = pos[h ^ 1] - 1
        if p < 0:
            p += d
        nxt[h] = by_src[start[g] + p]
    return nxt


@nb.njit(cache=True)
def _quadron_geometry(order, offset, ptr, nxt, src, dst, x, box, tilt, arm_src, arm_dst, c_off):
    """Per-quadron r, R, signed area and per-cell centroid, area, distinct grains, winding, second moments.

    Cell f's quadrons are ``order[ptr[f]:ptr[f+1]]``; quadron h (half-edge u -> g) has the contact points
    p_a = contact of h and p_b = contact of next(h), both seen from g's unwrapped centre in the frame of the face.
    The cell polygon p_a, G, p_b, ... is split into triangles (C, p_a, G) and (C, G, p_b) about the contact-point
    centroid C for the exact area moments.
    """
    nf = ptr.shape[0] - 1
    n_he = nxt.shape[0]
    r = np.empty((n_he, 2))
    R = np.empty((n_he, 2))
    signed = np.empty(n_he)
    cell_c = np.empty((nf, 2))
    cell_area = np.zeros(nf)
    distinct = np.empty(nf, dtype=np.int64)
    wraps = np.zeros(nf, dtype=np.bool_)
    second = np.full((nf, 2, 2), np.nan)
    aspect = np.full(nf, np.nan)
    pa = np.empty((n_he, 2))
    pb = np.empty((n_he, 2))
    gc = np.empty((n_he, 2))
    for f in range(nf):
        lo = ptr[f]
        hi = ptr[f + 1]
        e = hi - lo
        h0 = order[lo]
        bx = x[src[h0], 0]
        by = x[src[h0], 1]
        last = order[hi - 1]
        # the walk's total displacement is the lattice vector wx (Lx, 0) + wy (tilt, Ly)
        wy = np.rint(offset[last, 1] / box[1])
        wx = np.rint((offset[last, 0] - wy * tilt) / box[0])
        wraps[f] = wx != 0.0 or wy != 0.0
        cx = 0.0
        cy = 0.0
        for k in range(lo, hi):
            h = order[k]
            g = dst[h]
            yx = bx + offset[h, 0]
            yy = by + offset[h, 1]
            hn = nxt[h]
            pa[h, 0] = yx + arm_dst[h, 0]
            pa[h, 1] = yy + arm_dst[h, 1]
            pb[h, 0] = yx + arm_src[hn, 0]
            pb[h, 1] = yy + arm_src[hn, 1]
            gc[h, 0] = yx + c_off[g, 0]
            gc[h, 1] = yy + c_off[g, 1]
            cx += pa[h, 0]
            cy += pa[h, 1]
        cx /= e
        cy /= e
        cell_c[f, 0] = cx
        cell_c[f, 1] = cy
        # distinct grains: e is small, a quadratic scan is cheapest
        nd = 0
        for k in range(lo, hi):
            g = dst[order[k]]
            seen = False
            for m in range(lo, k):
                if dst[order[m]] == g:
                    seen = True
                    break
            if not seen:
                nd += 1
        distinct[f] = nd
        area = 0.0
        s1x = 0.0
        s1y = 0.0
        sxx = 0.0
        syy = 0.0
        sxy = 0.0
        for k in range(lo, hi):
            h = order[k]
            rx = pa[h, 0] - pb[h, 0]
            ry = pa[h, 1] - pb[h, 1]
            Rx = cx - gc[h, 0]
            Ry = cy - gc[h, 1]
            r[h, 0] = rx
            r[h, 1] = ry
            R[h, 0] = Rx
            R[h, 1] = Ry
            sa = 0.5 * (Rx * ry - Ry * rx)
            signed[h] = sa
            area += sa
            # triangles (C, p_a, G) and (C, G, p_b), relative to C
            for t in range(2):
                if t == 0:
                    px = pa[h, 0] - cx
                    py = pa[h, 1] - cy
                    qx = gc[h, 0] - cx
                    qy = gc[h, 1] - cy
                else:
                    px = gc[h, 0] - cx
                    py = gc[h, 1] - cy
                    qx = pb[h, 0] - cx
                    qy = pb[h, 1] - cy
                cr = px * qy - py * qx
                s1x += cr / 6.0 * (px + qx)
                s1y += cr / 6.0 * (py + qy)
                sxx += cr / 12.0 * (px * px + px * qx + qx * qx)
                syy += cr / 12.0 * (py * py + py * qy + qy * qy)
                sxy += cr / 24.0 * (2.0 * px * py + px * qy + qx * py + 2.0 * qx * qy)
        cell_area[f] = area
        if not wraps[f] and area > 0.0:
            mx = s1x / area
            my = s1y / area
            jxx = sxx - area * mx * mx
            jyy = syy - area * my * my
            jxy = sxy - area * mx * my
            second[f, 0, 0] = jxx
            second[f, 1, 1] = jyy
            second[f, 0, 1] = jxy
            second[f, 1, 0] = jxy
            tr = 0.5 * (jxx + jyy)
            disc = np.sqrt(0.25 * (jxx - jyy) ** 2 + jxy * jxy)
            lmin = tr - disc
            if lmin > 0.0:
                aspect[f] = np.sqrt((tr + disc) / lmin)
    return r, R, signed, cell_c, cell_area, distinct, wraps, second, aspect


@dataclass(frozen=True, eq=False)
class Tessellation:
    """The quadron tessellation of a packing: per-quadron and per-cell tables.

    Quadrons are indexed by half-edge: ``q`` in ``0 .. n_quadrons - 1``; on a torus quadron ``2k`` belongs to the
    second grain of ``contacts[k]`` and quadron ``2k + 1`` to the first (a bounded packing's outer faces and their
    half-edges are dropped, and the rest keep that order). Cells are indexed ``0 .. n_cells - 1``.

    Attributes
    ----------
    network : ContactNetwork
        Contacts, rattlers and coordination of the whole packing (:func:`quadrons.network.contact_network`).
    box : ndarray, shape (2,)
        Box lengths (Lx, Ly): the periods, or along a bounded axis its extent.
    tilt : float
        The box's xy tilt (0 for an orthogonal box; see :class:`~quadrons.packing.Packing`).
    in_network : ndarray, shape (N,), bool
        Grains that are vertices of the tessellated network (non-rattlers of the largest component).
    n_islands : int
        Connected components of the non-rattler graph other than the largest one (dropped).
    n_island_grains : int
        Grains in those components.
    contacts : ndarray, shape (E, 2), int64
        The tessellated contacts (i < j), a subset of ``network.contacts``.
    contact_index : ndarray, shape (E,), int64
        Row of each tessellated contact in ``network.contacts`` (and hence in the packing's force list).
    contact_points : ndarray, shape (E, 2)
        Contact points, wrapped into the box.
    grain_centroids : ndarray, shape (N, 2)
        The grain vertex of the quadrons, wrapped into the box: the mean of each network grain's contact points
        (or the disc centre with ``grain_vertex="centre"``); the disc centre for grains outside the network.
    grain : ndarray, shape (Q,), int64
        The grain of each quadron.
    cell : ndarray, shape (Q,), int64
        The cell of each quadron.
    cell_order : ndarray, shape (Q,), int64
        Order e of the quadron's cell.
    contact_a, contact_b : ndarray, shape (Q,), int64
        The two angularly consecutive contacts of the grain that bound the quadron (rows of ``contacts``);
        r = p_a - p_b.
    r : ndarray, shape (Q, 2)
        Inter-contact vector :math:`\\vec r^q`, anticlockwise around the grain.
    R : ndarray, shape (Q, 2)
        :math:`\\vec R^q` = cell centroid - grain centroid.
    signed_area : ndarray, shape (Q,)
        :math:`\\tfrac12 \\vec R^q \\times \\vec r^q = \\tfrac12 \\mathrm{Tr}\\, C^q` (eq. Vq); they sum to the box area.
    order : ndarray, shape (F,), int64
        Cell orders e (grain visits).
    cell_ptr : ndarray, shape (F + 1,), int64
        Quadrons of cell f are ``cell_quadrons[cell_ptr[f]:cell_ptr[f + 1]]``, in anticlockwise order.
    cell_quadrons : ndarray, shape (Q,), int64
    cell_centroid : ndarray, shape (F, 2)
        Mean of the contact points met around the cell, wrapped into the box.
    cell_area : ndarray, shape (F,)
        Signed area of the cell (sum of its quadrons' signed areas).
    cell_distinct_grains : ndarray, shape (F,), int64
        Distinct grains around the cell (< order when a grain is visited twice).
    wraps : ndarray, shape (F,), bool
        The boundary walk winds around the torus (its displacement is a non-zero lattice vector; no centroid;
        excluded from ``valid``).
    second_moment : ndarray, shape (F, 2, 2)
        Area second-moment tensor J of the cell polygon about its area centroid (length^4).
    aspect_ratio : ndarray, shape (F,)
        :math:`\\sqrt{\\lambda_{max}/\\lambda_{min}}` of J (nan for a wrapping or degenerate cell).
    mean_grain_area : float
        Mean disc area over all N grains (the normalisation of v, DESIGN.md ``summary.json``).
    radii : ndarray, shape (N,)
        The packing's radii.
    boundary : ndarray, shape (F,), bool
        Cells with a grain on an outer face of a bounded packing (excluded from ``valid``); none on a torus.
    n_outer_faces : int
        Outer faces of a bounded packing, dropped: not cells, and their quadrons are not quadrons (1 on a plane, 2
        on a cylinder whose network spans the periodic axis, 0 on a torus).
    edge_grains : ndarray, shape (N,), bool
        Grains on an outer face of a bounded packing (their contacts with the wall, or with grains beyond the field
        of view, are missing); none on a torus.
    periodic : (bool, bool)
        The packing's periodic axes.
    """

    network: ContactNetwork
    box: np.ndarray
    in_network: np.ndarray
    n_islands: int
    n_island_grains: int
    contacts: np.ndarray
    contact_index: np.ndarray
    contact_points: np.ndarray
    grain_centroids: np.ndarray
    grain: np.ndarray
    cell: np.ndarray
    cell_order: np.ndarray
    contact_a: np.ndarray
    contact_b: np.ndarray
    r: np.ndarray
    R: np.ndarray
    signed_area: np.ndarray
    order: np.ndarray
    cell_ptr: np.ndarray
    cell_quadrons: np.ndarray
    cell_centroid: np.ndarray
    cell_area: np.ndarray
    cell_distinct_grains: np.ndarray
    wraps: np.ndarray
    second_moment: np.ndarray
    aspect_ratio: np.ndarray
    mean_grain_area: float
    radii: np.ndarray
    boundary: np.ndarray
    n_outer_faces: int
    edge_grains: np.ndarray
    periodic: tuple[bool, bool]
    tilt: float = 0.0

    # ------------------------------------------------------------------ counts
    @property
    def n_quadrons(self) -> int:
        return int(self.grain.shape[0])

    @property
    def n_cells(self) -> int:
        return int(self.order.shape[0])

    @property
    def n_vertices(self) -> int:
        """Grains of the tessellated network, V."""
        return int(self.in_network.sum())

    @property
    def n_edges(self) -> int:
        """Contacts of the tessellated network, E."""
        return int(self.contacts.shape[0])

    @property
    def euler_characteristic(self) -> int:
        """V - E + F over the cells (outer faces not counted): 0 on the torus when the network is connected and
        every cell is a disc; :attr:`euler_expected` in general."""
        return self.n_vertices - self.n_edges + self.n_cells

    @property
    def euler_expected(self) -> int:
        """V - E + F of a connected network whose cells are discs: 0 on a torus; 2 - (outer faces) with a bounded
        axis (1 on a plane, 0 for a band that spans a cylinder's periodic axis)."""
        return 0 if self.n_outer_faces == 0 else 2 - self.n_outer_faces

    @property
    def periodic_box(self) -> Box:
        """The packing's box as one value (:class:`quadrons.box.Box`: lengths, tilt, periodic axes)."""
        return Box(float(self.box[0]), float(self.box[1]), self.tilt, self.periodic)

    @property
    def box_area(self) -> float:
        return float(self.box[0] * self.box[1])

    @property
    def z_mean(self) -> float:
        """2E/V over the tessellated network (equals ``network.z_mean`` when there are no islands)."""
        return 2.0 * self.n_edges / self.n_vertices if self.n_vertices else float("nan")

    @property
    def e_mean(self) -> float:
        """Mean cell order 2E/F over all cells (= Σ e / F)."""
        return float(self.order.mean()) if self.n_cells else float("nan")

    @property
    def n_wrapping_cells(self) -> int:
        return int(self.wraps.sum())

    # ------------------------------------------------------------------ derived per-quadron quantities
    @property
    def area(self) -> np.ndarray:
        """Quadron volumes :math:`V_q = |\\tfrac12 \\vec r^q \\times \\vec R^q|`, shape (Q,)."""
        return np.abs(self.signed_area)

    @property
    def valid(self) -> np.ndarray:
        """Quadrons of non-wrapping, non-boundary cells (all of them for a spanning network on a torus), shape (Q,)
        bool."""
        return ~(self.wraps | self.boundary)[self.cell]

    @property
    def v(self) -> np.ndarray:
        """:math:`v = V_q/\\bar V_g` with :math:`\\bar V_g` the mean disc area of all grains, shape (Q,)."""
        return self.area / self.mean_grain_area

    @property
    def structure_tensor(self) -> np.ndarray:
        """:math:`C^q = (\\epsilon\\cdot\\vec r^q)\\otimes\\vec R^q` (eq. C), shape (Q, 2, 2); ½ Tr C = signed area."""
        er = self.r @ EPSILON.T
        return er[:, :, None] * self.R[:, None, :]

    @property
    def nonrattler_mean_grain_area(self) -> float:
        """Mean disc area of the tessellated grains, the exact :math:`\\bar V_g` of v̄ = 1/(φ′ z̄) (NOTES item 10)."""
        return float(np.pi * np.mean(self.radii[self.in_network] ** 2))

    @property
    def phi_network(self) -> float:
        """Disc area of the tessellated grains / box area."""
        return float(np.pi * np.sum(self.radii[self.in_network] ** 2) / self.box_area)

    # ------------------------------------------------------------------ tables
    def quadron_table(self) -> dict[str, np.ndarray]:
        """One row per quadron (the columns of ``quadrons.csv``): grain, cell, cell_order, area, rx, ry, Rx, Ry."""
        return {
            "grain": self.grain,
            "cell": self.cell,
            "cell_order": self.cell_order,
            "area": self.area,
            "rx": self.r[:, 0],
            "ry": self.r[:, 1],
            "Rx": self.R[:, 0],
            "Ry": self.R[:, 1],
        }

    def cell_table(self) -> dict[str, np.ndarray]:
        """One row per cell: order, centroid, signed area, distinct grains, wraps, aspect ratio, boundary (a cell
        along a bounded packing's outer face)."""
        return {
            "cell": np.arange(self.n_cells),
            "order": self.order,
            "cx": self.cell_centroid[:, 0],
            "cy": self.cell_centroid[:, 1],
            "area": self.cell_area,
            "distinct_grains": self.cell_distinct_grains,
            "wraps": self.wraps,
            "aspect_ratio": self.aspect_ratio,
            "boundary": self.boundary,
        }

    def summary(self) -> dict[str, Any]:
        """The keys of ``summary.json`` (DESIGN.md "File formats"), plus extras under their own names.

        DESIGN keys: n_grains, n_rattlers, rattler_fraction, z_mean (over non-rattlers, islands included),
        phi, phi_prime (exact), n_cells, e_mean, n_quadrons, mean_grain_area, v_mean, sum_area (Σ |V_q|),
        box_area. For a bounded packing the cells are the faces of the network but its outer face(s), and its
        box is the container (phi = disc area / Lx Ly; the signed areas then sum to the area inside the network's
        outer boundary, not to the box's). Extras: the box's xy tilt (``box_tilt``, 0 for an orthogonal box), its
        periodic axes (``box_periodic``: "pp", "pf", "fp" or "ff", p periodic, f bounded), the outer faces dropped,
        the boundary cells, ``euler_expected``, for a bounded packing ``n_interior_cells``, ``e_mean_interior``
        and ``v_mean_interior`` (over the cells away from the edges) and ``z_mean_interior`` (the mean contact
        number of the network grains not on an outer face, ``n_interior_grains``), the single-pass rattler count,
        islands, the Euler characteristic, z̄ and ē of the tessellated network with Euler's ē = 2z̄/(z̄-2) (exact on a torus
        only), the approximate φ′ = (1-η_r)φ, the signed area sum,
        the non-rattler mean grain area, v̄ normalised by it (``v_mean_nonrattler``), and the two forms of
        eq. (mod_phi): ``inv_phi_prime_z`` = 1/(φ′z̄), which equals ``v_mean_nonrattler`` exactly, and
        ``inv_eta_phi_z`` = 1/((1-η_r)φz̄), which equals ``v_mean`` exactly.
        """
        net = self.network
        valid = self.valid
        area = self.area
        v_mean = float(area.mean() / self.mean_grain_area) if self.n_quadrons else float("nan")
        z_t = self.z_mean
        out: dict[str, Any] = {
            "n_grains": net.n_grains,
            "n_rattlers": net.n_rattlers,
            "rattler_fraction": net.rattler_fraction,
            "z_mean": net.z_mean,
            "phi": net.phi,
            "phi_prime": net.phi_prime,
            "n_cells": self.n_cells,
            "e_mean": self.e_mean,
            "n_quadrons": self.n_quadrons,
            "mean_grain_area": self.mean_grain_area,
            "v_mean": v_mean,
            "sum_area": float(area.sum()),
            "box_area": self.box_area,
            # extras
            "box_tilt": self.tilt,
            "box_periodic": "".join("p" if f else "f" for f in self.periodic),
            "n_outer_faces": self.n_outer_faces,
            "n_boundary_cells": int(self.boundary.sum()),
            "euler_expected": self.euler_expected,
            "n_rattlers_single_pass": net.n_rattlers_single_pass,
            "n_contacts": int(net.contacts.shape[0]),
            "contacts_from_geometry": net.from_geometry,
            "contact_tolerance": net.tol,
            "n_islands": self.n_islands,
            "n_island_grains": self.n_island_grains,
            "n_network_grains": self.n_vertices,
            "n_network_contacts": self.n_edges,
            "euler_characteristic": self.euler_characteristic,
            "n_wrapping_cells": self.n_wrapping_cells,
            "n_cells_with_repeated_grain": int(np.sum(self.cell_distinct_grains < self.order)),
            "z_mean_network": z_t,
            "e_mean_euler": 2.0 * z_t / (z_t - 2.0) if z_t > 2 else float("nan"),
            "phi_prime_approx": (1.0 - net.rattler_fraction) * net.phi,
            "signed_area_sum": float(self.signed_area.sum()),
            "nonrattler_mean_grain_area": self.nonrattler_mean_grain_area,
            "v_mean_nonrattler": float(area.mean() / self.nonrattler_mean_grain_area) if self.n_quadrons else float("nan"),
            # eq. (mod_phi): 1/(phi' z) = v_mean_nonrattler exactly; 1/((1 - eta_r) phi z) = v_mean exactly; the
            # paper's v = V_q / (all-grain mean) with 1/(phi' z) mixes the two normalisations (NOTES item 10)
            "inv_phi_prime_z": 1.0 / (self.phi_network * z_t) if self.n_quadrons else float("nan"),
            "inv_eta_phi_z": 1.0 / ((1.0 - net.rattler_fraction) * net.phi * net.z_mean)
            if net.z_mean > 0
            else float("nan"),
            "n_valid_quadrons": int(valid.sum()),
            "aspect_ratio_mean": float(np.nanmean(self.aspect_ratio[~self.wraps])) if (~self.wraps).any() else float("nan"),
        }
        if self.n_outer_faces:  # a bounded packing: the statistics of the cells away from its edges
            interior = ~(self.wraps | self.boundary)
            out["n_interior_cells"] = int(interior.sum())
            inner = self.in_network & ~self.edge_grains
            degree = np.bincount(self.contacts.ravel(), minlength=self.in_network.shape[0])
            out["n_interior_grains"] = int(inner.sum())
            out["z_mean_interior"] = float(degree[inner].mean()) if inner.any() else float("nan")
            out["e_mean_interior"] = float(self.order[interior].mean()) if interior.any() else float("nan")
            out["v_mean_interior"] = (float(area[valid].mean() / self.mean_grain_area) if valid.any()
                                      else float("nan"))
        return out


def _largest_component(n: int, contacts: np.ndarray, alive: np.ndarray) -> tuple[np.ndarray, int]:
    """Mask of the largest connected component among ``alive`` grains, and the number of other components."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if contacts.shape[0] == 0:
        return np.zeros(n, dtype=bool), 0
    g = coo_matrix((np.ones(contacts.shape[0]), (contacts[:, 0], contacts[:, 1])), shape=(n, n))
    ncomp, labels = connected_components(g, directed=False)
    labels = np.where(alive, labels, -1)
    counts = np.bincount(labels[alive], minlength=ncomp)
    big = int(np.argmax(counts))
    n_other = int(np.sum(counts > 0)) - 1
    return labels == big, n_other


def tessellate(
    packing: Packing,
    tol: float | None = None,
    from_geometry: bool | None = None,
    network: ContactNetwork | None = None,
    max_overlap: float | None = DEFAULT_MAX_OVERLAP,
    grain_vertex: str = "centroid",
) -> Tessellation:
    """Build the quadron tessellation of a packing (periodic, sheared or bounded box).

    Parameters
    ----------
    packing : Packing
        Any packing: ours (with its force-carrying contact list) or another code's; periodic, sheared or bounded.
    tol : float, optional
        Geometric contact tolerance (length units) when contacts come from geometry: a pair touches if its
        overlap exceeds -tol. Default :data:`quadrons.network.DEFAULT_TOL_FACTOR` x the mean diameter.
    from_geometry : bool, optional
        True: derive contacts from geometry even if the packing lists some; False: use the packing's list.
        Default: the list if present, else geometry.
    network : ContactNetwork, optional
        A precomputed :func:`quadrons.network.contact_network` of ``packing`` (then ``tol`` and ``from_geometry``
        are ignored).
    max_overlap : float or None
        Largest accepted relative overlap :math:`\\delta_{ij}/(r_i + r_j)` of a tessellated contact (default
        :data:`DEFAULT_MAX_OVERLAP`); a larger one means the file is not a packing of touching discs (radii given
        as diameters, wrong units), and the straight contact edges could cross. None: no check.
    grain_vertex : {"centroid", "centre"}
        The grain's vertex of its quadrons: the mean of its contact points (the paper's DEM analysis, default) or
        the disc centre (the free cell model's choice, for comparing the two; NOTES item 12). Any choice tiles
        the box, so the signed areas still sum to the box area.

    Returns
    -------
    Tessellation

    Raises
    ------
    ValueError
        If there are no contacts, if no grain survives rattler removal (no force-carrying network), if a contact
        overlaps by more than ``max_overlap``, or if two contacts of one grain point in the same direction.

    Examples
    --------
    A triangular lattice of touching equal discs on a torus: every grain has six contacts, every cell is a triangle
    of three quadrons, the quadrons tile the box and Euler's relation on the torus, V - E + F = 0, holds.

    >>> import numpy as np
    >>> from quadrons import Packing, tessellate
    >>> x = np.array([[i + 0.5 * (j % 2), j * np.sqrt(3) / 2] for j in range(4) for i in range(4)])
    >>> p = Packing(positions=x, radii=np.full(16, 0.5), box=np.array([4.0, 2 * np.sqrt(3)]))
    >>> t = tessellate(p)
    >>> t.n_quadrons, t.n_cells, sorted(set(t.order.tolist())), t.z_mean, t.euler_characteristic
    (96, 32, [3], 6.0, 0)
    >>> round(float(t.area.sum() / p.box_area), 12)
    1.0
    """
    if network is None:
        network = contact_network(packing, tol=tol, from_geometry=from_geometry)
    n = packing.n_grains
    if network.contacts.shape[0] == 0:
        raise ValueError("the packing has no contacts at all: nothing to tessellate")
    alive = ~network.rattlers
    if not alive.any():
        raise ValueError(
            f"every grain is a rattler ({network.contacts.shape[0]} contacts, none in a loop): no force-carrying network"
        )
    act = network.contacts[network.active]
    act_index = np.flatnonzero(network.active)
    in_net, n_islands = _largest_component(n, act, alive)
    keep = in_net[act[:, 0]]  # both ends lie in the same component
    contacts = np.ascontiguousarray(act[keep])
    contact_index = act_index[keep]
    n_island_grains = int(alive.sum() - in_net.sum())

    geom = contact_geometry(packing, contacts)
    if max_overlap is not None and contacts.shape[0]:
        rel = geom.overlap / (packing.radii[contacts[:, 0]] + packing.radii[contacts[:, 1]])
        k = int(np.argmax(rel))
        if rel[k] > max_overlap:
            a, b = (int(g) for g in contacts[k])
            raise ValueError(
                f"grains {a} and {b} overlap by {100 * rel[k]:.3g}% of their radii sum (more than "
                f"{100 * max_overlap:.3g}%): not a packing of touching discs (radii given as diameters? wrong units?)"
            )
    centroids = grain_centroids(packing, contacts, geometry=geom)  # unwrapped image of each centre
    if grain_vertex == "centroid":
        c_off = centroids - packing.positions
    elif grain_vertex == "centre":
        c_off = np.zeros_like(centroids)
        centroids = packing.positions.copy()
    else:
        raise ValueError(f"grain_vertex must be 'centroid' or 'centre'; got {grain_vertex!r}")
    x = packing.positions
    rad = packing.radii
    box = packing.box
    tilt = packing.tilt
    pbox = packing.periodic_box

    m = contacts.shape[0]
    n_he = 2 * m
    i, j = contacts[:, 0], contacts[:, 1]
    # half-edge 2k: i -> j, 2k + 1: j -> i
    src = np.empty(n_he, dtype=np.int64)
    dst = np.empty(n_he, dtype=np.int64)
    src[0::2], src[1::2] = i, j
    dst[0::2], dst[1::2] = j, i
    vec = np.empty((n_he, 2))
    vec[0::2], vec[1::2] = geom.branch, -geom.branch
    normal = np.empty((n_he, 2))
    normal[0::2], normal[1::2] = geom.normal, -geom.normal
    delta = np.repeat(geom.overlap, 2)
    arm_src = (rad[src] - delta / 2)[:, None] * normal  # contact point - centre of src
    arm_dst = -(rad[dst] - delta / 2)[:, None] * normal  # contact point - centre of dst

    # Angular order of the outgoing half-edges at every grain (CSR by source, insertion sort by angle inside).
    angle = np.arctan2(vec[:, 1], vec[:, 0])
    deg = np.bincount(src, minlength=n)
    start = np.concatenate(([0], np.cumsum(deg)))
    by_src = np.argsort(src, kind="stable")
    dup_grain = _sort_by_angle(by_src, start, angle)
    if dup_grain >= 0:
        raise ValueError(f"grain {dup_grain} has two contacts in the same direction (coincident neighbours)")
    next_he = _next_half_edge(by_src, start, src, dst)

    face, order_he, offset, ptr, nf = _walk_faces(next_he, np.ascontiguousarray(vec))
    if nf < 0:  # pragma: no cover - next_he is a permutation by construction
        raise RuntimeError("internal error: the face map is not a permutation")
    (r, R, signed, cell_c, cell_area, distinct, wraps, second, aspect) = _quadron_geometry(
        order_he, offset, ptr, next_he, src, dst, x, box, tilt, arm_src, arm_dst, c_off
    )
    order_cells = np.diff(ptr)
    periodic = pbox.periodic
    outer, boundary, edge_grains = _outer_faces(packing, face, dst, cell_area, wraps, n)
    if outer.any():
        euler = int(in_net.sum()) - m + int((~outer).sum())
        if euler != 2 - int(outer.sum()):
            raise ValueError(
                f"V - E + F = {euler} over the cells, where a network of non-crossing contacts with "
                f"{int(outer.sum())} outer face(s) has {2 - int(outer.sum())}: contacts cross each other; not a "
                f"packing of touching discs"
            )
    contact_a = np.arange(n_he) // 2
    contact_b = next_he // 2
    cell_quadrons = order_he
    if outer.any():  # drop the outer face(s) and their half-edges; renumber cells and quadrons
        keep_face = ~outer
        keep_he = keep_face[face]
        new_face = np.cumsum(keep_face) - 1
        new_q = np.cumsum(keep_he) - 1
        cell_quadrons = new_q[order_he[keep_he[order_he]]]
        order_cells = order_cells[keep_face]
        ptr = np.concatenate(([0], np.cumsum(order_cells)))
        face = new_face[face[keep_he]]
        dst, contact_a, contact_b = dst[keep_he], contact_a[keep_he], contact_b[keep_he]
        r, R, signed = r[keep_he], R[keep_he], signed[keep_he]
        cell_c, cell_area, distinct, wraps = cell_c[keep_face], cell_area[keep_face], distinct[keep_face], wraps[keep_face]
        second, aspect, boundary = second[keep_face], aspect[keep_face], boundary[keep_face]

    e_q = order_cells[face]
    out_arrays = dict(
        contact_points=pbox.wrap(geom.points),
        grain_centroids=np.where(in_net[:, None], pbox.wrap(centroids), x),
        grain=dst,
        cell=face,
        cell_order=e_q.astype(np.int64),
        contact_a=contact_a,
        contact_b=contact_b,
        r=r,
        R=R,
        signed_area=signed,
        order=order_cells.astype(np.int64),
        cell_ptr=ptr.astype(np.int64),
        cell_quadrons=cell_quadrons,
        cell_centroid=pbox.wrap(cell_c),
        cell_area=cell_area,
        cell_distinct_grains=distinct,
        wraps=wraps,
        boundary=boundary,
        second_moment=second,
        aspect_ratio=aspect,
    )
    for arr in out_arrays.values():
        arr.setflags(write=False)
    return Tessellation(
        network=network,
        box=box,
        tilt=tilt,
        in_network=in_net,
        n_islands=n_islands,
        n_island_grains=n_island_grains,
        contacts=contacts,
        contact_index=contact_index,
        mean_grain_area=float(np.pi * np.mean(rad**2)),
        radii=rad,
        n_outer_faces=int(outer.sum()),
        edge_grains=edge_grains,
        periodic=periodic,
        **out_arrays,
    )


def _outer_faces(packing: Packing, face: np.ndarray, dst: np.ndarray, cell_area: np.ndarray, wraps: np.ndarray,
                 n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The outer face(s) of a packing with a bounded axis (per face, bool), the cells along them (per face, bool)
    and the grains on them (per grain, bool).

    On a plane (both axes bounded) the network's outer face is the one face whose boundary walk runs clockwise:
    negative signed area. With one periodic axis (a cylinder) the faces that wind around it (the two ends of a
    band that spans it) are outer too. A doubly periodic packing has none. A cell is a boundary cell if one of its
    grains lies on an outer face: its grains' contacts with what lies beyond (a wall, grains outside the field of
    view) are missing, so its shape is not the bulk's.
    """
    nf = cell_area.shape[0]
    if packing.doubly_periodic:
        return np.zeros(nf, dtype=bool), np.zeros(nf, dtype=bool), np.zeros(n, dtype=bool)
    outer = (cell_area < 0) | wraps
    if not (packing.periodic[0] or packing.periodic[1]) and int(outer.sum()) != 1:
        raise ValueError(
            f"the network has {int(outer.sum())} faces of negative area on the plane (one expected, its outer "
            f"face): contacts cross each other; not a packing of touching discs"
        )
    on_outer = np.zeros(n, dtype=bool)
    on_outer[dst[outer[face]]] = True
    hit = on_outer[dst] & ~outer[face]
    boundary = np.bincount(face[hit], minlength=nf) > 0
    return outer, boundary, on_outer

