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

**Tiles and vectors.** Within a block the pairs go in tiles of :data:`PAIR_TILE`, in three passes: (1) a scalar
pass gathers each touching pair's data (separation, radii, relative velocity, spins, reduced mass, history) into a
column of a scratch array on the stack (:mod:`quadrons.dem._stack`) and settles the pairs not touching; (2) the
contact law runs on the columns with no branches, which LLVM vectorises (four pairs per AVX2 instruction); (3) a
scalar pass adds the results to the grains and the sums, in pair order. A pair's arithmetic is the same operations
in the same order as the plain branchy loop (each select keeps exactly the value that the branch computes), and
every sum still takes the pairs in pair order: the results are the same bits as the plain loop's (a test compares
them with a pair-by-pair Python loop) and as engine ``dem-4``'s before the tiles. The square roots and divisions
bound pass (2); the Coulomb limit's (one root, three divisions) are left out of it unless the tile before had more
than 1/16 of its contacts sliding, and the few sliding contacts are redone one by one. Measured on the
benchmark's jammed state (N = 20,000, 2.8 listed pairs per disc, one thread): 31 -> 19.5 ns per listed pair at
mu = 0.5, 36 -> 22 at mu = 0.01.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange

from ._jit import parallel_and_serial, renamed, slot_class
from ._stack import stack_f64, stack_i64
from .box import STRESS_XX, STRESS_XY, STRESS_YX, STRESS_YY
from .neighbours import HISTORY_FX, HISTORY_FY, HISTORY_SX, HISTORY_SY

__all__ = ["contact_forces", "block_forces", "block_forces_serial", "add_cross_forces", "add_cross_forces_serial",
           "add_cross_share", "reduce_blocks", "cross_index", "pair_masses", "FORCE_BLOCK", "PAIR_TILE", "use_threads",
           "BSUM", "BSUM_WIDTH", "CROSS", "CROSS_WIDTH"]

#: Grains per block of the force evaluation. Fixed (never derived from the thread count), so that results are.
FORCE_BLOCK = 1024

#: Columns of the per-block sums ``bsum`` (n_blocks, ``BSUM_WIDTH``; see :class:`BSUM`): the stress (xx, xy, yx,
#: yy) times the area, the sum of the contact-force magnitudes, the elastic energy, the largest squared change of a
#: contact force, the largest overlap, the contacts, the sliding contacts (the counts as floats).
(BSUM_SXX, BSUM_SXY, BSUM_SYX, BSUM_SYY, BSUM_SUM_FORCE, BSUM_ENERGY, BSUM_MAX_DF2, BSUM_MAX_OVERLAP, BSUM_N_CONTACTS,
 BSUM_N_SLIDING, BSUM_WIDTH) = range(11)

#: Columns of the compact store ``cross`` (n_cross, ``CROSS_WIDTH``) of the cross pairs' shares: the force on i
#: from j (x, y), the torque on j.
CROSS_FX, CROSS_FY, CROSS_TJ, CROSS_WIDTH = range(4)

BSUM = slot_class("BSUM", "BSUM_", globals(), "Columns of the per-block sums ``bsum`` (the ints ``BSUM_*``), and "
                  "``WIDTH``.")
CROSS = slot_class("CROSS", "CROSS_", globals(), "Columns of the cross store ``cross`` (the ints ``CROSS_*``), and "
                   "``WIDTH``.")


def use_threads(n_grains: int) -> bool:
    """Whether a system of ``n_grains`` runs the parallel kernels: numba has more than one thread and there is more
    than one force block (a single block has nothing to share out, and its parallel regions would only pay for
    starting and joining the threads: ten times the cost of a step at N = 60). The results are the same bits
    either way.

    Parameters
    ----------
    n_grains : int
        Number of grains N of the system.

    Returns
    -------
    bool
        True when ``numba.get_num_threads() > 1`` and ``n_grains > FORCE_BLOCK``.
    """
    return numba.get_num_threads() > 1 and n_grains > FORCE_BLOCK


#: Listed pairs per tile of the force evaluation (see the module docstring). Only the speed depends on it.
PAIR_TILE = 64

# Rows of a tile's scratch array (one row of _TS numbers per quantity, a column per touching pair): the inputs
# gathered in pass 1 and the outputs of the contact law (pass 2). The row stride is not a multiple of 512 bytes,
# so that rows do not alias in the cache's set index. Indices in the tiled kernels are cast to np.uint64: numba
# wraps a negative signed index around (a compare and a select per access), an unsigned one it takes as it is
# (measured on the touching test alone, one thread: 3.9 -> 2.7 ns per pair).
_TS = PAIR_TILE + 8
(_DX, _DY, _RI, _RJ, _DVX, _DVY, _WI, _WJ, _ME, _H0, _H1, _H2, _H3,
 _FIX, _FIY, _TI, _TJ, _PXX, _PXY, _PYX, _PYY, _DF2, _DEL, _FMAG, _EN, _SL, _N0, _N1) = range(28)
_NBUF = 28 * _TS
#: A tile whose predecessor (same block) had more than this fraction of its contacts sliding evaluates the Coulomb
#: limit inside the vectorised pass; otherwise the rare sliding contacts are redone one by one (same bits).
_SLIDE_FRACTION = 0.0625

#: Whether :func:`_contact_law` applies the Coulomb limit: rebound to a compile-time constant in each of its two
#: compilations (``renamed``, below); the source itself is never compiled.
_SLIP = True


def _contact_law(buf, c0, c1, edx, edy, kn, kt, mu, gamma_n, dt):
    """The contact law on columns ``c0 .. c1 - 1`` of a tile's scratch array (every column a touching pair).

    Written without branches (selects), so that LLVM vectorises it; every select picks the value that the plain
    branchy form computes, so the results are the same bits. Compiled twice (:func:`quadrons.dem._jit.renamed`):
    with ``_SLIP`` the Coulomb limit included; without, the limit is left out (its square root and three divisions
    cost a third of the loop) and a sliding contact is only flagged in row ``_SL``, for the caller to redo (the
    variant with the limit, on that one column).
    """
    T = _TS
    for q in range(c0, c1):
        dx = buf[np.uint64(_DX * T + q)]
        dy = buf[np.uint64(_DY * T + q)]
        ri = buf[np.uint64(_RI * T + q)]
        rj = buf[np.uint64(_RJ * T + q)]
        d2 = dx * dx + dy * dy
        rs = ri + rj
        d = math.sqrt(d2)
        ok = d > 1e-300  # coincident centres (random initial states only): any direction will do
        nx = dx / d if ok else 1.0
        ny = dy / d if ok else 0.0
        delta = rs - d
        ai = ri - 0.5 * delta
        aj = rj - 0.5 * delta
        wsum = buf[np.uint64(_WI * T + q)] * ai + buf[np.uint64(_WJ * T + q)] * aj
        vrx = buf[np.uint64(_DVX * T + q)] - edx * dx - ny * wsum
        vry = buf[np.uint64(_DVY * T + q)] - edy * dy + nx * wsum
        vn = vrx * nx + vry * ny
        fn = kn * delta + gamma_n * buf[np.uint64(_ME * T + q)] * vn
        fn = 0.0 if fn < 0.0 else fn
        vtx = vrx - vn * nx
        vty = vry - vn * ny
        # rotate the stored spring into the current tangent plane, keeping its magnitude
        sx = buf[np.uint64(_H0 * T + q)]
        sy = buf[np.uint64(_H1 * T + q)]
        mag_old = math.sqrt(sx * sx + sy * sy)
        sn = sx * nx + sy * ny
        rx = sx - sn * nx
        ry = sy - sn * ny
        mag_new = math.sqrt(rx * rx + ry * ry)
        sc = mag_old / mag_new
        stored = sx != 0.0 or sy != 0.0
        turned = mag_new > 0.0
        sx = (rx * sc if turned else rx) if stored else sx
        sy = (ry * sc if turned else ry) if stored else sy
        sx += vtx * dt
        sy += vty * dt
        ftx = -kt * sx
        fty = -kt * sy
        ft2 = ftx * ftx + fty * fty
        fmax = mu * fn
        slide = ft2 > fmax * fmax
        if _SLIP:  # a compile-time constant
            ratio = fmax / math.sqrt(ft2)
            ftx = ftx * ratio if slide else ftx
            fty = fty * ratio if slide else fty
            if kt > 0.0:
                sx = -ftx / kt if slide else sx
                sy = -fty / kt if slide else sy
        fix = -fn * nx + ftx
        fiy = -fn * ny + fty
        tc = nx * fty - ny * ftx
        buf[np.uint64(_FIX * T + q)] = fix
        buf[np.uint64(_FIY * T + q)] = fiy
        buf[np.uint64(_TI * T + q)] = ai * tc
        buf[np.uint64(_TJ * T + q)] = aj * tc
        buf[np.uint64(_PXX * T + q)] = fix * dx
        buf[np.uint64(_PXY * T + q)] = fix * dy
        buf[np.uint64(_PYX * T + q)] = fiy * dx
        buf[np.uint64(_PYY * T + q)] = fiy * dy
        ddx = fix - buf[np.uint64(_H2 * T + q)]
        ddy = fiy - buf[np.uint64(_H3 * T + q)]
        buf[np.uint64(_DF2 * T + q)] = ddx * ddx + ddy * ddy
        buf[np.uint64(_DEL * T + q)] = delta
        buf[np.uint64(_FMAG * T + q)] = math.sqrt(fix * fix + fiy * fiy)
        buf[np.uint64(_EN * T + q)] = 0.5 * kn * delta * delta + 0.5 * kt * (sx * sx + sy * sy)
        buf[np.uint64(_SL * T + q)] = 1.0 if slide else 0.0
        buf[np.uint64(_N0 * T + q)] = sx
        buf[np.uint64(_N1 * T + q)] = sy


_contact_law_noslip = njit(cache=True, error_model="numpy")(renamed(_contact_law, "noslip", {"_SLIP": False}))
_contact_law_slip = njit(cache=True, error_model="numpy")(renamed(_contact_law, "slip", {"_SLIP": True}))


def block_forces(x, v, w, r, box, edot, pi, pj, meff, hist, kn, kt, mu, gamma_n, dt, f, tq, cross, cross_base, bsum):
    """Evaluate every listed pair, the grain blocks in parallel; set the blocks' own forces and torques.

    ``meff`` (P,) holds the pairs' reduced masses (:func:`pair_masses`). ``hist`` (P, 4) is updated in place
    (columns ``HISTORY_SX``, ``HISTORY_SY`` the tangential spring, ``HISTORY_FX``, ``HISTORY_FY`` the force on i
    from j; :mod:`quadrons.dem.neighbours`). ``f`` (N, 2)
    and ``tq`` (N,) get every pair's contribution except the share of a cross pair's ``j``, which goes to
    ``cross`` (n_cross, :data:`CROSS_WIDTH`), row = the pair's rank among the cross pairs (zeros for a cross pair
    not touching); block ``b`` starts at row ``cross_base[b]`` (:func:`cross_index`). Add the shares with
    :func:`add_cross_forces`. ``bsum`` (n_blocks, :data:`BSUM_WIDTH`) receives each block's sums (:class:`BSUM`).
    ``pi`` must be non-decreasing.

    Each block takes its pairs in tiles of :data:`PAIR_TILE` (see the module docstring): (1) gather the touching
    pairs' data into a scratch array on the stack, a column each, and settle the pairs not touching; (2) the
    contact law on the columns (:func:`_contact_law`, vectorised); (3) add the results in pair order.

    ``block_forces_serial`` is the same kernel compiled without ``prange`` (:mod:`quadrons.dem._jit`): same
    arguments, same bits.

    Parameters
    ----------
    x : (N, 2) float array
        Positions, wrapped into [0, Lx) x [0, Ly) (length units; the minimum image is one conditional shift).
    v : (N, 2) float array
        Peculiar (non-affine) velocities (length / time).
    w : (N,) float array
        Angular velocities, counterclockwise positive (1/time).
    r : (N,) float array
        Radii (length units).
    box : (2,) float array
        The periodic lengths (Lx, Ly) (length units).
    edot : (2,) float array
        The box strain rates (edot_x, edot_y) (1/time): the affine flow ``edot * l`` of a pair's branch vector.
    pi, pj : (P,) int64 arrays
        The listed pairs, ``pi < pj``, grouped by ``pi`` in non-decreasing order.
    meff : (P,) float array
        The pairs' reduced masses :math:`m_i m_j / (m_i + m_j)` (:func:`pair_masses`).
    hist : (P, HISTORY_WIDTH) float array
        The pairs' history rows (tangential spring, last force on i from j); updated in place.
    kn : float
        Normal stiffness (force / length).
    kt : float
        Tangential stiffness :math:`k_s` (force / length).
    mu : float
        Coulomb friction coefficient (>= 0).
    gamma_n : float
        Normal dashpot (1/time): the damping force is ``gamma_n * meff * v_n``.
    dt : float
        The time step (time units): the tangential spring grows by ``v_t dt``.
    f : (N, 2) float array
        Output: the forces on the grains (force units), overwritten, less the cross pairs' shares of their ``j``.
    tq : (N,) float array
        Output: the torques on the grains (force x length), overwritten, less the cross pairs' shares.
    cross : (n_cross, CROSS_WIDTH) float array
        Output: the cross pairs' shares (force on i from j, torque on j), a row per cross pair.
    cross_base : (n_blocks + 1,) int64 array
        The first row of ``cross`` of each block's cross pairs (:func:`cross_index`).
    bsum : (n_blocks, BSUM_WIDTH) float array
        Output: each block's sums (:class:`BSUM`), overwritten; :func:`reduce_blocks` adds them up.

    Returns
    -------
    None
        The results are written into ``f``, ``tq``, ``cross``, ``bsum`` and ``hist``.
    """
    n = x.shape[0]
    lx = box[0]
    ly = box[1]
    hlx = 0.5 * lx
    hly = 0.5 * ly
    edx = edot[0]
    edy = edot[1]
    T = _TS
    nb = (n + FORCE_BLOCK - 1) // FORCE_BLOCK
    for b in prange(nb):
        buf = numba.carray(stack_f64(_NBUF), (_NBUF,))
        kidx = numba.carray(stack_i64(PAIR_TILE), (PAIR_TILE,))
        slot = numba.carray(stack_i64(PAIR_TILE), (PAIR_TILE,))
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
        slip = False
        for t0 in range(k0, k1, PAIR_TILE):
            t1 = min(t0 + PAIR_TILE, k1)
            # 1. gather; a pair not touching forgets its spring and counts with its whole force as a change
            cnt = 0
            for k in range(t0, t1):
                i = pi[k]
                j = pj[k]
                ui = np.uint64(i)
                uj = np.uint64(j)
                uk = np.uint64(k)
                q = cnt  # this pair's column, if it touches
                # positions are wrapped into the box, so |dx| < L and one conditional shift is the minimum image
                dx = x[uj, 0] - x[ui, 0]
                if dx >= hlx:
                    dx -= lx
                elif dx < -hlx:
                    dx += lx
                dy = x[uj, 1] - x[ui, 1]
                if dy >= hly:
                    dy -= ly
                elif dy < -hly:
                    dy += ly
                rs = r[ui] + r[uj]
                touching = not (dx * dx + dy * dy >= rs * rs)
                h2 = hist[uk, HISTORY_FX]
                h3 = hist[uk, HISTORY_FY]
                buf[np.uint64(_DX * T + q)] = dx
                buf[np.uint64(_DY * T + q)] = dy
                buf[np.uint64(_RI * T + q)] = r[ui]
                buf[np.uint64(_RJ * T + q)] = r[uj]
                buf[np.uint64(_DVX * T + q)] = v[ui, 0] - v[uj, 0]
                buf[np.uint64(_DVY * T + q)] = v[ui, 1] - v[uj, 1]
                buf[np.uint64(_WI * T + q)] = w[ui]
                buf[np.uint64(_WJ * T + q)] = w[uj]
                buf[np.uint64(_ME * T + q)] = meff[uk]
                buf[np.uint64(_H0 * T + q)] = hist[uk, HISTORY_SX]
                buf[np.uint64(_H1 * T + q)] = hist[uk, HISTORY_SY]
                buf[np.uint64(_H2 * T + q)] = h2
                buf[np.uint64(_H3 * T + q)] = h3
                kidx[np.uint64(q)] = k
                df2 = 0.0 if touching else h2 * h2 + h3 * h3
                if df2 > max_df2:
                    max_df2 = df2
                hist[uk, HISTORY_SX] = 0.0  # rewritten in 3. if touching
                hist[uk, HISTORY_SY] = 0.0
                hist[uk, HISTORY_FX] = 0.0
                hist[uk, HISTORY_FY] = 0.0
                if j >= g1:  # a cross pair (i < j, so j is this block's exactly when j < g1): zero unless touching
                    uc = np.uint64(c)
                    cross[uc, CROSS_FX] = 0.0
                    cross[uc, CROSS_FY] = 0.0
                    cross[uc, CROSS_TJ] = 0.0
                    slot[np.uint64(q)] = c
                    c += 1
                else:
                    slot[np.uint64(q)] = -1
                cnt += 1 if touching else 0
            # 2. the contact law on the touching pairs
            if slip:
                _contact_law_slip(buf, 0, cnt, edx, edy, kn, kt, mu, gamma_n, dt)
            else:
                _contact_law_noslip(buf, 0, cnt, edx, edy, kn, kt, mu, gamma_n, dt)
            # 3. add them up in pair order
            tile_ns = 0
            for q in range(cnt):
                if not slip and buf[np.uint64(_SL * T + q)] != 0.0:  # sliding: redo it with the Coulomb limit
                    _contact_law_slip(buf, q, q + 1, edx, edy, kn, kt, mu, gamma_n, dt)
                k = kidx[np.uint64(q)]
                uk = np.uint64(k)
                ui = np.uint64(pi[k])
                fix = buf[np.uint64(_FIX * T + q)]
                fiy = buf[np.uint64(_FIY * T + q)]
                f[ui, 0] += fix
                f[ui, 1] += fiy
                tq[ui] += buf[np.uint64(_TI * T + q)]
                s = slot[np.uint64(q)]
                if s < 0:
                    uj = np.uint64(pj[k])
                    f[uj, 0] -= fix
                    f[uj, 1] -= fiy
                    tq[uj] += buf[np.uint64(_TJ * T + q)]
                else:
                    us = np.uint64(s)
                    cross[us, CROSS_FX] = fix
                    cross[us, CROSS_FY] = fiy
                    cross[us, CROSS_TJ] = buf[np.uint64(_TJ * T + q)]
                # stress: force on j from i (= -F_i) times branch vector l = (dx, dy)
                sxx -= buf[np.uint64(_PXX * T + q)]
                sxy -= buf[np.uint64(_PXY * T + q)]
                syx -= buf[np.uint64(_PYX * T + q)]
                syy -= buf[np.uint64(_PYY * T + q)]
                df2 = buf[np.uint64(_DF2 * T + q)]
                if df2 > max_df2:
                    max_df2 = df2
                delta = buf[np.uint64(_DEL * T + q)]
                if delta > max_overlap:
                    max_overlap = delta
                sum_force += buf[np.uint64(_FMAG * T + q)]
                energy += buf[np.uint64(_EN * T + q)]
                tile_ns += 1 if buf[np.uint64(_SL * T + q)] != 0.0 else 0
                hist[uk, HISTORY_SX] = buf[np.uint64(_N0 * T + q)]
                hist[uk, HISTORY_SY] = buf[np.uint64(_N1 * T + q)]
                hist[uk, HISTORY_FX] = fix
                hist[uk, HISTORY_FY] = fiy
            nc += cnt
            ns += tile_ns
            slip = tile_ns > _SLIDE_FRACTION * cnt
        bsum[b, BSUM_SXX] = sxx
        bsum[b, BSUM_SXY] = sxy
        bsum[b, BSUM_SYX] = syx
        bsum[b, BSUM_SYY] = syy
        bsum[b, BSUM_SUM_FORCE] = sum_force
        bsum[b, BSUM_ENERGY] = energy
        bsum[b, BSUM_MAX_DF2] = max_df2
        bsum[b, BSUM_MAX_OVERLAP] = max_overlap
        bsum[b, BSUM_N_CONTACTS] = nc
        bsum[b, BSUM_N_SLIDING] = ns


@njit(cache=True, inline="always", error_model="numpy")
def add_cross_share(g, f, tq, cross_start, cross_slots, cross):
    """Add grain ``g``'s cross-pair shares to ``f[g]`` and ``tq[g]``, in increasing pair order (see
    :func:`cross_index`); nothing for a grain without cross pairs.

    Parameters
    ----------
    g : int
        The grain's index.
    f : (N, 2) float array
        The forces (force units); row ``g`` is updated in place (the force on ``j`` is minus that on ``i``).
    tq : (N,) float array
        The torques (force x length); entry ``g`` is updated in place.
    cross_start : (N + 1,) int64 array
        Grain ``g``'s cross pairs are entries ``cross_start[g]:cross_start[g + 1]`` of ``cross_slots``.
    cross_slots : (n_cross,) int64 array
        Their rows of ``cross``, each grain's in increasing pair order.
    cross : (n_cross, CROSS_WIDTH) float array
        The cross pairs' shares, as :func:`block_forces` stores them.

    Returns
    -------
    None
        ``f[g]`` and ``tq[g]`` are changed in place.
    """
    a0 = cross_start[g]
    a1 = cross_start[g + 1]
    if a0 == a1:
        return
    fx = f[g, 0]
    fy = f[g, 1]
    t = tq[g]
    for a in range(a0, a1):
        k = cross_slots[a]
        fx -= cross[k, CROSS_FX]
        fy -= cross[k, CROSS_FY]
        t += cross[k, CROSS_TJ]
    f[g, 0] = fx
    f[g, 1] = fy
    tq[g] = t


def add_cross_forces(f, tq, cross_start, cross_slots, cross):
    """Add the cross pairs' shares to their ``j`` grains, each grain's in increasing pair order (parallel).

    ``cross_start`` (N + 1,) and ``cross_slots`` come from :func:`cross_index`. ``add_cross_forces_serial`` is
    the same kernel compiled without ``prange`` (:mod:`quadrons.dem._jit`): same arguments, same bits.

    Parameters
    ----------
    f : (N, 2) float array
        The forces (force units) that :func:`block_forces` set; updated in place.
    tq : (N,) float array
        The torques (force x length) that :func:`block_forces` set; updated in place.
    cross_start : (N + 1,) int64 array
        Grain ``g``'s cross pairs are entries ``cross_start[g]:cross_start[g + 1]`` of ``cross_slots``.
    cross_slots : (n_cross,) int64 array
        Their rows of ``cross``, each grain's in increasing pair order.
    cross : (n_cross, CROSS_WIDTH) float array
        The cross pairs' shares, as :func:`block_forces` stores them.

    Returns
    -------
    None
        ``f`` and ``tq`` are changed in place.
    """
    for g in prange(f.shape[0]):
        add_cross_share(g, f, tq, cross_start, cross_slots, cross)


block_forces, block_forces_serial = parallel_and_serial(block_forces)
add_cross_forces, add_cross_forces_serial = parallel_and_serial(add_cross_forces)


@njit(cache=True, error_model="numpy")
def reduce_blocks(bsum, box, stress):
    """The stress (``STRESS_SIZE``,; :mod:`quadrons.dem.box`) from the blocks' sums ``bsum`` (:class:`BSUM`), and
    ``(n_contacts, sum_force, max_dforce, energy, max_overlap, n_sliding)`` over all pairs (see
    :func:`contact_forces`). Blocks in order: the sums have one fixed order.

    Parameters
    ----------
    bsum : (n_blocks, BSUM_WIDTH) float array
        The blocks' sums, as :func:`block_forces` sets them.
    box : (2,) float array
        The periodic lengths (Lx, Ly) (length units): the stress is the sum over the area Lx Ly.
    stress : (STRESS_SIZE,) float array
        Output: the contact stress (xx, xy, yx, yy) (force / length), overwritten.

    Returns
    -------
    n_contacts : int
        Pairs with overlap > 0.
    sum_force : float
        Sum of contact-force magnitudes.
    max_dforce : float
        Largest change of a pair's contact-force vector since the previous evaluation.
    energy : float
        Elastic energy of the contacts.
    max_overlap : float
        Largest overlap (length units).
    n_sliding : int
        Contacts at the Coulomb limit.
    """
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
        sxx += bsum[b, BSUM_SXX]
        sxy += bsum[b, BSUM_SXY]
        syx += bsum[b, BSUM_SYX]
        syy += bsum[b, BSUM_SYY]
        sum_force += bsum[b, BSUM_SUM_FORCE]
        energy += bsum[b, BSUM_ENERGY]
        if bsum[b, BSUM_MAX_DF2] > max_df2:
            max_df2 = bsum[b, BSUM_MAX_DF2]
        if bsum[b, BSUM_MAX_OVERLAP] > max_overlap:
            max_overlap = bsum[b, BSUM_MAX_OVERLAP]
        nc += int(bsum[b, BSUM_N_CONTACTS])
        ns += int(bsum[b, BSUM_N_SLIDING])
    area = box[0] * box[1]
    stress[STRESS_XX] = sxx / area
    stress[STRESS_XY] = sxy / area
    stress[STRESS_YX] = syx / area
    stress[STRESS_YY] = syy / area
    # sqrt is monotone and correctly rounded: the largest root is the root of the largest square, bit for bit
    return nc, sum_force, math.sqrt(max_df2), energy, max_overlap, ns


@njit(cache=True, error_model="numpy")
def contact_forces(x, v, w, r, m, box, edot, pi, pj, hist, kn, kt, mu, gamma_n, dt, f, tq, stress):
    """Evaluate every listed pair; set forces (N, 2), torques (N,) and the contact stress (4,).

    ``hist`` (P, 4) is updated in place: columns ``HISTORY_SX``, ``HISTORY_SY`` the tangential spring,
    ``HISTORY_FX``, ``HISTORY_FY`` the force on i from j (:mod:`quadrons.dem.neighbours`). The pair
    list must be grouped by ``i`` in increasing order (as :func:`quadrons.dem.neighbours.build_pairs` makes it).
    This convenience form builds the cross-pair index on every call; the time loop
    (:func:`quadrons.dem.integrate.run_chunk`) builds it once per Verlet list.

    Parameters
    ----------
    x : (N, 2) float array
        Positions, wrapped into [0, Lx) x [0, Ly) (length units).
    v : (N, 2) float array
        Peculiar (non-affine) velocities (length / time).
    w : (N,) float array
        Angular velocities, counterclockwise positive (1/time).
    r : (N,) float array
        Radii (length units).
    m : (N,) float array
        Masses (mass units; the protocol's disc mass is D^2); they set the pairs' reduced masses.
    box : (2,) float array
        The periodic lengths (Lx, Ly) (length units).
    edot : (2,) float array
        The box strain rates (edot_x, edot_y) (1/time).
    pi, pj : (P,) int64 arrays
        The listed pairs, ``pi < pj``, grouped by ``pi`` in non-decreasing order.
    hist : (P, HISTORY_WIDTH) float array
        The pairs' history rows; updated in place.
    kn : float
        Normal stiffness (force / length).
    kt : float
        Tangential stiffness :math:`k_s` (force / length).
    mu : float
        Coulomb friction coefficient (>= 0).
    gamma_n : float
        Normal dashpot (1/time).
    dt : float
        The time step (time units).
    f : (N, 2) float array
        Output: the forces on the grains (force units), overwritten.
    tq : (N,) float array
        Output: the torques on the grains (force x length), overwritten.
    stress : (STRESS_SIZE,) float array
        Output: the contact stress (xx, xy, yx, yy) (force / length), overwritten.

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
    block_forces(x, v, w, r, box, edot, pi, pj, meff, hist, kn, kt, mu, gamma_n, dt, f, tq, cross, cross_base, bsum)
    add_cross_forces(f, tq, cross_start, cross_slots, cross)
    return reduce_blocks(bsum, box, stress)


@njit(cache=True, error_model="numpy")
def cross_index(pi, pj, n):
    """The index of the cross pairs of a pair list (once per Verlet list).

    Cross pairs have ``i`` and ``j`` in different :data:`FORCE_BLOCK` blocks; each has a row of the cross store,
    its rank among the cross pairs in pair order.

    Parameters
    ----------
    pi, pj : (P,) int64 arrays
        The listed pairs, ``pi < pj``, grouped by ``pi`` in non-decreasing order.
    n : int
        Number of grains N.

    Returns
    -------
    cross_start : ndarray of int64, shape (N + 1,)
        Grain ``g``'s cross pairs (as ``j``) are entries ``cross_start[g]:cross_start[g + 1]`` of ``cross_slots``;
        ``cross_start[N]`` is the number of cross pairs.
    cross_slots : ndarray of int64, shape (n_cross,)
        Their rows of the cross store, each grain's in increasing pair order.
    cross_base : ndarray of int64, shape (n_blocks + 1,)
        The first row of each block's cross pairs (the cross pairs whose ``i`` lies in an earlier block).

    Raises
    ------
    ValueError
        If ``pi`` decreases anywhere (the pair list must be grouped by i in increasing order).
    """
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
    """Reduced masses :math:`m_i m_j / (m_i + m_j)` of the listed pairs (P,), once per Verlet list.

    Parameters
    ----------
    m : (N,) float array
        The grains' masses (mass units).
    pi, pj : (P,) int64 arrays
        The listed pairs.

    Returns
    -------
    (P,) float array
        The reduced mass of each pair.
    """
    out = np.empty(pi.shape[0])
    for k in prange(pi.shape[0]):
        out[k] = m[pi[k]] * m[pj[k]] / (m[pi[k]] + m[pj[k]])
    return out
