"""The compiled side of the free cell model: closing one cell, its geometry, its acceptance, and many attempts.

numba kernels over plain arrays, called by :mod:`quadrons.freecell` (which states the model: the draws, the
Newton-Raphson closure, the acceptance and the quadrons of a cell, and the units). Each attempt depends only on its
own draws, so the results do not depend on the number of threads. The outcome codes and the tolerances are module
ints and floats, which the compiled code reads as constants.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = ["STATUS", "STATUS_ACCEPTED", "STATUS_NEWTON", "STATUS_WINDING", "STATUS_OVERLAP", "STATUS_CROSSING",
           "STATUS_RESIDUAL", "STATUS_NO_ROOT", "RESIDUAL_TOL", "geometry", "check_cell", "attempt_cells", "recompute"]

#: Outcome codes of one attempt (module-level ints: the compiled kernel reads them as constants): accepted, a Newton
#: failure, a root winding more than once, non-neighbour discs touching or overlapping, the centre polygon crossing
#: itself, the closure residual too large, no closing position of the free sides (no root to find).
(STATUS_ACCEPTED, STATUS_NEWTON, STATUS_WINDING, STATUS_OVERLAP, STATUS_CROSSING, STATUS_RESIDUAL,
 STATUS_NO_ROOT) = range(7)
#: The codes by name (the keys of :attr:`quadrons.freecell.FreeCells.rejected`, with ``"accepted"``).
STATUS = {"accepted": STATUS_ACCEPTED, "newton": STATUS_NEWTON, "winding": STATUS_WINDING, "overlap": STATUS_OVERLAP,
          "crossing": STATUS_CROSSING, "residual": STATUS_RESIDUAL, "no_root": STATUS_NO_ROOT}

#: Newton-Raphson: at most 50 iterations, a step capped at 0.5 rad, converged below 1e-14 x the perimeter.
_MAX_ITER = 50
_MAX_STEP = 0.5
_NEWTON_TOL = 1e-14
#: Acceptance: the closure residual below 1e-12 length units; non-neighbours apart by more than (r_i + r_j)(1 + 1e-10).
RESIDUAL_TOL = 1e-12
_OVERLAP_TOL = 1e-10


@nb.njit(cache=True)
def _newton(l, theta, e, ia, ib, ic):
    """Solve theta[ia], theta[ib] (theta[ic] = 2 pi - the rest) for closure. Returns (converged, residual)."""
    per = 0.0
    for j in range(e):
        per += l[j]
    tol = _NEWTON_TOL * per
    rest = 0.0
    for j in range(e):
        if j != ic:
            rest += theta[j]
    theta[ic] = 2.0 * math.pi - rest
    sin_w = np.empty(e)
    cos_w = np.empty(e)
    for it in range(_MAX_ITER + 1):
        w = 0.0
        fx = 0.0
        fy = 0.0
        for j in range(e):
            w += theta[j]
            sin_w[j] = math.sin(w)
            cos_w[j] = math.cos(w)
            fx += l[j] * cos_w[j]
            fy += l[j] * sin_w[j]
        res = math.sqrt(fx * fx + fy * fy)
        if res < tol:
            return True, res
        if it == _MAX_ITER:
            return False, res
        # d omega_j / d theta_a = [a <= j] - [c <= j]
        jxa = 0.0
        jya = 0.0
        jxb = 0.0
        jyb = 0.0
        for j in range(e):
            da = (1.0 if ia <= j else 0.0) - (1.0 if ic <= j else 0.0)
            db = (1.0 if ib <= j else 0.0) - (1.0 if ic <= j else 0.0)
            jxa += -l[j] * sin_w[j] * da
            jya += l[j] * cos_w[j] * da
            jxb += -l[j] * sin_w[j] * db
            jyb += l[j] * cos_w[j] * db
        det = jxa * jyb - jxb * jya
        if not (abs(det) > 1e-300):
            return False, res
        sa = -(fx * jyb - fy * jxb) / det
        sb = -(jxa * fy - jya * fx) / det
        big = max(abs(sa), abs(sb))
        if big > _MAX_STEP:
            sa *= _MAX_STEP / big
            sb *= _MAX_STEP / big
        if not (math.isfinite(sa) and math.isfinite(sb)):
            return False, res
        theta[ia] += sa
        theta[ib] += sb
        theta[ic] -= sa + sb
    return False, res


@nb.njit(cache=True)
def _reachable(l, theta, e):
    """With the last three angles solved, sides e-3 and e-2 are free in direction, side e-1 points along +x and
    the others are fixed: a root exists only if |l_{e-3} - l_{e-2}| <= |K| <= l_{e-3} + l_{e-2}, K the sum of
    the fixed sides (the two-circle condition)."""
    kx = l[e - 1]
    ky = 0.0
    w = 0.0
    for j in range(e - 3):
        w += theta[j]
        kx += l[j] * math.cos(w)
        ky += l[j] * math.sin(w)
    k = math.hypot(kx, ky)
    a = l[e - 3]
    b = l[e - 2]
    return abs(a - b) <= k <= a + b


@nb.njit(cache=True)
def _segments_cross(ax, ay, bx, by, cx, cy, dx, dy):
    d1 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    d2 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    d3 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    d4 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    return (d1 > 0) != (d2 > 0) and (d3 > 0) != (d4 > 0)


@nb.njit(cache=True)
def geometry(r, theta, e, cxy, pxy, area_c, area_g):
    """Centres, contact points and the quadron signed areas (disc-centre and contact-centroid vertices)."""
    w = 0.0
    x = 0.0
    y = 0.0
    for j in range(e):
        w += theta[j]
        cxy[j, 0] = x
        cxy[j, 1] = y
        ux = math.cos(w)
        uy = math.sin(w)
        pxy[j, 0] = x + r[j] * ux
        pxy[j, 1] = y + r[j] * uy
        lj = r[j] + r[(j + 1) % e]
        x += lj * ux
        y += lj * uy
    mx = 0.0
    my = 0.0
    for j in range(e):
        mx += pxy[j, 0]
        my += pxy[j, 1]
    mx /= e
    my /= e
    for j in range(e):
        jm = (j - 1 + e) % e
        rx = pxy[jm, 0] - pxy[j, 0]
        ry = pxy[jm, 1] - pxy[j, 1]
        Rx = mx - cxy[j, 0]
        Ry = my - cxy[j, 1]
        area_c[j] = 0.5 * (Rx * ry - Ry * rx)
        gx = 0.5 * (pxy[jm, 0] + pxy[j, 0])
        gy = 0.5 * (pxy[jm, 1] + pxy[j, 1])
        Rx = mx - gx
        Ry = my - gy
        area_g[j] = 0.5 * (Rx * ry - Ry * rx)
    return math.hypot(x, y)  # closure residual: the last centre back at the first


@nb.njit(cache=True)
def check_cell(r, cxy, e):
    """``STATUS_ACCEPTED`` if no non-neighbour discs touch or overlap and the centre polygon is simple; else
    ``STATUS_OVERLAP`` or ``STATUS_CROSSING``."""
    for i in range(e):
        for j in range(i + 2, e):
            if i == 0 and j == e - 1:
                continue
            dx = cxy[j, 0] - cxy[i, 0]
            dy = cxy[j, 1] - cxy[i, 1]
            s = (r[i] + r[j]) * (1.0 + _OVERLAP_TOL)
            if dx * dx + dy * dy <= s * s:
                return STATUS_OVERLAP
    for i in range(e):
        i2 = (i + 1) % e
        for j in range(i + 2, e):
            j2 = (j + 1) % e
            if j2 == i:
                continue
            if _segments_cross(cxy[i, 0], cxy[i, 1], cxy[i2, 0], cxy[i2, 1],
                               cxy[j, 0], cxy[j, 1], cxy[j2, 0], cxy[j2, 1]):
                return STATUS_CROSSING
    return STATUS_ACCEPTED


@nb.njit(cache=True, parallel=True)
def attempt_cells(e, radii, draws, uniform_free, ia, ib, ic, out_theta, out_ac, out_ag, out_res, status):
    """Run len(radii) attempts in parallel chunks; each attempt depends only on its own draws, so the result is
    independent of the number of threads."""
    n = radii.shape[0]
    n_chunks = (n + 1023) // 1024
    for c in nb.prange(n_chunks):
        lo = c * 1024
        hi = min(n, lo + 1024)
        _attempt_range(lo, hi, e, radii, draws, uniform_free, ia, ib, ic, out_theta, out_ac, out_ag, out_res, status)


@nb.njit(cache=True)
def _attempt_range(lo, hi, e, radii, draws, uniform_free, ia, ib, ic, out_theta, out_ac, out_ag, out_res, status):
    """Attempts lo..hi-1: write every attempt's angles, areas, residual and status."""
    consecutive = ia == e - 3 and ib == e - 2 and ic == e - 1
    l = np.empty(e)
    theta = np.empty(e)
    cxy = np.empty((e, 2))
    pxy = np.empty((e, 2))
    ac = np.empty(e)
    ag = np.empty(e)
    two_pi = 2.0 * math.pi
    for k in range(lo, hi):
        r = radii[k]
        for j in range(e):
            l[j] = r[j] + r[(j + 1) % e]
        if uniform_free:
            free = 0.0
            for j in range(e):
                if j != ia and j != ib and j != ic:
                    theta[j] = math.pi * draws[k, j]
                    free += theta[j]
            share = (two_pi - free) / 3.0
            theta[ia] = share
            theta[ib] = share
            theta[ic] = share
        else:
            tot = 0.0
            for j in range(e):
                tot += draws[k, j]
            for j in range(e):
                theta[j] = two_pi * draws[k, j] / tot
        if e == 3:
            # unique: the triangle of the three side lengths (law of cosines), anticlockwise
            a = l[0]
            b = l[1]
            c = l[2]
            # interior angle at centre j is between sides j-1 and j; turning angle = pi - interior
            # centre 1 (between sides 0 and 1): opposite side is the one joining centres 0 and 2, i.e. side 2
            ang1 = math.acos(min(1.0, max(-1.0, (a * a + b * b - c * c) / (2 * a * b))))
            ang2 = math.acos(min(1.0, max(-1.0, (b * b + c * c - a * a) / (2 * b * c))))
            theta[0] = 0.0
            theta[1] = math.pi - ang1
            theta[2] = math.pi - ang2
            theta[0] = two_pi - theta[1] - theta[2]
            ok = True
        elif consecutive and not _reachable(l, theta, e):
            status[k] = STATUS_NO_ROOT  # no closing position of the two free sides exists: no root for Newton
            continue
        else:
            ok, _ = _newton(l, theta, e, ia, ib, ic)
        if not ok:
            status[k] = STATUS_NEWTON
            continue
        tot = 0.0
        for j in range(e):
            t = theta[j] - two_pi * math.floor(theta[j] / two_pi)  # in [0, 2 pi)
            if t > math.pi:
                t -= two_pi
            elif t <= -math.pi:
                t += two_pi
            theta[j] = t
            tot += t
        if abs(tot - two_pi) > 1e-9:
            status[k] = STATUS_WINDING
            continue
        res = geometry(r, theta, e, cxy, pxy, ac, ag)
        out_res[k] = res
        for j in range(e):
            out_theta[k, j] = theta[j]
            out_ac[k, j] = ac[j]
            out_ag[k, j] = ag[j]
        if not (res < RESIDUAL_TOL):
            status[k] = STATUS_RESIDUAL
            continue
        status[k] = check_cell(r, cxy, e)


@nb.njit(cache=True, parallel=True)
def recompute(radii, angles, area_c, area_g, res):
    n, e = radii.shape
    for c in nb.prange((n + 1023) // 1024):
        cxy = np.empty((e, 2))
        pxy = np.empty((e, 2))
        ac = np.empty(e)
        ag = np.empty(e)
        for k in range(c * 1024, min(n, c * 1024 + 1024)):
            res[k] = geometry(radii[k], angles[k], e, cxy, pxy, ac, ag)
            for j in range(e):
                area_c[k, j] = ac[j]
                area_g[k, j] = ag[j]
