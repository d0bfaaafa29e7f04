"""The contact law: linear springs with Coulomb friction (Cundall & Strack 1979), for discs in 2D.

For a listed pair (i, j) with unit normal :math:`n = (x_j - x_i)/d` (minimum image) and overlap
:math:`\\delta = r_i + r_j - d > 0`:

- contact point at :math:`x_i + a_i n`, lever arms :math:`a_i = r_i - \\delta/2`, :math:`a_j = r_j - \\delta/2`
  (so :math:`a_i + a_j = d`: the pair of tangential forces acts at one point and angular momentum is conserved);
- relative velocity of i with respect to j at the contact, including the affine box flow ``edot`` (see ``box``):
  :math:`v_{rel} = v_i - v_j - \\dot\\varepsilon \\odot l + (\\omega_i a_i + \\omega_j a_j)\\, n^\\perp`,
  :math:`n^\\perp = (-n_y, n_x)`, :math:`v_n = v_{rel}\\cdot n` (> 0 approaching);
- normal force magnitude :math:`F_n = \\max(0, k_n\\delta + \\gamma_n m_{eff} v_n)`, a linear spring with a dashpot
  (:math:`m_{eff} = m_i m_j/(m_i+m_j)`; ``gamma_n`` in 1/time, as LAMMPS' ``gran/hooke/history``);
- tangential spring :math:`s`: rotated into the current tangent plane each step (its magnitude kept), then
  incremented by :math:`v_t\\,dt`; trial force :math:`F_t = -k_s s` with :math:`k_s = ` ``kt``; if
  :math:`|F_t| > \\mu F_n` the contact slips and the spring is rescaled to :math:`|k_s s| = \\mu F_n`;
- force on i: :math:`F_i = -F_n n + F_t`, on j: :math:`-F_i`; torques :math:`\\tau_i = a_i\\, n\\times F_t`,
  :math:`\\tau_j = a_j\\, n \\times F_t`.

A pair that is not touching has its history reset (a broken contact forgets its spring).

**Evaluation order, threads and bits.** The grains are cut into fixed blocks of :data:`FORCE_BLOCK` consecutive
indices; the pair list is grouped by ``i`` (:func:`quadrons.dem.neighbours.build_pairs`), so each block owns the
pairs whose ``i`` it holds. The blocks run in parallel (``numba.prange``): a block adds each of its pairs' forces to
its own grains at once, in pair order, and stores the share of a grain ``j`` of a later block (a *cross* pair, about
a tenth of them at N = 20,000) in a compact array of cross shares, in pair order (slot = the pair's rank among the
cross pairs, so each block writes its own consecutive slots); :func:`add_cross_forces` then adds those to their
grains, each grain's in pair order. (Compact, because a store indexed by pair, P rows for a few thousand shares,
cost a cache line per share on write and again on read: some 10 % of a step at N = 20,000.) Sums over
pairs (stress, energy, mean force) are taken per block, then over blocks in block order. Every sum therefore has
one fixed order, set by the data and :data:`FORCE_BLOCK` alone: the forces, the trajectory and every statistic are
the same bits for any number of threads (a test checks it), and one thread does almost exactly the work of a
plain serial loop.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ._jit import parallel_and_serial

__all__ = ["contact_forces", "block_forces", "block_forces_serial", "add_cross_forces", "add_cross_forces_serial", "add_cross_share", "reduce_blocks", "cross_index", "pair_masses", "FORCE_BLOCK", "BSUM_WIDTH",
           "CROSS_WIDTH"]

#: Grains per block of the force evaluation. Fixed (never derived from the thread count), so that results are.
FORCE_BLOCK = 1024

#: Columns of the per-block sums ``bsum``: stress (xx, xy, yx, yy) times the area, sum of force magnitudes,
#: elastic energy, largest squared force change, largest overlap, contacts, sliding contacts.
BSUM_WIDTH = 10

#: Columns of the compact store ``cross`` of the cross pairs' shares: the force on i from j (x, y), the torque on j.
CROSS_WIDTH = 3


def block_forces(x, v, w, r, m, box, edot, pi, pj, meff, hist, kn, kt, mu, gamma_n, dt, f, tq, cross, cross_base,
                 bsum):
    """Evaluate every listed pair, the grain blocks in parallel; set the blocks' own forces and torques.

    ``meff`` (P,) holds the pairs' reduced masses (:func:`pair_masses`). ``hist`` (P, 4) is updated in place
    (columns 0-1 the tangential spring, 2-3 the force on i from j). ``f`` (N, 2)
    and ``tq`` (N,) get every pair's contribution except the share of a cross pair's ``j``, which goes to
    ``cross`` (n_cross, 3), row = the pair's rank among the cross pairs (zeros for a cross pair not touching); block
    ``b`` starts at row ``cross_base[b]`` (:func:`cross_index`). Add the shares with :func:`add_cross_forces`.
    ``bsum`` (n_blocks, :data:`BSUM_WIDTH`) receives each block's sums. ``pi`` must be non-decreasing.
    """
    n = x.shape[0]
    lx = box[0]
    ly = box[1]
    hlx = 0.5 * lx
    hly = 0.5 * ly
    nb = (n + FORCE_BLOCK - 1) // FORCE_BLOCK
    for b in prange(nb):
        g0 = b * FORCE_BLOCK
        g1 = min(g0 + FORCE_BLOCK, n)
        for g in range(g0, g1):
            f[g, 0] = 0.0
            f[g, 1] = 0.0
            tq[g] = 0.0
        k0 = np.searchsorted(pi, g0)
        k1 = np.searchsorted(pi, g1)
        sxx = 0.0
        sxy = 0.0
        syx = 0.0
        syy = 0.0
        sum_force = 0.0
        energy = 0.0
        max_df2 = 0.0
        max_overlap = 0.0
        nc = 0
        ns = 0
        c = cross_base[b]  # this block's next row of the cross store
        for k in range(k0, k1):
            i = pi[k]
            j = pj[k]
            inside = j < g1  # i < j, so j is this block's exactly when j < g1
            # positions are wrapped into the box, so |dx| < L and one conditional shift is the minimum image
            dx = x[j, 0] - x[i, 0]
            if dx >= hlx:
                dx -= lx
            elif dx < -hlx:
                dx += lx
            dy = x[j, 1] - x[i, 1]
            if dy >= hly:
                dy -= ly
            elif dy < -hly:
                dy += ly
            d2 = dx * dx + dy * dy
            rs = r[i] + r[j]
            if d2 >= rs * rs:  # not touching: forget the spring (a broken contact counts with its whole force)
                df2 = hist[k, 2] * hist[k, 2] + hist[k, 3] * hist[k, 3]
                if df2 > max_df2:
                    max_df2 = df2
                hist[k, 0] = 0.0
                hist[k, 1] = 0.0
                hist[k, 2] = 0.0
                hist[k, 3] = 0.0
                if not inside:
                    cross[c, 0] = 0.0
                    cross[c, 1] = 0.0
                    cross[c, 2] = 0.0
                    c += 1
                continue
            d = math.sqrt(d2)
            if d > 1e-300:
                nx = dx / d
                ny = dy / d
            else:  # coincident centres (random initial states only): any direction will do
                nx = 1.0
                ny = 0.0
            delta = rs - d
            if delta > max_overlap:
                max_overlap = delta
            ai = r[i] - 0.5 * delta
            aj = r[j] - 0.5 * delta
            wsum = w[i] * ai + w[j] * aj
            vrx = v[i, 0] - v[j, 0] - edot[0] * dx - ny * wsum
            vry = v[i, 1] - v[j, 1] - edot[1] * dy + nx * wsum
            vn = vrx * nx + vry * ny
            fn = kn * delta + gamma_n * meff[k] * vn
            if fn < 0.0:
                fn = 0.0
            vtx = vrx - vn * nx
            vty = vry - vn * ny
            # rotate the stored spring into the current tangent plane, keeping its magnitude
            sx = hist[k, 0]
            sy = hist[k, 1]
            if sx != 0.0 or sy != 0.0:
                mag_old = math.sqrt(sx * sx + sy * sy)
                sn = sx * nx + sy * ny
                sx -= sn * nx
                sy -= sn * ny
                mag_new = math.sqrt(sx * sx + sy * sy)
                if mag_new > 0.0:
                    sc = mag_old / mag_new
                    sx *= sc
                    sy *= sc
            sx += vtx * dt
            sy += vty * dt
            ftx = -kt * sx
            fty = -kt * sy
            ft2 = ftx * ftx + fty * fty
            fmax = mu * fn
            if ft2 > fmax * fmax:
                ratio = fmax / math.sqrt(ft2)
                ftx *= ratio
                fty *= ratio
                if kt > 0.0:
                    sx = -ftx / kt
                    sy = -fty / kt
                ns += 1
            hist[k, 0] = sx
            hist[k, 1] = sy
            fix = -fn * nx + ftx
            fiy = -fn * ny + fty
            tc = nx * fty - ny * ftx
            f[i, 0] += fix
            f[i, 1] += fiy
            tq[i] += ai * tc
            if inside:
                f[j, 0] -= fix
                f[j, 1] -= fiy
                tq[j] += aj * tc
            else:
                cross[c, 0] = fix
                cross[c, 1] = fiy
                cross[c, 2] = aj * tc
                c += 1
            # stress: force on j from i (= -F_i) times branch vector l = (dx, dy)
            sxx -= fix * dx
            sxy -= fix * dy
            syx -= fiy * dx
            syy -= fiy * dy
            ddx = fix - hist[k, 2]
            ddy = fiy - hist[k, 3]
            df2 = ddx * ddx + ddy * ddy
            if df2 > max_df2:
                max_df2 = df2
            hist[k, 2] = fix
            hist[k, 3] = fiy
            sum_force += math.sqrt(fix * fix + fiy * fiy)
            nc += 1
            energy += 0.5 * kn * delta * delta + 0.5 * kt * (sx * sx + sy * sy)
        bsum[b, 0] = sxx
        bsum[b, 1] = sxy
        bsum[b, 2] = syx
        bsum[b, 3] = syy
        bsum[b, 4] = sum_force
        bsum[b, 5] = energy
        bsum[b, 6] = max_df2
        bsum[b, 7] = max_overlap
        bsum[b, 8] = nc
        bsum[b, 9] = ns


@njit(cache=True, inline="always", error_model="numpy")
def add_cross_share(g, f, tq, cross_start, cross_slots, cross):
    """Add grain ``g``'s cross-pair shares to ``f[g]`` and ``tq[g]``, in increasing pair order (see
    :func:`cross_index`); nothing for a grain without cross pairs."""
    a0 = cross_start[g]
    a1 = cross_start[g + 1]
    if a0 == a1:
        return
    fx = f[g, 0]
    fy = f[g, 1]
    t = tq[g]
    for a in range(a0, a1):
        k = cross_slots[a]
        fx -= cross[k, 0]
        fy -= cross[k, 1]
        t += cross[k, 2]
    f[g, 0] = fx
    f[g, 1] = fy
    tq[g] = t


def add_cross_forces(f, tq, cross_start, cross_slots, cross):
    """Add the cross pairs' shares to their ``j`` grains, each grain's in increasing pair order (parallel).

    ``cross_start`` (N + 1,) and ``cross_slots`` come from :func:`cross_index`.
    """
    for g in prange(f.shape[0]):
        add_cross_share(g, f, tq, cross_start, cross_slots, cross)


block_forces, block_forces_serial = parallel_and_serial(block_forces)
add_cross_forces, add_cross_forces_serial = parallel_and_serial(add_cross_forces)


@njit(cache=True, error_model="numpy")
def reduce_blocks(bsum, box, stress):
    """The stress (4,) from the blocks' sums, and ``(n_contacts, sum_force, max_dforce, energy, max_overlap,
    n_sliding)`` over all pairs (see :func:`contact_forces`). Blocks in order: the sums have one fixed order."""
    sxx = 0.0
    sxy = 0.0
    syx = 0.0
    syy = 0.0
    sum_force = 0.0
    energy = 0.0
    max_df2 = 0.0
    max_overlap = 0.0
    nc = 0
    ns = 0
    for b in range(bsum.shape[0]):
        sxx += bsum[b, 0]
        sxy += bsum[b, 1]
        syx += bsum[b, 2]
        syy += bsum[b, 3]
        sum_force += bsum[b, 4]
        energy += bsum[b, 5]
        if bsum[b, 6] > max_df2:
            max_df2 = bsum[b, 6]
        if bsum[b, 7] > max_overlap:
            max_overlap = bsum[b, 7]
        nc += int(bsum[b, 8])
        ns += int(bsum[b, 9])
    area = box[0] * box[1]
    stress[0] = sxx / area
    stress[1] = sxy / area
    stress[2] = syx / area
    stress[3] = syy / area
    # sqrt is monotone and correctly rounded: the largest root is the root of the largest square, bit for bit
    return nc, sum_force, math.sqrt(max_df2), energy, max_overlap, ns


@njit(cache=True, error_model="numpy")
def contact_forces(x, v, w, r, m, box, edot, pi, pj, hist, kn, kt, mu, gamma_n, dt, f, tq, stress):
    """Evaluate every listed pair; set forces (N, 2), torques (N,) and the contact stress (4,).

    ``hist`` (P, 4) is updated in place: columns 0-1 the tangential spring, 2-3 the force on i from j. The pair
    list must be grouped by ``i`` in increasing order (as :func:`quadrons.dem.neighbours.build_pairs` makes it).
    This convenience form builds the cross-pair index on every call; the time loop
    (:func:`quadrons.dem.integrate.run_chunk`) builds it once per Verlet list.

    Returns
    -------
    n_contacts : int
        Pairs with overlap > 0.
    sum_force : float
        Sum of contact-force magnitudes (for the mean contact force).
    max_dforce : float
        Largest change of a pair's contact-force vector since the previous evaluation (a contact forming or
        breaking counts with its whole force).
    energy : float
        Elastic energy :math:`\\sum \\tfrac12 k_n\\delta^2 + \\tfrac12 k_s |s|^2`.
    max_overlap : float
        Largest overlap.
    n_sliding : int
        Contacts at the Coulomb limit this evaluation.
    """
    n = x.shape[0]
    cross_start, cross_slots, cross_base = cross_index(pi, pj, n)
    cross = np.empty((cross_start[n], CROSS_WIDTH))
    bsum = np.empty(((n + FORCE_BLOCK - 1) // FORCE_BLOCK, BSUM_WIDTH))
    meff = pair_masses(m, pi, pj)
    block_forces(x, v, w, r, m, box, edot, pi, pj, meff, hist, kn, kt, mu, gamma_n, dt, f, tq, cross, cross_base,
                 bsum)
    add_cross_forces(f, tq, cross_start, cross_slots, cross)
    return reduce_blocks(bsum, box, stress)


@njit(cache=True, error_model="numpy")
def cross_index(pi, pj, n):
    """The index of the cross pairs of a pair list (once per Verlet list).

    Cross pairs have ``i`` and ``j`` in different :data:`FORCE_BLOCK` blocks; each has a row of the cross store,
    its rank among the cross pairs in pair order.

    Returns
    -------
    cross_start : ndarray of int64, shape (N + 1,)
        Grain ``g``'s cross pairs (as ``j``) are entries ``cross_start[g]:cross_start[g + 1]`` of ``cross_slots``;
        ``cross_start[N]`` is the number of cross pairs.
    cross_slots : ndarray of int64, shape (n_cross,)
        Their rows of the cross store, each grain's in increasing pair order.
    cross_base : ndarray of int64, shape (n_blocks + 1,)
        The first row of each block's cross pairs (the cross pairs whose ``i`` lies in an earlier block).

    Raises if ``pi`` decreases anywhere."""
    p = pi.shape[0]
    nb = (n + FORCE_BLOCK - 1) // FORCE_BLOCK
    start = np.zeros(n + 1, dtype=np.int64)
    base = np.zeros(nb + 1, dtype=np.int64)
    for k in range(p):
        if k > 0 and pi[k] < pi[k - 1]:
            raise ValueError("the pair list must be grouped by i in increasing order")
        if pi[k] // FORCE_BLOCK != pj[k] // FORCE_BLOCK:
            start[pj[k] + 1] += 1
            base[pi[k] // FORCE_BLOCK + 1] += 1
    for g in range(n):
        start[g + 1] += start[g]
    for b in range(nb):
        base[b + 1] += base[b]
    fill = start[:n].copy()
    slots = np.empty(start[n], dtype=np.int64)
    rank = 0
    for k in range(p):
        if pi[k] // FORCE_BLOCK != pj[k] // FORCE_BLOCK:
            j = pj[k]
            slots[fill[j]] = rank
            fill[j] += 1
            rank += 1
    return start, slots, base


@njit(cache=True, parallel=True, error_model="numpy")
def pair_masses(m, pi, pj):
    """Reduced masses :math:`m_i m_j / (m_i + m_j)` of the listed pairs (P,), once per Verlet list."""
    out = np.empty(pi.shape[0])
    for k in prange(pi.shape[0]):
        out[k] = m[pi[k]] * m[pj[k]] / (m[pi[k]] + m[pj[k]])
    return out
