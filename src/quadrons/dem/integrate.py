"""Time integration: velocity Verlet for translation and rotation, fused with the servo, the Verlet-list upkeep
and the damping, in one compiled loop over a chunk of steps.

One step (``dt``):

1. half kick ``v += dt/2 (F/m - gamma_g v)``, ``w += dt/2 (tau/I - gamma_g w)``;
2. box strain rate ``edot`` from the current stress (the servo of :mod:`quadrons.dem.box`; zero if off);
3. drift ``x <- (x + v dt)(1 + edot dt)``, ``L <- L (1 + edot dt)``, wrap;
4. rebuild the Verlet list if needed, carrying the per-pair history;
5. contact forces at the new positions with the half-step velocities (dashpots, tangential increments);
6. second half kick;
7. optionally FIRE velocity control (Bitzek et al., PRL 97, 170201, 2006) on the generalised velocity (v, w):
   with power ``P = F.v + tau.w > 0`` mix ``v <- (1 - alpha) v + alpha |v| F/|F|`` (likewise ``w``), and after
   ``n_min`` positive steps shrink ``alpha``; with ``P <= 0`` freeze all velocities and reset ``alpha``.
   The time step stays fixed (the tangential springs integrate real displacements).

``gamma_g`` is a weak global viscous drag on the peculiar (non-affine) velocities, in 1/time.

**Relaxation damping** (``prm[PRM.RELAX] = alpha > 0``; off by default): Cundall's local non-viscous damping
(Cundall & Strack 1979; the "local damping" of PFC) on the grains that carry contacts, in place of the drag: each
half kick uses ``a - alpha |a| sgn(v)`` componentwise (likewise for the spin), with ``a = F/m`` and no ``gamma_g``
term, while a grain with no contact force (net force and torque exactly zero) keeps the drag ``-gamma_g v`` (the
local damping of a force-free grain is zero, so a rattler would otherwise never stop). The damping opposes the motion
with a fixed fraction of the out-of-balance force, whatever the speed: a cluster pushed by a small residual force
is not slowed to the creeping terminal speed F/(m gamma_g) of a drag, and an oscillation loses the same fraction of
its energy per cycle at any frequency. The protocol switches it on once the compaction is over
(:mod:`quadrons.dem.protocol`, ``relax_damping``).

How the loop is laid out:

- Without FIRE, step 6 of one step and steps 1-3 of the next touch each grain once, in one pass (the servo needs only
  the stress, known once the forces are); the arithmetic per grain is the same as in separate passes.
- The forces come from the grain blocks of :func:`quadrons.dem.forces.block_forces`, in parallel; the shares of
  the cross pairs are added inside that grain pass. Grain passes run in fixed blocks of :data:`GRAIN_BLOCK`;
  maxima are taken per block and then over blocks (exact in any order). So every number is the same, bit for bit,
  for any ``numba.set_num_threads`` (tested).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ._jit import parallel_and_serial, renamed, slot_class
from .box import servo_strain_rates
from .forces import (
    BSUM_WIDTH,
    CROSS_WIDTH,
    FORCE_BLOCK,
    add_cross_share,
    block_forces,
    block_forces_serial,
    cross_index,
    pair_masses,
    reduce_blocks,
)
from .neighbours import build_pairs, transfer_history

__all__ = ["run_chunk", "PRM", "STAT", "FIRE", "GRAIN_BLOCK"]

# The slots of the small vectors of :func:`run_chunk`, each list defined once, as module-level ints: numba reads
# those as compile-time constants. The classes PRM, FIRE and STAT are made from them (:func:`slot_class`) for the
# Python side. (An IntEnum member indexes as fast, the same machine code, but numba takes none where an int is
# needed, e.g. ``np.zeros(STAT.SIZE)``, and a class of slots also carries SIZE and LATER_DEFAULTS.)

#: Slots of the float parameter vector ``prm`` (see :class:`PRM`); ``PRM_SIZE`` is its length.
(PRM_KN, PRM_KT, PRM_MU, PRM_GAMMA_N, PRM_DT, PRM_SKIN, PRM_SIGMA_C, PRM_EDOT_MAX, PRM_GAMMA_G, PRM_FIRE_ON,
 PRM_SERVO_ON, PRM_FIRE_ALPHA0, PRM_FIRE_FALPHA, PRM_FIRE_NMIN, PRM_SERVO_GAIN, PRM_RELAX, PRM_SERVO_GAIN_DEV,
 PRM_SIZE) = range(18)
#: Slots of the FIRE state vector ``fire``: alpha, positive-step count, total resets; ``FIRE_SIZE`` its length.
FIRE_ALPHA, FIRE_NPOS, FIRE_RESETS, FIRE_SIZE = range(4)
#: Slots of the statistics vector returned by :func:`run_chunk` (see :class:`STAT`); ``STAT_SIZE`` its length.
(STAT_MAX_STEP_DISP, STAT_MAX_DFORCE, STAT_REBUILDS, STAT_N_CONTACTS, STAT_SUM_FORCE, STAT_ENERGY, STAT_MAX_OVERLAP,
 STAT_KINETIC, STAT_N_SLIDING, STAT_MAX_DFORCE_REL, STAT_SIZE) = range(11)
#: Columns of the per-block maxima ``gstat`` of the grain passes: the largest squared step displacement, the
#: largest squared displacement since the last Verlet build; ``_GSTAT_WIDTH`` columns.
_GSTAT_STEP, _GSTAT_BUILD, _GSTAT_WIDTH = range(3)

PRM = slot_class(
    "PRM", "PRM_", globals(),
    """Indices into the float parameter vector ``prm`` of :func:`run_chunk` (the ints ``PRM_*``), and ``SIZE``.

    ``LATER_DEFAULTS`` holds the values of the slots added after a state was first saved (dem-5: ``RELAX``,
    ``SERVO_GAIN_DEV``), for a checkpoint whose ``prm`` is shorter: each is the value that leaves the dynamics as
    they were.""",
    LATER_DEFAULTS={PRM_RELAX: 0.0, PRM_SERVO_GAIN_DEV: 0.0})
FIRE = slot_class(
    "FIRE", "FIRE_", globals(),
    "Indices into the FIRE state vector (alpha, positive-step count, total resets; the ints ``FIRE_*``), and "
    "``SIZE``.")
STAT = slot_class(
    "STAT", "STAT_", globals(),
    "Indices into the statistics vector returned by :func:`run_chunk` (over the chunk's steps; the ints "
    "``STAT_*``), and ``SIZE``.")


@njit(cache=True, inline="always", error_model="numpy")
def _into_box(xa, length):
    """A coordinate moved by one drift, wrapped back into [0, length) (no division when it stayed inside)."""
    if xa < 0.0 or xa >= length:
        xa -= length * math.floor(xa / length)
        if xa >= length:  # floor round-off at the upper edge
            xa -= length
    return xa


@njit(cache=True, error_model="numpy")
def _block_maxima(gstat):
    """Largest entries of the two columns of the per-block maxima ``gstat`` (exact in any order)."""
    m1 = 0.0
    m2 = 0.0
    for b in range(gstat.shape[0]):
        if gstat[b, _GSTAT_STEP] > m1:
            m1 = gstat[b, _GSTAT_STEP]
        if gstat[b, _GSTAT_BUILD] > m2:
            m2 = gstat[b, _GSTAT_BUILD]
    return m1, m2


@njit(cache=True, inline="always", error_model="numpy")
def _servo(stress, servo_on, sigma_c, edot_max, gain, gain_dev, dt, box, edot):
    """Step 2 of a step: the box strain rates from the stress, and the drift's growth of the box.

    Parameters
    ----------
    stress : ndarray, shape (4,)
        The contact stress (xx, xy, yx, yy; force / length) at the current positions.
    servo_on : bool
        Whether the servo drives the box; without it the box stays fixed (``edot = 0``).
    sigma_c, edot_max, gain, gain_dev : float
        The servo's target stress (force / length), largest rate (1/time) and gains (dimensionless); see
        :func:`quadrons.dem.box.servo_strain_rates`.
    dt : float
        The time step.
    box : ndarray, shape (2,)
        The box lengths (read only).
    edot : ndarray, shape (2,)
        Receives the box strain rates (1/time).

    Returns
    -------
    gx, gy : float
        The growth factors ``1 + edot dt`` of the drift (dimensionless).
    lx, ly : float
        The box lengths after the drift, ``box * (gx, gy)``.
    """
    if servo_on:
        servo_strain_rates(stress, sigma_c, edot_max, gain, gain_dev, edot)
    else:
        edot[0] = 0.0
        edot[1] = 0.0
    gx = 1.0 + edot[0] * dt
    gy = 1.0 + edot[1] * dt
    return gx, gy, box[0] * gx, box[1] * gy


#: Grains per block of the parallel grain pass. Small enough for an even split over a few threads (numba hands each
#: thread an equal run of blocks: 4,096 left one thread 3 of the 5 blocks at N = 20,000). Only the per-block maxima
#: depend on it, and a maximum is exact in any order: the results never depend on it nor on the thread count.
GRAIN_BLOCK = 512


@njit(cache=True, inline="always", error_model="numpy")
def _local_kick(vc, a, g, alpha, hdt):
    """Half kick of one velocity component ``vc`` with acceleration ``a``, drag ``g`` and Cundall's local damping
    ``alpha`` (``a - alpha |a| sgn(vc)``; sgn 0 = 0)."""
    d = alpha * abs(a)
    if vc > 0.0:
        a -= d
    elif vc < 0.0:
        a += d
    return vc + hdt * (a - g * vc)


def _grains(gather, kick2, drift, x, v, w, f, tq, dsp, inv_m, inv_i, hdt, gamma_g, dt, gx, gy, lx, ly,
            cross_start, cross_slots, cross, gstat, alpha):
    """One pass over the grains, blocks of :data:`GRAIN_BLOCK` in parallel: add the cross pairs' shares to each
    grain's force (``gather``; see :mod:`quadrons.dem.forces`), second half kick (``kick2``), then (``drift``) the
    next step's first half kick and drift.

    With ``alpha > 0`` the kicks use the relaxation damping (module docstring) instead of the drag alone.

    Returns the largest squared step displacement and the largest squared displacement since the last Verlet
    build (zeros without ``drift``). The body is written out rather than calling one per-grain helper: numba
    compiles a helper with this many array arguments into a loop some 25 times slower (small helpers with few
    arguments, such as :func:`_into_box` and :func:`quadrons.dem.forces.add_cross_share`, are inlined well).
    """
    n = x.shape[0]
    nb = gstat.shape[0]
    for b in prange(nb):
        m1 = 0.0
        m2 = 0.0
        for i in range(b * GRAIN_BLOCK, min((b + 1) * GRAIN_BLOCK, n)):
            if gather:
                add_cross_share(i, f, tq, cross_start, cross_slots, cross)
            im = inv_m[i]
            if alpha > 0.0:
                g = gamma_g if (f[i, 0] == 0.0 and f[i, 1] == 0.0 and tq[i] == 0.0) else 0.0
                for _ in range(int(kick2) + int(drift)):
                    v[i, 0] = _local_kick(v[i, 0], f[i, 0] * im, g, alpha, hdt)
                    v[i, 1] = _local_kick(v[i, 1], f[i, 1] * im, g, alpha, hdt)
                    w[i] = _local_kick(w[i], tq[i] * inv_i[i], g, alpha, hdt)
            else:
                if kick2:
                    v[i, 0] += hdt * (f[i, 0] * im - gamma_g * v[i, 0])
                    v[i, 1] += hdt * (f[i, 1] * im - gamma_g * v[i, 1])
                    w[i] += hdt * (tq[i] * inv_i[i] - gamma_g * w[i])
                if drift:
                    v[i, 0] += hdt * (f[i, 0] * im - gamma_g * v[i, 0])
                    v[i, 1] += hdt * (f[i, 1] * im - gamma_g * v[i, 1])
                    w[i] += hdt * (tq[i] * inv_i[i] - gamma_g * w[i])
            if drift:
                ddx = v[i, 0] * dt
                ddy = v[i, 1] * dt
                xa = (x[i, 0] + ddx) * gx
                ya = (x[i, 1] + ddy) * gy
                xa = _into_box(xa, lx)
                ya = _into_box(ya, ly)
                x[i, 0] = xa
                x[i, 1] = ya
                da = (dsp[i, 0] + ddx) * gx
                db = (dsp[i, 1] + ddy) * gy
                dsp[i, 0] = da
                dsp[i, 1] = db
                s2 = ddx * ddx + ddy * ddy
                if s2 > m1:
                    m1 = s2
                d2 = da * da + db * db
                if d2 > m2:
                    m2 = d2
        gstat[b, _GSTAT_STEP] = m1
        gstat[b, _GSTAT_BUILD] = m2
    return _block_maxima(gstat)


#: Compile-time switch of :func:`_fused`: False in the common pass, True in its relaxation-damping twin.
_RELAX_PASS = False


def _fused(x, v, w, f, tq, dsp, inv_m, inv_i, hdt, gamma_g, dt, gx, gy, lx, ly, cross_start, cross_slots, cross,
           gstat, alpha):
    """The common grain pass of a step: :func:`_grains` with every flag on, written without flags (twice as fast:
    LLVM keeps the flags' branches inside the loop). Same arithmetic in the same order, so the same bits.

    Compiled twice (:func:`quadrons.dem._jit.renamed`): ``_fused`` ignores ``alpha``; ``_fused_relax`` (the
    compile-time constant ``_RELAX_PASS``) kicks with the relaxation damping ``alpha`` (module docstring) through
    :func:`_local_kick`. The constant removes the other branch, so the common pass keeps its code and speed."""
    n = x.shape[0]
    nb = gstat.shape[0]
    for b in prange(nb):
        m1 = 0.0
        m2 = 0.0
        for i in range(b * GRAIN_BLOCK, min((b + 1) * GRAIN_BLOCK, n)):
            add_cross_share(i, f, tq, cross_start, cross_slots, cross)
            im = inv_m[i]
            ax = f[i, 0] * im
            ay = f[i, 1] * im
            aw = tq[i] * inv_i[i]
            v0 = v[i, 0]
            v1 = v[i, 1]
            wi = w[i]
            if _RELAX_PASS:  # a compile-time constant
                g = gamma_g if (ax == 0.0 and ay == 0.0 and aw == 0.0) else 0.0
                v0 = _local_kick(v0, ax, g, alpha, hdt)  # second half kick of this step
                v1 = _local_kick(v1, ay, g, alpha, hdt)
                wi = _local_kick(wi, aw, g, alpha, hdt)
                v0 = _local_kick(v0, ax, g, alpha, hdt)  # first half kick of the next
                v1 = _local_kick(v1, ay, g, alpha, hdt)
                wi = _local_kick(wi, aw, g, alpha, hdt)
            else:
                v0 += hdt * (ax - gamma_g * v0)  # second half kick of this step
                v1 += hdt * (ay - gamma_g * v1)
                wi += hdt * (aw - gamma_g * wi)
                v0 += hdt * (ax - gamma_g * v0)  # first half kick of the next
                v1 += hdt * (ay - gamma_g * v1)
                wi += hdt * (aw - gamma_g * wi)
            v[i, 0] = v0
            v[i, 1] = v1
            w[i] = wi
            ddx = v0 * dt
            ddy = v1 * dt
            xa = (x[i, 0] + ddx) * gx
            ya = (x[i, 1] + ddy) * gy
            xa = _into_box(xa, lx)
            ya = _into_box(ya, ly)
            x[i, 0] = xa
            x[i, 1] = ya
            da = (dsp[i, 0] + ddx) * gx
            db = (dsp[i, 1] + ddy) * gy
            dsp[i, 0] = da
            dsp[i, 1] = db
            s2 = ddx * ddx + ddy * ddy
            if s2 > m1:
                m1 = s2
            d2 = da * da + db * db
            if d2 > m2:
                m2 = d2
        gstat[b, _GSTAT_STEP] = m1
        gstat[b, _GSTAT_BUILD] = m2
    return _block_maxima(gstat)


_grains, _grains_serial = parallel_and_serial(_grains)
_fused_relax, _fused_relax_serial = parallel_and_serial(renamed(_fused, "relax", {"_RELAX_PASS": True}))
_fused, _fused_serial = parallel_and_serial(_fused)


@njit(cache=True, error_model="numpy")
def run_chunk(x, v, w, r, m, inertia, box, box_ref, pi, pj, hist, f, tq, stress, dsp, edot, prm, fire, nsteps,
              parallel):
    """Advance the state by ``nsteps`` steps in place.

    Arrays ``x, v, dsp, f`` are (N, 2); ``w, r, m, inertia, tq`` (N,); ``box, box_ref, edot`` (2,); ``stress`` (4,);
    ``hist`` (P, 4) aligned with the pair list ``pi, pj``. ``f, tq, stress`` must hold the forces of the current
    state on entry (they do on exit). The pair list may be rebuilt, so the (possibly new) ``pi, pj, hist`` are
    returned, with a statistics vector (see :class:`STAT`). ``max_dforce`` there is the largest per-step change of
    any contact force; ``MAX_DFORCE_REL`` divides each step's largest change by that step's mean contact force.
    ``parallel`` picks the multi-threaded kernels (on ``numba.get_num_threads()`` threads) or their serial twins
    (:mod:`quadrons.dem._jit`); the results are the same bits either way and for any number of threads.

    Parameters
    ----------
    x : (N, 2) float array
        Positions, wrapped into [0, Lx) x [0, Ly) (length units); updated in place.
    v : (N, 2) float array
        Peculiar (non-affine) velocities (length / time); updated in place.
    w : (N,) float array
        Angular velocities, counterclockwise positive (1/time); updated in place.
    r : (N,) float array
        Radii (length units).
    m : (N,) float array
        Masses (mass units).
    inertia : (N,) float array
        Moments of inertia (mass x length^2).
    box : (2,) float array
        The periodic lengths (Lx, Ly) (length units); updated in place when the servo moves the box.
    box_ref : (2,) float array
        The box lengths at the last Verlet build; updated in place at a rebuild.
    pi, pj : (P,) int64 arrays
        The Verlet list (:func:`quadrons.dem.neighbours.build_pairs`), grouped by ``pi`` in increasing order.
    hist : (P, HISTORY_WIDTH) float array
        The pairs' history rows (:mod:`quadrons.dem.neighbours`), aligned with ``pi, pj``; updated in place.
    f : (N, 2) float array
        The forces (force units) of the current state; updated in place.
    tq : (N,) float array
        The torques (force x length) of the current state; updated in place.
    stress : (STRESS_SIZE,) float array
        The contact stress (xx, xy, yx, yy) (force / length) of the current state; updated in place.
    dsp : (N, 2) float array
        Each grain's displacement since the last Verlet build (length units; carried along by the affine
        deformation, reset at a rebuild); updated in place.
    edot : (2,) float array
        Receives the box strain rates (1/time) of the servo (zero when it is off).
    prm : (PRM.SIZE,) float array
        The parameters, by slot (:class:`PRM`): stiffnesses, friction, dashpot, time step, skin, servo, drag,
        FIRE, relaxation damping.
    fire : (FIRE.SIZE,) float array
        The FIRE state (:class:`FIRE`: alpha, positive-step count, resets); updated in place when FIRE is on.
    nsteps : int
        Number of steps to take.
    parallel : bool
        Whether to run the multi-threaded kernels (True) or their serial twins (False): same bits.

    Returns
    -------
    pi, pj : (P',) int64 arrays
        The pair list at the end (a new one if the list was rebuilt).
    hist : (P', HISTORY_WIDTH) float array
        Its history rows.
    stats : (STAT.SIZE,) float array
        The chunk's statistics, by slot (:class:`STAT`): largest step displacement, largest force change (and
        relative to the mean contact force), rebuilds, and, at the last step, contacts, sum of the contact-force
        magnitudes, elastic and kinetic energy, largest overlap, sliding contacts.
    """
    n = x.shape[0]
    kn = prm[PRM_KN]
    kt = prm[PRM_KT]
    mu = prm[PRM_MU]
    gamma_n = prm[PRM_GAMMA_N]
    dt = prm[PRM_DT]
    skin = prm[PRM_SKIN]
    sigma_c = prm[PRM_SIGMA_C]
    edot_max = prm[PRM_EDOT_MAX]
    gamma_g = prm[PRM_GAMMA_G]
    fire_on = prm[PRM_FIRE_ON] != 0.0
    servo_on = prm[PRM_SERVO_ON] != 0.0
    alpha0 = prm[PRM_FIRE_ALPHA0]
    falpha = prm[PRM_FIRE_FALPHA]
    nmin = prm[PRM_FIRE_NMIN]
    servo_gain = prm[PRM_SERVO_GAIN]
    alpha = prm[PRM_RELAX]
    gain_dev = prm[PRM_SERVO_GAIN_DEV]
    cut = 2.0 * r.max() + skin
    hdt = 0.5 * dt
    inv_m = 1.0 / m
    inv_i = 1.0 / inertia
    stats = np.zeros(STAT_SIZE)
    max_step_disp2 = 0.0
    max_df = 0.0
    max_df_rel = 0.0
    rebuilds = 0
    n_contacts = 0
    sum_force = 0.0
    energy = 0.0
    max_overlap = 0.0
    n_sliding = 0
    gstat = np.zeros(((n + GRAIN_BLOCK - 1) // GRAIN_BLOCK, _GSTAT_WIDTH))
    cross_start, cross_slots, cross_base = cross_index(pi, pj, n)
    cross = np.empty((cross_start[n], CROSS_WIDTH))
    meff = pair_masses(m, pi, pj)
    bsum = np.empty(((n + FORCE_BLOCK - 1) // FORCE_BLOCK, BSUM_WIDTH))
    dsp_max2 = 0.0
    gx = 1.0  # the drift's growth factors and new box lengths, set by _servo before any drift
    gy = 1.0
    lx = box[0]
    ly = box[1]
    for s in range(nsteps):
        if s == 0 or fire_on:
            # 1.-3. half kick, servo, drift (otherwise done in the previous step's grain pass)
            gx, gy, lx, ly = _servo(stress, servo_on, sigma_c, edot_max, servo_gain, gain_dev, dt, box, edot)
            if parallel:
                s2, dsp_max2 = _grains(False, False, True, x, v, w, f, tq, dsp, inv_m, inv_i, hdt, gamma_g, dt, gx,
                                       gy, lx, ly, cross_start, cross_slots, cross, gstat, alpha)
            else:
                s2, dsp_max2 = _grains_serial(False, False, True, x, v, w, f, tq, dsp, inv_m, inv_i, hdt, gamma_g, dt,
                                              gx, gy, lx, ly, cross_start, cross_slots, cross, gstat, alpha)
            if s2 > max_step_disp2:
                max_step_disp2 = s2
            box[0] = lx
            box[1] = ly
        # 4. Verlet list upkeep: a listed separation shrinks at most by 2 max|dsp| plus the affine shrink
        shrink = 0.0
        for a in range(2):
            sa = 1.0 - box[a] / box_ref[a]
            if sa > shrink:
                shrink = sa
        if 2.0 * math.sqrt(dsp_max2) + shrink * cut > skin:
            npi, npj = build_pairs(x, r, box, skin)
            hist = transfer_history(pi, pj, hist, npi, npj, n)
            pi = npi
            pj = npj
            for i in range(n):
                dsp[i, 0] = 0.0
                dsp[i, 1] = 0.0
            box_ref[0] = box[0]
            box_ref[1] = box[1]
            rebuilds += 1
            cross_start, cross_slots, cross_base = cross_index(pi, pj, n)
            cross = np.empty((cross_start[n], CROSS_WIDTH))
            meff = pair_masses(m, pi, pj)
        # 5. forces (the cross pairs' shares are added in the grain pass below)
        if parallel:
            block_forces(x, v, w, r, box, edot, pi, pj, meff, hist, kn, kt, mu, gamma_n, dt, f, tq, cross,
                         cross_base, bsum)
        else:
            block_forces_serial(x, v, w, r, box, edot, pi, pj, meff, hist, kn, kt, mu, gamma_n, dt, f, tq, cross,
                                cross_base, bsum)
        n_contacts, sum_force, dfc, energy, max_overlap, n_sliding = reduce_blocks(bsum, box, stress)
        if dfc > max_df:
            max_df = dfc
        if n_contacts > 0 and sum_force > 0.0:
            rel = dfc / (sum_force / n_contacts)
            if rel > max_df_rel:
                max_df_rel = rel
        # 6. second half kick, fused with the next step's 1.-3. when FIRE is off
        nxt = (not fire_on) and s < nsteps - 1
        if nxt:  # (otherwise the grain pass below does not drift, and reads none of gx, gy, lx, ly)
            gx, gy, lx, ly = _servo(stress, servo_on, sigma_c, edot_max, servo_gain, gain_dev, dt, box, edot)
        if nxt and alpha > 0.0 and parallel:
            s2, dsp_max2 = _fused_relax(x, v, w, f, tq, dsp, inv_m, inv_i, hdt, gamma_g, dt, gx, gy, lx, ly,
                                        cross_start, cross_slots, cross, gstat, alpha)
        elif nxt and alpha > 0.0:
            s2, dsp_max2 = _fused_relax_serial(x, v, w, f, tq, dsp, inv_m, inv_i, hdt, gamma_g, dt, gx, gy, lx, ly,
                                               cross_start, cross_slots, cross, gstat, alpha)
        elif nxt and parallel:
            s2, dsp_max2 = _fused(x, v, w, f, tq, dsp, inv_m, inv_i, hdt, gamma_g, dt, gx, gy, lx, ly, cross_start,
                                  cross_slots, cross, gstat, alpha)
        elif nxt:
            s2, dsp_max2 = _fused_serial(x, v, w, f, tq, dsp, inv_m, inv_i, hdt, gamma_g, dt, gx, gy, lx, ly,
                                         cross_start, cross_slots, cross, gstat, alpha)
        elif parallel:
            s2, dsp_max2 = _grains(True, True, False, x, v, w, f, tq, dsp, inv_m, inv_i, hdt, gamma_g, dt, gx, gy,
                                   lx, ly, cross_start, cross_slots, cross, gstat, alpha)
        else:
            s2, dsp_max2 = _grains_serial(True, True, False, x, v, w, f, tq, dsp, inv_m, inv_i, hdt, gamma_g, dt, gx,
                                          gy, lx, ly, cross_start, cross_slots, cross, gstat, alpha)
        if nxt:
            if s2 > max_step_disp2:
                max_step_disp2 = s2
            box[0] = lx
            box[1] = ly
        # 7. FIRE velocity control
        if fire_on:
            power = 0.0
            vn2 = 0.0
            fn2 = 0.0
            wn2 = 0.0
            tn2 = 0.0
            for i in range(n):
                power += f[i, 0] * v[i, 0] + f[i, 1] * v[i, 1] + tq[i] * w[i]
                vn2 += v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1]
                fn2 += f[i, 0] * f[i, 0] + f[i, 1] * f[i, 1]
                wn2 += w[i] * w[i]
                tn2 += tq[i] * tq[i]
            if power > 0.0:
                a = fire[FIRE_ALPHA]
                cv = a * math.sqrt(vn2 / fn2) if fn2 > 0.0 else 0.0
                cw = a * math.sqrt(wn2 / tn2) if tn2 > 0.0 else 0.0
                for i in range(n):
                    v[i, 0] = (1.0 - a) * v[i, 0] + cv * f[i, 0]
                    v[i, 1] = (1.0 - a) * v[i, 1] + cv * f[i, 1]
                    w[i] = (1.0 - a) * w[i] + cw * tq[i]
                fire[FIRE_NPOS] += 1.0
                if fire[FIRE_NPOS] > nmin:
                    fire[FIRE_ALPHA] = a * falpha
            else:
                for i in range(n):
                    v[i, 0] = 0.0
                    v[i, 1] = 0.0
                    w[i] = 0.0
                fire[FIRE_ALPHA] = alpha0
                fire[FIRE_NPOS] = 0.0
                fire[FIRE_RESETS] += 1.0
    kin = 0.0
    for i in range(n):
        kin += 0.5 * m[i] * (v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1]) + 0.5 * inertia[i] * w[i] * w[i]
    stats[STAT_MAX_STEP_DISP] = math.sqrt(max_step_disp2)
    stats[STAT_MAX_DFORCE] = max_df
    stats[STAT_MAX_DFORCE_REL] = max_df_rel
    stats[STAT_REBUILDS] = rebuilds
    stats[STAT_N_CONTACTS] = n_contacts
    stats[STAT_SUM_FORCE] = sum_force
    stats[STAT_ENERGY] = energy
    stats[STAT_MAX_OVERLAP] = max_overlap
    stats[STAT_KINETIC] = kin
    stats[STAT_N_SLIDING] = n_sliding
    return pi, pj, hist, stats
