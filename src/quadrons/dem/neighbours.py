"""Neighbour search: a cell list builds a Verlet list of pairs within ``r_i + r_j + skin``.

The Verlet list is rebuilt only when a grain's non-affine displacement since the last build, doubled, plus the
largest affine shrink of any listed separation, exceeds the skin (see :func:`needs_rebuild`), so no pair can come into
contact unlisted. Each pair carries a history row (the tangential spring and the last contact force);
:func:`transfer_history` carries it across a rebuild, so a contact's tangential history survives.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .box import min_image

__all__ = ["build_pairs", "transfer_history", "spatial_order", "HISTORY_WIDTH"]

#: Columns of the per-pair history: tangential spring (sx, sy), force on i from j (fx, fy).
HISTORY_WIDTH = 4


@njit(cache=True, error_model="numpy")
def _count_or_fill(x, r, box, skin, ncx, ncy, head, nxt, out_i, out_j, fill):
    n = r.shape[0]
    count = 0
    lx = box[0]
    ly = box[1]
    if ncx >= 3 and ncy >= 3:
        for i in range(n):
            cx = int(x[i, 0] / lx * ncx)
            cy = int(x[i, 1] / ly * ncy)
            if cx >= ncx:
                cx = ncx - 1
            if cy >= ncy:
                cy = ncy - 1
            for ox in range(-1, 2):
                gx = (cx + ox) % ncx
                for oy in range(-1, 2):
                    gy = (cy + oy) % ncy
                    j = head[gx * ncy + gy]
                    while j >= 0:
                        if j > i:
                            dx = min_image(x[j, 0] - x[i, 0], lx)
                            dy = min_image(x[j, 1] - x[i, 1], ly)
                            rc = r[i] + r[j] + skin
                            if dx * dx + dy * dy < rc * rc:
                                if fill:
                                    out_i[count] = i
                                    out_j[count] = j
                                count += 1
                        j = nxt[j]
    else:  # small box: all pairs, minimum image
        for i in range(n):
            for j in range(i + 1, n):
                dx = min_image(x[j, 0] - x[i, 0], lx)
                dy = min_image(x[j, 1] - x[i, 1], ly)
                rc = r[i] + r[j] + skin
                if dx * dx + dy * dy < rc * rc:
                    if fill:
                        out_i[count] = i
                        out_j[count] = j
                    count += 1
    return count


@njit(cache=True, error_model="numpy")
def build_pairs(x, r, box, skin):
    """Verlet list of pairs (i < j) closer than ``r_i + r_j + skin`` (minimum image).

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
    cut = 2.0 * r.max() + skin
    ncx = int(box[0] / cut)
    ncy = int(box[1] / cut)
    head = -np.ones(max(ncx * ncy, 1), dtype=np.int64)
    nxt = -np.ones(n, dtype=np.int64)
    if ncx >= 3 and ncy >= 3:
        # insert in reverse so each cell's chain runs in increasing index order (deterministic pair order)
        for i in range(n - 1, -1, -1):
            cx = int(x[i, 0] / box[0] * ncx)
            cy = int(x[i, 1] / box[1] * ncy)
            if cx >= ncx:
                cx = ncx - 1
            if cy >= ncy:
                cy = ncy - 1
            c = cx * ncy + cy
            nxt[i] = head[c]
            head[c] = i
    dummy = np.empty(0, dtype=np.int64)
    count = _count_or_fill(x, r, box, skin, ncx, ncy, head, nxt, dummy, dummy, False)
    pi = np.empty(count, dtype=np.int64)
    pj = np.empty(count, dtype=np.int64)
    _count_or_fill(x, r, box, skin, ncx, ncy, head, nxt, pi, pj, True)
    return pi, pj


@njit(cache=True, error_model="numpy")
def transfer_history(old_i, old_j, old_hist, new_i, new_j, n):
    """History rows of the new pair list: copied from the same pair (i, j) of the old list, zero for new pairs."""
    new_hist = np.zeros((new_i.shape[0], old_hist.shape[1]))
    if old_i.shape[0] == 0:
        return new_hist
    keys = old_i * n + old_j
    order = np.argsort(keys, kind="mergesort")
    skeys = keys[order]
    for k in range(new_i.shape[0]):
        key = new_i[k] * n + new_j[k]
        pos = np.searchsorted(skeys, key)
        if pos < skeys.shape[0] and skeys[pos] == key:
            src = order[pos]
            for c in range(old_hist.shape[1]):
                new_hist[k, c] = old_hist[src, c]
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
