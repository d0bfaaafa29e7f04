"""Contact network: geometric contacts on the torus, iterative rattler removal, z, phi, phi', contact points."""

from __future__ import annotations

import numpy as np
import pytest
from lattices import square_lattice, triangular_lattice
from naive import contacts_by_lattice_images, contacts_by_minimum_image

from quadrons.network import (
    contact_geometry,
    contact_network,
    contacts_from_geometry,
    grain_centroids,
    rattler_mask,
)
from quadrons.packing import Packing


def test_triangular_lattice_is_exact():
    p = triangular_lattice(shift=(0.3, 0.1))
    net = contact_network(p)
    assert net.from_geometry
    assert net.contacts.shape[0] == 3 * p.n_grains  # six neighbours each, every contact shared by two
    assert np.all(net.degree == 6)
    assert net.n_rattlers == 0 and net.n_rattlers_single_pass == 0
    assert net.z_mean == 6.0
    assert net.phi == pytest.approx(np.pi / (2 * np.sqrt(3)), rel=1e-14)
    assert net.phi_prime == net.phi
    assert net.rattler_fraction == 0.0


@pytest.mark.parametrize("shift", [(0.0, 0.0), (0.5, 0.5), (-0.25, 6.9)])
def test_square_lattice_is_exact(shift):
    p = square_lattice(shift=shift)
    net = contact_network(p)
    assert net.contacts.shape[0] == 2 * p.n_grains
    assert net.z_mean == 4.0
    assert net.phi == pytest.approx(np.pi / 4, rel=1e-14)


def test_rattler_in_a_square_hole():
    lat = square_lattice(n=6)
    hole = np.array([[2.5, 2.5]])  # centre of a square hole: room for radius (sqrt 2 - 1)/2 = 0.207
    p = Packing(positions=np.vstack([lat.positions, hole]), radii=np.append(lat.radii, 0.15), box=lat.box)
    net = contact_network(p)
    assert net.rattlers.tolist() == [False] * 36 + [True]
    assert net.n_rattlers == 1 and net.rattler_fraction == pytest.approx(1 / 37)
    assert net.z_mean == 4.0
    assert net.phi_prime == pytest.approx(lat.phi, rel=1e-14)
    assert net.phi - net.phi_prime == pytest.approx(np.pi * 0.15**2 / p.box_area, rel=1e-12)


def test_dangling_chain_removed_by_iteration_but_only_its_end_by_one_pass():
    # core: a ring of 6 grains (everyone has 2 contacts); chain 6-7-8 hangs from grain 0
    ring = [(k, (k + 1) % 6) for k in range(6)]
    chain = [(0, 6), (6, 7), (7, 8)]
    contacts = np.array(sorted(tuple(sorted(c)) for c in ring + chain))
    rattlers, single, rounds = rattler_mask(9, contacts)
    assert np.flatnonzero(rattlers).tolist() == [6, 7, 8]
    assert single == 1  # only the free end, grain 8
    assert rounds == 3

    # the same through a packing with an explicit contact list
    ang = np.linspace(0, 2 * np.pi, 6, endpoint=False)
    pos = np.vstack([np.column_stack([10 + 3 * np.cos(ang), 10 + 3 * np.sin(ang)]), [[14, 10], [15, 10], [16, 10]]])
    p = Packing(positions=pos, radii=np.full(9, 0.5), box=[20.0, 20.0], contacts=contacts)
    net = contact_network(p)
    assert not net.from_geometry
    assert net.n_rattlers == 3 and net.n_rattlers_single_pass == 1
    assert net.z_mean == 2.0  # the ring: 6 contacts among 6 grains
    assert net.active.sum() == 6


def test_isolated_pair_and_tree_are_all_rattlers():
    contacts = np.array([[0, 1], [2, 3], [3, 4], [3, 5]])  # a dimer and a star
    rattlers, single, _ = rattler_mask(7, contacts)
    assert rattlers.all()
    assert single == 6  # grains 0, 1, 2, 4, 5 (degree 1) and 6 (degree 0); the star's centre survives one pass


def test_no_non_rattlers_gives_nan_z():
    p = Packing(positions=[[1, 1], [5, 5]], radii=[0.5, 0.5], box=[10.0, 10.0])
    net = contact_network(p)
    assert net.n_rattlers == 2 and np.isnan(net.z_mean) and net.phi_prime == 0.0


def test_geometric_contacts_match_brute_force_across_the_boundary():
    rng = np.random.default_rng(11)
    n = 150
    radii = 0.5 * np.exp(0.2 * rng.standard_normal(n))
    box = np.array([11.0, 9.0])
    pos = rng.random((n, 2)) * box
    p = Packing(positions=pos, radii=radii, box=box)
    for tol in (1e-6, 0.05, -0.05):
        got = contacts_from_geometry(p, tol=tol)
        assert got.dtype == np.int64 and np.all(got[:, 0] < got[:, 1])
        assert set(map(tuple, got.tolist())) == contacts_by_minimum_image(p, tol)
        assert np.array_equal(got, got[np.lexsort((got[:, 1], got[:, 0]))])
    # at least one contact crosses the periodic boundary, so the test exercises minimum image
    c = contacts_from_geometry(p)
    raw = p.positions[c[:, 1]] - p.positions[c[:, 0]]
    assert np.any(np.abs(raw) > box / 2)


@pytest.mark.parametrize("tilt", [0.0, 2.6, -5.4, 4.9])
def test_geometric_contacts_in_a_tilted_box_match_brute_force(tilt):
    """A sheared (Lees-Edwards) box: the image search (not the periodic tree, which cannot tilt) against a brute
    force over lattice images; with tilt 0 the same brute force checks the orthogonal path."""
    rng = np.random.default_rng(12)
    n = 150
    radii = 0.5 * np.exp(0.2 * rng.standard_normal(n))
    box = np.array([11.0, 9.0])
    p = Packing(positions=rng.random((n, 2)) * box, radii=radii, box=box, tilt=tilt)
    for tol in (1e-6, 0.05):
        got = contacts_from_geometry(p, tol=tol)
        assert got.dtype == np.int64 and np.all(got[:, 0] < got[:, 1])
        assert np.array_equal(got, got[np.lexsort((got[:, 1], got[:, 0]))])
        assert set(map(tuple, got.tolist())) == contacts_by_lattice_images(p, tol)
    # contacts across the slanted edges are found: some pair's raw separation is not its minimum image
    c = contacts_from_geometry(p)
    raw = p.positions[c[:, 1]] - p.positions[c[:, 0]]
    assert np.any(np.abs(p.minimum_image(raw) - raw) > 1.0)


@pytest.mark.parametrize("periodic", [(False, False), (True, False), (False, True)])
def test_geometric_contacts_in_a_bounded_box_match_brute_force(periodic):
    """No contact closes through a bounded axis (walls, an experiment's field of view)."""
    rng = np.random.default_rng(14)
    n = 200
    radii = 0.5 * np.exp(0.2 * rng.standard_normal(n))
    box = np.array([12.0, 10.0])
    p = Packing(positions=rng.random((n, 2)) * box, radii=radii, box=box, periodic=periodic)
    got = contacts_from_geometry(p, tol=1e-6)
    assert set(map(tuple, got.tolist())) == contacts_by_lattice_images(p, 1e-6)
    # the doubly periodic packing has more (those across the edges)
    assert len(contacts_from_geometry(Packing(positions=p.positions, radii=radii, box=box), tol=1e-6)) > len(got)


def test_tilted_image_search_equals_the_periodic_tree_on_an_orthogonal_box():
    from quadrons.network import _candidate_pairs_tilted

    rng = np.random.default_rng(13)
    n = 300
    radii = 0.5 * np.exp(0.2 * rng.standard_normal(n))
    box = np.array([14.0, 12.0])
    p = Packing(positions=rng.random((n, 2)) * box, radii=radii, box=box)
    cut = 2 * radii.max()
    from scipy.spatial import cKDTree

    tree = np.sort(cKDTree(p.positions, boxsize=box).query_pairs(cut, output_type="ndarray"), axis=1)
    ours = _candidate_pairs_tilted(p, cut)
    assert set(map(tuple, ours.tolist())) == set(map(tuple, tree.tolist()))


def test_tolerance_decides_near_contacts():
    gap = 1e-4
    p = Packing(positions=[[1.0, 1.0], [2.0 + gap, 1.0]], radii=[0.5, 0.5], box=[6.0, 6.0])
    assert contacts_from_geometry(p, tol=0.5 * gap).shape[0] == 0
    assert contacts_from_geometry(p, tol=2 * gap).tolist() == [[0, 1]]
    assert contacts_from_geometry(p).shape[0] == 0  # default 1e-6 D


def test_statistics_invariant_under_translation_and_relabelling():
    rng = np.random.default_rng(5)
    n = 120
    radii = 0.5 * np.exp(0.2 * rng.standard_normal(n))
    box = np.array([9.0, 9.0])
    p = Packing(positions=rng.random((n, 2)) * box, radii=radii, box=box)
    base = contact_network(p, tol=0.02)
    perm = rng.permutation(n)
    moved = Packing(positions=p.positions[perm] + rng.random(2) * 50, radii=radii[perm], box=box)
    other = contact_network(moved, tol=0.02)
    assert other.contacts.shape == base.contacts.shape
    assert other.z_mean == pytest.approx(base.z_mean, rel=1e-15)
    assert other.n_rattlers == base.n_rattlers
    assert np.array_equal(other.rattlers, base.rattlers[perm])
    assert base.n_rattlers_single_pass <= base.n_rattlers
    assert other.phi_prime == pytest.approx(base.phi_prime, rel=1e-12)


def test_explicit_list_can_be_overridden_by_geometry():
    lat = triangular_lattice(nx=6, ny=4, shift=(0.3, 0.1))
    p = Packing(positions=lat.positions, radii=lat.radii, box=lat.box, contacts=[[0, 1]], forces=[[1.0, 0.0]])
    assert contact_network(p).contacts.shape[0] == 1
    assert contact_network(p, from_geometry=True).z_mean == 6.0
    with pytest.raises(ValueError, match="no contact list"):
        contact_network(lat, from_geometry=False)


def test_contact_points_and_centroids():
    # two overlapping unequal discs across the boundary: the point sits at x_i + (r_i - delta/2) n
    p = Packing(positions=[[9.8, 2.0], [0.5, 2.0]], radii=[0.5, 0.3], box=[10.0, 5.0])
    c = contacts_from_geometry(p)
    g = contact_geometry(p, c)
    np.testing.assert_allclose(g.branch, [[0.7, 0.0]], atol=1e-12)
    np.testing.assert_allclose(g.overlap, [0.1], atol=1e-12)
    np.testing.assert_allclose(g.points, [[9.8 + 0.45, 2.0]], atol=1e-12)
    # the same point seen from j: x_j - (r_j - delta/2) n
    assert g.points[0, 0] - 10.0 == pytest.approx(0.5 - (0.3 - 0.05))
    # triangular lattice: each grain's contact points are symmetric about its centre
    lat = triangular_lattice(shift=(0.3, 0.1))
    cl = contacts_from_geometry(lat)
    cen = grain_centroids(lat, cl)
    assert np.abs(cen - lat.positions).max() < 1e-12
