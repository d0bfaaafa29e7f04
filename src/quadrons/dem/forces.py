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
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


__all__ = ["contact_forces"]


@njit(cache=True, error_model="numpy")
def contact_forces(x, v, w, r, m, box, edot, pi, pj, hist, kn, kt, mu, gamma_n, dt, f, tq, stress):
    """Evaluate every listed pair; accumulate forces (N, 2), torques (N,) and the contact stress (4,).

    ``hist`` (P, 4) is updated in place: columns 0-1 the tangential spring, 2-3 the force on i from j.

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
    for i in range(n):
        f[i, 0] = 0.0
        f[i, 1] = 0.0
        tq[i] = 0.0
    sxx = 0.0
    sxy = 0.0
    syx = 0.0
    syy = 0.0
    lx = box[0]
    ly = box[1]
    hlx = 0.5 * lx
    hly = 0.5 * ly
    n_contacts = 0
    n_sliding = 0
    sum_force = 0.0
    max_dforce = 0.0
    energy = 0.0
    max_overlap = 0.0
    for k in range(pi.shape[0]):
        i = pi[k]
        j = pj[k]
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
        if d2 >= rs * rs:
            if hist[k, 2] != 0.0 or hist[k, 3] != 0.0:
                df = math.sqrt(hist[k, 2] * hist[k, 2] + hist[k, 3] * hist[k, 3])
                if df > max_dforce:
                    max_dforce = df
            hist[k, 0] = 0.0
            hist[k, 1] = 0.0
            hist[k, 2] = 0.0
            hist[k, 3] = 0.0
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
        meff = m[i] * m[j] / (m[i] + m[j])
        fn = kn * delta + gamma_n * meff * vn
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
            ft = math.sqrt(ft2)
            ratio = fmax / ft
            ftx *= ratio
            fty *= ratio
            if kt > 0.0:
                sx = -ftx / kt
                sy = -fty / kt
            n_sliding += 1
        hist[k, 0] = sx
        hist[k, 1] = sy
        fix = -fn * nx + ftx
        fiy = -fn * ny + fty
        f[i, 0] += fix
        f[i, 1] += fiy
        f[j, 0] -= fix
        f[j, 1] -= fiy
        c = nx * fty - ny * ftx
        tq[i] += ai * c
        tq[j] += aj * c
        # stress: force on j from i (= -F_i) times branch vector l = (dx, dy)
        sxx -= fix * dx
        sxy -= fix * dy
        syx -= fiy * dx
        syy -= fiy * dy
        ddx = fix - hist[k, 2]
        ddy = fiy - hist[k, 3]
        df = math.sqrt(ddx * ddx + ddy * ddy)
        if df > max_dforce:
            max_dforce = df
        hist[k, 2] = fix
        hist[k, 3] = fiy
        sum_force += math.sqrt(fix * fix + fiy * fiy)
        n_contacts += 1
        energy += 0.5 * kn * delta * delta + 0.5 * kt * (sx * sx + sy * sy)
    area = lx * ly
    stress[0] = sxx / area
    stress[1] = sxy / area
    stress[2] = syx / area
    stress[3] = syy / area
    return n_contacts, sum_force, max_dforce, energy, max_overlap, n_sliding
