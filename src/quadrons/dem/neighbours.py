"""Neighbour search: a cell list builds a Verlet list of pairs within ``r_i + r_j + skin``.

The Verlet list is rebuilt only when a grain's non-affine displacement since the last build, doubled, plus the
largest affine shrink of any listed separation, exceeds the skin (see :func:`quadrons.dem.integrate.run_chunk`),
so no pair can come into contact unlisted. Each pair carries a history row (the tangential spring and the last
contact force); :func:`transfer_history` carries it across a rebuild, so a contact's tangential history survives.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .box import min_image

__all__ = ["build_pairs", "transfer_history", "spatial_order", "needs_rebuild", "HISTORY_SX", "HISTORY_SY",
           "HISTORY_FX", "HISTORY_FY", "HISTORY_WIDTH"]

#: Columns of the per-pair history ``hist`` (P, ``HISTORY_WIDTH``): the tangential spring (sx, sy; length units)
#: and the force on i from j at the last evaluation (fx, fy; force units).
HISTORY_SX, HISTORY_SY, HISTORY_FX, HISTORY_FY, HISTORY_WIDTH = range(5)


@njit(cache=True, inline="always", error_model="numpy")
def _cell_of(xa, la, nc):
    c = int(xa / la * nc)
    if c >= nc:
        c = nc - 1
    return c


@njit(cache=True, inline="always", error_model="numpy")
def _within(i, j, x, r, lx, ly, skin):
    """Whether grains i and j are closer than r_i + r_j + skin (minimum image)."""
    dx = min_image(x[j, 0] - x[i, 0], lx)
    dy = min_image(x[j, 1] - x[i, 1], ly)
    rc = r[i] + r[j] + skin
    return dx * dx + dy * dy < rc * rc


@njit(cache=True, inline="always", error_model="numpy")
def _visit(i, x, r, lx, ly, skin, ncx, ncy, head, nxt, out_j, start, fill):
    """Neighbours j > i of grain i within r_i + r_j + skin, in the fixed order of the 3 x 3 cell stencil."""
    count = 0
    n = r.shape[0]
    if ncx >= 3 and ncy >= 3:
        cx = _cell_of(x[i, 0], lx, ncx)
        cy = _cell_of(x[i, 1], ly, ncy)
        for ox in range(-1, 2):
            gx = (cx + ox) % ncx
            for oy in range(-1, 2):
                gy = (cy + oy) % ncy
                j = head[gx * ncy + gy]
                while j >= 0:
                    if j > i and _within(i, j, x, r, lx, ly, skin):
                        if fill:
                            out_j[start + count] = j
                        count += 1
                    j = nxt[j]
    else:  # small box: all pairs, minimum image
        for j in range(i + 1, n):
            if _within(i, j, x, r, lx, ly, skin):
                if fill:
                    out_j[start + count] = j
                count += 1
    return count


@njit(cache=True, parallel=True, error_model="numpy")
def build_pairs(x, r, box, skin):
    """Verlet list of pairs (i < j) closer than ``r_i + r_j + skin`` (minimum image).

    Grains are counted and then filled in parallel (``numba.prange``), each grain's neighbours in the fixed order of
    its cell stencil, so the list is the same, entry for entry, whatever the number of threads.

    Parameters
    ----------
    x : ndarray (N, 2)
        Wrapped positions.
    r : ndarray (N,)
        Radii.
    box : ndarray (2,)
        Periodic lengths.
    skin : float
        Verlet skin (length units).

    Returns
    -------
    pi, pj : ndarray (P,) int64
        Pair indices, grouped by ``i`` in increasing order.
    """
    n = r.shape[0]
    lx = box[0]
    ly = box[1]
    cut = 2.0 * r.max() + skin
    ncx = int(lx / cut)
    ncy = int(ly / cut)
    head = -np.ones(max(ncx * ncy, 1), dtype=np.int64)
    nxt = -np.ones(n, dtype=np.int64)
    if ncx >= 3 and ncy >= 3:
        # insert in reverse so each cell's chain runs in increasing index order (deterministic pair order)
        for i in range(n - 1, -1, -1):
            c = _cell_of(x[i, 0], lx, ncx) * ncy + _cell_of(x[i, 1], ly, ncy)
            nxt[i] = head[c]
            head[c] = i
    counts = np.zeros(n, dtype=np.int64)
    dummy = np.empty(0, dtype=np.int64)
    for i in prange(n):
        counts[i] = _visit(i, x, r, lx, ly, skin, ncx, ncy, head, nxt, dummy, 0, False)
    start = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        start[i + 1] = start[i] + counts[i]
    p = start[n]
    pi = np.empty(p, dtype=np.int64)
    pj = np.empty(p, dtype=np.int64)
    for i in prange(n):
        _visit(i, x, r, lx, ly, skin, ncx, ncy, head, nxt, pj, start[i], True)
        for a in range(start[i], start[i + 1]):
            pi[a] = i
    return pi, pj


@njit(cache=True, error_model="numpy")
def _rows(idx, n):
    """Counting sort of pair rows by ``idx`` (stable): start offsets (n + 1,) and the rows in increasing order."""
    start = np.zeros(n + 1, dtype=np.int64)
    for k in range(idx.shape[0]):
        start[idx[k] + 1] += 1
    for g in range(n):
        start[g + 1] += start[g]
    fill = start[:n].copy()
    rows = np.empty(idx.shape[0], dtype=np.int64)
    for k in range(idx.shape[0]):
        g = idx[k]
        rows[fill[g]] = k
        fill[g] += 1
    return start, rows


@njit(cache=True, parallel=True, error_model="numpy")
def transfer_history(old_i, old_j, old_hist, new_i, new_j, n):
    """History rows of the new pair list: copied from the same pair (i, j) of the old list, zero for new pairs.

    The old rows are grouped by ``i`` (a stable counting sort, so any order of the old list is accepted); each
    new pair looks for its ``j`` among the few old pairs of its ``i``: linear in the number of pairs, and parallel.

    Parameters
    ----------
    old_i, old_j : (P_old,) int64 arrays
        The old pair list (any order).
    old_hist : (P_old, W) float array
        Its history rows (W = ``HISTORY_WIDTH`` in the engine; any width is copied).
    new_i, new_j : (P_new,) int64 arrays
        The new pair list.
    n : int
        Number of grains N (every index is below it).

    Returns
    -------
    (P_new, W) float array
        The history rows of the new pairs, a new array.
    """
    width = old_hist.shape[1]
    new_hist = np.zeros((new_i.shape[0], width))
    if old_i.shape[0] == 0:
        return new_hist
    start, rows = _rows(old_i, n)
    for k in prange(new_i.shape[0]):
        i = new_i[k]
        j = new_j[k]
        for a in range(start[i], start[i + 1]):
            src = rows[a]
            if old_j[src] == j:
                for c in range(width):
                    new_hist[k, c] = old_hist[src, c]
                break
    return new_hist


def spatial_order(x: np.ndarray, box: np.ndarray, cell: float) -> np.ndarray:
    """A permutation that numbers grains cell by cell (square cells of side ~``cell``, row after row).

    Neighbours in space then sit close in memory, so the pair loop reads positions and velocities from cache
    (about 25 % faster at N = 20,000 than a random numbering). Ties keep the input order (stable sort), so the
    permutation is deterministic.

    Parameters
    ----------
    x : ndarray (N, 2)
        Wrapped positions.
    box : ndarray (2,)
        Periodic lengths (Lx, Ly) (length units).
    cell : float
        Cell side (length units), e.g. the mean diameter.

    Returns
    -------
    ndarray (N,) int64
        ``order`` such that ``x[order]`` is in cell order.
    """
    ncx = max(1, int(box[0] / cell))
    ncy = max(1, int(box[1] / cell))
    cx = np.minimum((x[:, 0] / box[0] * ncx).astype(np.int64), ncx - 1)
    cy = np.minimum((x[:, 1] / box[1] * ncy).astype(np.int64), ncy - 1)
    return np.argsort(cy * ncx + cx, kind="stable").astype(np.int64)


@njit(cache=True, error_model="numpy")
def needs_rebuild(dsp, box, box_ref, cut, skin):
    """Whether the Verlet list built ``skin`` beyond contact may have lost a pair that now touches.

    Since the last build a listed separation shrank by at most twice the largest grain displacement plus the
    affine shrink of the box, ``max_a (1 - L_a / L_a,ref)`` times the cut-off distance ``cut``; the list is
    rebuilt when that bound exceeds the skin (:mod:`quadrons.dem.integrate`, step 4, applies the same bound).

    Parameters
    ----------
    dsp : (N, 2) float64 array
        Displacement of each grain since the last build (length units).
    box, box_ref : (2,) float64 arrays
        Box lengths now and at the last build.
    cut : float
        The largest listed separation, twice the largest radius plus the skin (length units).
    skin : float
        The list's skin beyond contact (length units).
    """
    n = dsp.shape[0]
    m2 = 0.0
    for i in range(n):
        d2 = dsp[i, 0] * dsp[i, 0] + dsp[i, 1] * dsp[i, 1]
        if d2 > m2:
            m2 = d2
    shrink = 0.0
    for a in range(2):
        s = 1.0 - box[a] / box_ref[a]
        if s > shrink:
            shrink = s
    return 2.0 * math.sqrt(m2) + shrink * cut > skin
