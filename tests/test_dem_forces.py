"""The contact law against analytic results: head-on collision, Coulomb stick-slip, periodic images."""

import math

import numpy as np
import pytest
from naive import plain_forces
from scipy.optimize import brentq

from quadrons.dem.forces import contact_forces
from quadrons.dem.simulation import Simulation, disc_masses


def _collide(x0, box, v0, gamma_n, dt):
    """Two equal discs (r = 0.5) approaching head-on along x with speeds +-v0; return the simulation history."""
    r = np.array([0.5, 0.5])
    sim = Simulation(x0, r, box, mu=0.5, gamma_n=gamma_n, dt=dt, velocities=np.array([[v0, 0.0], [-v0, 0.0]]))
    touching = []
    for _ in range(40000):
        sim.run(1)
        touching.append(sim.overlaps().size > 0)
        if len(touching) > 10 and touching[-2] and not touching[-1]:
            break
    return sim, np.array(touching)


def _analytic(v0, gamma_n, m_eff, kn=1.0):
    """Linear spring-dashpot with no tension: delta'' = -(kn delta + gamma m_eff delta')/m_eff, delta(0)=0,
    delta'(0)=2 v0. Force vanishes at t*, then the discs separate freely until delta = 0."""
    w0 = math.sqrt(kn / m_eff)
    beta = gamma_n / 2
    wd = math.sqrt(w0**2 - beta**2)
    u0 = 2 * v0

    def delta(t):
        return u0 / wd * math.exp(-beta * t) * math.sin(wd * t)

    def ddelta(t):
        return u0 / wd * math.exp(-beta * t) * (wd * math.cos(wd * t) - beta * math.sin(wd * t))

    def force(t):
        return w0**2 * delta(t) + gamma_n * ddelta(t)

    t_star = brentq(force, 0.5 * math.pi / wd, math.pi / wd)
    u_exit = ddelta(t_star)  # negative: separating
    t_contact = t_star + delta(t_star) / -u_exit
    return t_contact, -u_exit / u0


@pytest.mark.parametrize("gamma_n", [0.0, 0.5, 1.5])
def test_head_on_collision_matches_linear_spring_dashpot(gamma_n):
    """Bounds from the discretisation: the contact time is counted in whole steps, so it is off by at most a step
    at entry and one at exit, 2 dt / t_c = 1.8e-3 (hence rel 2e-3); the restitution by the force jumps the
    half-step kicks straddle at entry and exit (the dashpot's gamma_n m_eff v0, then the kink at separation),
    O(gamma_n dt) = 3e-3 x 1/4 at the largest gamma_n, plus Verlet's O((w dt)^2) = 8e-6 (measured 3e-7, 1.1e-4,
    7.3e-4 for gamma_n = 0, 0.5, 1.5; contact times within 2.5e-4, 1.6e-4, 7.4e-4). Two discs, no chaos: the
    bits differ between CPUs by round-off only."""
    v0 = 1e-3
    dt = 2e-3
    m, _ = disc_masses(np.array([0.5]))
    m_eff = m[0] / 2
    sim, touching = _collide(np.array([[4.0, 5.0], [5.0 + 2 * v0 * 0.5 * dt, 5.0]]), np.array([20.0, 20.0]), v0,
                             gamma_n, dt)
    t_contact_num = touching.sum() * dt
    e_num = (sim.v[1, 0] - sim.v[0, 0]) / (2 * v0)
    t_contact, e = _analytic(v0, gamma_n, m_eff)
    assert t_contact_num == pytest.approx(t_contact, rel=2e-3)
    assert e_num == pytest.approx(e, rel=2e-3)
    if gamma_n == 0.0:
        assert t_contact == pytest.approx(math.pi * math.sqrt(m_eff), rel=1e-12)
        assert e_num == pytest.approx(1.0, abs=1e-3)
    # momentum is conserved to round-off
    assert np.abs(sim.momentum()).max() < 1e-15


def test_collision_across_periodic_boundary_equals_interior():
    v0, dt, gamma_n = 1e-3, 2e-3, 0.5
    box = np.array([20.0, 20.0])
    gap = 2 * v0 * 0.5 * dt
    inner, _ = _collide(np.array([[9.5, 7.0], [10.5 + gap, 7.0]]), box, v0, gamma_n, dt)
    # the same pair, its centre of mass on the x = 0 boundary
    edge, _ = _collide(np.array([[19.5, 7.0], [0.5 + gap, 7.0]]), box, v0, gamma_n, dt)
    assert inner.step == edge.step
    np.testing.assert_allclose(edge.v, inner.v, rtol=0, atol=1e-15)
    sep_inner = inner.x[1, 0] - inner.x[0, 0]
    sep_edge = (edge.x[1, 0] - edge.x[0, 0]) % box[0]
    assert sep_edge == pytest.approx(sep_inner, abs=1e-12)


def _kernel_args(x, v, w, r, box, hist):
    m, _ = disc_masses(r)
    n = r.shape[0]
    return dict(x=x, v=v, w=w, r=r, m=m, box=box, edot=np.zeros(2), pi=np.array([0]), pj=np.array([1]), hist=hist,
                f=np.zeros((n, 2)), tq=np.zeros(n), stress=np.zeros(4))


def test_coulomb_stick_slip_threshold():
    """A pressed contact loaded tangentially at constant rate sticks (|Ft| = ks u) until |Ft| = mu Fn, then slips."""
    kn, kt, mu, dt = 1.0, 0.25, 0.3, 0.01
    delta = 1e-3
    r = np.array([0.5, 0.5])
    x = np.array([[5.0, 5.0], [6.0 - delta, 5.0]])
    vt = 1e-4  # grain 0 slides along +y relative to grain 1
    v = np.array([[0.0, vt], [0.0, 0.0]])
    w = np.zeros(2)
    hist = np.zeros((1, 4))
    a = _kernel_args(x, v, w, r, np.array([20.0, 20.0]), hist)
    fn = kn * delta
    slip_step = math.ceil(mu * fn / (kt * vt * dt))
    for k in range(1, slip_step + 50):
        contact_forces(a["x"], a["v"], a["w"], a["r"], a["m"], a["box"], a["edot"], a["pi"], a["pj"], hist, kn, kt,
                       mu, 0.0, dt, a["f"], a["tq"], a["stress"])
        ft = a["f"][0, 1]
        assert a["f"][0, 0] == pytest.approx(-fn, rel=1e-12)
        if k < slip_step:
            assert ft == pytest.approx(-kt * vt * dt * k, rel=1e-9)  # stick: opposes the sliding
        else:
            assert ft == pytest.approx(-mu * fn, rel=1e-12)  # slip: at the Coulomb limit
            assert math.hypot(*hist[0, :2]) == pytest.approx(mu * fn / kt, rel=1e-12)
        # torques: tau_i = a_i n x Ft, equal for both discs, and the pair is force-free in total
        assert a["f"][0] + a["f"][1] == pytest.approx(np.zeros(2), abs=1e-18)
    # reversing the motion unloads elastically at once (the rescaled spring is not stuck at the limit)
    a["v"][0, 1] = -vt
    contact_forces(a["x"], a["v"], a["w"], a["r"], a["m"], a["box"], a["edot"], a["pi"], a["pj"], hist, kn, kt, mu,
                   0.0, dt, a["f"], a["tq"], a["stress"])
    assert a["f"][0, 1] == pytest.approx(-mu * fn + kt * vt * dt, rel=1e-9)


def test_rolling_contact_gives_no_tangential_force():
    """Two discs spinning in opposite senses roll on each other: the contact points do not slide."""
    kn, kt, mu, dt = 1.0, 0.25, 0.5, 0.01
    delta = 1e-3
    r = np.array([0.5, 0.7])
    x = np.array([[5.0, 5.0], [5.0 + 1.2 - delta, 5.0]])
    ai, aj = r[0] - delta / 2, r[1] - delta / 2
    w = np.array([0.01 / ai, -0.01 / aj])  # contact-point velocities cancel
    hist = np.zeros((1, 4))
    a = _kernel_args(x, np.zeros((2, 2)), w, r, np.array([20.0, 20.0]), hist)
    for _ in range(10):
        contact_forces(a["x"], a["v"], a["w"], a["r"], a["m"], a["box"], a["edot"], a["pi"], a["pj"], hist, kn, kt,
                       mu, 0.0, dt, a["f"], a["tq"], a["stress"])
    assert abs(a["f"][0, 1]) < 1e-18
    # whereas co-rotation slides: force opposes and torques on both discs have the same sign (n x Ft)
    a["w"][:] = [0.01, 0.01]
    contact_forces(a["x"], a["v"], a["w"], a["r"], a["m"], a["box"], a["edot"], a["pi"], a["pj"], hist, kn, kt, mu,
                   0.0, dt, a["f"], a["tq"], a["stress"])
    assert a["f"][0, 1] < 0 and a["tq"][0] < 0 and a["tq"][1] < 0
    assert a["tq"][0] / a["tq"][1] == pytest.approx(ai / aj, rel=1e-12)


def test_stress_of_a_single_contact():
    """sigma = (1/A) f (x) l for one compressed contact along x: sigma_xx = Fn d / A, other components zero."""
    delta = 1e-3
    r = np.array([0.5, 0.5])
    x = np.array([[5.0, 5.0], [6.0 - delta, 5.0]])
    hist = np.zeros((1, 4))
    box = np.array([20.0, 10.0])
    a = _kernel_args(x, np.zeros((2, 2)), np.zeros(2), r, box, hist)
    contact_forces(a["x"], a["v"], a["w"], a["r"], a["m"], box, a["edot"], a["pi"], a["pj"], hist, 1.0, 0.25, 0.5,
                   0.0, 0.01, a["f"], a["tq"], a["stress"])
    np.testing.assert_allclose(a["stress"], [delta * (1 - delta) / 200.0, 0, 0, 0], atol=1e-20)


# --------------------------------------------------------------------------- the kernel against the plain law
def _random_state(n, phi, seed, coincident=False):
    """Discs at random in a periodic box, numbered cell by cell, with random velocities, spins and history."""
    from quadrons.dem.neighbours import build_pairs, spatial_order

    rng = np.random.default_rng(seed)
    r = 0.5 * np.exp(0.2 * rng.standard_normal(n))
    side = math.sqrt(math.pi * np.sum(r**2) / phi)
    box = np.array([side, 1.1 * side])
    x = rng.random((n, 2)) * box
    if coincident:
        x[1] = x[0]
    order = spatial_order(x, box, float(np.mean(2 * r)))
    x, r = x[order], r[order]
    pi, pj = build_pairs(x, r, box, 0.3)
    hist = np.zeros((pi.size, 4))
    hist[:, :2] = 1e-2 * rng.standard_normal((pi.size, 2)) * (rng.random((pi.size, 1)) < 0.7)
    hist[:, 2:] = 0.1 * rng.standard_normal((pi.size, 2))
    return dict(x=x, v=1e-2 * rng.standard_normal((n, 2)), w=1e-2 * rng.standard_normal(n), r=r,
                m=disc_masses(r)[0], box=box, pi=pi, pj=pj, hist=hist)


def _run_kernel(kernel, st, law, edot, calls):
    from quadrons.dem.forces import (
        BSUM_WIDTH,
        CROSS_WIDTH,
        FORCE_BLOCK,
        add_cross_forces_serial,
        cross_index,
        pair_masses,
    )

    n = st["r"].size
    start, slots, base = cross_index(st["pi"], st["pj"], n)
    hist = st["hist"].copy()
    f, tq = np.zeros((n, 2)), np.zeros(n)
    cross = np.full((start[n], CROSS_WIDTH), np.nan)
    bsum = np.zeros(((n + FORCE_BLOCK - 1) // FORCE_BLOCK, BSUM_WIDTH))
    meff = pair_masses(st["m"], st["pi"], st["pj"])
    for _ in range(calls):
        kernel(st["x"], st["v"], st["w"], st["r"], st["box"], edot, st["pi"], st["pj"], meff, hist, *law, f, tq,
               cross, base, bsum)
        add_cross_forces_serial(f, tq, start, slots, cross)
    return f, tq, hist, bsum


LAWS = [  # kn, kt, mu, gamma_n, dt: the paper's, frictionless, the minimiser's, stiff friction, ...
    (1.0, 0.25, 0.5, 0.5, 0.01), (1.0, 0.25, 0.0, 0.5, 0.01), (1.0, 0.0, 0.0, 0.0, 0.0), (1.0, 0.25, 10.0, 0.0, 0.02),
    (1.0, 0.25, 0.01, 0.5, 0.01), (2.0, 0.5, 1e-4, 1.0, 0.05)]


@pytest.mark.parametrize("phi, coincident", [(0.85, False), (1.3, True)])
def test_tiled_kernel_is_the_plain_law_bit_for_bit(phi, coincident):
    """One block (N <= FORCE_BLOCK): forces, torques, history, stress and every per-block figure equal a plain
    pair-by-pair loop bit for bit, for both compilations and through three successive evaluations (the history
    carries over); the states cover coincident centres, contacts not touching, zero springs, the minimiser's law
    (kt = mu = 0), and both ways of handling sliding contacts (a tile with more than 1/16 of its contacts sliding
    takes the Coulomb limit in the vectorised pass)."""
    from quadrons.dem.forces import FORCE_BLOCK, block_forces, block_forces_serial

    st = _random_state(900, phi, seed=3, coincident=coincident)
    assert st["r"].size <= FORCE_BLOCK
    fractions = []
    for law in LAWS:
        for edot in (np.zeros(2), np.array([1e-4, -2e-4])):
            hist = st["hist"].copy()
            for _ in range(3):
                want_f, want_tq, want_sums = plain_forces(st["x"], st["v"], st["w"], st["r"], st["m"], st["box"],
                                                           edot, st["pi"], st["pj"], hist, *law)
            for kernel in (block_forces_serial, block_forces):
                f, tq, got_hist, bsum = _run_kernel(kernel, st, law, edot, calls=3)
                assert f.tobytes() == want_f.tobytes(), (law, edot)
                assert tq.tobytes() == want_tq.tobytes(), (law, edot)
                assert got_hist.tobytes() == hist.tobytes(), (law, edot)
                assert bsum[0].tobytes() == want_sums.tobytes(), (law, edot)
            fractions.append(want_sums[9] / want_sums[8])
    assert max(fractions) > 1 / 16 and 0 < min(f for f in fractions if f > 0) < 1 / 16
    assert min(fractions) == 0.0  # and laws where nothing slides


def test_tiled_kernel_many_blocks_and_threads():
    """Several blocks with cross pairs: the per-pair results (history) equal the plain loop bit for bit, the
    forces to round-off (the sums run in another order), and the parallel and serial compilations agree exactly."""
    from quadrons.dem.forces import block_forces, block_forces_serial

    st = _random_state(3500, 0.9, seed=5)
    law = LAWS[0]
    edot = np.array([1e-4, -2e-4])
    hist = st["hist"].copy()
    want_f, want_tq, _ = plain_forces(st["x"], st["v"], st["w"], st["r"], st["m"], st["box"], edot, st["pi"],
                                       st["pj"], hist, *law)
    f1, tq1, h1, b1 = _run_kernel(block_forces_serial, st, law, edot, calls=1)
    f2, tq2, h2, b2 = _run_kernel(block_forces, st, law, edot, calls=1)
    assert h1.tobytes() == hist.tobytes()
    assert f1.tobytes() == f2.tobytes() and tq1.tobytes() == tq2.tobytes() and h1.tobytes() == h2.tobytes()
    assert b1.tobytes() == b2.tobytes()
    np.testing.assert_allclose(f1, want_f, rtol=0, atol=1e-12 * np.abs(want_f).max())
    np.testing.assert_allclose(tq1, want_tq, rtol=0, atol=1e-12 * np.abs(want_tq).max())
