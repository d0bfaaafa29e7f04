"""Frictionless energy minimisation (FIRE) of the harmonic overlap energy: how random initial states are relaxed.

Minimises :math:`E = \\sum_{\\langle ij\\rangle} \\tfrac12 k_n \\delta_{ij}^2` over the positions (no rotation, no
friction) with FIRE (Bitzek et al., PRL 97, 170201, 2006; standard parameters: N_min = 5, f_inc = 1.1,
f_dec = 0.5, alpha_0 = 0.1, f_alpha = 0.99, dt_max = 10 dt_0), unit masses.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .box import STRESS_SIZE, wrap_positions
from .forces import (
    BSUM_WIDTH,
    CROSS_WIDTH,
    FORCE_BLOCK,
    add_cross_forces,
    add_cross_forces_serial,
    block_forces,
    block_forces_serial,
    cross_index,
    pair_masses,
    reduce_blocks,
    use_threads,
)
from .neighbours import HISTORY_WIDTH, build_pairs, needs_rebuild

__all__ = ["fire_relax"]


@njit(cache=True, error_model="numpy")
def _forces(x, v, w, r, box, edot, pi, pj, meff, hist, f, tq, cross, bsum, cross_start, cross_slots, cross_base,
            parallel):
    """Frictionless harmonic forces (kn = 1), parallel or serial (same bits)."""
    if parallel:
        block_forces(x, v, w, r, box, edot, pi, pj, meff, hist, 1.0, 0.0, 0.0, 0.0, 0.0, f, tq, cross, cross_base,
                     bsum)
        add_cross_forces(f, tq, cross_start, cross_slots, cross)
    else:
        block_forces_serial(x, v, w, r, box, edot, pi, pj, meff, hist, 1.0, 0.0, 0.0, 0.0, 0.0, f, tq, cross,
                            cross_base, bsum)
        add_cross_forces_serial(f, tq, cross_start, cross_slots, cross)


@njit(cache=True, error_model="numpy")
def _fire_loop(x, r, box, skin, dt0, max_iter, overlap_tol, force_tol, pi, pj, parallel):
    n = x.shape[0]
    v = np.zeros((n, 2))
    w = np.zeros(n)
    m = np.ones(n)
    f = np.zeros((n, 2))
    tq = np.zeros(n)
    stress = np.zeros(STRESS_SIZE)
    edot = np.zeros(2)
    dsp = np.zeros((n, 2))
    box_ref = box.copy()
    hist = np.zeros((pi.shape[0], HISTORY_WIDTH))
    cut = 2.0 * r.max() + skin
    dt = dt0
    dtmax = 10.0 * dt0
    alpha = 0.1
    npos = 0
    cross_start, cross_slots, cross_base = cross_index(pi, pj, n)
    cross = np.empty((cross_start[n], CROSS_WIDTH))
    meff = pair_masses(m, pi, pj)
    bsum = np.empty(((n + FORCE_BLOCK - 1) // FORCE_BLOCK, BSUM_WIDTH))
    _forces(x, v, w, r, box, edot, pi, pj, meff, hist, f, tq, cross, bsum, cross_start, cross_slots, cross_base,
            parallel)
    nc, sf, dfc, energy, max_overlap, ns = reduce_blocks(bsum, box, stress)
    it = 0
    fmax = force_tol + 1.0
    while it < max_iter and max_overlap > overlap_tol and fmax > force_tol:
        # FIRE mixing and power
        p = 0.0
        vn2 = 0.0
        fn2 = 0.0
        for i in range(n):
            p += f[i, 0] * v[i, 0] + f[i, 1] * v[i, 1]
            vn2 += v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1]
            fn2 += f[i, 0] * f[i, 0] + f[i, 1] * f[i, 1]
        if p > 0.0:
            c = alpha * math.sqrt(vn2 / fn2) if fn2 > 0.0 else 0.0
            for i in range(n):
                v[i, 0] = (1.0 - alpha) * v[i, 0] + c * f[i, 0]
                v[i, 1] = (1.0 - alpha) * v[i, 1] + c * f[i, 1]
            npos += 1
            if npos > 5:
                dt = min(dt * 1.1, dtmax)
                alpha *= 0.99
        else:
            for i in range(n):
                v[i, 0] = 0.0
                v[i, 1] = 0.0
            dt *= 0.5
            alpha = 0.1
            npos = 0
        # semi-implicit Euler (the MD integrator of the original FIRE)
        for i in range(n):
            v[i, 0] += dt * f[i, 0]
            v[i, 1] += dt * f[i, 1]
            x[i, 0] += dt * v[i, 0]
            x[i, 1] += dt * v[i, 1]
            dsp[i, 0] += dt * v[i, 0]
            dsp[i, 1] += dt * v[i, 1]
        wrap_positions(x, box)
        if needs_rebuild(dsp, box, box_ref, cut, skin):
            pi, pj = build_pairs(x, r, box, skin)
            hist = np.zeros((pi.shape[0], HISTORY_WIDTH))
            cross_start, cross_slots, cross_base = cross_index(pi, pj, n)
            cross = np.empty((cross_start[n], CROSS_WIDTH))
            meff = pair_masses(m, pi, pj)
            for i in range(n):
                dsp[i, 0] = 0.0
                dsp[i, 1] = 0.0
        _forces(x, v, w, r, box, edot, pi, pj, meff, hist, f, tq, cross, bsum, cross_start, cross_slots, cross_base,
                parallel)
        nc, sf, dfc, energy, max_overlap, ns = reduce_blocks(bsum, box, stress)
        fmax = 0.0
        for i in range(n):
            fa = abs(f[i, 0]) + abs(f[i, 1])
            if fa > fmax:
                fmax = fa
        if nc > 0:
            fmax /= sf / nc  # relative to the mean contact force
        it += 1
    return it, energy, max_overlap, fmax


def fire_relax(positions: np.ndarray, radii: np.ndarray, box: np.ndarray, *, overlap_tol: float = 1e-9,
               force_tol: float = 1e-6, max_iter: int = 1_000_000, skin: float = 0.3) -> tuple[np.ndarray, dict]:
    """Relax overlaps frictionlessly until the largest overlap is below ``overlap_tol`` (length units), or, for a
    state that is jammed (an energy minimum with overlaps), until every grain's net force is below ``force_tol``
    times the mean contact force.

    Parameters
    ----------
    positions : ndarray (N, 2)
        Disc centres (length units); not changed (the relaxation works on a wrapped copy).
    radii : ndarray (N,)
        Disc radii (length units).
    box : ndarray (2,)
        The periodic lengths (Lx, Ly) (length units).
    overlap_tol : float
        Stop when max overlap <= this (length units).
    force_tol : float
        Stop at a jammed minimum when max_i (|F_x| + |F_y|) / mean contact force <= this.
    max_iter : int
        Give up after this many FIRE iterations (dense states at the edge of jamming): the residual is reported.
    skin : float
        Verlet skin of the pair list (length units): a larger one is rebuilt less often but lists more pairs.

    Returns
    -------
    positions : ndarray (N, 2)
        Relaxed, wrapped positions (a new array).
    info : dict
        ``iterations``, ``energy`` (kn = 1), ``max_overlap``, ``overlap_free`` (bool), ``max_net_force_relative``
        (the last max_i (|F_x| + |F_y|) / mean contact force), ``jammed_minimum`` (bool: stopped by ``force_tol``
        with overlaps left).
    """
    x = np.array(positions, dtype=np.float64, copy=True)
    r = np.asarray(radii, dtype=np.float64)
    b = np.asarray(box, dtype=np.float64).copy()
    wrap_positions(x, b)
    pi, pj = build_pairs(x, r, b, skin)
    dt0 = 0.1  # unit masses, kn = 1: a tenth of the contact period / 2 pi
    it, energy, max_overlap, fmax = _fire_loop(x, r, b, skin, dt0, int(max_iter), float(overlap_tol),
                                               float(force_tol), pi, pj, use_threads(r.shape[0]))
    return x, {"iterations": int(it), "energy": float(energy), "max_overlap": float(max_overlap),
               "max_net_force_relative": float(fmax), "overlap_free": bool(max_overlap <= overlap_tol),
               "jammed_minimum": bool(max_overlap > overlap_tol and fmax <= force_tol)}
