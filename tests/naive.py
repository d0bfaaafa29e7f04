"""Brute-force references the tests compare the fast code against.

Each function here is the slow, obvious computation of something the package computes fast (cell lists, Verlet
lists, periodic trees, tiled numba kernels): all pairs, all lattice images, a plain Python loop. They are references,
so they are kept as they were written, numbers included (an image convention, a tie rule, a strict or non-strict
comparison): a change here changes what the tests check. Two that look alike are kept apart where they differ in
such a detail; each docstring says which.

Lengths are in the packing's length units (grain diameters of order 1); positions ``x`` have shape (N, 2), radii
``r`` shape (N,), an orthogonal periodic box ``box`` = (Lx, Ly) shape (2,).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from quadrons.box import Box
from quadrons.network import minimum_image
from quadrons.packing import Packing


# ------------------------------------------------------------------------------------------------ periodic images
def shortest_image_distances(p: Packing, reach: int = 3) -> np.ndarray:
    """Distance between every two grains' closest images, by trying every lattice translation within ``reach``.

    Parameters
    ----------
    p : Packing
        Any box: orthogonal or tilted, periodic along both, one or no axis.
    reach : int
        The translations tried are m a + n b with |m|, |n| <= ``reach`` (a, b the rows of ``p.lattice``), with
        m = 0 if the x axis is bounded and n = 0 if the y axis is: (2 reach + 1)^2 = 49 images by default.

    Returns
    -------
    ndarray, shape (N, N)
        ``best[i, j]`` = min over the images of |x_j - x_i + m a + n b| (length units); 0 on the diagonal.

    Notes
    -----
    Cost O(reach^2 N^2) time and O(N^2) memory.
    """
    d = p.positions[None, :, :] - p.positions[:, None, :]
    best = np.full(d.shape[:2], np.inf)
    for m in range(-reach, reach + 1) if p.periodic[0] else (0,):
        for k in range(-reach, reach + 1) if p.periodic[1] else (0,):
            img = d + m * p.lattice[0] + k * p.lattice[1]
            best = np.minimum(best, np.hypot(img[..., 0], img[..., 1]))
    return best


def shortest_image(d: np.ndarray, box: Box, reach: int = 3) -> np.ndarray:
    """The shortest lattice image of each separation vector, by trying every translation within ``reach``.

    Unlike :func:`shortest_image_distances` this returns the vectors, of given separations (not of all pairs of a
    packing), and translates along both axes whatever ``box.periodic`` says.

    Parameters
    ----------
    d : ndarray, shape (M, 2)
        Separation vectors (length units).
    box : Box
        The lattice a, b is ``box.lattice`` (orthogonal or tilted).
    reach : int
        The candidates are d + m a + n b with |m|, |n| <= ``reach``, (2 reach + 1)^2 of them.

    Returns
    -------
    ndarray, shape (M, 2)
        Each row the shortest candidate, scanned in the order of ``itertools.product`` over (m, n); a later one
        replaces the best so far only if it is shorter by more than 1e-12, so of (nearly) equal lengths the first
        found is kept.

    Notes
    -----
    Cost O(reach^2 M) time, O(M) memory.
    """
    best = np.array(d, dtype=float)
    for m, n in itertools.product(range(-reach, reach + 1), repeat=2):
        cand = d + m * box.lattice[0] + n * box.lattice[1]
        shorter = np.hypot(*cand.T) < np.hypot(*best.T) - 1e-12
        best[shorter] = cand[shorter]
    return best


# -------------------------------------------------------------------------------------------------- contact pairs
def contacts_by_minimum_image(p: Packing, tol: float) -> set[tuple[int, int]]:
    """Every pair of grains that overlap by more than -``tol``, by a Python loop over the pairs.

    The separation is :func:`quadrons.network.minimum_image` of x_b - x_a in the orthogonal, doubly periodic box
    ``p.box`` (the packing's tilt and bounded axes are not looked at: for those see
    :func:`contacts_by_lattice_images`). A pair is in contact when r_a + r_b - |d| > -tol.

    Parameters
    ----------
    p : Packing
        An orthogonal, doubly periodic packing.
    tol : float
        Contact tolerance (length units): positive counts near misses, negative asks for a real overlap.

    Returns
    -------
    set of (int, int)
        The pairs (a, b), a < b.

    Notes
    -----
    Cost O(N^2) time, in Python.
    """
    out = set()
    for a in range(p.n_grains):
        for b in range(a + 1, p.n_grains):
            d = minimum_image(p.positions[b] - p.positions[a], p.box)
            if p.radii[a] + p.radii[b] - np.hypot(*d) > -tol:
                out.add((a, b))
    return out


def contacts_by_lattice_images(p: Packing, tol: float) -> set[tuple[int, int]]:
    """Every pair whose closest image over 7 x 7 lattice translations (along the periodic axes) overlaps by more
    than -``tol``.

    The distance is :func:`shortest_image_distances` (reach 3), so any box: tilted, or with bounded axes (no
    translation along those). A pair is in contact when r_i + r_j - distance > -tol.

    Parameters
    ----------
    p : Packing
        Any packing.
    tol : float
        Contact tolerance (length units).

    Returns
    -------
    set of (int, int)
        The pairs (i, j), i < j.

    Notes
    -----
    Cost O(N^2) time and memory (49 images).
    """
    best = shortest_image_distances(p)
    i, j = np.triu_indices(p.n_grains, 1)
    hit = p.radii[i] + p.radii[j] - best[i, j] > -tol
    return set(zip(i[hit].tolist(), j[hit].tolist()))


def pairs_within_skin(x: np.ndarray, r: np.ndarray, box: np.ndarray, skin: float) -> set[tuple[int, int]]:
    """Every pair closer than r_i + r_j + ``skin`` (strictly), over all pairs: what a Verlet list must hold.

    The minimum image is d - L floor(d/L + 1/2) (a separation of exactly L/2 goes to -L/2), in the orthogonal
    periodic box ``box``.

    Parameters
    ----------
    x : ndarray, shape (N, 2)
        Positions (length units).
    r : ndarray, shape (N,)
        Radii.
    box : ndarray, shape (2,)
        Periodic lengths (Lx, Ly).
    skin : float
        The list's margin beyond contact (length units).

    Returns
    -------
    set of (int, int)
        The pairs (i, j), i < j, with |x_j - x_i| < r_i + r_j + skin.

    Notes
    -----
    Cost O(N^2) time and memory.
    """
    d = x[None, :, :] - x[:, None, :]
    d -= box * np.floor(d / box + 0.5)
    dist = np.hypot(d[..., 0], d[..., 1])
    i, j = np.nonzero(np.triu(dist < r[:, None] + r[None, :] + skin, k=1))
    return set(zip(i.tolist(), j.tolist()))


# ----------------------------------------------------------------------------------------------------------- gaps
def min_relative_gap(x: np.ndarray, r: np.ndarray, box: np.ndarray) -> float:
    """The smallest relative gap over all pairs, min d_ij / (r_i + r_j) - 1 (independent of any cell list).

    The minimum image is d - L floor(d/L + 1/2), in the orthogonal periodic box ``box``. Compare
    :func:`pair_gaps`: absolute gaps, every pair, another rounding of the image.

    Parameters
    ----------
    x : ndarray, shape (N, 2)
        Positions (length units).
    r : ndarray, shape (N,)
        Radii.
    box : ndarray, shape (2,)
        Periodic lengths (Lx, Ly).

    Returns
    -------
    float
        Dimensionless: negative where two discs overlap, 0 at contact.

    Notes
    -----
    Cost O(N^2) time and memory.
    """
    d = x[:, None, :] - x[None, :, :]
    d -= box * np.floor(d / box + 0.5)
    dist = np.hypot(d[..., 0], d[..., 1])
    rel = dist / (r[:, None] + r[None, :]) - 1.0
    np.fill_diagonal(rel, np.inf)
    return float(rel.min())


def pair_gaps(x: np.ndarray, r: np.ndarray, box: np.ndarray) -> np.ndarray:
    """The gap d_ij - r_i - r_j of every pair i < j.

    The minimum image is d - L round(d/L) (numpy's round, half to even), in the orthogonal periodic box ``box``.
    Compare :func:`min_relative_gap`: one relative number, another rounding of the image.

    Parameters
    ----------
    x : ndarray, shape (N, 2)
        Positions (length units).
    r : ndarray, shape (N,)
        Radii.
    box : ndarray, shape (2,)
        Periodic lengths (Lx, Ly).

    Returns
    -------
    ndarray, shape (N (N - 1) / 2,)
        Gaps (length units; negative for an overlap), pairs in the order of ``np.triu_indices(N, k=1)``.

    Notes
    -----
    Cost O(N^2) time and memory.
    """
    i, j = np.triu_indices(r.size, k=1)
    d = x[j] - x[i]
    d -= box * np.round(d / box)
    return np.hypot(d[:, 0], d[:, 1]) - r[i] - r[j]


# --------------------------------------------------------------------------------------------------- contact law
def plain_forces(x, v, w, r, m, box, edot, pi, pj, hist, kn, kt, mu, gamma_n, dt):
    """The contact law of :mod:`quadrons.dem.forces` as a plain Python loop over the pairs, in pair order, branches
    and all (Python floats are IEEE doubles, as the kernel's): the reference the tiled kernels equal bit for bit.

    Parameters
    ----------
    x, v : ndarray, shape (N, 2)
        Positions and velocities (length, length per time unit).
    w : ndarray, shape (N,)
        Spins (per time unit).
    r, m : ndarray, shape (N,)
        Radii and masses.
    box : ndarray, shape (2,)
        Periodic lengths (Lx, Ly), orthogonal box; the image is taken by one shift of +-L when a component is
        >= L/2 or < -L/2.
    edot : ndarray, shape (2,)
        Affine strain rate of the box (per time unit), subtracted from the relative velocity.
    pi, pj : ndarray, shape (P,)
        The pairs (a Verlet list), taken in this order.
    hist : ndarray, shape (P, 4)
        Per pair: the tangential spring (2) and the last contact force on i (2); **updated in place** (zeroed for a
        pair not in contact).
    kn, kt, mu, gamma_n, dt : float
        Normal and tangential stiffness, friction coefficient, normal damping rate, time step.

    Returns
    -------
    f : ndarray, shape (N, 2)
        Forces.
    tq : ndarray, shape (N,)
        Torques.
    sums : ndarray, shape (10,)
        The four stress sums (xx, xy, yx, yy, times the area), then the per-block figures: sum of force magnitudes,
        elastic energy, largest squared force change, largest overlap, number of contacts, number sliding.

    Notes
    -----
    Cost O(P) time, in pure Python.
    """
    n = len(r)
    f = [[0.0, 0.0] for _ in range(n)]
    tq = [0.0] * n
    s = [0.0] * 4
    sum_force = energy = max_df2 = max_overlap = 0.0
    nc = ns = 0
    lx, ly = float(box[0]), float(box[1])
    for k in range(len(pi)):
        i, j = int(pi[k]), int(pj[k])
        dx = float(x[j, 0]) - float(x[i, 0])
        dx = dx - lx if dx >= 0.5 * lx else (dx + lx if dx < -0.5 * lx else dx)
        dy = float(x[j, 1]) - float(x[i, 1])
        dy = dy - ly if dy >= 0.5 * ly else (dy + ly if dy < -0.5 * ly else dy)
        h = [float(c) for c in hist[k]]
        rs = float(r[i]) + float(r[j])
        if dx * dx + dy * dy >= rs * rs:
            max_df2 = max(max_df2, h[2] * h[2] + h[3] * h[3])
            hist[k] = 0.0
            continue
        d = math.sqrt(dx * dx + dy * dy)
        nx, ny = (dx / d, dy / d) if d > 1e-300 else (1.0, 0.0)
        delta = rs - d
        max_overlap = max(max_overlap, delta)
        ai, aj = float(r[i]) - 0.5 * delta, float(r[j]) - 0.5 * delta
        wsum = float(w[i]) * ai + float(w[j]) * aj
        vrx = float(v[i, 0]) - float(v[j, 0]) - float(edot[0]) * dx - ny * wsum
        vry = float(v[i, 1]) - float(v[j, 1]) - float(edot[1]) * dy + nx * wsum
        vn = vrx * nx + vry * ny
        meff = float(m[i]) * float(m[j]) / (float(m[i]) + float(m[j]))
        fn = kn * delta + gamma_n * meff * vn
        if fn < 0.0:
            fn = 0.0
        vtx, vty = vrx - vn * nx, vry - vn * ny
        sx, sy = h[0], h[1]
        if sx != 0.0 or sy != 0.0:
            mag_old = math.sqrt(sx * sx + sy * sy)
            sn = sx * nx + sy * ny
            sx, sy = sx - sn * nx, sy - sn * ny
            mag_new = math.sqrt(sx * sx + sy * sy)
            if mag_new > 0.0:
                sx, sy = sx * (mag_old / mag_new), sy * (mag_old / mag_new)
        sx, sy = sx + vtx * dt, sy + vty * dt
        ftx, fty = -kt * sx, -kt * sy
        fmax = mu * fn
        if ftx * ftx + fty * fty > fmax * fmax:
            ratio = fmax / math.sqrt(ftx * ftx + fty * fty)
            ftx, fty = ftx * ratio, fty * ratio
            if kt > 0.0:
                sx, sy = -ftx / kt, -fty / kt
            ns += 1
        fix, fiy = -fn * nx + ftx, -fn * ny + fty
        tc = nx * fty - ny * ftx
        f[i][0] += fix
        f[i][1] += fiy
        tq[i] += ai * tc
        f[j][0] -= fix
        f[j][1] -= fiy
        tq[j] += aj * tc
        s = [s[0] - fix * dx, s[1] - fix * dy, s[2] - fiy * dx, s[3] - fiy * dy]
        max_df2 = max(max_df2, (fix - h[2]) ** 2 + (fiy - h[3]) ** 2)
        hist[k] = [sx, sy, fix, fiy]
        sum_force += math.sqrt(fix * fix + fiy * fiy)
        nc += 1
        energy += 0.5 * kn * delta * delta + 0.5 * kt * (sx * sx + sy * sy)
    return np.array(f), np.array(tq), np.array(s + [sum_force, energy, max_df2, max_overlap, nc, ns])
