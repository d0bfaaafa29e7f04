"""Conservation laws of the integrator: energy without damping, momentum always."""

import numpy as np
import pytest

from quadrons.dem.minimize import fire_relax
from quadrons.dem.simulation import Simulation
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
