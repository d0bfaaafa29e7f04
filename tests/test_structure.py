"""quadrons.structure: per-system records from the tessellation, seeds pooled, arrays concatenated."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from lattices import square_grid

from quadrons import structure
from quadrons.packing import Packing
from quadrons.tessellation import tessellate


@pytest.fixture(scope="module")
def smoke(smoke_lis_assemblies):
    """Two cached smoke packings (LIS at mu = 0.01 and 10) and their specs (``conftest.py``)."""
    return smoke_lis_assemblies


def square_grid_packing(nx=6, ny=6, cut_rows=None):
    """A periodic square lattice with nearest-neighbour contacts (radius 0.1: contact points at the midpoints);
    ``cut_rows=(2, 3)`` removes the vertical contacts between those rows, so two faces wind around the box."""
    pos, c, box = square_grid(nx, ny)
    if cut_rows is not None:
        a, b = cut_rows
        c = c[~np.array([(i // nx == a and j // nx == b) for i, j in c])]
    c = np.unique(np.sort(c, axis=1), axis=0)
    return Packing(positions=pos, radii=np.full(nx * ny, 0.1), box=box, contacts=c,
                   metadata={"params": {"mu": 0.5, "initial_phi": 0.82, "seed": 3}})


def test_structure_of_agrees_with_the_tessellation_summary(smoke):
    specs, packings = smoke
    for spec, packing in zip(specs, packings):
        tess = tessellate(packing)
        summary = tess.summary()
        s = structure.structure_of(packing, spec)
        assert (s.mu, s.initial_phi, s.seed, s.n_grains) == (spec.mu, spec.initial_phi, spec.seed, spec.n_grains)
        assert s.initial_state == "LIS" and s.n_seeds == 1
        assert s.summary == summary
        # a jammed packing: every quadron and every cell is kept
        assert summary["n_wrapping_cells"] == 0
        assert s.n_quadrons == summary["n_quadrons"] and s.n_cells == summary["n_cells"]
        assert np.isclose(s.v.mean(), summary["v_mean"], rtol=1e-12)
        assert np.isclose(s.u.mean(), 1.0, rtol=1e-12)
        assert np.allclose(s.u, s.v / s.v.mean())
        assert np.isclose(s.order.mean(), summary["e_mean"], rtol=1e-12)
        assert np.isclose(s.order.mean(), summary["e_mean_euler"], rtol=1e-12)  # Euler on the torus
        assert np.array_equal(s.order[s.cell], s.cell_order)  # cell ids index the per-cell arrays
        assert np.array_equal(np.bincount(s.cell, minlength=s.n_cells), s.order)  # e quadrons per cell of order e
        assert np.array_equal(s.aspect_ratio, tess.aspect_ratio, equal_nan=True)
        assert np.allclose(s.v, tess.v)
        # records read like flat mappings
        assert s["z_mean"] == summary["z_mean"] and s["mu"] == spec.mu and s["initial_state"] == "LIS"
        row = s.record()
        assert row["initial_state"] == "LIS" and row["mu"] == spec.mu and row["phi_prime"] == summary["phi_prime"]
        with pytest.raises(ValueError, match="read-only"):
            s.v[0] = 1.0


def test_parameters_come_from_the_metadata(smoke):
    specs, packings = smoke
    s = structure.structure_of(packings[1])
    assert (s.mu, s.initial_phi, s.seed) == (10.0, 0.76, 0)
    bare = Packing(packings[1].positions, packings[1].radii, packings[1].box, packings[1].contacts)
    with pytest.raises(ValueError, match="pass params"):
        structure.structure_of(bare)
    with pytest.raises(ValueError, match="ProtocolParams"):
        structure.structure_of(bare, params={"mu": 1.0})


def test_structures_run_through_the_cache(smoke):
    specs, packings = smoke
    got = structure.structures(specs)
    assert [(s.mu, s.initial_phi) for s in got] == [(p.mu, p.initial_phi) for p in specs]
    for s, packing in zip(got, packings):
        assert np.array_equal(s.v, structure.structure_of(packing).v)


def test_wrapping_cells_are_left_out():
    packing = square_grid_packing(cut_rows=(2, 3))
    tess = tessellate(packing)
    assert tess.n_wrapping_cells == 2
    s = structure.structure_of(packing, tessellation=tess)
    assert (s.mu, s.initial_phi, s.seed, s.initial_state) == (0.5, 0.82, 3, "IIS")
    assert s.n_cells == tess.n_cells - 2 and np.all(s.order == 4)
    assert s.n_quadrons == int(tess.valid.sum()) == 4 * s.n_cells
    assert np.allclose(np.sort(s.v * tess.mean_grain_area), np.sort(tess.area[tess.valid]))
    assert np.array_equal(np.bincount(s.cell), s.order)


def test_pooling_seeds_and_arrays(smoke):
    _, packings = smoke
    a = structure.structure_of(packings[0])
    b = dataclasses.replace(structure.structure_of(packings[0]), seed=1)
    other = structure.structure_of(packings[1])
    pooled = structure.pool_seeds([a, other, b])
    assert len(pooled) == 2 and pooled[1] is other
    p = pooled[0]
    assert p.seed == -1 and p.n_seeds == 2 and p.n_grains == 2 * a.n_grains
    assert p.n_quadrons == 2 * a.n_quadrons and p.n_cells == 2 * a.n_cells
    assert np.array_equal(p.cell[: a.n_quadrons], a.cell)
    assert np.array_equal(p.cell[a.n_quadrons:], a.cell + a.n_cells)  # distinct cells across seeds
    assert np.array_equal(p.order[p.cell], p.cell_order)
    assert np.isclose(p.summary["z_mean"], a.summary["z_mean"])
    assert p.label == "LIS, μ = 0.01"
    values, groups = structure.pooled([a, other], "u")
    assert values.size == a.n_quadrons + other.n_quadrons
    assert np.unique(groups).size == a.n_cells + other.n_cells
    rows = structure.records([a, other])
    assert [r["mu"] for r in rows] == [0.01, 10.0]
    with pytest.raises(ValueError, match="empty"):
        structure.pooled([], "u")


def test_inconsistent_arrays_are_refused():
    with pytest.raises(ValueError, match="shape of v"):
        structure.SystemStructure(0.1, 0.76, 0, 10, {}, np.ones(4), np.ones(3), np.zeros(4, int), np.zeros(4, int),
                                  np.array([4]), np.array([1.0]))
    with pytest.raises(ValueError, match="cell ids"):
        structure.SystemStructure(0.1, 0.76, 0, 10, {}, np.ones(4), np.ones(4), np.full(4, 4), np.full(4, 1),
                                  np.array([4]), np.array([1.0]))
