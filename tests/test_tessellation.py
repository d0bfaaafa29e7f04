"""The quadron tessellation: exact identities on lattices, constructed awkward cases, random graphs and DEM packings."""

import math
import shutil
import subprocess

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from lattices import square_grid, triangular_lattice

from quadrons.packing import Packing
from quadrons.tessellation import EPSILON, tessellate

SQRT3 = math.sqrt(3.0)


# ---------------------------------------------------------------------------------------------------------- builders
def graph_packing(pos, contacts, box, radius=0.1):
    """A packing with an explicit contact list. Equal radii put every contact point at the midpoint of its pair."""
    c = np.sort(np.asarray(contacts, dtype=np.int64), axis=1)
    c = np.unique(c, axis=0)
    d = np.asarray(pos)[c[:, 1]] - np.asarray(pos)[c[:, 0]]
    d -= box * np.round(d / box)
    radius = min(radius, 0.45 * float(np.hypot(d[:, 0], d[:, 1]).min()))  # no overlaps: midpoints stay put
    return Packing(positions=pos, radii=np.full(len(pos), radius), box=box, contacts=c)


def multiset(t, decimals=9):
    """Sorted (e, V_q) pairs, rounded: the tessellation's content independent of labels and position."""
    keys = np.column_stack([t.cell_order, np.round(t.area, decimals)])
    return keys[np.lexsort((keys[:, 1], keys[:, 0]))]


def check_identities(t, box_area, rel=1e-12):
    """Identities that hold for every tessellation, whatever the geometry."""
    assert t.signed_area.sum() == pytest.approx(box_area, rel=rel)
    assert t.n_quadrons == 2 * t.n_edges
    assert t.order.sum() == t.n_quadrons
    # every quadron of cell f is listed once in the CSR, and cell_order is the cell's order
    assert np.array_equal(np.sort(t.cell_quadrons), np.arange(t.n_quadrons))
    assert np.array_equal(t.cell_order, t.order[t.cell])
    assert np.allclose(np.bincount(t.cell, weights=t.signed_area, minlength=t.n_cells), t.cell_area)
    # 1/2 Tr C^q = signed area (eq. Vq with the paper's epsilon)
    assert np.allclose(0.5 * np.trace(t.structure_tensor, axis1=1, axis2=2), t.signed_area, atol=1e-14 * box_area)


# ---------------------------------------------------------------------------------------------------------- lattices
@pytest.mark.jit_free
def test_triangular_lattice_all_cells_of_order_three_and_equal_quadrons():
    p = triangular_lattice(8, 6)
    t = tessellate(p)
    assert np.all(t.order == 3)
    assert t.n_cells == 2 * p.n_grains
    check_identities(t, p.box_area)
    # every quadron equal: the cell (equilateral triangle, side 1) split into 3
    assert np.allclose(t.area, SQRT3 / 12, rtol=1e-12)
    assert np.allclose(t.v, 1 / math.tan(math.pi / 3) / math.pi)  # v^RPC(3) = 0.1838
    assert np.allclose(t.aspect_ratio, 1.0)
    assert t.euler_characteristic == 0
    assert t.z_mean == 6.0 and t.e_mean == 2 * 6 / (6 - 2)


@pytest.mark.jit_free
def test_square_lattice_order_four():
    nx, ny = 5, 7
    pos, _, box = square_grid(nx, ny)
    p = Packing(positions=pos, radii=np.full(nx * ny, 0.5), box=box)  # contacts from geometry
    t = tessellate(p)
    assert np.all(t.order == 4)
    check_identities(t, p.box_area)
    assert np.allclose(t.area, 0.25) and np.allclose(t.v, 1 / math.pi)  # v^RPC(4) = 1/pi
    assert t.euler_characteristic == 0
    assert np.allclose(t.aspect_ratio, 1.0)


@pytest.mark.jit_free
def test_quadron_vectors_on_the_square_lattice():
    """r circulates the grain anticlockwise; R points from the grain centre to the cell centre."""
    pos, c, box = square_grid(4, 4)
    t = tessellate(graph_packing(pos, c, box))
    # For every quadron, r is a rotation of the grain-to-cell diagonal: anticlockwise around the grain means
    # r x (p - x_g) ... the grain's contact points go anticlockwise: (p_a - x_g) x (p_b - x_g) < 0 for r = p_a - p_b.
    R = t.R
    assert np.allclose(np.abs(R), 0.5)
    cross = R[:, 0] * t.r[:, 1] - R[:, 1] * t.r[:, 0]
    assert np.all(cross > 0)
    er = t.r @ EPSILON.T
    assert np.allclose(er[:, 0], t.r[:, 1]) and np.allclose(er[:, 1], -t.r[:, 0])


@pytest.mark.jit_free
def test_stretched_lattice_aspect_ratio():
    """A rectangular lattice a x b has rectangular cells; the second-moment ellipse of an a x b rectangle has axis ratio a/b."""
    pos, c, box = square_grid(4, 6)
    pos = pos * np.array([2.0, 1.0])
    t = tessellate(graph_packing(pos, c, box * np.array([2.0, 1.0])))
    assert np.allclose(t.aspect_ratio, 2.0)
    assert np.allclose(t.second_moment[:, 0, 0], 2.0**3 * 1.0 / 12)
    assert np.allclose(t.second_moment[:, 1, 1], 2.0 * 1.0**3 / 12)
    assert np.allclose(t.second_moment[:, 0, 1], 0.0, atol=1e-12)


# ---------------------------------------------------------------------------------------------------------- awkward cases
def _holed_square(nx=8, ny=8):
    """Square lattice with the 2 x 2 block of grains (3..4, 3..4) removed: a 3 x 3 hole of order 12."""
    pos, c, box = square_grid(nx, ny)
    idx = lambda col, row: row * nx + col  # noqa: E731
    removed = {idx(a, b) for a in (3, 4) for b in (3, 4)}
    keep = ~np.isin(c, list(removed)).any(axis=1)
    return pos, c[keep], box, idx, removed


def _reindex(pos, contacts, removed):
    """Drop the removed grains and renumber."""
    alive = np.ones(len(pos), bool)
    alive[list(removed)] = False
    new = -np.ones(len(pos), np.int64)
    new[alive] = np.arange(alive.sum())
    return pos[alive], new[contacts]


@pytest.mark.jit_free
def test_hole_is_one_cell_of_order_twelve():
    pos, c, box, idx, removed = _holed_square()
    pos, c = _reindex(pos, c, removed)
    t = tessellate(graph_packing(pos, c, box))
    check_identities(t, 64.0)
    assert sorted(np.unique(t.order)) == [4, 12]
    assert np.sum(t.order == 12) == 1
    assert t.euler_characteristic == 0
    big = int(np.flatnonzero(t.order == 12)[0])
    # the hole's region is bounded by contact points and grain centroids: each of the 8 rim grains with three
    # contacts has its centroid 1/6 outside the rim line, adding a triangle of base 1 and height 1/6
    assert t.cell_area[big] == pytest.approx(9.0 + 8 / 12, rel=1e-12)
    assert np.allclose(t.cell_centroid[big], [3.5, 3.5])


@pytest.mark.jit_free
def test_bridge_grain_visited_twice():
    """A triangle hung in the hole by one contact chain: the chain's grains are visited twice by the hole cell."""
    pos, c, box, idx, removed = _holed_square()
    extra = np.array([[3.5, 2.6], [3.2, 3.3], [3.8, 3.3], [3.5, 3.9]])  # B, T1, T2, T3
    n0 = len(pos)
    B, T1, T2, T3 = n0, n0 + 1, n0 + 2, n0 + 3
    pos = np.vstack([pos, extra])
    L = idx(3, 2)
    c = np.vstack([c, [[L, B], [B, T1], [B, T2], [T1, T2], [T1, T3], [T2, T3]]])
    pos, c = _reindex(pos, c, removed)
    t = tessellate(graph_packing(pos, c, box))
    check_identities(t, 64.0)
    assert t.euler_characteristic == 0
    assert t.n_islands == 0
    hole = int(np.argmax(t.order))
    assert t.order[hole] == 18  # 12 rim visits + B, T1, T3, T2, B, and L again
    assert t.cell_distinct_grains[hole] == 16
    assert sorted(t.order[t.order == 3].tolist()) == [3, 3]  # the two triangles B-T1-T2 and T1-T2-T3
    # the bridge contact L-B is met from both sides: its contact point counts twice in the hole's centroid
    he = t.cell_quadrons[t.cell_ptr[hole]: t.cell_ptr[hole + 1]]
    contacts_met = t.contact_a[he]
    twice = np.flatnonzero(np.bincount(contacts_met) == 2)
    assert len(twice) == 1  # the walk L-B-T1-T3-T2-B-L meets L-B in both directions, the others once
    assert sorted(t.contacts[twice[0]].tolist()) == sorted([int(x) for x in np.flatnonzero(np.isclose(pos, [3.5, 2.6]).all(1))] + [idx(3, 2) - sum(1 for r in removed if r < idx(3, 2))])
    assert t.summary()["n_cells_with_repeated_grain"] == 1


@pytest.mark.jit_free
def test_island_is_dropped_and_counted():
    pos, c, box, idx, removed = _holed_square()
    n0 = len(pos)
    pos = np.vstack([pos, [[3.2, 3.2], [3.8, 3.2], [3.5, 3.8]]])
    c = np.vstack([c, [[n0, n0 + 1], [n0 + 1, n0 + 2], [n0, n0 + 2]]])
    pos, c = _reindex(pos, c, removed)
    t = tessellate(graph_packing(pos, c, box))
    assert t.n_islands == 1 and t.n_island_grains == 3
    assert t.network.n_rattlers == 0  # the island's grains have two contacts each: not rattlers
    assert not t.in_network[-3:].any() and t.in_network[:-3].all()
    check_identities(t, 64.0)
    assert t.euler_characteristic == 0
    assert np.sum(t.order == 12) == 1  # the hole stays one cell
    s = t.summary()
    assert s["n_islands"] == 1 and s["e_mean"] == pytest.approx(s["e_mean_euler"])


@pytest.mark.jit_free
def test_cells_crossing_the_boundary_are_whole():
    """Translate a jittered lattice so that cells straddle the periodic boundary: nothing changes."""
    p = triangular_lattice(6, 6, jitter=0.05, seed=3)  # overlaps up to ~20%: switch the overlap guard off
    t0 = tessellate(p, max_overlap=None)
    shifted = Packing(positions=p.positions + np.array([2.71, -1.3]), radii=p.radii, box=p.box)
    t1 = tessellate(shifted, max_overlap=None)
    assert np.allclose(multiset(t0), multiset(t1))
    check_identities(t1, p.box_area)


@pytest.mark.jit_free
def test_network_that_does_not_span_has_wrapping_cells():
    """Cut the vertical contacts between two rows: the cut is a face winding around the box; it is flagged."""
    nx, ny = 6, 6
    pos, c, box = square_grid(nx, ny)
    row = lambda k: k // nx  # noqa: E731
    cut = np.array([(row(a) == 2 and row(b) == 3) for a, b in c])
    t = tessellate(graph_packing(pos, c[~cut], box))
    assert t.n_wrapping_cells == 2  # the annulus is met by two boundary walks, each winding once in x
    assert t.euler_characteristic == 2
    assert np.all(t.order[~t.wraps] == 4)
    assert t.valid.sum() == 4 * np.sum(~t.wraps)
    assert np.all(np.isnan(t.aspect_ratio[t.wraps]))
    assert t.summary()["n_wrapping_cells"] == 2


@pytest.mark.jit_free
def test_grain_with_collinear_contacts():
    """A grain inserted at the midpoint of a lattice contact has two opposite contacts (collinear contact points)."""
    pos, c, box = square_grid(5, 5)
    k = 7
    a, b = c[k]
    mid = pos[a] + np.array([0.5, 0.0]) if np.allclose(pos[b] - pos[a], [1, 0]) else pos[a] + np.array([0.0, 0.5])
    n0 = len(pos)
    c2 = np.vstack([np.delete(c, k, axis=0), [[a, n0], [b, n0]]])
    pos2 = np.vstack([pos, mid])
    t = tessellate(graph_packing(pos2, c2, box))
    check_identities(t, 25.0)
    assert t.euler_characteristic == 0
    assert np.allclose(t.grain_centroids[n0], mid)  # the centroid of two opposite contact points is the centre
    assert sorted(t.order[t.order != 4].tolist()) == [5, 5]
    mine = t.grain == n0
    # each pentagon's contact points: (1/4, 0), (3/4, 0), (1, 1/2), (1/2, 1), (0, 1/2) -> centroid (1/2, 2/5), so
    # R = (0, 2/5) from the inserted grain, r has length 1/2, and each of its two quadrons has area 1/10
    assert mine.sum() == 2 and np.allclose(t.area[mine], 0.1, rtol=1e-12)


@pytest.mark.jit_free
def test_overlapping_everything_is_a_clear_error():
    """Radii given as diameters: every neighbour pair overlaps by half its radii sum."""
    p = triangular_lattice(6, 6)
    doubled = Packing(positions=p.positions, radii=2 * p.radii, box=p.box)
    with pytest.raises(ValueError, match=r"overlap by 50% of their radii sum"):
        tessellate(doubled)


@pytest.mark.jit_free
def test_no_network_is_a_clear_error():
    pos = np.array([[1.0, 1.0], [5.0, 5.0]])
    with pytest.raises(ValueError, match="no contacts"):
        tessellate(Packing(positions=pos, radii=np.array([0.5, 0.5]), box=np.array([10.0, 10.0])))
    pos = np.array([[1.0, 1.0], [1.9, 1.0], [5.0, 5.0]])
    with pytest.raises(ValueError, match="rattler"):
        tessellate(Packing(positions=pos, radii=np.array([0.5, 0.5, 0.5]), box=np.array([10.0, 10.0])))


# ---------------------------------------------------------------------------------------------------------- random graphs
def periodic_delaunay(n, seed, remove_frac):
    """Random points on the unit-density torus, the periodic Delaunay graph, some edges removed (keeping degree >= 3)."""
    from scipy.spatial import Delaunay

    rng = np.random.default_rng(seed)
    L = math.sqrt(n)
    pos = rng.uniform(0, L, size=(n, 2))
    shifts = np.array([(a, b) for a in (-1, 0, 1) for b in (-1, 0, 1)], float) * L
    ext = (pos[None, :, :] + shifts[:, None, :]).reshape(-1, 2)
    tri = Delaunay(ext)
    s = tri.simplices
    e = np.vstack([s[:, [0, 1]], s[:, [1, 2]], s[:, [0, 2]]])
    central = (e // n == 4).any(axis=1)
    e = e[central]
    d = ext[e[:, 1]] - ext[e[:, 0]]
    pairs = e % n
    mi = pos[pairs[:, 1]] - pos[pairs[:, 0]]
    mi -= L * np.round(mi / L)
    if not np.allclose(mi, d):  # an edge longer than half the box: not a valid minimum-image graph
        return None
    pairs = np.unique(np.sort(pairs, axis=1), axis=0)
    if np.any(pairs[:, 0] == pairs[:, 1]):
        return None
    deg = np.bincount(pairs.ravel(), minlength=n)
    keep = np.ones(len(pairs), bool)
    for k in rng.permutation(len(pairs))[: int(remove_frac * len(pairs))]:
        a, b = pairs[k]
        if deg[a] > 3 and deg[b] > 3:
            keep[k] = False
            deg[a] -= 1
            deg[b] -= 1
    return pos, pairs[keep], np.array([L, L])


@pytest.mark.jit_free
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n=st.integers(30, 120),
    seed=st.integers(0, 2**31 - 1),
    remove=st.floats(0.0, 0.35),
    shift=st.tuples(st.floats(-50, 50), st.floats(-50, 50)),
    transform=st.sampled_from(["none", "reflect_x", "reflect_y", "swap"]),
)
def test_random_planar_graphs_identities_and_invariance(n, seed, remove, shift, transform):
    built = periodic_delaunay(n, seed, remove)
    assume(built is not None)
    pos, c, box = built
    p = graph_packing(pos, c, box, radius=0.05)
    t = tessellate(p)
    check_identities(t, p.box_area, rel=1e-10)
    assume(t.n_wrapping_cells == 0 and t.n_islands == 0)
    assert t.euler_characteristic == 0
    assert t.e_mean == pytest.approx(2 * t.z_mean / (t.z_mean - 2), rel=1e-12)
    # a Delaunay graph with edges removed is a straight-line embedding: every cell is a simple polygon, every
    # quadron has a positive signed area only if the grain centroid and cell centroid sit on opposite sides;
    # the absolute areas sum to at least the box area
    assert t.area.sum() >= p.box_area * (1 - 1e-12)

    # relabel, translate, reflect or swap axes: the multiset of (e, V_q) is unchanged
    rng = np.random.default_rng(seed + 1)
    perm = rng.permutation(n)
    inv = np.argsort(perm)
    q = pos[perm] + np.array(shift)
    cc = inv[c]
    b = box.copy()
    if transform == "reflect_x":
        q[:, 0] = -q[:, 0]
    elif transform == "reflect_y":
        q[:, 1] = -q[:, 1]
    elif transform == "swap":
        q = q[:, ::-1]
        b = b[::-1]
    t2 = tessellate(graph_packing(q, cc, b, radius=0.05))
    assert np.allclose(multiset(t), multiset(t2), atol=1e-9)


@pytest.mark.jit_free
def test_periodic_replica_repeats_every_quadron():
    """Tiling the torus 2 x 3 times (Packing.replicate) repeats every (e, V_q) six times."""
    built = periodic_delaunay(60, 11, 0.2)
    assert built is not None
    pos, c, box = built
    p = graph_packing(pos, c, box, radius=0.05)
    t = tessellate(p)
    big = tessellate(p.replicate(2, 3))
    assert big.n_quadrons == 6 * t.n_quadrons
    assert big.euler_characteristic == 0
    assert np.allclose(np.repeat(multiset(t), 6, axis=0), multiset(big), atol=1e-9)


# ---------------------------------------------------------------------------------------------------------- tilted boxes
@pytest.mark.jit_free
@pytest.mark.parametrize("seed, gamma", [(3, 0.3), (5, -0.45), (7, 0.12), (9, 1.0)])
def test_sheared_graph_keeps_every_quadron_area(seed, gamma):
    """Shear a periodic graph affinely, x' = x + gamma y, into a tilted box (tilt gamma Ly, reduced): an
    orientation-preserving linear map keeps the angular order of every grain's contacts, so the cells and their
    orders are the same; with equal radii every contact point is a midpoint, so all vertices move affinely, r and
    R become S r and S R, and each quadron's signed area (a cross product, det S = 1) is unchanged."""
    built = periodic_delaunay(80, seed, 0.2)
    assert built is not None
    pos, c, box = built
    p = graph_packing(pos, c, box, radius=0.05)
    t = tessellate(p)
    S = np.array([[1.0, gamma], [0.0, 1.0]])
    q = Packing(positions=pos @ S.T, radii=p.radii, box=box, contacts=p.contacts, tilt=gamma * box[1])
    sheared = q.minimum_image(q.positions[p.contacts[:, 1]] - q.positions[p.contacts[:, 0]])
    original = p.minimum_image(pos[p.contacts[:, 1]] - pos[p.contacts[:, 0]])
    np.testing.assert_allclose(sheared, original @ S.T, atol=1e-9)  # every contact is still its minimum image
    ts = tessellate(q)
    check_identities(ts, q.box_area, rel=1e-10)
    assert ts.euler_characteristic == 0 and ts.n_wrapping_cells == 0
    assert np.array_equal(ts.cell_order, t.cell_order) and np.array_equal(ts.cell, t.cell)
    np.testing.assert_allclose(ts.signed_area, t.signed_area, rtol=0, atol=1e-12 * box[0] ** 2)
    np.testing.assert_allclose(ts.r, t.r @ S.T, atol=1e-12 * box[0])
    np.testing.assert_allclose(ts.R, t.R @ S.T, atol=1e-12 * box[0])
    assert ts.summary()["box_tilt"] == q.tilt


def test_tilted_supercell_is_the_orthogonal_replica(smoke_packings):
    """The lattice spanned by (2 Lx, 0) and (Lx, Ly) is a sublattice of the packing's own: two copies of the
    packing in that tilted box (tilt Lx, reduced to -Lx) are the same infinite packing as its 2 x 1 replica, so
    every statistic must agree, contacts found from geometry through the tilted image search."""
    p = smoke_packings[0]
    lx, ly = p.box
    tilted = Packing(positions=np.vstack([p.positions, p.positions + [lx, 0.0]]), radii=np.tile(p.radii, 2),
                     box=[2 * lx, ly], tilt=lx)
    assert tilted.tilt == -lx
    flat = p.replicate(2, 1)
    ta = tessellate(tilted, from_geometry=True, tol=0.0)
    tb = tessellate(flat, from_geometry=True, tol=0.0)
    assert ta.n_quadrons == tb.n_quadrons and ta.n_cells == tb.n_cells
    assert ta.euler_characteristic == 0 and ta.n_wrapping_cells == 0
    assert np.allclose(multiset(ta), multiset(tb), atol=1e-9)
    sa, sb = ta.summary(), tb.summary()
    for key in ("z_mean", "phi", "phi_prime", "e_mean", "v_mean", "rattler_fraction", "n_rattlers"):
        assert sa[key] == pytest.approx(sb[key], rel=1e-12), key
    assert ta.signed_area.sum() == pytest.approx(2 * lx * ly, rel=1e-12)
    # the cell centroids are wrapped into the parallelogram
    c = ta.cell_centroid
    t_frac = c[:, 1] / ly
    s_frac = (c[:, 0] - tilted.tilt * t_frac) / (2 * lx)
    assert s_frac.min() >= -1e-12 and s_frac.max() < 1 + 1e-12 and t_frac.min() >= 0 and t_frac.max() < 1


def run_lammps(tmp_path, p, boundary, commands):
    """Run LAMMPS on packing ``p`` (a data file of atom style sphere, box [0, Lx] x [0, Ly]; Hookean granular
    contacts, NVE of discs) with ``commands`` after the set-up, and read back its final dump (17 digits)."""
    lx, ly = p.box
    lines = ["quadrons test", "", f"{p.n_grains} atoms", "1 atom types", "", f"0 {float(lx)!r} xlo xhi",
             f"0 {float(ly)!r} ylo yhi", "-0.5 0.5 zlo zhi", "", "Atoms # sphere", ""]
    lines += [f"{k + 1} 1 {2 * float(r)!r} {6 / (math.pi * 2 * float(r))!r} {float(x)!r} {float(y)!r} 0.0"
              for k, ((x, y), r) in enumerate(zip(p.positions, p.radii))]
    (tmp_path / "in.data").write_text("\n".join(lines) + "\n")
    deck = f"""units lj
dimension 2
boundary {boundary}
atom_style sphere
comm_modify vel yes
read_data in.data
pair_style gran/hooke/history 1.0 0.25 0.5 0.0 0.5 1
pair_coeff * *
neighbor 0.3 bin
neigh_modify delay 0 every 1 check yes
fix 1 all nve/sphere disc
fix 2 all enforce2d
timestep 0.02
{commands}
write_dump all custom out.dump id x y z radius modify format float %.17g
"""
    (tmp_path / "in.deck").write_text(deck)
    subprocess.run(["lmp", "-in", "in.deck", "-log", "none"], cwd=tmp_path, check=True, capture_output=True,
                   timeout=300)
    return Packing.load(tmp_path / "out.dump")


@pytest.mark.skipif(shutil.which("lmp") is None, reason="LAMMPS (Debian's lammps, executable lmp) is not installed")
def test_packing_sheared_by_lammps(tmp_path, smoke_packings):
    """Another code's sheared packing: LAMMPS shears a DEM packing (fix deform xy, Lees-Edwards remap of the
    velocities) past a box flip; its triclinic dump is tessellated with the exact identities of the torus."""
    p = smoke_packings[1].replicate(2, 2)
    lx, ly = p.box
    q = run_lammps(tmp_path, p, "p p p", """change_box all triclinic
fix 3 all deform 1 xy erate 0.005 remap v
run 8000""")
    bounds = (tmp_path / "out.dump").read_text().splitlines()[5].split()
    xy = float(bounds[2])
    assert q.tilt == pytest.approx(xy, rel=1e-14) and abs(xy) > 0.05 * lx  # sheared by 0.8, flipped once
    assert abs(0.8 * ly - xy) > 0.5 * lx
    t = tessellate(q)
    check_identities(t, q.box_area, rel=1e-10)
    assert t.euler_characteristic == 0 and t.n_wrapping_cells == 0
    s = t.summary()
    assert s["e_mean"] == pytest.approx(s["e_mean_euler"], rel=1e-12)
    assert s["box_tilt"] == q.tilt


# ---------------------------------------------------------------------------------------------------------- bounded boxes
def cells_by_grains(t, grain_ids):
    """{sorted grain ids of the cell: cell index} (the ids mapped through ``grain_ids``)."""
    out = {}
    for f in range(t.n_cells):
        q = t.cell_quadrons[t.cell_ptr[f]:t.cell_ptr[f + 1]]
        out.setdefault(tuple(sorted(grain_ids[t.grain[q]].tolist())), []).append(f)
    return out


def window(p, lo, hi, periodic):
    """The grains of ``p`` with centres in the window [lo, hi] (per bounded axis), their contacts among
    themselves, as a packing bounded along the axes where ``periodic`` is False (an experiment's field of view)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    inside = np.ones(p.n_grains, bool)
    for a in (0, 1):
        if not periodic[a]:
            inside &= (p.positions[:, a] > lo[a]) & (p.positions[:, a] < hi[a])
    idx = np.flatnonzero(inside)
    new = -np.ones(p.n_grains, np.int64)
    new[idx] = np.arange(idx.size)
    c = p.contacts[inside[p.contacts[:, 0]] & inside[p.contacts[:, 1]]]
    shift = np.where(periodic, 0.0, lo)
    box = np.where(periodic, p.box, hi - lo)
    return Packing(positions=p.positions[idx] - shift, radii=p.radii[idx], box=box, contacts=np.sort(new[c], axis=1),
                   periodic=tuple(periodic)), idx


@pytest.mark.parametrize("periodic, n_outer", [((False, False), 1), ((True, False), 2), ((False, True), 2)])
def test_field_of_view_keeps_the_bulk_cells(smoke_packings, periodic, n_outer):
    """Cut a window out of a periodic DEM packing (an experiment sees a field of view; a shear cell has walls):
    its outer face(s) are dropped, V - E + F = 2 - (outer faces), and every cell away from the edges (no grain on
    an outer face) is a cell of the periodic packing: the same grains, order and area, bit for bit up to
    round-off."""
    p = smoke_packings[0].replicate(3, 3)
    t = tessellate(p)
    w, idx = window(p, 0.2 * p.box, 0.8 * p.box, periodic)
    tw = tessellate(w)
    assert tw.n_outer_faces == n_outer
    assert tw.euler_characteristic == tw.euler_expected == 2 - n_outer
    assert tw.n_wrapping_cells == 0
    assert 0 < tw.boundary.sum() < tw.n_cells
    periodic_cells = cells_by_grains(t, np.arange(p.n_grains))
    n_interior = 0
    for key, fs in cells_by_grains(tw, idx).items():
        for f in fs:
            if tw.boundary[f]:
                continue
            n_interior += 1
            g = periodic_cells[key][0]
            assert tw.order[f] == t.order[g]
            assert tw.cell_area[f] == pytest.approx(t.cell_area[g], rel=1e-11)
    s = tw.summary()
    assert n_interior == s["n_interior_cells"] > 0.4 * tw.n_cells
    # a grain off the outer face keeps all its contacts: its degree is the bulk's
    deg_w = np.bincount(tw.contacts.ravel(), minlength=w.n_grains)
    deg_p = np.bincount(t.contacts.ravel(), minlength=p.n_grains)
    inner = tw.in_network & ~tw.edge_grains
    assert inner.sum() == s["n_interior_grains"] > 0
    np.testing.assert_array_equal(deg_w[inner], deg_p[idx[inner]])
    assert s["z_mean_interior"] == pytest.approx(deg_p[idx[inner]].mean(), rel=1e-15)
    assert tw.edge_grains.any() and not (tw.edge_grains & ~tw.in_network).any()
    assert s["box_periodic"] == "".join("p" if f else "f" for f in periodic)
    # the quadron tables hold the kept cells only, consistently
    assert tw.n_quadrons == tw.order.sum() == len(tw.grain)
    assert np.array_equal(np.sort(tw.cell_quadrons), np.arange(tw.n_quadrons))
    assert np.array_equal(tw.cell_order, tw.order[tw.cell])
    assert np.allclose(np.bincount(tw.cell, weights=tw.signed_area, minlength=tw.n_cells), tw.cell_area)
    assert np.all(tw.signed_area[tw.valid] > 0) and not tw.valid[tw.boundary[tw.cell]].any()
    # the signed areas no longer add up to the box: the region inside the outer boundary is smaller
    assert 0 < tw.signed_area.sum() < w.box_area


@pytest.mark.jit_free
def test_open_square_patch():
    """A bounded n x n square grid: (n-1)^2 cells of order 4, V - E + F = 1; the cells away from the rim are unit
    squares (their grains' centroids are their centres), the rim ring's are not."""
    n = 7
    pos, c, box = square_grid(n, n)
    inner = (pos[c[:, 0]] - pos[c[:, 1]])
    keep = np.all(np.abs(inner) <= 1.0 + 1e-12, axis=1)  # drop the periodic wrap-around bonds
    p = Packing(positions=pos + 0.5, radii=np.full(n * n, 0.5), box=box, contacts=np.sort(c[keep], axis=1),
                periodic=(False, False))
    t = tessellate(p)
    assert t.n_cells == (n - 1) ** 2 and np.all(t.order == 4)
    assert t.euler_characteristic == 1 == t.euler_expected and t.n_outer_faces == 1
    assert t.boundary.sum() == (n - 1) ** 2 - (n - 3) ** 2
    np.testing.assert_allclose(t.cell_area[~t.boundary], 1.0, rtol=1e-12)
    assert not np.allclose(t.cell_area[t.boundary], 1.0)


@pytest.mark.jit_free
def test_crossing_contacts_on_a_plane_are_refused():
    """Two contacts that cross (not a packing of touching discs): the faces of the rotation system are not those
    of a plane graph (V - E + F = -1, not 1)."""
    pos = np.array([[1.0, 1.0], [3.0, 1.0], [3.0, 3.0], [1.0, 3.0]])
    c = np.array([[0, 1], [1, 2], [2, 3], [0, 3], [0, 2], [1, 3]])
    p = Packing(positions=pos, radii=np.full(4, 0.4), box=[4.0, 4.0], contacts=c, periodic=(False, False))
    with pytest.raises(ValueError, match=r"V - E \+ F = -1 over the cells, where a network of non-crossing contacts "
                                         r"with 1 outer face\(s\) has 1: contacts cross"):
        tessellate(p, max_overlap=None)


@pytest.mark.skipif(shutil.which("lmp") is None, reason="LAMMPS (Debian's lammps, executable lmp) is not installed")
def test_packing_between_lammps_walls(tmp_path, smoke_packings):
    """Another code's bounded packing: a field of view of a DEM packing relaxed by LAMMPS between granular walls
    (boundary f f p, fix wall/gran at the four sides); its dump is read as bounded and tessellated with the plane's
    identities (one outer face, V - E + F = 1)."""
    p = smoke_packings[1].replicate(3, 3)
    w, _ = window(p, 0.1 * p.box, 0.9 * p.box, (False, False))
    lx, ly = w.box
    q = run_lammps(tmp_path, w, "f f p", f"""fix 3 all wall/gran hooke/history 1.0 0.25 0.5 0.0 0.5 1 xplane 0.0 {float(lx)!r}
fix 4 all wall/gran hooke/history 1.0 0.25 0.5 0.0 0.5 1 yplane 0.0 {float(ly)!r}
fix 5 all viscous 0.05
run 3000""")
    assert q.periodic == (False, False) and q.n_grains == w.n_grains
    t = tessellate(q)
    assert t.n_outer_faces == 1 and t.euler_characteristic == 1 == t.euler_expected
    s = t.summary()
    assert 0 < s["n_interior_cells"] < s["n_cells"] and s["box_periodic"] == "ff"
    assert np.all(t.signed_area[t.valid] > 0) and t.n_wrapping_cells == 0


# ---------------------------------------------------------------------------------------------------------- DEM packings
@pytest.fixture(scope="module")
def smoke_packings(smoke_lis_assemblies):
    """The smoke preset's LIS packings at mu = 0.01 and 10 (``conftest.py``)."""
    return smoke_lis_assemblies[1]


def test_dem_packings_exact_identities(smoke_packings):
    for p in smoke_packings:
        t = tessellate(p)
        check_identities(t, p.box_area, rel=1e-11)
        assert t.n_wrapping_cells == 0 and t.n_islands == 0
        assert t.euler_characteristic == 0
        s = t.summary()
        assert s["e_mean"] == pytest.approx(s["e_mean_euler"], rel=1e-12)
        assert s["n_quadrons"] == pytest.approx(s["n_network_grains"] * s["z_mean_network"], rel=1e-12)
        assert s["z_mean"] == s["z_mean_network"]
        # v-bar identities (eq. mod_phi): exact with matching normalisations
        assert s["v_mean"] == pytest.approx(1 / ((1 - s["rattler_fraction"]) * s["phi"] * s["z_mean"]), rel=1e-12)
        assert s["v_mean_nonrattler"] == pytest.approx(1 / (s["phi_prime"] * s["z_mean"]), rel=1e-12)
        # quadron areas of a jammed packing are positive: the absolute areas add up to the box
        assert s["sum_area"] == pytest.approx(s["box_area"], rel=1e-9)
        assert np.all(t.order >= 3)


def test_replicated_dem_packing(smoke_packings):
    p = smoke_packings[1]
    big = p.replicate(2, 2)
    assert big.n_grains == 4 * p.n_grains and big.contacts.shape[0] == 4 * p.contacts.shape[0]
    t, t4 = tessellate(p), tessellate(big)
    assert t4.summary()["z_mean"] == pytest.approx(t.summary()["z_mean"], rel=1e-12)
    assert np.allclose(np.repeat(multiset(t), 4, axis=0), multiset(t4), atol=1e-9)


def test_dem_packing_geometric_contacts_agree_with_the_list(smoke_packings):
    """The packing's force-carrying list and its geometric contacts give the same tessellation."""
    p = smoke_packings[0]
    t_list = tessellate(p)
    t_geom = tessellate(p, from_geometry=True, tol=0.0)
    assert t_geom.n_quadrons == t_list.n_quadrons
    assert np.allclose(multiset(t_list), multiset(t_geom))


def test_disc_centre_as_grain_vertex(smoke_packings):
    """With the disc centre as the grain vertex the quadrons still tile the box; on a lattice nothing changes."""
    p = smoke_packings[1]
    t = tessellate(p, grain_vertex="centre")
    check_identities(t, p.box_area, rel=1e-11)
    assert np.allclose(t.grain_centroids[t.in_network], p.positions[t.in_network])
    t0 = tessellate(p)
    assert not np.allclose(t.area, t0.area)
    lat = triangular_lattice(4, 4)
    assert np.allclose(tessellate(lat, grain_vertex="centre").area, tessellate(lat).area)
    with pytest.raises(ValueError, match="grain_vertex"):
        tessellate(p, grain_vertex="middle")
