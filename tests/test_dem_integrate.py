"""Conservation laws of the integrator: energy without damping, momentum always.

The bounds come from the method, not from a number one machine printed (the bits of a chaotic trajectory differ
between CPUs; a bound set just above one machine's drift failed on the next). What they rely on:

* With the contact network fixed, the harmonic contact law is a smooth Hamiltonian: quadratic in the overlaps and
  the tangential springs, plus a geometric (prestress) term of relative size f / (kn d), about the overlap, 1e-2 or
  less here. Velocity Verlet is a second-order symplectic method: it keeps a shadow Hamiltonian H~ = H + O(dt^2),
  so the energy error stays bounded and oscillates, with an amplitude proportional to dt^2 (it does not drift).
  For one harmonic mode of frequency w it keeps H~ = p^2/2 + (1 - (w dt)^2/4) w^2 q^2/2 exactly, so the energy
  stays within (w dt)^2/4 / (1 - (w dt)^2/4) of the mode's energy of its start; the linear dynamics is a sum of
  such modes, all with w <= w_max (:func:`_verlet_energy_bound`).
* Contacts forming or breaking make the law only C1 (the force is continuous, its derivative jumps at contact):
  each such event adds an energy error of the order of kn (v dt)^2, with v ~ 1e-3 here some 1e-9 of the energy,
  far below the bounds. Over a long run the trajectory is chaotic, so the error's exact value differs between
  CPUs: the long run is checked against the bound alone; the order (error ratio at dt, dt/2, dt/4) is measured over
  a run short enough (25 sqrt(m_min/kn), a few contact periods) that few contacts form or break and the smooth,
  second-order part dominates.
* Momentum: every pair force is added to one grain and subtracted from the other, so the total force vanishes up
  to rounding; :func:`_momentum_bound` is the worst case of that rounding, accumulated linearly over the steps.
"""

import numpy as np
import pytest
from lattices import compressed_triangular_lattice

from quadrons.dem.minimize import fire_relax
from quadrons.dem.simulation import Simulation, disc_masses
from quadrons.sizes import lognormal_diameters

EPS = np.finfo(np.float64).eps

#: Accepted band of err(dt) / err(dt/2) for a second-order method: 4 in the limit; the band excludes order 1 (2)
#: and order 3 (8), i.e. it measures the order as log2(ratio) in [1.58, 2.32]. The slack covers the sampling of
#: the maximum (every 10 steps) and the few contact events of the run. Measured: 3.78-4.23 (4 seeds, dense
#: frictionless, both halvings); 3.95 on the sticking crystal.
ORDER_RATIO_BAND = (3.0, 5.0)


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


def _max_coordination(sim) -> int:
    pairs, _ = sim.contacts()
    return int(np.bincount(pairs.ravel(), minlength=sim.n).max()) if pairs.size else 0


def _verlet_energy_bound(sim, z_max: int, kt: float = 0.0) -> float:
    """Largest relative change of the energy of one mode that velocity Verlet makes on the linearised dynamics,
    (w_max dt)^2/4 / (1 - (w_max dt)^2/4) (module docstring), with the highest frequency bounded by the Rayleigh
    quotient of the mass-weighted stiffness: each contact c adds kn (h_n . u)^2 + kt (h_t . u)^2, with
    |h_n|^2 = 1/m_i + 1/m_j <= 2/m_min and, for the tangential spring at contact arms a <= r on discs of inertia
    m r^2/2, |h_t|^2 = 1/m_i + 1/m_j + a_i^2/I_i + a_j^2/I_j <= 6/m_min; a grain is in at most z_max contacts, so
    w_max^2 <= 2 z_max (kn + 3 kt) / m_min (kn = 1; kt only where friction holds the springs)."""
    w2_dt2 = 2.0 * z_max * (1.0 + 3.0 * kt) / sim.m.min() * sim.dt**2
    q = w2_dt2 / 4.0
    assert q < 0.5, "time step too large for the bound"
    return q / (1.0 - q)


def _momentum_bound(sim, steps: int) -> float:
    """Worst-case rounding of the total momentum over ``steps`` steps: per step the two half kicks add
    dt sum_i f_i, whose exact value is zero and whose rounding is at most eps x z_max x sum over contacts of
    2 |f_c| (each grain's sum of at most z_max terms), plus the rounding of each m_i v_i (eps |m_i v_i|, twice)."""
    pairs, forces = sim.contacts()
    z_max = max(_max_coordination(sim), 1)
    per_step = (sim.dt * EPS * z_max * 2.0 * np.abs(forces).sum()
                + 2.0 * EPS * np.abs(sim.m[:, None] * sim.v).sum())
    return 2.0 * steps * per_step  # x2: the forces and velocities of the run up to twice those of this state


def _energy_run(sim, chunks, steps):
    """(E0, max_t |E(t) - E0| / E0 over ``chunks`` samples ``steps`` steps apart, largest coordination seen)."""
    e0 = sim.kinetic_energy() + sim.elastic_energy()
    energies = []
    z_max = _max_coordination(sim)
    for _ in range(chunks):
        sim.run(steps)
        energies.append(sim.kinetic_energy() + sim.elastic_energy())
        z_max = max(z_max, _max_coordination(sim))
    return e0, np.max(np.abs(np.array(energies) - e0)) / e0, z_max


def _frictionless(dense_state, seed, refine=1):
    x, r, box, _ = dense_state
    rng = np.random.default_rng(seed)
    sim = Simulation(x, r, box, mu=0.0, gamma_n=0.0, velocities=rng.normal(0, 1e-3, (r.size, 2)),
                     spins=rng.normal(0, 1e-3, r.size))
    sim.set(dt=0.05 * np.sqrt(sim.m.min()) / refine)
    return sim


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_energy_error_is_second_order_in_dt(dense_state, seed):
    """gamma_n = 0, no drag, no FIRE, mu = 0: the largest energy error over the same physical time (500 steps at
    dt = 0.05 sqrt(m_min/kn), sampled every 10 of them) at dt, dt/2 and dt/4 falls by about 4 per halving
    (:data:`ORDER_RATIO_BAND`): velocity Verlet is second order. Three seeds of the velocities; the run is short
    enough that bits that differ between CPUs do not move the maxima: velocities moved by 1 ulp give positions
    within 1.8e-15 after the run (dt and dt/4) and the same maxima to all digits."""
    errors = []
    for refine in (1, 2, 4):
        sim = _frictionless(dense_state, seed, refine)
        e0, err, z_max = _energy_run(sim, 50, 10 * refine)
        assert err < _verlet_energy_bound(sim, z_max)
        errors.append(err)
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    for ratio in ratios:
        assert ORDER_RATIO_BAND[0] < ratio < ORDER_RATIO_BAND[1], (errors, ratios)


def test_energy_is_conserved_without_damping_frictionless(dense_state):
    """The same Hamiltonian system over 20,000 steps at dt = 0.05 sqrt(m_min/kn), with contacts forming and
    breaking: the largest energy error (sampled every 1,000 steps) stays below the bound of the method
    (:func:`_verlet_energy_bound`, relative to the whole energy E0, which bounds the energy of the modes since the
    elastic energy is >= 0): 7.6e-3, some 35 times the errors measured (1.1e-4 to 2.2e-4 for five velocity
    draws on an Intel Xeon; 1.38e-4 on an AMD EPYC for the draw of an earlier version of this test, which failed
    there against a bound of 1e-4 fitted to the Xeon). Momentum is conserved to rounding (:func:`_momentum_bound`)."""
    sim = _frictionless(dense_state, seed=7)
    p0, p_bound = sim.momentum(), _momentum_bound(sim, 20_000)
    e0, drift, z_max = _energy_run(sim, 20, 1000)
    assert drift < _verlet_energy_bound(sim, z_max)
    assert np.abs(sim.momentum() - p0).max() < max(p_bound, _momentum_bound(sim, 20_000))
    assert sim.elastic_energy() > 0.1 * e0  # the test really exercised the contacts


def test_energy_is_conserved_with_sticking_friction():
    """Friction that never slips (mu huge) on a contact network that does not change (a compressed triangular
    crystal, velocities and spins perturbed): the tangential springs store the work of the tangential forces and
    torques. The crystal starts at its exact force balance with unloaded springs, so the energy of the modes is the
    initial kinetic energy K0 and the error is bounded by :func:`_verlet_energy_bound` (normal and tangential
    springs, z = 6) times K0 / E0, over 5,000 steps (measured: about 1/6 of the bound; the rotation of the spring
    into the tangent plane is the only non-conservative step, second order in the contact rotation). The network
    never changes and the trajectory is not chaotic, so the error at dt/2 is 1/4 of it (:data:`ORDER_RATIO_BAND`;
    measured 3.95)."""
    x, r, box = compressed_triangular_lattice()
    drifts = []
    for refine in (1, 2):
        rng = np.random.default_rng(11)
        sim = Simulation(x, r, box, mu=1e6, gamma_n=0.0, velocities=rng.normal(0, 1e-4, (r.size, 2)),
                         spins=rng.normal(0, 1e-3, r.size))
        assert sim.contacts()[0].shape[0] == 3 * r.size
        sim.set(dt=0.05 * np.sqrt(sim.m.min()) / refine)
        c0 = sim.contacts()[0].tolist()
        p0, p_bound = sim.momentum(), _momentum_bound(sim, 5000 * refine)
        k0 = sim.kinetic_energy()
        e0, drift, z_max = _energy_run(sim, 10, 500 * refine)
        assert sim.contacts()[0].tolist() == c0  # no contact formed or broke
        assert z_max == 6
        assert np.sum(sim.hist[:, :2] ** 2) > 0  # the tangential springs were loaded
        assert drift < _verlet_energy_bound(sim, z_max, kt=0.25) * k0 / e0
        assert np.abs(sim.momentum() - p0).max() < max(p_bound, _momentum_bound(sim, 5000 * refine))
        drifts.append(drift)
    assert ORDER_RATIO_BAND[0] < drifts[0] / drifts[1] < ORDER_RATIO_BAND[1], drifts


def test_dashpot_dissipates_and_momentum_still_conserved(dense_state):
    x, r, box, rng = dense_state
    v = rng.normal(0, 1e-3, (r.size, 2))
    v -= v.mean(axis=0)
    sim = Simulation(x, r, box, mu=0.5, gamma_n=0.5, velocities=v)
    p0, p_bound = sim.momentum(), _momentum_bound(sim, 5000)  # the start's forces and velocities: the largest
    e = [sim.kinetic_energy() + sim.elastic_energy()]
    for _ in range(10):
        sim.run(500)
        e.append(sim.kinetic_energy() + sim.elastic_energy())
    assert np.all(np.diff(e) < 0)
    assert np.abs(sim.momentum() - p0).max() < max(p_bound, _momentum_bound(sim, 5000))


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


# ----------------------------------------------------------------------------- relaxation damping (issue 17)
def _chain_turning_points(alpha, steps_per_period=200, n=10, spacing=0.99, amplitude=1e-3):
    """Turning-point amplitudes of grain 0 in the zone-boundary mode of a compressed periodic chain.

    n equal discs (D = 1, m = 1) on a line at ``spacing`` < D (every neighbour pair overlaps by 0.01 and stays in
    contact: the displacements, +-``amplitude``, are below half the overlap), frictionless, no dashpot. Grain i is
    displaced by (-1)^i A: each grain feels -4 kn u_i, an oscillator of omega^2 = 4 kn / m, and the local damping,
    -alpha |F_i| sgn(v_i), keeps the mode's shape (it is proportional to each grain's amplitude), so every grain
    follows m u'' = -m omega^2 (u + alpha |u| sgn(u')). Returns the amplitudes and omega dt.
    """
    r = np.full(n, 0.5)
    u = amplitude * (-1.0) ** np.arange(n)
    x = np.stack([spacing * np.arange(n) + 0.3 + u, np.full(n, 2.5)], axis=1)
    sim = Simulation(x, r, np.array([spacing * n, 5.0]), mu=0.0, gamma_n=0.0, relax_damping=alpha)
    omega = np.sqrt(4.0 / sim.m[0])
    period = 2 * np.pi / omega
    sim.set(dt=period / steps_per_period)
    rest = x[0, 0] - u[0]
    peaks, prev = [], 0.0
    for _ in range(6 * steps_per_period):
        sim.run(1)
        v = sim.v[0, 0]
        if prev != 0.0 and v != 0.0 and np.sign(v) != np.sign(prev):
            peaks.append(abs(sim.x[0, 0] - rest))
        prev = v
    return np.array(peaks), omega * sim.dt


@pytest.mark.parametrize("alpha", [0.0, 0.3, 0.7])
def test_local_damping_removes_its_fraction_of_the_amplitude_every_half_period(alpha):
    """Cundall's local damping on a harmonic oscillator: from a turning point A the grain moves towards the centre
    against (1 - alpha) of the restoring force and away from it against (1 + alpha), so energy balance gives the
    next turning point A' = A sqrt((1 - alpha) / (1 + alpha)), exactly. The bound on the measured ratio is the
    method's, second order in omega dt: each turning point is sampled within dt/2 of its time (an amplitude error
    below (omega dt)^2 / 8, twice in a ratio); the damping's sign is switched at a step boundary, up to a step late,
    where the grain moves by v dt <= omega^2 A dt^2 against 2 alpha |F| = 2 alpha kn A of wrongly signed damping: an
    energy error of 4 alpha (omega dt)^2 of the energy, 2 alpha (omega dt)^2 of the amplitude; velocity Verlet's own
    error on a harmonic mode is (omega dt)^2 / 4 or less (module docstring). Together: (1 + 2 alpha) (omega dt)^2."""
    peaks, wdt = _chain_turning_points(alpha)
    assert peaks.size >= 5
    ratios = peaks[1:] / peaks[:-1]
    exact = np.sqrt((1 - alpha) / (1 + alpha))
    assert np.all(np.abs(ratios / exact - 1) <= (1 + 2 * alpha) * wdt**2), (ratios, exact)


def test_local_damping_leaves_a_contact_free_grain_to_the_drag_bit_for_bit():
    """A grain without contact force keeps the global drag in the relaxation stage, with the same arithmetic."""
    r = np.array([0.5, 0.5])
    x = np.array([[1.0, 1.0], [4.0, 4.0]])
    vel = np.array([[1e-3, -2e-3], [-5e-4, 1e-3]])
    runs = []
    for alpha in (0.0, 0.7):
        sim = Simulation(x, r, np.array([8.0, 8.0]), mu=0.5, gamma_global=0.05, velocities=vel,
                         spins=np.array([1e-3, -1e-3]), relax_damping=alpha)
        sim.run(500)
        runs.append(sim)
    for k in ("x", "v", "w"):
        assert getattr(runs[0], k).tobytes() == getattr(runs[1], k).tobytes(), k
    assert np.all(np.abs(runs[1].v) < np.abs(vel))  # and the drag did act


def test_relaxation_damping_does_not_depend_on_the_thread_count(many_blocks_state):
    """The relaxation pass is a grain pass like the others: the same bits on one thread and on several."""
    import numba

    x, r, box, _ = many_blocks_state
    v = np.random.default_rng(6).normal(0, 1e-3, (r.size, 2))
    saved = numba.get_num_threads()
    out = []
    try:
        for threads in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(threads)
            sim = Simulation(x, r, box, mu=0.5, velocities=v, gamma_global=0.005, relax_damping=0.7,
                             sigma_c=1e-3, edot_max=2e-4, servo_gain_dev=3.0)
            sim.run(300)
            out.append(sim.state())
    finally:
        numba.set_num_threads(saved)
    for k in out[0]:
        assert np.array_equal(out[0][k], out[1][k]), k


def test_a_state_saved_before_the_later_slots_resumes_with_them_off(dense_state):
    """A checkpoint of dem-5 before the relaxation and deviatoric slots (``prm`` of 15 entries) resumes with them off,
    bit-identical to a state that has them at zero."""
    x, r, box, _ = dense_state
    sim = Simulation(x, r, box, mu=0.5, sigma_c=1e-4, edot_max=1e-4)
    state = sim.state()
    old = dict(state, prm=state["prm"][:15].copy())
    a, b = Simulation.from_state(state), Simulation.from_state(old)
    assert b.prm.tobytes() == a.prm.tobytes()
    a.run(200)
    b.run(200)
    assert a.x.tobytes() == b.x.tobytes() and a.box.tobytes() == b.box.tobytes()


def test_relax_damping_must_lie_below_one(dense_state):
    x, r, box, _ = dense_state
    sim = Simulation(x, r, box, mu=0.5)
    with pytest.raises(ValueError, match=r"relax_damping must lie in \[0, 1\); got 1.0"):
        sim.set(relax_damping=1.0)


# ---------------------------------------------------------------- the slots of the kernels' vectors
def test_slots_are_one_list_and_keep_their_numbers():
    """``prm`` and ``fire`` are saved in checkpoints, ``hist`` and ``stress`` with them: their slots are part of the
    file format and never move (a new slot goes at the end, with a value in ``PRM.LATER_DEFAULTS``). The classes
    the Python side reads are the module ints the kernels read, name for name."""
    from quadrons.dem import box, forces, integrate, neighbours

    prm = ["KN", "KT", "MU", "GAMMA_N", "DT", "SKIN", "SIGMA_C", "EDOT_MAX", "GAMMA_G", "FIRE_ON", "SERVO_ON",
           "FIRE_ALPHA0", "FIRE_FALPHA", "FIRE_NMIN", "SERVO_GAIN", "RELAX", "SERVO_GAIN_DEV", "SIZE"]
    stat = ["MAX_STEP_DISP", "MAX_DFORCE", "REBUILDS", "N_CONTACTS", "SUM_FORCE", "ENERGY", "MAX_OVERLAP", "KINETIC",
            "N_SLIDING", "MAX_DFORCE_REL", "SIZE"]
    bsum = ["SXX", "SXY", "SYX", "SYY", "SUM_FORCE", "ENERGY", "MAX_DF2", "MAX_OVERLAP", "N_CONTACTS", "N_SLIDING",
            "WIDTH"]
    lists = [(integrate, "PRM", prm), (integrate, "FIRE", ["ALPHA", "NPOS", "RESETS", "SIZE"]),
             (integrate, "STAT", stat), (forces, "BSUM", bsum), (forces, "CROSS", ["FX", "FY", "TJ", "WIDTH"])]
    for module, cls, names in lists:
        view = getattr(module, cls)
        assert [getattr(view, n) for n in names] == list(range(len(names))), cls
        assert {n: getattr(module, f"{cls}_{n}") for n in names} == {n: getattr(view, n) for n in names}
        slots = {k for k, v in vars(view).items() if type(v) is int}
        assert slots == set(names), cls
    assert integrate.PRM.LATER_DEFAULTS == {15: 0.0, 16: 0.0}
    assert [neighbours.HISTORY_SX, neighbours.HISTORY_SY, neighbours.HISTORY_FX, neighbours.HISTORY_FY,
            neighbours.HISTORY_WIDTH] == [0, 1, 2, 3, 4]
    assert [box.STRESS_XX, box.STRESS_XY, box.STRESS_YX, box.STRESS_YY, box.STRESS_SIZE] == [0, 1, 2, 3, 4]
