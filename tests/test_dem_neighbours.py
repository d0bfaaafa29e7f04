"""Verlet lists: complete (every pair within the cut-off, across the periodic boundary) and history-preserving."""

import numpy as np
import pytest
from naive import pairs_within_skin

from quadrons.dem.neighbours import build_pairs, transfer_history
from quadrons.dem.simulation import Simulation
from quadrons.sizes import lognormal_diameters


@pytest.mark.parametrize("n, side", [(30, 6.0), (400, 18.0), (900, 27.0)])
def test_pair_list_equals_brute_force(n, side):
    rng = np.random.default_rng(n)
    r = 0.5 * lognormal_diameters(n, rng=rng)
    box = np.array([side, side * 1.1])
    x = rng.uniform(0, 1, (n, 2)) * box
    pi, pj = build_pairs(x, r, box, 0.3)
    got = set(zip(pi.tolist(), pj.tolist()))
    assert len(got) == pi.size  # no duplicates
    assert np.all(pi < pj)
    assert got == pairs_within_skin(x, r, box, 0.3)


def test_history_transfer_follows_the_pair_not_the_row():
    old_i, old_j = np.array([0, 0, 2, 3]), np.array([1, 5, 3, 4])
    hist = np.arange(16, dtype=float).reshape(4, 4)
    new_i, new_j = np.array([2, 0, 1, 3]), np.array([3, 1, 2, 4])
    out = transfer_history(old_i, old_j, hist, new_i, new_j, 6)
    np.testing.assert_array_equal(out[0], hist[2])
    np.testing.assert_array_equal(out[1], hist[0])
    np.testing.assert_array_equal(out[2], 0.0)  # a new pair starts with no history
    np.testing.assert_array_equal(out[3], hist[3])


def test_tangential_history_survives_verlet_rebuilds():
    """A sheared, pressed pair of discs: a tiny skin forces a rebuild nearly every step; the trajectory (tangential
    spring included) must be the same as with a skin that never rebuilds."""
    r = np.array([0.5, 0.6, 0.55])
    x = np.array([[5.0, 5.0], [6.09, 5.0], [5.0, 6.04]])
    v = np.array([[0.0, 2e-4], [0.0, -1e-4], [1e-4, 0.0]])
    runs = []
    for skin in (1e-7, 0.5):
        sim = Simulation(x, r, np.array([12.0, 12.0]), mu=0.5, gamma_n=0.2, dt=0.01, skin=skin, velocities=v)
        st = [sim.run(10) for _ in range(10)]
        runs.append((sim, sum(s.rebuilds for s in st)))
    (a, na), (b, nb) = runs
    assert na >= 90 and nb == 0
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-13)
    np.testing.assert_allclose(a.w, b.w, rtol=0, atol=1e-13)
    pa, fa = a.contacts()
    pb, fb = b.contacts()
    assert pa.tolist() == pb.tolist() and len(pa) == 2
    assert np.all(np.abs(a.hist[:, :2]).sum(axis=1)[np.any(a.hist[:, 2:] != 0, axis=1)] > 0)  # springs loaded
    np.testing.assert_allclose(fa, fb, rtol=0, atol=1e-16)
