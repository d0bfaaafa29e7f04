"""Conservation laws of the integrator: energy without damping, momentum always."""

import numpy as np
import pytest

from quadrons.dem.minimize import fire_relax
from quadrons.dem.simulation import Simulation, disc_masses
from quadrons.sizes import lognormal_diameters


@pytest.fixture(scope="module")
def dense_state():
    n = 300
    rng = np.random.default_rng(7)
    r = 0.5 * lognormal_diameters(n, rng=rng)
    side = np.sqrt(np.pi * np.sum(r**2) / 0.80)
    box = np.array([side, side])
    x, info = fire_relax(rng.uniform(0, side, (n, 2)), r, box)
    # compress affinely by 0.5 % so that the state is overlapped and stressed
    box2 = box * 0.995
    return x * 0.995, r, box2, rng


def _energy_run(sim, chunks, steps):
    e0 = sim.kinetic_energy() + sim.elastic_energy()
    energies = []
    for _ in range(chunks):
        sim.run(steps)
        energies.append(sim.kinetic_energy() + sim.elastic_energy())
    return e0, np.max(np.abs(np.array(energies) - e0)) / e0


def test_energy_is_conserved_without_damping_frictionless(dense_state):
    """gamma_n = 0, no drag, no FIRE, mu = 0: a Hamiltonian system (harmonic overlaps are C1 at contact), and
    velocity Verlet keeps the energy to O(dt^2): bound 1e-4 relative over 20,000 steps at dt = 0.05 sqrt(m_min/kn),
    with contacts forming and breaking."""
    x, r, box, rng = dense_state
    v = rng.normal(0, 1e-3, (r.size, 2))
    sim = Simulation(x, r, box, mu=0.0, gamma_n=0.0, velocities=v, spins=rng.normal(0, 1e-3, r.size))
    sim.set(dt=0.05 * np.sqrt(sim.m.min()))
    p0 = sim.momentum()
    e0, drift = _energy_run(sim, 20, 1000)
    assert drift < 1e-4
    assert np.abs(sim.momentum() - p0).max() < 1e-14
    assert sim.elastic_energy() > 0.1 * e0  # the test really exercised the contacts


def _compressed_triangular_lattice(nx=8, ny=8, spacing=0.99):
    """Unit discs (r = 0.5) on a triangular lattice with nearest-neighbour distance ``spacing``: every grain has six
    contacts with overlap 1 - spacing, and the forces balance exactly."""
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    x = np.stack([(i + 0.5 * (j % 2)) * spacing, j * spacing * np.sqrt(3) / 2], axis=-1).reshape(-1, 2)
    box = np.array([nx * spacing, ny * spacing * np.sqrt(3) / 2])
    return x + 0.25, np.full(nx * ny, 0.5), box


def test_energy_is_conserved_with_sticking_friction():
    """Friction that never slips (mu huge) on a contact network that does not change (a compressed triangular
    crystal, velocities and spins perturbed): the tangential springs store the work of the tangential forces and
    torques. Bound 1e-4 relative over 5,000 steps (the rotation of the spring into the tangent plane is the only
    non-conservative step, second order in the contact rotation)."""
    x, r, box = _compressed_triangular_lattice()
    rng = np.random.default_rng(11)
    sim = Simulation(x, r, box, mu=1e6, gamma_n=0.0, velocities=rng.normal(0, 1e-4, (r.size, 2)),
                     spins=rng.normal(0, 1e-3, r.size))
    assert sim.contacts()[0].shape[0] == 3 * r.size
    sim.set(dt=0.05 * np.sqrt(sim.m.min()))
    c0 = sim.contacts()[0].tolist()
    p0 = sim.momentum()
    e0, drift = _energy_run(sim, 10, 500)
    assert sim.contacts()[0].tolist() == c0  # no contact formed or broke
    assert np.sum(sim.hist[:, :2] ** 2) > 0  # the tangential springs were loaded
    assert drift < 1e-4
    assert np.abs(sim.momentum() - p0).max() < 1e-14


def test_dashpot_dissipates_and_momentum_still_conserved(dense_state):
    x, r, box, rng = dense_state
    v = rng.normal(0, 1e-3, (r.size, 2))
    v -= v.mean(axis=0)
    sim = Simulation(x, r, box, mu=0.5, gamma_n=0.5, velocities=v)
    p0 = sim.momentum()
    e = [sim.kinetic_energy() + sim.elastic_energy()]
    for _ in range(10):
        sim.run(500)
        e.append(sim.kinetic_energy() + sim.elastic_energy())
    assert np.all(np.diff(e) < 0)
    assert np.abs(sim.momentum() - p0).max() < 1e-14


def test_same_start_same_trajectory_bit_for_bit(dense_state):
    x, r, box, rng = dense_state
    v = np.random.default_rng(3).normal(0, 1e-3, (r.size, 2))
    out = []
    for _ in range(2):
        sim = Simulation(x, r, box, mu=0.5, gamma_n=0.5, velocities=v, fire=True, edot_max=1e-5)
        sim.run(3000)
        out.append(sim.state())
    for k in out[0]:
        assert np.array_equal(out[0][k], out[1][k]), k


def test_resume_from_state_is_bit_identical(dense_state):
    x, r, box, rng = dense_state
    v = np.random.default_rng(4).normal(0, 1e-3, (r.size, 2))
    a = Simulation(x, r, box, mu=0.3, gamma_n=0.5, velocities=v, fire=True, edot_max=1e-5)
    a.run(1500)
    b = Simulation.from_state(a.state())
    a.run(1500)
    b.run(1500)
    sa, sb = a.state(), b.state()
    for k in sa:
        assert np.array_equal(sa[k], sb[k]), k


@pytest.fixture(scope="module")
def many_blocks_state():
    """3,000 discs: three force blocks (FORCE_BLOCK = 1024), so cross pairs and several threads are exercised."""
    from quadrons.dem.forces import FORCE_BLOCK
    from quadrons.dem.neighbours import spatial_order

    n = 3000
    assert n > 2 * FORCE_BLOCK
    rng = np.random.default_rng(11)
    r = 0.5 * lognormal_diameters(n, rng=rng)
    side = np.sqrt(np.pi * np.sum(r**2) / 0.83)
    box = np.array([side, side])
    x, _ = fire_relax(rng.uniform(0, side, (n, 2)), r, box)
    order = spatial_order(x, box, 1.0)
    return x[order] * 0.997, r[order], box * 0.997, rng


def test_trajectory_does_not_depend_on_the_thread_count(many_blocks_state):
    """Same state, servo and friction on 1 and on 2 numba threads: every array equal, bit for bit, including the
    Verlet rebuilds in between (the compression moves grains by more than the skin's worth)."""
    import numba

    x, r, box, rng = many_blocks_state
    v = np.random.default_rng(5).normal(0, 1e-3, (r.size, 2))
    saved = numba.get_num_threads()
    out, rebuilds = [], []
    try:
        for threads in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(threads)
            sim = Simulation(x, r, box, mu=0.5, gamma_n=0.5, velocities=v, gamma_global=0.005, edot_max=2e-4,
                             sigma_c=1e-3, skin=0.05)
            st = sim.run(1500)
            out.append(sim.state())
            rebuilds.append(st.rebuilds)
    finally:
        numba.set_num_threads(saved)
    assert rebuilds[0] > 0
    for k in out[0]:
        assert np.array_equal(out[0][k], out[1][k]), k


def test_block_forces_equal_a_direct_pair_sum(many_blocks_state):
    """Forces and torques of the blocked evaluation (cross pairs included) against a plain numpy sum over pairs
    with np.add.at, on a stressed 3,000-disc state with spins: equal to round-off (1e-12 of the largest force);
    the total force vanishes (Newton's third law) to 1e-13 of the sum of magnitudes."""
    from quadrons.dem.forces import contact_forces
    from quadrons.dem.neighbours import build_pairs

    x, r, box, rng = many_blocks_state
    n = r.size
    m, _ = disc_masses(r)
    v = rng.normal(0, 1e-2, (n, 2))
    w = rng.normal(0, 1e-2, n)
    pi, pj = build_pairs(x, r, box, 0.3)
    hist = np.zeros((pi.size, 4))
    hist[:, :2] = rng.normal(0, 1e-3, (pi.size, 2))  # pre-existing springs, rotated by the law
    h0 = hist.copy()
    f, tq, stress = np.zeros((n, 2)), np.zeros(n), np.zeros(4)
    edot = np.array([1e-4, -2e-4])
    kn, kt, mu, gn, dt = 1.0, 0.25, 0.3, 0.5, 0.02
    contact_forces(x, v, w, r, m, box, edot, pi, pj, hist, kn, kt, mu, gn, dt, f, tq, stress)
    # reference: the same law, vectorised
    l = x[pj] - x[pi]
    l -= box * np.round(l / box)
    d = np.hypot(l[:, 0], l[:, 1])
    t = d < r[pi] + r[pj]
    nrm = l / d[:, None]
    delta = r[pi] + r[pj] - d
    ai, aj = r[pi] - delta / 2, r[pj] - delta / 2
    ws = w[pi] * ai + w[pj] * aj
    perp = np.stack([-nrm[:, 1], nrm[:, 0]], axis=1)
    vrel = v[pi] - v[pj] - edot * l + ws[:, None] * perp
    vn = np.sum(vrel * nrm, axis=1)
    meff = m[pi] * m[pj] / (m[pi] + m[pj])
    fn = np.maximum(kn * delta + gn * meff * vn, 0.0)
    s = h0[:, :2]
    mag = np.hypot(s[:, 0], s[:, 1])
    s = s - np.sum(s * nrm, axis=1)[:, None] * nrm
    s *= np.where(mag > 0, mag / np.maximum(np.hypot(s[:, 0], s[:, 1]), 1e-300), 0.0)[:, None]
    s = s + (vrel - vn[:, None] * nrm) * dt
    ft = -kt * s
    ftm = np.hypot(ft[:, 0], ft[:, 1])
    slip = ftm > mu * fn
    ft[slip] *= (mu * fn[slip] / ftm[slip])[:, None]
    fi = -fn[:, None] * nrm + ft
    c = nrm[:, 0] * ft[:, 1] - nrm[:, 1] * ft[:, 0]
    fi[~t] = 0.0
    c[~t] = 0.0
    f_ref = np.zeros((n, 2))
    tq_ref = np.zeros(n)
    np.add.at(f_ref, pi, fi)
    np.add.at(f_ref, pj, -fi)
    np.add.at(tq_ref, pi, ai * c)
    np.add.at(tq_ref, pj, aj * c)
    scale = np.abs(f_ref).max()
    assert t.sum() > n  # a stressed, connected state
    assert np.abs(f - f_ref).max() < 1e-12 * scale
    assert np.abs(tq - tq_ref).max() < 1e-12 * scale
    assert np.abs(f.sum(axis=0)).max() < 1e-13 * np.abs(fi[t]).sum()
    sigma_ref = -np.einsum("ka,kb->ab", fi[t], l[t]) / (box[0] * box[1])
    assert np.allclose(stress.reshape(2, 2), sigma_ref, rtol=1e-12, atol=0)


def test_parallel_kernels_only_for_more_than_one_force_block():
    """One force block has nothing to share out: the serial twins run it whatever the thread count."""
    import numba

    from quadrons.dem.forces import FORCE_BLOCK, use_threads

    saved = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        assert not use_threads(FORCE_BLOCK + 1)
        if numba.config.NUMBA_NUM_THREADS > 1:
            numba.set_num_threads(2)
            assert use_threads(FORCE_BLOCK + 1) and not use_threads(FORCE_BLOCK) and not use_threads(60)
    finally:
        numba.set_num_threads(saved)
