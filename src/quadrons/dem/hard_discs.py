"""Hard (non-overlapping) polydisperse discs grown to a packing fraction phi0: the initial states "on the verge of
jamming". Two generators: Lubachevsky-Stillinger event-driven growth (:func:`grow_event_driven`, the one that
reaches phi0 = 0.84) and Monte Carlo growth with local projection (:func:`grow_hard_discs`, which stalls near
0.81-0.83 at N = 2000).

**Event-driven growth** (:func:`grow_event_driven`; B. D. Lubachevsky & F. H. Stillinger, J. Stat. Phys. 60, 561
(1990); A. Donev, S. Torquato & F. H. Stillinger, J. Comput. Phys. 202, 737 (2005)). The radii are ``s(t) r_i``
with ``s`` growing linearly in time, ``ds/dt = gamma``; masses ``pi r_i^2``, velocities Maxwell-Boltzmann at
kT = 1 (kT = kinetic energy / N), zero total momentum. The start is that of the Monte Carlo path (random centres,
overlaps at ``phi_start`` removed by local projection).

1. *Collisions.* A pair (i, j) at separation ``dr``, relative velocity ``dv``, meets when
   ``|dr + dv t| = (r_i + r_j)(s + gamma t)``: ``A t^2 + 2 B t + C = 0`` with ``A = dv^2 - a^2``,
   ``B = dr.dv - sigma a``, ``C = dr^2 - sigma^2`` (``sigma = (r_i + r_j) s``, ``a = (r_i + r_j) gamma``); the
   first root at which the gap closes, in the cancellation-free form ``C / (-B + sqrt(B^2 - A C))`` (or the larger
   root when ``A < 0``: the growth outruns a separating pair). Guard against round-off: a pair with ``C <= 0``
   collides now only if it approaches (``B < 0``); a pair that just collided separates (``B > 0``) and is never
   predicted at t = 0 again. At contact the normal relative velocity ``u`` is reflected relative to the growing
   surface, ``u -> 2 a - u`` (impulse ``J = 2 m_red (a - u)``, equal and opposite: momentum conserved exactly;
   kinetic energy grows by the work of the growth, so every 5 N collisions the velocities are rescaled to kT = 1).
2. *Calendar.* One pending event per disc (its first collision or its crossing into a neighbouring cell, cells at
   least ``2.2 r_max`` wide, so that only the 3 x 3 cells around a disc can hold its next partner) in an indexed
   binary heap; each disc counts its collisions, and an event whose partner collided since it was predicted is
   stale and re-predicted when it comes up. Positions are advanced lazily (each disc keeps its own time). The
   cost per event is a constant (about 25 pair predictions): the growth cost per disc is independent of N.
3. *Stop.* The growth stops at the instant s reaches 1 (s is then set to 1 exactly: the radii are the given ones,
   bit for bit, phi = phi0); then ``final_collisions_per_disc`` collisions without growth (energy conserving
   molecular dynamics), stopped half-way between two events, so that no pair is at contact (the smallest gap is
   reported). The pressure is the collision virial of that run (:func:`event_pressure`).
4. *Unreachable phi0.* Close to the jamming density of the growing packing the collision rate per unit growth
   diverges: a window pressure above ``z_cap`` (1e6) or an event budget spent ends the growth with a ValueError
   naming the phi reached.

Serial and seeded (the velocities from the caller's generator), so the same seed gives the same bits on any
thread count. The rate ``gamma`` is the knob: fast growth jams low, slow growth lets the discs find denser
arrangements (``EVENT_GROWTH_RATE`` states the measured choice).

**Monte Carlo growth** (:func:`grow_hard_discs`). The radii ``s r_i`` share one scale factor ``s``; the box is fixed, so
``phi = s^2 phi0`` and the state reaches phi0 exactly when ``s = 1`` (the radii are then the given ones, bit for bit).

1. *Start.* Uniform random centres (one seeded stream) at ``phi_start`` (0.4 by default, or phi0 if lower); the
   overlaps are removed by the local projection of step 3.
2. *Dynamics.* One sweep is N single-disc hard-disc Metropolis trials (a disc drawn at random, a displacement
   uniform in a square of half-side ``delta``, rejected if it makes any overlap); ``delta`` is adapted after each
   sweep towards an acceptance of 0.3.
3. *Growth.* After each sweep the scale grows by the factor ``1 + g`` (capped at 1), ``g = rate`` unless the
   last steps failed (below). The pairs that now overlap (those whose relative gap was below ``g``) are resolved
   locally: a queue holds the discs that may
   overlap; a popped disc is pushed apart from each disc it overlaps, along the line of centres, to a relative gap
   ``g / 2`` (the smaller disc moving more, in inverse proportion to area), and every disc that moved goes back
   into the queue. The cost is proportional to the number of overlapping pairs, hence to N: **the growth step does
   not depend on the smallest gap in the system** (a step limited by that gap shrinks like 1/N and makes the whole
   growth cost ~N^2). If the projection does not converge within ``max_pops_per_disc`` pops per disc in the queue
   (the discs are locally jammed at this scale) the growth step is undone and retried after the next sweep,
   optionally with ``g`` halved (down to ``min_step x rate``; each success raises it by 1.5 again, up to ``rate``;
   by default ``min_step = 1``, a fixed rate, which measured better); after ``max_failures`` consecutive
   failures, or ``max_sweeps`` sweeps, phi0 is declared unreachable (ValueError).
4. *Finish.* At ``s = 1`` and no overlap, ``final_sweeps`` more sweeps are run.

Growth by a set factor with local projection is N-independent per sweep, exact (no overlap by construction) and
serial, but pushing the overlapping pairs apart builds jammed near-contact networks: at N = 2000 from 0.4 it stalls
at phi = 0.808 / 0.816 / 0.829 for rates 1e-3 / 1e-4 / 3e-5 per sweep, short of 0.84 (hence the event-driven
path). It stays for the Monte Carlo equation-of-state validation (:func:`equilibrium_pressure`) and for phi0 it
reaches.

**No overlap.** Internally a pair overlaps when ``d < (r_i + r_j)(1 + GAP_TOL)`` (``GAP_TOL`` = 1e-10, relative),
so every accepted state keeps a relative gap of at least ``GAP_TOL`` (round-off of the minimum image at box sides
up to 1e3 D0 is ~1e-13 relative). A state is *checked* (:func:`count_overlaps`) with the stated tolerance
``OVERLAP_EPS`` = 1e-12: a pair overlaps if ``d < (r_i + r_j)(1 - OVERLAP_EPS)``.

**Random numbers.** SplitMix64 (Steele, Lea & Flood, OOPSLA 2014), seeded by one 64-bit draw from the caller's
``numpy.random.Generator``: serial, so the same seed gives the same bits on any thread count.

**Pressure** (:func:`contact_pressure`). The reduced pressure of hard discs, ``Z = P A / (N kT)``, from the contact
value of the pair distribution, generalised to polydisperse discs through a virtual compression (Eppenga & Frenkel,
Mol. Phys. 52, 1303 (1984)): scaling all radii by ``1 + xi`` makes ``n(xi)`` pairs overlap, and
``Z = 1 + lim_{xi -> 0} <n(xi)> / (2 N xi)`` (for monodisperse discs this is ``1 + 2 phi g(sigma+)``). The pair
gaps ``x_ij = d_ij / (r_i + r_j) - 1`` are histogrammed on ``[0, x_max)``, and ``ln`` of the density
``dn / (2 N dx)`` is fitted by a weighted quadratic in x and extrapolated to x = 0.

Validation (``tests/test_dem_hard_discs.py``): monodisperse equilibrium Monte Carlo at phi = 0.3, 0.5, 0.65 against
Henderson's equation of state ``Z = (1 + phi^2/8) / (1 - phi)^2`` (D. Henderson, Mol. Phys. 30, 971 (1975)). Its
own error is taken as its difference from Liu's fluid equation of state, ``Z_H - (phi^4/18 - 4 phi^4/21)/(1-phi)^2``
fitted to accurate simulation data (H. Liu, arXiv:2010.10624, 2020): 0.13 % at 0.3, 0.8 % at 0.5, 2.3 % at 0.65.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

from .minimize import fire_relax

__all__ = ["GAP_TOL", "OVERLAP_EPS", "EVENT_GROWTH_RATE", "grow_hard_discs", "grow_event_driven", "event_pressure",
           "equilibrium_pressure", "contact_pressure",
           "count_overlaps", "min_gap", "jamming_density", "henderson_z", "liu_z"]

#: Internal relative contact tolerance: a pair overlaps when d < (r_i + r_j)(1 + GAP_TOL); kept gap >= GAP_TOL.
GAP_TOL = 1e-10
#: Stated tolerance of the overlap check: a pair overlaps when d < (r_i + r_j)(1 - OVERLAP_EPS).
OVERLAP_EPS = 1e-12
#: Largest gap window of the pressure estimate (relative); the cell side covers pairs up to this gap.
_XMAX_CAP = 0.1
_TWO53 = 1.0 / 9007199254740992.0

# The kernels' slots and codes, each list defined once (module-level ints: numba reads them as compile-time
# constants).
#: Outcome of :func:`_resolve`: every overlap removed, the pop budget spent (locally jammed), a cell overflowed.
RESOLVE_DONE, RESOLVE_STUCK, RESOLVE_OVERFLOW = range(3)
#: Outcome of :func:`_grow`: s = 1 reached, too many consecutive failed growth steps, the sweep budget spent, a cell
#: overflowed.
GROW_DONE, GROW_JAMMED, GROW_SWEEPS, GROW_OVERFLOW = range(4)
#: Outcome of :func:`_ed_run`: done, a window pressure above z_cap, the event budget spent (or no event left), a
#: cell overflowed.
RUN_DONE, RUN_PRESSURE, RUN_BUDGET, RUN_OVERFLOW = range(4)
#: Slots of the statistics vector (``EV_SIZE``,) of :func:`_ed_run`: events, collisions, cell crossings, stale
#: events, the virial sum (sum of sigma J), the elapsed time, the kinetic energy at the end, the last window's Z,
#: the scale s at the end, the largest window Z, the collisions and the time since the last rescaling.
(EV_EVENTS, EV_COLLISIONS, EV_CROSSINGS, EV_STALE, EV_VIRIAL, EV_ELAPSED, EV_KINETIC, EV_Z_LAST, EV_SCALE, EV_Z_MAX,
 EV_WINDOW_COLLISIONS, EV_WINDOW_TIME, EV_SIZE) = range(13)
#: The partner of a disc's pending event that is a cell crossing (a collision's partner is the disc, >= 0).
_CROSS_X, _CROSS_Y = -1, -2
#: Slots of the state (``_Q_WIDTH``,) of the projection's ring-buffer queue: head, tail, size (the discs queued).
_Q_HEAD, _Q_TAIL, _Q_SIZE, _Q_WIDTH = range(4)


# ----------------------------------------------------------------------------- random numbers (SplitMix64)
@njit(cache=True, inline="always")
def _next_u64(state):
    z = state[0] + np.uint64(0x9E3779B97F4A7C15)
    state[0] = z
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(cache=True, inline="always")
def _uniform(state):
    """Uniform in [0, 1), 53 bits."""
    return float(_next_u64(state) >> np.uint64(11)) * _TWO53


# ----------------------------------------------------------------------------- cells
@njit(cache=True, inline="always")
def _wrap(a, length):
    a = a - length * math.floor(a / length)
    if a >= length:
        a -= length
    return a


@njit(cache=True, inline="always")
def _mi(d, length):
    return d - length * math.floor(d / length + 0.5)


@njit(cache=True, inline="always")
def _cell(px, py, lx, ly, ncx, ncy):
    cx = int(px / lx * ncx)
    cy = int(py / ly * ncy)
    if cx >= ncx:
        cx = ncx - 1
    if cy >= ncy:
        cy = ncy - 1
    return cy * ncx + cx


@njit(cache=True)
def _build_cells(x, box, ncx, ncy, members, count, cell_of, slot_of):
    """Fill the cell table; False if a cell overflows its capacity."""
    count[:] = 0
    cap = members.shape[1]
    for i in range(x.shape[0]):
        c = _cell(x[i, 0], x[i, 1], box[0], box[1], ncx, ncy)
        if count[c] >= cap:
            return False
        members[c, count[c]] = i
        cell_of[i] = c
        slot_of[i] = count[c]
        count[c] += 1
    return True


@njit(cache=True)
def _move_cell(i, c_new, members, count, cell_of, slot_of):
    """Move disc i to cell c_new; False on overflow."""
    c_old = cell_of[i]
    if c_old == c_new:
        return True
    if count[c_new] >= members.shape[1]:
        return False
    k = slot_of[i]
    last = members[c_old, count[c_old] - 1]
    members[c_old, k] = last
    slot_of[last] = k
    count[c_old] -= 1
    members[c_new, count[c_new]] = i
    slot_of[i] = count[c_new]
    cell_of[i] = c_new
    count[c_new] += 1
    return True


@njit(cache=True)
def _overlaps(i, px, py, x, r, s, box, ncx, ncy, members, count):
    """Whether disc i placed at (px, py) overlaps any other disc (relative tolerance GAP_TOL)."""
    lx = box[0]
    ly = box[1]
    tol2 = (1.0 + GAP_TOL) * (1.0 + GAP_TOL)
    c = _cell(px, py, lx, ly, ncx, ncy)
    cx = c % ncx
    cy = c // ncx
    for oy in range(-1, 2):
        yy = (cy + oy) % ncy
        for ox in range(-1, 2):
            cc = yy * ncx + (cx + ox) % ncx
            for k in range(count[cc]):
                j = members[cc, k]
                if j == i:
                    continue
                dx = _mi(px - x[j, 0], lx)
                dy = _mi(py - x[j, 1], ly)
                sig = s * (r[i] + r[j])
                if dx * dx + dy * dy < sig * sig * tol2:
                    return True
    return False


# ----------------------------------------------------------------------------- Monte Carlo and growth kernels
@njit(cache=True)
def _mc_sweeps(x, r, s, box, ncx, ncy, members, count, cell_of, slot_of, state, delta, nsweeps, adapt):
    """``nsweeps`` sweeps of N hard-disc trials; returns (accepted, delta, ok). ``adapt``: tune delta per sweep."""
    n = x.shape[0]
    lx = box[0]
    ly = box[1]
    dmax = 0.25 * min(lx / ncx, ly / ncy)
    accepted = 0
    for _ in range(nsweeps):
        acc_sweep = 0
        for _t in range(n):
            i = int(_uniform(state) * n)
            if i >= n:
                i = n - 1
            px = _wrap(x[i, 0] + delta * (2.0 * _uniform(state) - 1.0), lx)
            py = _wrap(x[i, 1] + delta * (2.0 * _uniform(state) - 1.0), ly)
            if not _overlaps(i, px, py, x, r, s, box, ncx, ncy, members, count):
                c_new = _cell(px, py, lx, ly, ncx, ncy)
                if not _move_cell(i, c_new, members, count, cell_of, slot_of):
                    return accepted, delta, False
                x[i, 0] = px
                x[i, 1] = py
                acc_sweep += 1
        accepted += acc_sweep
        if adapt:
            if acc_sweep > 0.3 * n:
                delta = min(delta * 1.05, dmax)
            else:
                delta = max(delta * 0.95, 1e-12)
    return accepted, delta, True


@njit(cache=True)
def _push_disc(i, x, r, s, box, ncx, ncy, members, count, cell_of, slot_of, state, target, queue, inq, qstate):
    """Push disc i apart from every disc it overlaps (Gauss-Seidel); enqueue the discs moved. Returns
    (moved, ok)."""
    lx = box[0]
    ly = box[1]
    n = x.shape[0]
    tol2 = (1.0 + GAP_TOL) * (1.0 + GAP_TOL)
    c = cell_of[i]
    cx = c % ncx
    cy = c // ncx
    moved = False
    for oy in range(-1, 2):
        yy = (cy + oy) % ncy
        for ox in range(-1, 2):
            cc = yy * ncx + (cx + ox) % ncx
            k = 0
            while k < count[cc]:
                j = members[cc, k]
                k += 1
                if j == i:
                    continue
                dx = _mi(x[i, 0] - x[j, 0], lx)
                dy = _mi(x[i, 1] - x[j, 1], ly)
                sig = s * (r[i] + r[j])
                d2 = dx * dx + dy * dy
                if d2 >= sig * sig * tol2:
                    continue
                d = math.sqrt(d2)
                if d > 0.0:
                    ux = dx / d
                    uy = dy / d
                else:
                    a = 2.0 * math.pi * _uniform(state)
                    ux = math.cos(a)
                    uy = math.sin(a)
                move = sig * (1.0 + target) - d
                ai = r[i] * r[i]
                aj = r[j] * r[j]
                wi = aj / (ai + aj)
                wj = ai / (ai + aj)
                x[i, 0] = _wrap(x[i, 0] + wi * move * ux, lx)
                x[i, 1] = _wrap(x[i, 1] + wi * move * uy, ly)
                x[j, 0] = _wrap(x[j, 0] - wj * move * ux, lx)
                x[j, 1] = _wrap(x[j, 1] - wj * move * uy, ly)
                moved = True
                if not _move_cell(j, _cell(x[j, 0], x[j, 1], lx, ly, ncx, ncy), members, count, cell_of, slot_of):
                    return moved, False
                if not inq[j]:
                    inq[j] = True
                    queue[qstate[_Q_TAIL]] = j
                    qstate[_Q_TAIL] = (qstate[_Q_TAIL] + 1) % n
                    qstate[_Q_SIZE] += 1
    if moved:
        if not _move_cell(i, _cell(x[i, 0], x[i, 1], lx, ly, ncx, ncy), members, count, cell_of, slot_of):
            return moved, False
        if not inq[i]:
            inq[i] = True
            queue[qstate[_Q_TAIL]] = i
            qstate[_Q_TAIL] = (qstate[_Q_TAIL] + 1) % n
            qstate[_Q_SIZE] += 1
    return moved, True


@njit(cache=True)
def _resolve(x, r, s, box, ncx, ncy, members, count, cell_of, slot_of, state, target, max_pops_per_disc):
    """Remove every overlap at scale s by local projection. Returns (status, pops): status ``RESOLVE_DONE``,
    ``RESOLVE_STUCK`` (not converged) or ``RESOLVE_OVERFLOW`` (a cell overflowed)."""
    n = x.shape[0]
    queue = np.empty(n, dtype=np.int64)
    inq = np.zeros(n, dtype=np.bool_)
    qstate = np.zeros(_Q_WIDTH, dtype=np.int64)
    for i in range(n):
        if _overlaps(i, x[i, 0], x[i, 1], x, r, s, box, ncx, ncy, members, count):
            inq[i] = True
            queue[qstate[_Q_TAIL]] = i
            qstate[_Q_TAIL] = (qstate[_Q_TAIL] + 1) % n
            qstate[_Q_SIZE] += 1
    budget = max_pops_per_disc * max(qstate[_Q_SIZE], 1)
    pops = 0
    while qstate[_Q_SIZE] > 0:
        if pops >= budget:
            return RESOLVE_STUCK, pops
        i = queue[qstate[_Q_HEAD]]
        qstate[_Q_HEAD] = (qstate[_Q_HEAD] + 1) % n
        qstate[_Q_SIZE] -= 1
        inq[i] = False
        pops += 1
        moved, ok = _push_disc(i, x, r, s, box, ncx, ncy, members, count, cell_of, slot_of, state, target, queue,
                               inq, qstate)
        if not ok:
            return RESOLVE_OVERFLOW, pops
    return RESOLVE_DONE, pops


@njit(cache=True)
def _grow(x, r, box, s, rate, ncx, ncy, members, count, cell_of, slot_of, state, delta, max_sweeps,
          max_failures, max_pops_per_disc, min_step):
    """Sweeps with growth up to s = 1 (step ``rate``, halved after a failed step down to ``min_step x rate``,
    raised by 1.5 after a success up to rate). Returns (status, s, sweeps, accepted, delta, pops, failures_total,
    g_min):
    status ``GROW_DONE`` (s = 1 reached), ``GROW_JAMMED`` (too many consecutive failures), ``GROW_SWEEPS`` (the sweep
    budget spent) or ``GROW_OVERFLOW`` (a cell overflowed)."""
    backup = np.empty_like(x)
    sweeps = 0
    accepted = 0
    pops = 0
    failures = 0
    failures_total = 0
    g = rate
    g_min = rate
    while s < 1.0:
        if sweeps >= max_sweeps:
            return GROW_SWEEPS, s, sweeps, accepted, delta, pops, failures_total, g_min
        a, delta, ok = _mc_sweeps(x, r, s, box, ncx, ncy, members, count, cell_of, slot_of, state, delta, 1, True)
        accepted += a
        sweeps += 1
        if not ok:
            return GROW_OVERFLOW, s, sweeps, accepted, delta, pops, failures_total, g_min
        s_new = min(s * (1.0 + g), 1.0)
        backup[:, :] = x
        status, p = _resolve(x, r, s_new, box, ncx, ncy, members, count, cell_of, slot_of, state, 0.5 * g,
                             max_pops_per_disc)
        pops += p
        if status == RESOLVE_DONE:
            s = s_new
            failures = 0
            g = min(rate, 1.5 * g)
        else:
            g = max(0.5 * g, min_step * rate)
            g_min = min(g_min, g)
            x[:, :] = backup
            if not _build_cells(x, box, ncx, ncy, members, count, cell_of, slot_of):
                return GROW_OVERFLOW, s, sweeps, accepted, delta, pops, failures_total, g_min
            failures += 1
            failures_total += 1
            if failures >= max_failures:
                return GROW_JAMMED, s, sweeps, accepted, delta, pops, failures_total, g_min
    return GROW_DONE, s, sweeps, accepted, delta, pops, failures_total, g_min


@njit(cache=True)
def _gap_scan(x, r, s, box, ncx, ncy, members, count, xmax, nbins, eps):
    """Histogram of relative gaps d/(r_i+r_j) - 1 in [0, xmax) (each pair once), smallest absolute and relative
    gap, and the number of pairs with d < (r_i + r_j)(1 - eps)."""
    lx = box[0]
    ly = box[1]
    hist = np.zeros(nbins, dtype=np.int64)
    w = xmax / nbins
    gmin = np.inf
    xmin = np.inf
    nover = 0
    for i in range(x.shape[0]):
        c = _cell(x[i, 0], x[i, 1], lx, ly, ncx, ncy)
        cx = c % ncx
        cy = c // ncx
        for oy in range(-1, 2):
            yy = (cy + oy) % ncy
            for ox in range(-1, 2):
                cc = yy * ncx + (cx + ox) % ncx
                for k in range(count[cc]):
                    j = members[cc, k]
                    if j <= i:
                        continue
                    dx = _mi(x[i, 0] - x[j, 0], lx)
                    dy = _mi(x[i, 1] - x[j, 1], ly)
                    sig = s * (r[i] + r[j])
                    d = math.sqrt(dx * dx + dy * dy)
                    g = d - sig
                    if g < gmin:
                        gmin = g
                    xr = d / sig - 1.0
                    if xr < xmin:
                        xmin = xr
                    if d < sig * (1.0 - eps):
                        nover += 1
                    if 0.0 <= xr < xmax:
                        b = int(xr / w)
                        if b < nbins:
                            hist[b] += 1
    return hist, gmin, xmin, nover


# ----------------------------------------------------------------------------- event-driven (Lubachevsky-Stillinger)
@njit(cache=True, inline="always")
def _pair_dt(dx, dy, dvx, dvy, sig, a):
    """Time until the gap of a pair closes: the first t >= 0 with |dr + dv t| = sig + a t while the gap shrinks
    (inf if never). ``C <= 0`` (at contact, or overlapping by round-off) with an approaching pair is a collision
    now; a separating pair at contact is never predicted to collide at t = 0 again (the guard)."""
    aa = dvx * dvx + dvy * dvy - a * a
    bb = dx * dvx + dy * dvy - sig * a
    cc = dx * dx + dy * dy - sig * sig
    if cc <= 0.0:
        if bb < 0.0:
            return 0.0
        if aa < 0.0:  # separating, but the growth catches up: the larger root
            return (bb + math.sqrt(bb * bb - aa * cc)) / (-aa)
        return np.inf
    if aa > 0.0:
        if bb >= 0.0:
            return np.inf
        dd = bb * bb - aa * cc
        if dd < 0.0:
            return np.inf
        return cc / (-bb + math.sqrt(dd))
    if aa < 0.0:
        dd = bb * bb - aa * cc
        if bb < 0.0:
            return cc / (-bb + math.sqrt(dd))
        return (bb + math.sqrt(dd)) / (-aa)
    if bb < 0.0:
        return -cc / (2.0 * bb)
    return np.inf


@njit(cache=True, inline="always")
def _before(i, j, key):
    return key[i] < key[j] or (key[i] == key[j] and i < j)


@njit(cache=True)
def _heap_fix(heap, hpos, key, i):
    """Restore the heap order after key[i] changed (sift up, then down)."""
    n = heap.shape[0]
    k = hpos[i]
    while k > 0:
        p = (k - 1) >> 1
        j = heap[p]
        if _before(j, i, key):
            break
        heap[k] = j
        hpos[j] = k
        k = p
    while True:
        c = 2 * k + 1
        if c >= n:
            break
        if c + 1 < n and _before(heap[c + 1], heap[c], key):
            c += 1
        j = heap[c]
        if _before(i, j, key):
            break
        heap[k] = j
        hpos[j] = k
        k = c
    heap[k] = i
    hpos[i] = k


@njit(cache=True)
def _predict(i, t, x, v, tloc, r, s_ref, gamma, box, ncx, ncy, members, count, cell_of, cnt, ev_t, ev_p, ev_c):
    """Next event of disc i (at time t, already advanced): its cell crossing or its first collision with a disc
    of the 3 x 3 cells around it."""
    lx = box[0]
    ly = box[1]
    wx = lx / ncx
    wy = ly / ncy
    c = cell_of[i]
    cx = c % ncx
    cy = c // ncx
    tx = np.inf
    if v[i, 0] > 0.0:
        tx = max(((cx + 1) * wx - x[i, 0]) / v[i, 0], 0.0)
    elif v[i, 0] < 0.0:
        tx = max((cx * wx - x[i, 0]) / v[i, 0], 0.0)
    ty = np.inf
    if v[i, 1] > 0.0:
        ty = max(((cy + 1) * wy - x[i, 1]) / v[i, 1], 0.0)
    elif v[i, 1] < 0.0:
        ty = max((cy * wy - x[i, 1]) / v[i, 1], 0.0)
    if tx <= ty:
        best = tx
        partner = _CROSS_X
    else:
        best = ty
        partner = _CROSS_Y
    s_t = s_ref + gamma * t
    for oy in range(-1, 2):
        yy = (cy + oy) % ncy
        for ox in range(-1, 2):
            cc = yy * ncx + (cx + ox) % ncx
            for k in range(count[cc]):
                j = members[cc, k]
                if j == i:
                    continue
                dtj = t - tloc[j]
                dx = _mi(x[i, 0] - (x[j, 0] + v[j, 0] * dtj), lx)
                dy = _mi(x[i, 1] - (x[j, 1] + v[j, 1] * dtj), ly)
                rs = r[i] + r[j]
                dt = _pair_dt(dx, dy, v[i, 0] - v[j, 0], v[i, 1] - v[j, 1], rs * s_t, rs * gamma)
                if dt < best:
                    best = dt
                    partner = j
    ev_t[i] = t + best
    ev_p[i] = partner
    ev_c[i] = cnt[partner] if partner >= 0 else 0


@njit(cache=True)
def _ed_run(x, v, m, r, box, s_ref, gamma, s_end, ncx, ncy, members, count, cell_of, slot_of, stop_collisions,
            max_events, sync_every, kt_target, z_cap, stats):
    """Event-driven hard-disc dynamics with radii ``r s(t)``, ``s(t) = s_ref + gamma t``.

    ``gamma > 0``: runs until s reaches ``s_end`` (stopped at that instant, s set to s_end exactly).
    ``gamma == 0``: runs ``stop_collisions`` collisions, then stops half-way to the next event (no pair at
    contact). Every ``sync_every`` collisions all discs are brought to the current time (the time origin moves
    there) and, if ``kt_target > 0``, the velocities are rescaled to kT = kt_target (kT = kinetic energy / N, two
    degrees of freedom per disc); the reduced pressure of that window (collision virial) above ``z_cap`` stops
    the run. Returns the status: ``RUN_DONE``, ``RUN_PRESSURE`` (pressure above z_cap), ``RUN_BUDGET`` (event
    budget spent, or no event left), ``RUN_OVERFLOW`` (a cell overflowed: cannot happen, cells are moved one step
    at a time). ``stats`` (float64, ``EV_SIZE``; slots ``EV_*``): events, collisions, crossings, stale events,
    virial sum (sum of sigma J), elapsed time, kinetic energy at the end, last window's Z, s at the end, the
    largest window Z, collisions since the last rescaling, elapsed time since it; the counts and sums are added
    to, the rest set."""
    n = x.shape[0]
    lx = box[0]
    ly = box[1]
    tloc = np.zeros(n)
    cnt = np.zeros(n, dtype=np.int64)
    ev_t = np.empty(n)
    ev_p = np.empty(n, dtype=np.int64)
    ev_c = np.zeros(n, dtype=np.int64)
    heap = np.arange(n)
    hpos = np.arange(n)
    t = 0.0
    t_end = (s_end - s_ref) / gamma if gamma > 0.0 else np.inf
    for i in range(n):
        _predict(i, t, x, v, tloc, r, s_ref, gamma, box, ncx, ncy, members, count, cell_of, cnt, ev_t, ev_p, ev_c)
    for i in range(n):
        _heap_fix(heap, hpos, ev_t, i)
    events = 0
    coll = 0
    cross = 0
    stale = 0
    vir = 0.0
    elapsed = 0.0
    win_coll = 0
    win_vir = 0.0
    ke0 = 0.0
    for i in range(n):
        ke0 += 0.5 * m[i] * (v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1])
    z_last = np.nan
    z_max = 0.0
    status = RUN_DONE
    while True:
        i = heap[0]
        te = ev_t[i]
        stop = False
        if gamma > 0.0 and te >= t_end:
            t_stop = t_end
            stop = True
        elif gamma == 0.0 and coll >= stop_collisions:
            t_stop = 0.5 * (t + te) if te < np.inf else t
            stop = True
        elif events >= max_events or te == np.inf:  # budget spent, or nothing moves (no event ever)
            t_stop = t
            stop = True
            status = RUN_BUDGET
        if stop:
            for k in range(n):
                x[k, 0] += v[k, 0] * (t_stop - tloc[k])
                x[k, 1] += v[k, 1] * (t_stop - tloc[k])
            elapsed += t_stop
            s_ref = s_end if (gamma > 0.0 and status == RUN_DONE) else s_ref + gamma * t_stop
            break
        events += 1
        t = te
        p = ev_p[i]
        dti = t - tloc[i]
        x[i, 0] += v[i, 0] * dti
        x[i, 1] += v[i, 1] * dti
        tloc[i] = t
        if p >= 0:
            if cnt[p] != ev_c[i]:
                stale += 1
                _predict(i, t, x, v, tloc, r, s_ref, gamma, box, ncx, ncy, members, count, cell_of, cnt, ev_t, ev_p,
                         ev_c)
                _heap_fix(heap, hpos, ev_t, i)
                continue
            dtp = t - tloc[p]
            x[p, 0] += v[p, 0] * dtp
            x[p, 1] += v[p, 1] * dtp
            tloc[p] = t
            dx = _mi(x[i, 0] - x[p, 0], lx)
            dy = _mi(x[i, 1] - x[p, 1], ly)
            d = math.sqrt(dx * dx + dy * dy)
            nx = dx / d
            ny = dy / d
            u = (v[i, 0] - v[p, 0]) * nx + (v[i, 1] - v[p, 1]) * ny
            a = (r[i] + r[p]) * gamma
            if u < a:  # the gap closes: reflect the normal velocity relative to the growing surface
                mred = m[i] * m[p] / (m[i] + m[p])
                jimp = 2.0 * mred * (a - u)
                v[i, 0] += jimp / m[i] * nx
                v[i, 1] += jimp / m[i] * ny
                v[p, 0] -= jimp / m[p] * nx
                v[p, 1] -= jimp / m[p] * ny
                vir += d * jimp
                win_vir += d * jimp
            cnt[i] += 1
            cnt[p] += 1
            coll += 1
            win_coll += 1
            _predict(i, t, x, v, tloc, r, s_ref, gamma, box, ncx, ncy, members, count, cell_of, cnt, ev_t, ev_p,
                     ev_c)
            _heap_fix(heap, hpos, ev_t, i)
            _predict(p, t, x, v, tloc, r, s_ref, gamma, box, ncx, ncy, members, count, cell_of, cnt, ev_t, ev_p,
                     ev_c)
            _heap_fix(heap, hpos, ev_t, p)
            if win_coll >= sync_every:
                ke1 = 0.0
                for k in range(n):
                    x[k, 0] += v[k, 0] * (t - tloc[k])
                    x[k, 1] += v[k, 1] * (t - tloc[k])
                    tloc[k] = 0.0
                    ke1 += 0.5 * m[k] * (v[k, 0] * v[k, 0] + v[k, 1] * v[k, 1])
                z_last = 1.0 + win_vir / (2.0 * t * 0.5 * (ke0 + ke1)) if t > 0.0 else np.inf
                z_max = max(z_max, z_last)
                elapsed += t
                s_ref = s_ref + gamma * t
                t_end = t_end - t if gamma > 0.0 else np.inf
                t = 0.0
                win_coll = 0
                win_vir = 0.0
                if kt_target > 0.0:
                    f = math.sqrt(kt_target * n / ke1)
                    for k in range(n):
                        v[k, 0] *= f
                        v[k, 1] *= f
                    ke1 = kt_target * n
                ke0 = ke1
                if z_last > z_cap:
                    status = RUN_PRESSURE
                    break
                for k in range(n):
                    _predict(k, t, x, v, tloc, r, s_ref, gamma, box, ncx, ncy, members, count, cell_of, cnt, ev_t,
                             ev_p, ev_c)
                for k in range(n):
                    _heap_fix(heap, hpos, ev_t, k)
        else:
            c = cell_of[i]
            cx = c % ncx
            cy = c // ncx
            if p == _CROSS_X:
                if v[i, 0] > 0.0:
                    cx += 1
                    if cx == ncx:
                        cx = 0
                        x[i, 0] -= lx
                else:
                    cx -= 1
                    if cx < 0:
                        cx = ncx - 1
                        x[i, 0] += lx
            else:
                if v[i, 1] > 0.0:
                    cy += 1
                    if cy == ncy:
                        cy = 0
                        x[i, 1] -= ly
                else:
                    cy -= 1
                    if cy < 0:
                        cy = ncy - 1
                        x[i, 1] += ly
            if not _move_cell(i, cy * ncx + cx, members, count, cell_of, slot_of):
                status = RUN_OVERFLOW
                break
            cross += 1
            _predict(i, t, x, v, tloc, r, s_ref, gamma, box, ncx, ncy, members, count, cell_of, cnt, ev_t, ev_p,
                     ev_c)
            _heap_fix(heap, hpos, ev_t, i)
    ke = 0.0
    for k in range(n):
        ke += 0.5 * m[k] * (v[k, 0] * v[k, 0] + v[k, 1] * v[k, 1])
    stats[EV_EVENTS] += events
    stats[EV_COLLISIONS] += coll
    stats[EV_CROSSINGS] += cross
    stats[EV_STALE] += stale
    stats[EV_VIRIAL] += vir
    stats[EV_ELAPSED] += elapsed
    stats[EV_KINETIC] = ke
    stats[EV_Z_LAST] = z_last
    stats[EV_SCALE] = s_ref
    stats[EV_Z_MAX] = max(stats[EV_Z_MAX], z_max)
    stats[EV_WINDOW_COLLISIONS] = win_coll
    stats[EV_WINDOW_TIME] = t
    return status


# ----------------------------------------------------------------------------- Python side
class _Cells:
    """Cell table of a fixed box, with cells at least ``2 r_max (1 + _XMAX_CAP)`` wide and a capacity bound that
    holds for any non-overlapping state."""

    def __init__(self, x, radii, box):
        rmax = float(radii.max())
        rmin = float(radii.min())
        side = 2.0 * rmax * (1.0 + _XMAX_CAP)
        self.ncx = int(box[0] // side)
        self.ncy = int(box[1] // side)
        if self.ncx < 3 or self.ncy < 3:
            raise ValueError(f"box {box[0]:.4g} x {box[1]:.4g} is too small for these discs: it must be at least "
                             f"3 x {side:.4g} (2.2 x the largest radius per cell) on each side; use more discs")
        a = max(box[0] / self.ncx, box[1] / self.ncy)
        cap = int(math.ceil((a + 2 * rmin) ** 2 / (math.pi * rmin**2))) + 4
        self.cap = max(cap, 8)
        n = x.shape[0]
        self.members = np.empty((self.ncx * self.ncy, self.cap), dtype=np.int64)
        self.count = np.zeros(self.ncx * self.ncy, dtype=np.int64)
        self.cell_of = np.empty(n, dtype=np.int64)
        self.slot_of = np.empty(n, dtype=np.int64)
        if not _build_cells(x, box, self.ncx, self.ncy, self.members, self.count, self.cell_of, self.slot_of):
            raise ValueError("too many disc centres in one cell: the start state is far too dense")

    def args(self):
        return self.ncx, self.ncy, self.members, self.count, self.cell_of, self.slot_of


def _as_state(positions, radii, box):
    x = np.array(positions, dtype=np.float64, copy=True)
    r = np.ascontiguousarray(radii, dtype=np.float64)
    b = np.ascontiguousarray(box, dtype=np.float64)
    n = r.shape[0]
    if r.ndim != 1 or n < 2 or not np.all(np.isfinite(r)) or np.any(r <= 0):
        raise ValueError("radii must be a 1-D array of at least 2 positive finite values")
    if b.shape != (2,) or not np.all(np.isfinite(b)) or np.any(b <= 0):
        raise ValueError(f"box must be two positive finite lengths (Lx, Ly); got {box!r}")
    if x.shape != (n, 2) or not np.all(np.isfinite(x)):
        raise ValueError(f"positions must be a finite ({n}, 2) array")
    for a in range(2):
        x[:, a] -= b[a] * np.floor(x[:, a] / b[a])
        x[x[:, a] >= b[a], a] -= b[a]
    return x, r, b


def _seed_state(rng) -> np.ndarray:
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(rng)
    return np.array([rng.integers(0, 2**64 - 1, dtype=np.uint64, endpoint=True)], dtype=np.uint64)


def henderson_z(phi: float) -> float:
    """Henderson's equation of state of hard discs, Z = (1 + phi^2/8) / (1 - phi)^2 (Mol. Phys. 30, 971, 1975).

    Parameters
    ----------
    phi : float
        Packing fraction, in [0, 1).

    Returns
    -------
    float
        The reduced pressure Z = P A / (N kT) (dimensionless).
    """
    return (1.0 + phi**2 / 8.0) / (1.0 - phi) ** 2


def liu_z(phi: float) -> float:
    """Liu's fluid equation of state of hard discs, (1 + phi^2/8 + phi^4/18 - 4 phi^4/21) / (1 - phi)^2
    (H. Liu, arXiv:2010.10624, Eq. 1), a refit of Henderson's form to accurate simulation data.

    Parameters
    ----------
    phi : float
        Packing fraction, in [0, 1).

    Returns
    -------
    float
        The reduced pressure Z = P A / (N kT) (dimensionless).
    """
    return (1.0 + phi**2 / 8.0 + phi**4 / 18.0 - 4.0 * phi**4 / 21.0) / (1.0 - phi) ** 2


def _fit_contact(hist: np.ndarray, xmax: float, n: int) -> float:
    """Z from a gap histogram (see the module docstring); NaN if fewer than 3 filled bins."""
    nb = hist.shape[0]
    w = xmax / nb
    xc = (np.arange(nb) + 0.5) * w
    ok = hist > 0
    if ok.sum() < 3:
        return float("nan")
    dens = hist[ok] / (2.0 * n * w)
    coef = np.polyfit(xc[ok], np.log(dens), 2, w=np.sqrt(hist[ok]))
    return 1.0 + float(np.exp(coef[-1]))


def contact_pressure(positions, radii, box, *, nbins: int = 20) -> float:
    """Reduced pressure Z = P A / (N kT) of one hard-disc configuration from the contact value of the pair
    distribution (virtual compression; see the module docstring). Two passes: a window x_max = 0.05, then
    x_max = min(0.1, 1 / (2 Z)) from the first estimate. Dimensionless; a single configuration is noisy.

    Parameters
    ----------
    positions : (N, 2) float array
        Disc centres (length units, D0 = 1); wrapped into the box (a copy: the input is not changed).
    radii : (N,) float array
        Disc radii (length units, > 0).
    box : (2,) float array
        The periodic lengths (Lx, Ly) (length units).
    nbins : int
        Bins of the gap histogram on [0, x_max).

    Returns
    -------
    float
        Z; NaN when fewer than 3 bins of the histogram are filled.

    Raises
    ------
    ValueError
        Bad positions, radii or box.
    """
    x, r, b = _as_state(positions, radii, box)
    cells = _Cells(x, r, b)
    z = float("nan")
    xmax = 0.05
    for _ in range(2):
        hist = _gap_scan(x, r, 1.0, b, cells.ncx, cells.ncy, cells.members, cells.count, xmax, nbins,
                         OVERLAP_EPS)[0]
        z = _fit_contact(hist, xmax, r.shape[0])
        if not math.isfinite(z):
            break
        xmax = min(_XMAX_CAP, 0.5 / z)
    return z


def count_overlaps(positions, radii, box, eps: float = OVERLAP_EPS) -> int:
    """Number of pairs with d_ij < (r_i + r_j)(1 - eps) (minimum image; eps relative, OVERLAP_EPS by default,
    in [0, 0.1]).

    Parameters
    ----------
    positions : (N, 2) float array
        Disc centres (length units, D0 = 1); wrapped into the box (a copy: the input is not changed).
    radii : (N,) float array
        Disc radii (length units, > 0).
    box : (2,) float array
        The periodic lengths (Lx, Ly) (length units).
    eps : float
        Relative tolerance, in [0, 0.1].

    Returns
    -------
    int
        The number of overlapping pairs.

    Raises
    ------
    ValueError
        ``eps`` out of range, or bad positions, radii or box.
    """
    if not 0.0 <= eps <= _XMAX_CAP:
        raise ValueError(f"eps must be in [0, {_XMAX_CAP}]; got {eps!r}")
    x, r, b = _as_state(positions, radii, box)
    cells = _Cells(x, r, b)
    return int(_gap_scan(x, r, 1.0, b, cells.ncx, cells.ncy, cells.members, cells.count, 0.05, 1, float(eps))[3])


def min_gap(positions, radii, box) -> tuple[float, float]:
    """Smallest gap d_ij - (r_i + r_j) over all pairs (length units: D0 = 1) and smallest relative gap
    d_ij / (r_i + r_j) - 1 (negative: an overlap). Pairs beyond the cell stencil (gaps > 0.2 r_max) are not
    seen; inf if no pair is that close.

    Parameters
    ----------
    positions : (N, 2) float array
        Disc centres (length units, D0 = 1); wrapped into the box (a copy: the input is not changed).
    radii : (N,) float array
        Disc radii (length units, > 0).
    box : (2,) float array
        The periodic lengths (Lx, Ly) (length units).

    Returns
    -------
    gap : float
        The smallest gap d_ij - (r_i + r_j) (length units).
    gap_relative : float
        The smallest relative gap d_ij / (r_i + r_j) - 1.
    """
    x, r, b = _as_state(positions, radii, box)
    cells = _Cells(x, r, b)
    _, g, xr, _ = _gap_scan(x, r, 1.0, b, cells.ncx, cells.ncy, cells.members, cells.count, 0.05, 1, OVERLAP_EPS)
    return float(g), float(xr)


def grow_hard_discs(radii, box, phi0: float, rng, *, rate: float = 1e-4, phi_start: float = 0.4,
                    final_sweeps: int = 10, max_sweeps: int | None = None, max_failures: int = 200,
                    max_pops_per_disc: int = 20, min_step: float = 1.0) -> tuple[np.ndarray, np.ndarray, dict]:
    """Grow hard polydisperse discs from a random state to packing fraction ``phi0`` (see the module docstring).

    Parameters
    ----------
    radii : ndarray (N,)
        The final radii (length units, D0 = 1), e.g. ``lognormal_diameters(...) / 2``; returned unchanged.
    box : ndarray (2,)
        Periodic lengths (Lx, Ly), with ``pi sum(r^2) / (Lx Ly) == phi0`` to 1e-12 relative (as
        ``protocol._draw_sizes`` makes the box side from phi0).
    phi0 : float
        Target packing fraction, in (0, 0.9069).
    rng : numpy.random.Generator or int
        The stream the centres and the Monte Carlo seed are drawn from (a seed for ``default_rng`` if an int).
    rate : float
        Relative growth of the radii per sweep (phi grows by ``(1 + rate)^2`` per sweep): the knob that sets how
        close to its own jamming density the final state lies (slower growth: denser-jamming states).
    phi_start : float
        Packing fraction of the random start (its overlaps removed); phi0 if that is lower.
    final_sweeps : int
        Sweeps at phi0 after the growth.
    max_sweeps : int or None
        Sweep budget of the growth; default ``10 x`` the sweeps of an unhindered growth plus 1000.
    max_failures, max_pops_per_disc : int
        Give up (ValueError) after this many consecutive failed growth steps; a growth step fails when its local
        projection needs more than ``max_pops_per_disc`` pops per overlapping disc.
    min_step : float
        After a failed growth step the next is halved, down to ``min_step x rate`` (1: a fixed rate, the default;
        measured at N = 2000 from 0.4, halving down to rate / 1000 stalled earlier: at phi 0.757 instead of 0.808
        for rate 1e-3, 0.812 instead of 0.816 for 1e-4).

    Returns
    -------
    positions : ndarray (N, 2)
        In [0, Lx) x [0, Ly); no pair closer than ``(r_i + r_j)(1 + GAP_TOL)``.
    radii : ndarray (N,)
        A copy of ``radii``.
    info : dict
        ``method``, ``rate``, ``phi_start``, ``phi0``, ``sweeps`` (growth + final), ``growth_sweeps``,
        ``acceptance`` (accepted / attempted trials), ``delta`` (final step, D0), ``projection_pops``,
        ``failed_growth_steps``, ``min_gap`` (D0), ``min_gap_relative``, ``overlaps`` (pairs with
        d < (r_i + r_j)(1 - OVERLAP_EPS): 0), ``overlap_eps``, ``pressure_z`` (contact-value estimate on the final
        state), ``wall_s``.

    Raises
    ------
    ValueError
        Bad input, or phi0 not reached within the budget (no state is returned).
    """
    t0 = time.perf_counter()
    phi0 = float(phi0)
    if not (0.0 < phi0 < math.pi / (2 * math.sqrt(3))):
        raise ValueError(f"phi0 must be in (0, 0.9069) (hexagonal close packing); got {phi0!r}")
    rate = float(rate)
    if not (0.0 < rate <= 0.1):
        raise ValueError(f"growth rate must be in (0, 0.1] per sweep; got {rate!r}")
    if not (0.0 < float(min_step) <= 1.0):
        raise ValueError(f"min_step must be in (0, 1]; got {min_step!r}")
    phi_start = float(phi_start)
    if not (0.0 < phi_start < 0.9):
        raise ValueError(f"phi_start must be in (0, 0.9); got {phi_start!r}")
    r = np.ascontiguousarray(radii, dtype=np.float64)
    b = np.ascontiguousarray(box, dtype=np.float64)
    _as_state(np.zeros((r.shape[0], 2)), r, b)
    n = r.shape[0]
    phi_box = math.pi * float(np.sum(r**2)) / float(b[0] * b[1])
    if abs(phi_box / phi0 - 1.0) > 1e-12:
        raise ValueError(f"the box and radii give phi = {phi_box!r}, not phi0 = {phi0!r}: make the box from phi0")
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(rng)
    x = np.column_stack([rng.uniform(0.0, b[0], n), rng.uniform(0.0, b[1], n)])
    _as_state(x, r, b)
    state = _seed_state(rng)
    cells = _Cells(x, r, b)
    s = math.sqrt(min(phi_start, phi0) / phi0)
    status, pops0 = _resolve(x, r, s, b, *cells.args(), state, 0.05, 10_000)
    if status != RESOLVE_DONE:
        raise ValueError(f"could not remove the overlaps of the random start at phi_start = {phi_start}")
    sweeps_ideal = math.log(1.0 / s) / math.log1p(rate)
    if max_sweeps is None:
        max_sweeps = int(10 * sweeps_ideal) + 1000
    delta = 0.1 * float(np.median(r))
    status, s_end, sweeps, accepted, delta, pops, failures, g_min = _grow(
        x, r, b, s, rate, *cells.args(), state, delta, int(max_sweeps), int(max_failures), int(max_pops_per_disc),
        float(min_step))
    if status != GROW_DONE:
        why = {GROW_JAMMED: f"{max_failures} consecutive growth steps could not remove their overlaps (the discs jam)",
               GROW_SWEEPS: f"the sweep budget ({max_sweeps}) is spent", GROW_OVERFLOW: "a cell overflowed"}[status]
        raise ValueError(f"hard discs could not be grown to phi0 = {phi0} at rate {rate}: stopped at phi = "
                         f"{phi0 * s_end**2:.5f} after {sweeps} sweeps; {why}. Use a lower phi0 or a slower rate")
    acc2, delta, ok = _mc_sweeps(x, r, 1.0, b, *cells.args(), state, delta, int(final_sweeps), True)
    if not ok:
        raise ValueError("a cell overflowed in the final sweeps")
    _, gmin, xmin, nover = _gap_scan(x, r, 1.0, b, cells.ncx, cells.ncy, cells.members, cells.count, 0.05, 1,
                                     OVERLAP_EPS)
    if nover != 0 or not xmin > 0:
        raise RuntimeError(f"internal error: the grown state has {nover} overlaps (min relative gap {xmin})")
    total_sweeps = sweeps + int(final_sweeps)
    info = {"method": "mc-growth-local-projection", "rate": rate, "phi_start": min(phi_start, phi0),
            "phi0": phi0, "n_grains": n, "sweeps": total_sweeps, "growth_sweeps": int(sweeps),
            "acceptance": (accepted + acc2) / max(1, n * total_sweeps), "delta": float(delta),
            "projection_pops": int(pops + pops0), "failed_growth_steps": int(failures),
            "smallest_growth_step": float(g_min),
            "min_gap": float(gmin), "min_gap_relative": float(xmin), "overlaps": int(nover),
            "overlap_eps": OVERLAP_EPS, "pressure_z": contact_pressure(x, r, b),
            "wall_s": time.perf_counter() - t0}
    return x, r.copy(), info


# ----------------------------------------------------------------------------- event-driven growth, Python side
#: Growth rate of :func:`grow_event_driven`, ds/dt in D0 per unit time at kT = 1 (m = disc area): the rate that
#: puts the phi0 = 0.84 state on the verge of jamming, 0 < phi_J - 0.84 <= 0.005. Measured (log-normal diameters
#: sigma = 0.2, from phi = 0.4; phi_J by :func:`jamming_density` with a 5e-4 bracket; Z the collision virial of
#: the final run; ``benchmarks/initial_states.py``): gamma = 5e-2 jams before 0.84 (at phi = 0.8392, N = 2000,
#: two seeds); 4e-2: phi_J = 0.8429, 0.8428 (N = 1000, seeds 1, 2) but 2 of 8 seeds reach 0.84 with Z > 9000
#: (almost jammed); 3e-2: phi_J = 0.8429, 0.8438 (N = 2000, seeds 1, 2), 0.8426, 0.8459 (N = 1000, seeds 1, 2;
#: the seed scatter at N = 1000, about +-0.002, is comparable to the margin); 2e-2: phi_J = 0.8451 (N = 1000),
#: past the margin; 1e-2 and 1e-3: Z = 211 and 151 at N = 2000 (free-volume estimates 0.84 / (1 - 2/Z) = 0.848,
#: 0.851). Slower growth lets the discs find denser arrangements, faster jams them lower (Lubachevsky-Stillinger;
#: Donev, Torquato & Stillinger). 3e-2 is the fastest measured rate at which no seed came close to jamming during
#: the growth (3.5e-2: phi_J = 0.8446 at N = 2000, seed 1, but 1 of 8 seeds at N = 1000 reached 0.84 with
#: Z = 1e4); from phi0 = 0.76 and 0.82 it gives phi_J = 0.8438 and 0.8438 (N = 1000, seed 1), 0.8409 and 0.8433
#: at N = 2000. Cost: about 300 events per disc from 0.4 to 0.84 at N = 1000, 2000 and 8000 alike.
EVENT_GROWTH_RATE = 3e-2


def _check_growth_input(radii, box, phi0):
    phi0 = float(phi0)
    if not (0.0 < phi0 < math.pi / (2 * math.sqrt(3))):
        raise ValueError(f"phi0 must be in (0, 0.9069) (hexagonal close packing); got {phi0!r}")
    r = np.ascontiguousarray(radii, dtype=np.float64)
    b = np.ascontiguousarray(box, dtype=np.float64)
    _as_state(np.zeros((r.shape[0], 2)), r, b)
    phi_box = math.pi * float(np.sum(r**2)) / float(b[0] * b[1])
    if abs(phi_box / phi0 - 1.0) > 1e-12:
        raise ValueError(f"the box and radii give phi = {phi_box!r}, not phi0 = {phi0!r}: make the box from phi0")
    return phi0, r, b


def _thermal_velocities(r, rng, kt=1.0):
    """Maxwell-Boltzmann velocities for masses pi r^2 at temperature kt, zero total momentum, kinetic energy
    exactly N kt (kT = kinetic energy / N: two degrees of freedom per disc)."""
    m = math.pi * r**2
    v = rng.standard_normal((r.shape[0], 2)) * np.sqrt(kt / m)[:, None]
    v -= (m[:, None] * v).sum(axis=0) / m.sum()
    v *= math.sqrt(kt * r.shape[0] / (0.5 * float(np.sum(m[:, None] * v * v))))
    return v


def _event_run(x, v, r, b, *, s_ref, gamma, s_end=1.0, collisions=0, max_events=10**12, sync_every=None,
               kt_target=0.0, z_cap=np.inf, stats=None):
    """Run :func:`_ed_run` in place on wrapped positions ``x`` (N, 2) and velocities ``v`` (N, 2), masses pi r^2;
    returns (status, stats). The positions come back wrapped into the box."""
    if not 0.0 < s_ref <= 1.0 or not s_ref <= s_end <= 1.0:
        raise ValueError("the scale must stay in (0, 1]: the cells are sized for the final radii")
    for a in range(2):
        x[:, a] -= b[a] * np.floor(x[:, a] / b[a])
        x[x[:, a] >= b[a], a] -= b[a]
    cells = _Cells(x, r, b)
    m = math.pi * r**2
    if stats is None:
        stats = np.zeros(EV_SIZE)
    if sync_every is None:
        sync_every = 5 * r.shape[0]
    status = _ed_run(x, v, m, r, b, float(s_ref), float(gamma), float(s_end), *cells.args(), int(collisions),
                     int(max_events), int(sync_every), float(kt_target), float(z_cap), stats)
    for a in range(2):
        x[:, a] -= b[a] * np.floor(x[:, a] / b[a])
        x[x[:, a] >= b[a], a] -= b[a]
    return status, stats


def grow_event_driven(radii, box, phi0: float, rng, *, gamma: float = EVENT_GROWTH_RATE, phi_start: float = 0.4,
                      final_collisions_per_disc: float = 20.0, max_events_per_disc: float = 2e5,
                      z_cap: float = 1e6) -> tuple[np.ndarray, np.ndarray, dict]:
    """Grow hard polydisperse discs to packing fraction ``phi0`` by Lubachevsky-Stillinger event-driven growth.

    Parameters
    ----------
    radii : (N,) float array
        The final radii (length units, D0 = 1), as :func:`grow_hard_discs`; returned unchanged.
    box : (2,) float array
        Periodic lengths (Lx, Ly), made from phi0: ``pi sum(r^2) / (Lx Ly) == phi0`` to 1e-12 relative, as
        :func:`grow_hard_discs`.
    phi0 : float
        Target packing fraction, in (0, 0.9069).
    rng : numpy.random.Generator or int
        The stream the centres, the Monte Carlo seed and the velocities are drawn from (a seed for
        ``default_rng`` if an int).
    gamma : float
        Growth rate ``ds/dt`` of the common scale of the radii (``r_i(t) = s(t) r_i``), in units of D0 per unit
        time (masses pi r_i^2, kT = 1, so thermal speeds are ~1 D0 per unit time): the knob that sets how close
        to its own jamming density the final state lies (slower: denser-jamming states); default
        ``EVENT_GROWTH_RATE`` (measured: the phi0 = 0.84 state on the verge of jamming).
    phi_start : float
        Packing fraction of the random start (its overlaps removed by local projection); phi0 if that is lower.
    final_collisions_per_disc : float
        Collisions per disc of the equilibration at phi0 without growth after s reached 1.
    max_events_per_disc : float
        Event budget of the growth (events per disc).
    z_cap : float
        The growth stops (phi0 unreachable) when the reduced pressure of a window of 5 N collisions exceeds this.

    Returns
    -------
    positions : ndarray (N, 2)
        In [0, Lx) x [0, Ly), stopped between two events (no pair at contact).
    radii : ndarray (N,)
        A copy of ``radii``.
    info : dict
        ``method``, ``gamma``, ``phi_start``, ``phi0``, ``n_grains``, ``events``, ``events_per_disc``,
        ``collisions``, ``collisions_per_disc`` (growth + equilibration), ``growth_events``, ``time`` (growth
        time, units above), ``growth_z_max`` (largest window pressure during the growth), ``pressure_z``
        (collision-virial Z of the equilibration at phi0), ``min_gap`` (D0), ``min_gap_relative``, ``overlaps``
        (0), ``overlap_eps``, ``projection_pops``, ``wall_s``.

    Raises
    ------
    ValueError
        Bad input, or phi0 not reached (pressure above ``z_cap`` or event budget spent), naming the phi reached.
    """
    t0 = time.perf_counter()
    phi0, r, b = _check_growth_input(radii, box, phi0)
    gamma = float(gamma)
    if not (0.0 < gamma <= 0.1):
        raise ValueError(f"growth rate gamma must be in (0, 0.1] (D0 per unit time); got {gamma!r}")
    phi_start = float(phi_start)
    if not (0.0 < phi_start < 0.9):
        raise ValueError(f"phi_start must be in (0, 0.9); got {phi_start!r}")
    n = r.shape[0]
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(rng)
    x = np.column_stack([rng.uniform(0.0, b[0], n), rng.uniform(0.0, b[1], n)])
    _as_state(x, r, b)
    state = _seed_state(rng)
    cells = _Cells(x, r, b)
    s0 = math.sqrt(min(phi_start, phi0) / phi0)
    status, pops0 = _resolve(x, r, s0, b, *cells.args(), state, 0.05, 10_000)
    if status != RESOLVE_DONE:
        raise ValueError(f"could not remove the overlaps of the random start at phi_start = {phi_start}")
    v = _thermal_velocities(r, rng)
    stats = np.zeros(EV_SIZE)
    if s0 < 1.0:
        status, stats = _event_run(x, v, r, b, s_ref=s0, gamma=gamma, s_end=1.0,
                                   max_events=int(max_events_per_disc * n), kt_target=1.0, z_cap=z_cap, stats=stats)
        if status != RUN_DONE:
            why = {RUN_PRESSURE: f"the pressure exceeded Z = {z_cap:.3g} (the discs jam)",
                   RUN_BUDGET: f"the event budget ({max_events_per_disc:.3g} per disc) is spent",
                   RUN_OVERFLOW: "a cell overflowed"}[status]
            raise ValueError(f"hard discs could not be grown to phi0 = {phi0} at gamma = {gamma}: stopped at phi = "
                             f"{phi0 * stats[EV_SCALE]**2:.5f} after {stats[EV_EVENTS] / n:.4g} events per disc; "
                             f"{why}. Use a "
                             "lower phi0 or a slower growth")
    growth = stats.copy()
    v *= math.sqrt(n / (0.5 * float(np.sum(math.pi * r[:, None] ** 2 * v * v))))  # kT = 1 again
    ke = 0.5 * float(np.sum(math.pi * r[:, None] ** 2 * v * v))
    eq = np.zeros(EV_SIZE)
    _event_run(x, v, r, b, s_ref=1.0, gamma=0.0, collisions=int(final_collisions_per_disc * n), stats=eq)
    z = 1.0 + eq[EV_VIRIAL] / (2.0 * eq[EV_ELAPSED] * ke) if eq[EV_ELAPSED] > 0 else float("nan")
    cells = _Cells(x, r, b)
    _, gmin, xmin, nover = _gap_scan(x, r, 1.0, b, cells.ncx, cells.ncy, cells.members, cells.count, 0.05, 1,
                                     OVERLAP_EPS)
    if nover != 0 or not xmin > 0:
        raise RuntimeError(f"internal error: the grown state has {nover} overlaps (min relative gap {xmin})")
    events = growth[EV_EVENTS] + eq[EV_EVENTS]
    colls = growth[EV_COLLISIONS] + eq[EV_COLLISIONS]
    info = {"method": "event-driven-growth", "gamma": gamma, "phi_start": min(phi_start, phi0), "phi0": phi0,
            "n_grains": n, "events": int(events), "events_per_disc": float(events / n), "collisions": int(colls),
            "collisions_per_disc": float(colls / n), "growth_events": int(growth[EV_EVENTS]),
            "growth_events_per_disc": float(growth[EV_EVENTS] / n), "time": float(growth[EV_ELAPSED]),
            "growth_z_max": float(growth[EV_Z_MAX]), "pressure_z": float(z),
            "min_gap": float(gmin), "min_gap_relative": float(xmin), "overlaps": int(nover),
            "overlap_eps": OVERLAP_EPS, "projection_pops": int(pops0), "wall_s": time.perf_counter() - t0}
    return x, r.copy(), info


def event_pressure(positions, radii, box, rng, *, collisions_per_disc: float = 200.0,
                   equilibration_per_disc: float = 50.0, blocks: int = 10) -> dict:
    """Reduced pressure of hard discs at fixed phi by event-driven molecular dynamics (NVE, masses pi r^2,
    kT = 1), from the collision virial, with a block-average error.

    In two dimensions ``P A = K + (1 / (2 t)) sum_c sigma_c J_c`` (virial theorem, time average over t; K the
    kinetic energy, each collision c an impulse of size ``J_c = 2 m_red |u_n|`` along the line of centres at
    distance ``sigma_c``), so with ``N kT = K``: ``Z = P A / (N kT) = 1 + sum_c sigma_c J_c / (2 t K)``.
    Returns ``z`` (mean of the blocks), ``z_err`` (their standard error), ``z_blocks``, ``collisions``,
    ``positions``.

    Parameters
    ----------
    positions : (N, 2) float array
        The start state's disc centres, no pair overlapping (length units, D0 = 1); wrapped into the box (a copy:
        the input is not changed).
    radii : (N,) float array
        Disc radii (length units, > 0).
    box : (2,) float array
        The periodic lengths (Lx, Ly) (length units).
    rng : numpy.random.Generator or int
        The stream the thermal velocities are drawn from (a seed for ``default_rng`` if an int).
    collisions_per_disc : float
        Collisions per disc of the measurement, shared out over the blocks.
    equilibration_per_disc : float
        Collisions per disc run first, not measured.
    blocks : int
        Number of blocks of the block average (>= 2).

    Returns
    -------
    dict
        ``z`` (float), ``z_err`` (float), ``z_blocks`` ((blocks,) float array, the blocks' Z), ``collisions``
        (int, the collisions measured) and ``positions`` ((N, 2) float array, the final state).

    Raises
    ------
    ValueError
        The start state has overlaps, ``blocks < 2``, or bad positions, radii or box.
    """
    x, r, b = _as_state(positions, radii, box)
    if count_overlaps(x, r, b) != 0:
        raise ValueError("the start state has overlaps")
    if blocks < 2:
        raise ValueError("need at least 2 blocks")
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(rng)
    n = r.shape[0]
    v = _thermal_velocities(r, rng)
    ke = 0.5 * float(np.sum(math.pi * r[:, None] ** 2 * v * v))
    _event_run(x, v, r, b, s_ref=1.0, gamma=0.0, collisions=int(equilibration_per_disc * n))
    per = int(collisions_per_disc * n / blocks)
    zs = []
    for _ in range(blocks):
        st = np.zeros(EV_SIZE)
        _event_run(x, v, r, b, s_ref=1.0, gamma=0.0, collisions=per, stats=st)
        zs.append(1.0 + st[EV_VIRIAL] / (2.0 * st[EV_ELAPSED] * ke))
    zs = np.array(zs)
    return {"z": float(zs.mean()), "z_err": float(zs.std(ddof=1) / math.sqrt(blocks)), "z_blocks": zs,
            "collisions": per * blocks, "positions": x}


def equilibrium_pressure(positions, radii, box, rng, *, sweeps: int = 4000, equilibration: int = 1000,
                         blocks: int = 20, nbins: int = 20) -> dict:
    """Reduced pressure of hard discs at fixed phi by equilibrium Monte Carlo (NVT), with a block-average error.

    ``equilibration`` sweeps with the step adapted to acceptance 0.3, then ``sweeps`` sweeps at a fixed step (so
    detailed balance holds), a gap histogram every sweep, ``blocks`` block histograms; Z of each block by
    :func:`contact_pressure`'s fit (window ``min(0.1, 1/(2 Z))`` from a pilot estimate at the end of the
    equilibration). Returns ``z`` (mean of the blocks), ``z_err`` (their standard error), ``z_blocks``,
    ``acceptance``, ``xmax``, ``positions`` (the final state).

    Parameters
    ----------
    positions : (N, 2) float array
        The start state's disc centres, no pair overlapping (length units, D0 = 1); wrapped into the box (a copy:
        the input is not changed).
    radii : (N,) float array
        Disc radii (length units, > 0).
    box : (2,) float array
        The periodic lengths (Lx, Ly) (length units).
    rng : numpy.random.Generator or int
        The stream the Monte Carlo seed is drawn from (a seed for ``default_rng`` if an int).
    sweeps : int
        Measured sweeps at the fixed step (>= ``blocks``; ``sweeps // blocks`` per block).
    equilibration : int
        Sweeps first, the step adapted, not measured.
    blocks : int
        Number of blocks of the block average (>= 2).
    nbins : int
        Bins of each block's gap histogram on [0, xmax).

    Returns
    -------
    dict
        ``z`` (float), ``z_err`` (float), ``z_blocks`` ((blocks,) float array), ``acceptance`` (float, accepted /
        attempted trials), ``xmax`` (float, the gap window), ``delta`` (float, the step, length units) and
        ``positions`` ((N, 2) float array, the final state).

    Raises
    ------
    ValueError
        The start state has overlaps, fewer than 2 blocks or than one sweep per block, or bad positions, radii or
        box.
    """
    x, r, b = _as_state(positions, radii, box)
    if count_overlaps(x, r, b) != 0:
        raise ValueError("the start state has overlaps")
    if blocks < 2 or sweeps < blocks:
        raise ValueError("need at least 2 blocks and one sweep per block")
    state = _seed_state(rng)
    cells = _Cells(x, r, b)
    delta = 0.1 * float(np.median(r))
    _, delta, ok = _mc_sweeps(x, r, 1.0, b, *cells.args(), state, delta, int(equilibration), True)
    z_pilot = contact_pressure(x, r, b)
    xmax = min(_XMAX_CAP, 0.5 / z_pilot) if math.isfinite(z_pilot) else _XMAX_CAP
    per = sweeps // blocks
    zs = []
    acc = 0
    for _ in range(blocks):
        h = np.zeros(nbins, dtype=np.int64)
        for _ in range(per):
            a, delta, ok = _mc_sweeps(x, r, 1.0, b, *cells.args(), state, delta, 1, False)
            acc += a
            h += _gap_scan(x, r, 1.0, b, cells.ncx, cells.ncy, cells.members, cells.count, xmax, nbins, OVERLAP_EPS)[0]
        zs.append(_fit_contact(h, xmax, r.shape[0] * per))
    zs = np.array(zs)
    return {"z": float(zs.mean()), "z_err": float(zs.std(ddof=1) / math.sqrt(blocks)), "z_blocks": zs,
            "acceptance": acc / (r.shape[0] * per * blocks), "xmax": xmax, "delta": float(delta), "positions": x}


def jamming_density(positions, radii, box, *, dphi: float = 1e-3, tol: float = 2e-5, energy_tol: float = 1e-12,
                    max_iter: int = 200_000, overlap_tol: float = 1e-9) -> tuple[float, dict]:
    """Frictionless jamming density of a state: compress it with soft harmonic discs until it jams.

    Repeated affine compressions (all radii scaled by ``sqrt(phi'/phi)``, the box fixed, so phi rises by
    ``dphi``), each followed by FIRE minimisation of the harmonic overlap energy (kn = 1, :func:`quadrons.dem.
    minimize.fire_relax`) from the last unjammed minimum; the state is jammed when the minimised energy per grain
    exceeds ``energy_tol`` (kn D0^2). The first jammed step is then bracketed by bisection to ``tol`` in phi.

    Parameters
    ----------
    positions : (N, 2) float array
        Disc centres (length units, D0 = 1); wrapped into the box (a copy: the input is not changed).
    radii : (N,) float array
        Disc radii (length units, > 0).
    box : (2,) float array
        The periodic lengths (Lx, Ly) (length units).
    dphi : float
        Step in phi of the compressions before the bisection.
    tol : float
        Width in phi of the final bracket.
    energy_tol : float
        A minimised energy per grain above this (kn D0^2) counts as jammed.
    max_iter : int
        FIRE iteration budget of each minimisation.
    overlap_tol : float
        A minimisation stops once the largest overlap is below this (length units): an unjammed minimum.

    Returns
    -------
    phi_j : float
        Midpoint of the final bracket (unjammed below, jammed above).
    info : dict
        ``phi_lo``, ``phi_hi``, ``relaxations``, ``fire_iterations``, ``energy_hi`` (per grain at phi_hi),
        ``wall_s``.

    Raises
    ------
    ValueError
        The state is already jammed at its own phi, or no jamming is found below hexagonal close packing.
    """
    t0 = time.perf_counter()
    x, r, b = _as_state(positions, radii, box)
    n = r.shape[0]
    area = float(b[0] * b[1])
    phi_base = math.pi * float(np.sum(r**2)) / area
    iters = 0
    relax = 0

    def relaxed(x_from, phi):
        nonlocal iters, relax
        rr = r * math.sqrt(phi / phi_base)
        xo, inf = fire_relax(x_from, rr, b, overlap_tol=overlap_tol, force_tol=1e-9, max_iter=max_iter)
        iters += inf["iterations"]
        relax += 1
        return xo, inf["energy"] / n

    x_lo, e = relaxed(x, phi_base)
    if e > energy_tol:
        raise ValueError(f"the state is already jammed at phi = {phi_base:.5f} (energy per grain {e:.3g})")
    lo = phi_base
    while True:
        hi = lo + dphi
        if hi >= 0.9069:
            raise ValueError("no jamming below hexagonal close packing")
        x_hi, e_hi = relaxed(x_lo, hi)
        if e_hi > energy_tol:
            break
        lo, x_lo = hi, x_hi
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        x_mid, e_mid = relaxed(x_lo, mid)
        if e_mid > energy_tol:
            hi, e_hi = mid, e_mid
        else:
            lo, x_lo = mid, x_mid
    return 0.5 * (lo + hi), {"phi_lo": lo, "phi_hi": hi, "relaxations": relax, "fire_iterations": iters,
                             "energy_hi": e_hi, "wall_s": time.perf_counter() - t0}
