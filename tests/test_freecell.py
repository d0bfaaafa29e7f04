"""The free cell model: exact geometry, closure, acceptance, determinism and errors."""

import math

import numba
import numpy as np
import pytest

from quadrons.freecell import STATUS, cell_geometry, free_cells, solve_cell, v_rpc
from quadrons.sizes import parent_mean_grain_area

pytestmark = pytest.mark.jit_free  # all of them: none needs a DEM packing


def shoelace(p):
    x, y = p[:, 0], p[:, 1]
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


def centres_numpy(r, theta):
    """Independent construction of the centre polygon from radii and turning angles."""
    e = len(r)
    l = r + np.roll(r, -1)
    w = np.cumsum(theta)
    steps = l[:, None] * np.column_stack([np.cos(w), np.sin(w)])
    c = np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])
    return c[:e], c[e], w


def test_v_rpc_values_of_the_paper():
    paper = [0.1838, 0.3183, 0.4381, 0.5513, 0.6610, 0.7685, 0.8745, 0.9797]
    assert np.allclose(v_rpc(np.arange(3, 11)), paper, atol=5e-5)
    with pytest.raises(ValueError, match="order must be >= 3"):
        v_rpc(2)


@pytest.mark.parametrize("e", [3, 4, 5, 6, 8, 10])
def test_regular_cell_gives_exactly_v_rpc(e):
    r = 0.37
    g = cell_geometry(np.full(e, r), np.full(e, 2 * math.pi / e))
    assert g["valid"]
    assert np.allclose(g["area_centre"] / (math.pi * r**2), v_rpc(e), rtol=1e-12)
    assert g["closure_residual"] < 1e-14


def test_order_three_against_the_law_of_cosines():
    fc = free_cells(3, 500, seed=4)
    assert fc.acceptance_rate == 1.0 and fc.n_newton_failures == 0  # three touching discs always close
    for k in range(0, 500, 37):
        r = fc.radii[k]
        a, b, c = r[0] + r[1], r[1] + r[2], r[2] + r[0]  # sides c0c1, c1c2, c2c0
        # independent triangle: c0 at the origin, c1 on the x axis, c2 above
        x2 = (a**2 + c**2 - b**2) / (2 * a)
        tri = np.array([[0.0, 0.0], [a, 0.0], [x2, math.sqrt(c**2 - x2**2)]])
        ours = fc.centres(k)
        # same triangle up to a rotation: compare the interior angles and the side lengths
        for p in (ours, tri):
            assert shoelace(p) > 0
        d_ours = np.linalg.norm(ours - np.roll(ours, -1, axis=0), axis=1)
        d_tri = np.linalg.norm(tri - np.roll(tri, -1, axis=0), axis=1)
        assert np.allclose(d_ours, d_tri, rtol=1e-12)
        # quadrons from the independent triangle: contact point j on side j at r_j from c_j
        u = np.roll(tri, -1, axis=0) - tri
        u /= np.linalg.norm(u, axis=1)[:, None]
        p = tri + r[:, None] * u
        C = p.mean(axis=0)
        areas = [shoelace(np.array([tri[j], p[j], C, p[j - 1]])) for j in range(3)]
        assert np.allclose(fc.area_centre[k], areas, rtol=1e-10)


@pytest.mark.parametrize("e", [4, 6, 9])
@pytest.mark.parametrize("angles, solved", [("simplex", "consecutive"), ("uniform", "spread")])
def test_accepted_cells_close_and_do_not_overlap(e, angles, solved):
    fc = free_cells(e, 400, seed=e, angles=angles, solved=solved)
    assert fc.n_cells == 400
    assert fc.n_attempts == fc.n_cells + sum(fc.rejected.values())
    assert fc.closure_residual.max() < 1e-12
    for k in range(fc.n_cells):
        r, t = fc.radii[k], fc.angles[k]
        c, end, w = centres_numpy(r, t)
        assert np.hypot(*end) < 1e-12  # closes (eq. fcm02), computed independently
        assert abs(t.sum() - 2 * math.pi) < 1e-9  # eq. fcm01
        assert np.all(np.abs(t) <= math.pi + 1e-15)
        d = np.linalg.norm(c[:, None, :] - c[None, :, :], axis=2)
        s = r[:, None] + r[None, :]
        idx = np.arange(e)
        neighbour = (np.abs(idx[:, None] - idx[None, :]) % (e - 1) <= 1) | (np.abs(idx[:, None] - idx[None, :]) == e - 1)
        assert np.allclose(d[np.abs(idx[:, None] - idx[None, :]) == 1], s[np.abs(idx[:, None] - idx[None, :]) == 1])
        assert np.all(d[~neighbour] > s[~neighbour])  # no other disc touches or overlaps
        # the quadrons tile the polygon of centres (centre vertex) and that of the contact points (centroid vertex)
        p = c + r[:, None] * np.column_stack([np.cos(w), np.sin(w)])
        assert fc.area_centre[k].sum() == pytest.approx(shoelace(c), rel=1e-10)
        assert fc.area_centroid[k].sum() == pytest.approx(shoelace(p), rel=1e-10)


def test_counts_and_summary():
    fc = free_cells(6, 2000, seed=1)
    s = fc.summary()
    assert s["n_cells"] == 2000 and s["order"] == 6
    assert s["acceptance_rate"] == pytest.approx(2000 / fc.n_attempts)
    assert s["v_rpc"] == pytest.approx(v_rpc(6))
    assert s["gamma"] == pytest.approx(s["v_mean"] / s["v_rpc"])
    assert s["v_mean"] == pytest.approx(np.abs(fc.area_centre).mean() / parent_mean_grain_area(0.2))
    assert 0 < s["gamma"] < 1  # irregular cells have smaller quadrons than the regular one (paper, Fig. 17)
    assert set(fc.rejected) == set(STATUS) - {"accepted"}


def test_deterministic_and_independent_of_threads():
    a = free_cells(7, 3000, seed=11)
    b = free_cells(7, 3000, seed=11)
    assert np.array_equal(a.radii, b.radii) and np.array_equal(a.area_centre, b.area_centre)
    assert a.n_attempts == b.n_attempts and a.rejected == b.rejected
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        c = free_cells(7, 3000, seed=11)
    finally:
        numba.set_num_threads(old)
    assert np.array_equal(a.area_centre, c.area_centre) and np.array_equal(a.angles, c.angles)
    d = free_cells(7, 3000, seed=12)
    assert not np.array_equal(a.radii, d.radii)


def test_stopping_at_exactly_n_cells_does_not_depend_on_block_size():
    """The first 100 accepted cells of a run of 1000 are the 100 cells of a run of 100."""
    big = free_cells(5, 1000, seed=3)
    small = free_cells(5, 100, seed=3)
    assert np.array_equal(big.radii[:100], small.radii)


def test_solve_cell_recovers_a_perturbed_regular_hexagon():
    e = 6
    t = np.full(e, 2 * math.pi / e)
    t[3:] += np.array([0.05, -0.08, 0.02])
    out, ok = solve_cell(np.full(e, 0.5), t)
    assert ok
    assert np.allclose(out, 2 * math.pi / e, atol=1e-12)
    assert cell_geometry(np.full(e, 0.5), out)["valid"]


def test_vertex_choice():
    fc = free_cells(6, 500, seed=2, vertex="centroid")
    assert fc.vertex == "centroid"
    assert np.allclose(fc.v, np.abs(fc.area_centroid).ravel() / fc.mean_grain_area)
    s = fc.summary()
    assert "v_mean_centre" in s and s["v_mean_centre"] > s["v_mean"]  # the chord midpoint cuts off the disc caps


@pytest.mark.parametrize(
    "kwargs, pattern",
    [
        (dict(order=2, n_cells=10), r"order \(the cell order e\) must be an integer >= 3"),
        (dict(order=6, n_cells=0), r"n_cells must be an integer >= 1"),
        (dict(order=6, n_cells=-5), r"n_cells must be an integer >= 1"),
        (dict(order=6, n_cells=10, sigma=-0.1), r"sigma must be finite and >= 0"),
        (dict(order=6, n_cells=10, angles="gaussian"), r"angles must be one of simplex, uniform"),
        (dict(order=6, n_cells=10, vertex="middle"), r"vertex must be one of centre, centroid"),
        (dict(order=6.5, n_cells=10), r"must be an integer"),
        (dict(order=6, n_cells=10, median=0), r"median diameter must be positive"),
    ],
)
def test_bad_arguments(kwargs, pattern):
    with pytest.raises(ValueError, match=pattern):
        free_cells(**kwargs)


def test_hopeless_request_is_a_clear_error():
    with pytest.raises(ValueError, match=r"accepted in 50 attempts"):
        free_cells(10, 10_000, seed=0, max_attempts=50)


def test_cell_shapes_match_the_quadrons_and_the_tessellation_construction():
    fc = free_cells(6, 300, seed=5)
    area, aspect = fc.cell_shapes("centre")
    assert np.allclose(area, fc.area_centre.sum(axis=1), rtol=1e-10)
    area_g, _ = fc.cell_shapes("centroid")
    assert np.allclose(area_g, fc.area_centroid.sum(axis=1), rtol=1e-10)
    assert np.all(aspect >= 1.0)
    # a regular hexagon has aspect 1; a 2:1 rectangle's polygon has aspect 2
    g = cell_geometry(np.full(6, 0.5), np.full(6, math.pi / 3))
    from quadrons.freecell import polygon_shapes

    a, asp = polygon_shapes(g["centres"][None])
    assert asp[0] == pytest.approx(1.0, abs=1e-12)
    rect = np.array([[[0, 0], [2, 0], [2, 1], [0, 1]]], float)
    a, asp = polygon_shapes(rect)
    assert a[0] == pytest.approx(2.0) and asp[0] == pytest.approx(2.0)


def test_cell_areas_recompute_the_ensemble_bit_for_bit():
    from quadrons.freecell import cell_areas

    fc = free_cells(7, 1500, seed=21)
    ac, ag, res = cell_areas(fc.radii, fc.angles)
    assert np.array_equal(ac, fc.area_centre) and np.array_equal(ag, fc.area_centroid)
    assert np.array_equal(res, fc.closure_residual)
    with pytest.raises(ValueError, match="one shape"):
        cell_areas(fc.radii, fc.angles[:, :3])


def test_status_codes_keep_their_numbers():
    """The named codes the kernel writes are the values of ``STATUS`` (the cached cells' ``rejected`` keys)."""
    from quadrons import freecell

    assert STATUS == {"accepted": 0, "newton": 1, "winding": 2, "overlap": 3, "crossing": 4, "residual": 5,
                      "no_root": 6}
    assert {k: getattr(freecell, f"STATUS_{k.upper()}") for k in STATUS} == STATUS
