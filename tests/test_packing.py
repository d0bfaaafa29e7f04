"""Packing: validation, wrapping, tilted boxes, the .npz format (atomic writes, bad files), LAMMPS files."""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest
from naive import shortest_image_distances

from quadrons.packing import Packing, load_packing


def random_packing(n=30, seed=1, with_contacts=True):
    rng = np.random.default_rng(seed)
    radii = 0.5 * np.exp(0.2 * rng.standard_normal(n))
    box = np.array([9.0, 7.5])
    positions = rng.random((n, 2)) * box
    kwargs = {}
    if with_contacts:
        i = rng.integers(0, n - 1, size=40)
        j = i + 1 + rng.integers(0, 3, size=40)
        j = np.minimum(j, n - 1)
        pairs = np.unique(np.column_stack([i, j]), axis=0)
        pairs = pairs[pairs[:, 0] < pairs[:, 1]]
        kwargs = dict(contacts=pairs, forces=rng.standard_normal((len(pairs), 2)))
    meta = {"params": {"n_grains": n, "mu": 0.5, "initial_phi": 0.82, "seed": seed}, "steps": 1234,
            "wall_s": 1.5, "convergence": {"stress_error": 3.2e-4, "note": "ünïcode"}}
    return Packing(positions=positions, radii=radii, box=box, metadata=meta, **kwargs)


def assert_bit_identical(a: Packing, b: Packing):
    for name in ("positions", "radii", "box", "contacts", "forces"):
        x, y = getattr(a, name), getattr(b, name)
        if x is None:
            assert y is None, name
            continue
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert x.tobytes() == y.tobytes(), name
    assert a.metadata == b.metadata
    assert a.tilt == b.tilt


# ---------------------------------------------------------------- construction
def test_arrays_are_typed_and_read_only():
    p = random_packing()
    assert p.positions.dtype == np.float64 and p.contacts.dtype == np.int64
    with pytest.raises(ValueError):
        p.positions[0, 0] = 1.0


def test_positions_are_wrapped_not_rejected():
    box = np.array([10.0, 8.0])
    pos = np.array([[-0.5, 3.0], [10.5, -8.25], [4.0, 17.0], [-1e-300, 2.0], [3.1, 7.999]])
    p = Packing(positions=pos, radii=np.full(5, 0.4), box=box)
    assert np.all(p.positions >= 0) and np.all(p.positions < box)
    # periodic images of the inputs
    shift = (pos - p.positions) / box
    assert np.allclose(shift, np.round(shift), atol=1e-12)
    # coordinates already inside are untouched, bit for bit
    assert p.positions[4].tobytes() == pos[4].tobytes()
    assert p.positions[3, 0] == 0.0  # -1e-300 mod 10 rounds to 10.0, which is mapped to 0


@pytest.mark.parametrize(
    "kwargs, pattern",
    [
        (dict(radii=[0.5, 0.4, -0.3, 0.5]), r"radii must be positive; grain 2 has -0\.3"),
        (dict(radii=[0.5, 0.0, 0.4, 0.5]), r"radii must be positive; grain 1"),
        (dict(radii=[0.5, 0.5, 0.5, np.nan]), r"radii must be finite; grain 3"),
        (dict(positions=[[1, 1], [2, np.nan], [3, 3], [4, 4]]), r"positions must be finite; grain 1"),
        (dict(positions=[[1, 1], [2, 2], [3, 3]]), r"positions must have shape"),
        (dict(box=[10.0, -1.0]), r"box lengths must be positive"),
        (dict(box=[10.0, np.inf]), r"box lengths must be positive and finite"),
        (dict(box=[10.0]), r"box must have shape"),
        (dict(box=[10.0, 2.0]), r"too small.*4 x the largest radius"),
        (dict(contacts=[[0, 1], [2, 1]]), r"i < j; contact 1"),
        (dict(contacts=[[0, 1], [1, 4]]), r"contact 1 .* outside 0\.\.3"),
        (dict(contacts=[[0, 1], [1, 2], [0, 1]]), r"listed twice"),
        (dict(contacts=[[0, 1, 2]]), r"contacts must have shape"),
        (dict(contacts=[[0.5, 1]]), r"integer grain indices"),
        (dict(forces=[[1.0, 0.0]]), r"forces given without contacts"),
        (dict(contacts=[[0, 1], [1, 2]], forces=[[1.0, 0.0]]), r"forces must have shape"),
        (dict(contacts=[[0, 1]], forces=[[np.inf, 0.0]]), r"forces must be finite; contact 0"),
        (dict(radii=[]), r"no grains|shape"),
        (dict(metadata=[1, 2]), r"metadata must be a dict"),
    ],
)
def test_bad_arrays_give_one_line_errors(kwargs, pattern):
    base = dict(positions=[[1, 1], [2, 2], [3, 3], [4, 4]], radii=[0.5] * 4, box=[10.0, 10.0])
    base.update(kwargs)
    if "radii" in kwargs and len(kwargs["radii"]) == 0:
        base["positions"] = np.zeros((0, 2))
    with pytest.raises(ValueError, match=pattern) as info:
        Packing(**base)
    assert "\n" not in str(info.value)


def test_box_must_exceed_four_largest_radii_strictly():
    pos = [[0.5, 0.5], [1.5, 1.5]]
    with pytest.raises(ValueError, match="too small"):
        Packing(positions=pos, radii=[0.5, 0.5], box=[2.0, 3.0])  # exactly 4 r_max
    Packing(positions=pos, radii=[0.5, 0.5], box=[2.0 + 1e-9, 3.0])


# ---------------------------------------------------------------- tilted (sheared) boxes
def fractional(p):
    t = p.positions[:, 1] / p.box[1]
    return np.column_stack([(p.positions[:, 0] - p.tilt * t) / p.box[0], t])


@pytest.mark.parametrize("tilt, reduced", [(2.0, 2.0), (-4.5, -4.5), (4.5, -4.5), (7.0, -2.0), (-20.0, -2.0),
                                           (-0.0, 0.0)])
def test_tilt_is_reduced_to_the_same_lattice_and_positions_wrapped(tilt, reduced):
    """(Lx, 0) and (xy + k Lx, Ly) span one lattice: the tilt is stored in [-Lx/2, Lx/2); positions anywhere are
    moved by lattice vectors into the parallelogram; positions already inside are kept bit for bit."""
    rng = np.random.default_rng(4)
    box = np.array([9.0, 7.5])
    raw = rng.uniform(-30.0, 30.0, (200, 2))
    p = Packing(positions=raw, radii=np.full(200, 0.3), box=box, tilt=tilt)
    assert p.tilt == reduced and str(p.tilt) == str(reduced)  # no -0.0
    f = fractional(p)
    assert f.min() >= -1e-15 and f.max() < 1.0 + 1e-15
    # the move is a lattice vector
    move = np.linalg.solve(p.lattice.T, (p.positions - raw).T).T
    assert np.abs(move - np.round(move)).max() < 1e-9
    q = Packing(positions=p.positions, radii=p.radii, box=box, tilt=p.tilt)
    np.testing.assert_array_equal(q.positions, p.positions)


@pytest.mark.parametrize("tilt, pattern", [(float("nan"), "tilt must be finite"), ("0.5", "tilt must be a number"),
                                           (True, "tilt must be a number"), (None, "tilt must be a number")])
def test_bad_tilt_is_named(tilt, pattern):
    with pytest.raises(ValueError, match=pattern):
        Packing(positions=[[1.0, 1.0], [3.0, 3.0]], radii=[0.5, 0.5], box=[6.0, 6.0], tilt=tilt)


def test_tilted_round_trip_and_untilted_files_unchanged(tmp_path):
    p = random_packing()
    q = Packing(positions=p.positions, radii=p.radii, box=p.box, contacts=p.contacts, forces=p.forces, tilt=2.25)
    q.save(tmp_path / "t.npz")
    r = load_packing(tmp_path / "t.npz")
    assert r.tilt == 2.25
    assert_bit_identical(q, r)
    with np.load(tmp_path / "t.npz") as data:
        assert float(data["tilt"]) == 2.25
    p.save(tmp_path / "o.npz")
    with np.load(tmp_path / "o.npz") as data:
        assert "tilt" not in data.files


def test_bad_tilt_in_npz_is_named(tmp_path):
    np.savez(tmp_path / "b.npz", positions=[[1.0, 1.0], [3.0, 3.0]], radii=[0.5, 0.5], box=[6.0, 6.0], tilt=[1.0, 2.0])
    with pytest.raises(ValueError, match=r"'tilt' must be one number"):
        load_packing(tmp_path / "b.npz")


@pytest.mark.parametrize("tilt", [1.7, -3.1])
def test_minimum_image_in_a_tilted_box_is_the_shortest_image(tilt):
    """Against a brute-force search over 7 x 7 lattice images, for every separation under min(Lx, Ly)/2."""
    rng = np.random.default_rng(8)
    p = Packing(positions=rng.uniform(0, 9, (80, 2)), radii=np.full(80, 0.3), box=[9.0, 7.5], tilt=tilt)
    d = p.positions[None, :, :] - p.positions[:, None, :]
    best = shortest_image_distances(p)
    mi = p.minimum_image(d)
    short = best < p.box.min() / 2
    assert short.sum() > 500
    np.testing.assert_allclose(np.hypot(mi[..., 0], mi[..., 1])[short], best[short], rtol=1e-12, atol=1e-12)
    move = np.linalg.solve(p.lattice.T, (mi - d).reshape(-1, 2).T)
    assert np.abs(move - np.round(move)).max() < 1e-9  # a lattice translation of the raw separation


def test_replicate_a_tilted_packing():
    """Tiling a sheared packing nx x ny: the lattice (nx a, ny b), every contact joins the same-length image."""
    p0 = random_packing()
    p = Packing(positions=p0.positions, radii=p0.radii, box=p0.box, contacts=p0.contacts, forces=p0.forces, tilt=2.0)
    big = p.replicate(2, 3)
    np.testing.assert_array_equal(big.box, [18.0, 22.5])
    assert big.tilt == 6.0
    d = p.minimum_image(p.positions[p.contacts[:, 1]] - p.positions[p.contacts[:, 0]])
    D = big.minimum_image(big.positions[big.contacts[:, 1]] - big.positions[big.contacts[:, 0]])
    np.testing.assert_allclose(np.sort(np.hypot(*D.T)), np.sort(np.tile(np.hypot(*d.T), 6)), rtol=1e-12)
    # grain k of copy (a, b) sits at x_k + a (Lx, 0) + b (tilt, Ly), up to a lattice vector of the replica
    a, b = 1, 2
    k = np.arange(p.n_grains)
    shift = big.positions[(a * 3 + b) * p.n_grains + k] - (p.positions + a * p.lattice[0] + b * p.lattice[1])
    np.testing.assert_allclose(big.minimum_image(shift), 0.0, atol=1e-12)


# ---------------------------------------------------------------- bounded boxes (walls, experiments)
@pytest.mark.parametrize("periodic", [(False, False), (True, False), (False, True)])
def test_bounded_axes_are_not_wrapped_and_round_trip(tmp_path, periodic):
    p0 = random_packing()
    p = Packing(positions=p0.positions, radii=p0.radii, box=p0.box, contacts=p0.contacts, periodic=periodic)
    assert p.periodic == periodic and not p.doubly_periodic
    p.save(tmp_path / "b.npz")
    q = load_packing(tmp_path / "b.npz")
    assert q.periodic == periodic
    assert_bit_identical(p, q)
    # no minimum image along a bounded axis
    d = np.array([[0.8 * p.box[0], 0.8 * p.box[1]]])
    mi = p.minimum_image(d)
    for a in (0, 1):
        assert mi[0, a] == (d[0, a] if not periodic[a] else d[0, a] - p.box[a])


def test_bounded_axis_needs_positions_inside_and_no_tilt():
    pos = [[1.0, 1.0], [3.0, 6.5]]
    with pytest.raises(ValueError, match=r"grain 1 at y = 6.5 lies outside \[0, 6.0\], the box along the "
                                         r"non-periodic y axis"):
        Packing(positions=pos, radii=[0.5, 0.5], box=[6.0, 6.0], periodic=(True, False))
    Packing(positions=pos, radii=[0.5, 0.5], box=[6.0, 6.0], periodic=(False, True))  # y is periodic: wrapped
    with pytest.raises(ValueError, match=r"a tilted box \(tilt 1.0\) must be periodic in x and y"):
        Packing(positions=[[1.0, 1.0]], radii=[0.5], box=[6.0, 6.0], tilt=1.0, periodic=(True, False))
    with pytest.raises(ValueError, match=r"periodic must be two booleans"):
        Packing(positions=[[1.0, 1.0]], radii=[0.5], box=[6.0, 6.0], periodic=(1, 1))
    # a bounded axis may be shorter than 4 radii (a narrow channel); a periodic one may not
    Packing(positions=[[1.0, 0.5]], radii=[0.5], box=[6.0, 1.0], periodic=(True, False))
    with pytest.raises(ValueError, match=r"too small"):
        Packing(positions=[[1.0, 0.5]], radii=[0.5], box=[6.0, 1.0])
    with pytest.raises(ValueError, match=r"only a doubly periodic packing can be replicated"):
        Packing(positions=[[1.0, 0.5]], radii=[0.5], box=[6.0, 1.0], periodic=(True, False)).replicate(2, 2)


def test_bad_periodic_in_npz_is_named(tmp_path):
    np.savez(tmp_path / "b.npz", positions=[[1.0, 1.0]], radii=[0.5], box=[6.0, 6.0], periodic=[1, 0])
    with pytest.raises(ValueError, match=r"'periodic' must be two booleans"):
        load_packing(tmp_path / "b.npz")


@pytest.mark.parametrize("flags, periodic", [("ff ff pp", (False, False)), ("pp fm pp", (True, False)),
                                             ("ss pp ff", (False, True))])
def test_lammps_bounded_dump(tmp_path, flags, periodic):
    """A LAMMPS box with walls ('f') or shrink-wrapped ('s', 'm') is read as bounded along that axis."""
    rng = np.random.default_rng(2)
    n = 12
    ids = rng.permutation(np.arange(1, n + 1))
    bounds = [(-5.0, 7.0), (2.0, 11.0), (-0.5, 0.5)]
    x, y = rng.uniform(-4.0, 6.0, n), rng.uniform(3.0, 10.0, n)
    rows = [(int(i), float(a), float(b), 0.4) for i, a, b in zip(ids, x, y)]
    path = tmp_path / "walls.dump"
    path.write_text(dump_frame(3, ids, ["id", "x", "y", "radius"], rows, bounds, header=flags))
    p = load_packing(path)
    assert p.periodic == periodic and p.metadata["boundary"] == " ".join(flags.split()[:2])
    order = np.argsort(ids)
    np.testing.assert_allclose(p.positions, np.column_stack([x + 5.0, y - 2.0])[order], atol=1e-12)


# ---------------------------------------------------------------- npz
def test_round_trip_is_bit_identical(tmp_path):
    p = random_packing()
    path = tmp_path / "p.npz"
    p.save(path)
    q = load_packing(path)
    assert_bit_identical(p, q)
    # and stable: saving the loaded packing gives the same arrays again
    q.save(tmp_path / "q.npz")
    assert_bit_identical(p, Packing.load(tmp_path / "q.npz"))


def test_round_trip_without_contacts(tmp_path):
    p = random_packing(with_contacts=False)
    p.save(tmp_path / "p.npz")
    q = load_packing(tmp_path / "p.npz")
    assert q.contacts is None and q.forces is None
    assert_bit_identical(p, q)
    with np.load(tmp_path / "p.npz") as data:
        assert set(data.files) == {"positions", "radii", "box", "metadata"}
        assert json.loads(str(data["metadata"][()]))["steps"] == 1234


def test_metadata_with_numpy_scalars_is_saved_as_json(tmp_path):
    p = Packing(positions=[[1, 1], [3, 3]], radii=[0.5, 0.5], box=[5.0, 5.0],
                metadata={"steps": np.int64(7), "phi": np.float64(0.84), "v": np.arange(3)})
    p.save(tmp_path / "m.npz")
    assert load_packing(tmp_path / "m.npz").metadata == {"steps": 7, "phi": 0.84, "v": [0, 1, 2]}


def test_save_does_not_append_suffix(tmp_path):
    p = random_packing()
    p.save(tmp_path / "plain")
    assert (tmp_path / "plain").is_file() and not (tmp_path / "plain.npz").exists()
    assert_bit_identical(p, load_packing(tmp_path / "plain"))


def test_interrupted_write_leaves_nothing_half_written(tmp_path, monkeypatch):
    p = random_packing()
    target = tmp_path / "p.npz"
    real_savez = np.savez

    def failing_savez(file, **arrays):
        real_savez(file, **arrays)  # the bytes are written ...
        raise RuntimeError("disk full")  # ... and then the writer dies

    monkeypatch.setattr(np, "savez", failing_savez)
    with pytest.raises(RuntimeError, match="disk full"):
        p.save(target)
    assert list(tmp_path.iterdir()) == []

    # an existing file survives a failed overwrite untouched
    monkeypatch.setattr(np, "savez", real_savez)
    p.save(target)
    before = target.read_bytes()
    monkeypatch.setattr(np, "savez", failing_savez)
    with pytest.raises(RuntimeError):
        random_packing(seed=5).save(target)
    assert target.read_bytes() == before
    assert sorted(x.name for x in tmp_path.iterdir()) == ["p.npz"]


def _save_raw(path, **arrays):
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


@pytest.fixture
def good_arrays():
    p = random_packing()
    return dict(positions=p.positions, radii=p.radii, box=p.box, contacts=p.contacts, forces=p.forces,
                metadata=np.array(json.dumps(p.metadata)))


@pytest.mark.parametrize(
    "change, pattern",
    [
        (lambda a: a.pop("radii"), r"lacks 'radii'"),
        (lambda a: (a.pop("positions"), a.pop("box")), r"lacks 'positions', 'box'"),
        (lambda a: a.pop("contacts"), r"has 'forces' but no 'contacts'"),
        (lambda a: a.__setitem__("radii", np.where(np.arange(len(a["radii"])) == 4, -0.2, a["radii"])),
         r"radii must be positive; grain 4"),
        (lambda a: a.__setitem__("positions", np.where(np.arange(len(a["radii"]))[:, None] == 7, np.nan,
                                                       a["positions"])), r"positions must be finite; grain 7"),
        (lambda a: a.__setitem__("metadata", np.array("{not json")), r"'metadata' is not valid JSON"),
        (lambda a: a.__setitem__("metadata", np.array("[1, 2]")), r"'metadata' must be a JSON object"),
        (lambda a: a.__setitem__("box", np.array([1.0, 1.0])), r"box .* too small"),
    ],
)
def test_bad_npz_files_name_the_problem(tmp_path, good_arrays, change, pattern):
    change(good_arrays)
    path = tmp_path / "bad.npz"
    _save_raw(path, **good_arrays)
    with pytest.raises(ValueError, match=pattern) as info:
        load_packing(path)
    assert "\n" not in str(info.value) and "bad.npz" in str(info.value)


@pytest.mark.parametrize("keep", [0.3, 0.6, 0.95])
def test_truncated_npz_is_reported(tmp_path, keep):
    p = random_packing(n=400)
    full = tmp_path / "full.npz"
    p.save(full)
    data = full.read_bytes()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(ValueError, match="truncated or corrupt") as info:
        load_packing(cut)
    assert "\n" not in str(info.value)


def test_other_unreadable_files(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_packing(tmp_path / "missing.npz")
    (tmp_path / "empty.npz").write_bytes(b"")
    with pytest.raises(ValueError, match="is empty"):
        load_packing(tmp_path / "empty.npz")
    (tmp_path / "text.txt").write_text("hello world\n")
    with pytest.raises(ValueError, match="neither a .npz archive, nor a LAMMPS dump .*, nor a LAMMPS data file"):
        load_packing(tmp_path / "text.txt")
    with pytest.raises(ValueError, match="is a directory"):
        load_packing(tmp_path)


# ---------------------------------------------------------------- LAMMPS dumps
def dump_frame(timestep, ids, cols, table, bounds, header="pp pp pp"):
    lines = ["ITEM: TIMESTEP", str(timestep), "ITEM: NUMBER OF ATOMS", str(len(ids)), f"ITEM: BOX BOUNDS {header}"]
    lines += [f"{lo!r} {hi!r}" for lo, hi in bounds]
    lines.append("ITEM: ATOMS " + " ".join(cols))
    for row in table:
        lines.append(" ".join(repr(v) if isinstance(v, float) else str(v) for v in row))
    return "\n".join(lines) + "\n"


def assert_same_packing(p, q):
    """Two reads of one packing: the same positions, radii and box, bit for bit."""
    np.testing.assert_array_equal(p.positions, q.positions)
    np.testing.assert_array_equal(p.radii, q.radii)
    np.testing.assert_array_equal(p.box, q.box)


@pytest.fixture
def lammps_state():
    rng = np.random.default_rng(3)
    n = 12
    ids = rng.permutation(np.arange(1, n + 1))  # LAMMPS writes atoms in any order
    bounds = [(-5.0, 7.0), (2.0, 11.0), (-0.5, 0.5)]
    radii = 0.3 + 0.2 * rng.random(n)
    # unwrapped positions, some outside the box
    x = rng.uniform(-8.0, 12.0, n)
    y = rng.uniform(0.0, 14.0, n)
    return ids, bounds, radii, x, y


def expected_positions(ids, bounds, x, y):
    order = np.argsort(ids)
    L = np.array([bounds[0][1] - bounds[0][0], bounds[1][1] - bounds[1][0]])
    pos = np.column_stack([x - bounds[0][0], y - bounds[1][0]])[order]
    return np.mod(pos, L), L, order


@pytest.mark.parametrize("size_col", ["radius", "diameter"])
def test_lammps_dump_last_frame_with_radius_or_diameter(tmp_path, lammps_state, size_col):
    ids, bounds, radii, x, y = lammps_state
    size = radii if size_col == "radius" else 2 * radii
    cols = ["id", "type", "x", "y", "z", size_col, "vx"]
    first = dump_frame(0, ids, cols, [(i, 1, 0.0, 0.0, 0.0, 0.4, 0.0) for i in ids], bounds)
    rows = [(int(i), 1, float(xx), float(yy), 0.0, float(s), 0.1) for i, xx, yy, s in zip(ids, x, y, size)]
    path = tmp_path / "dump.lammpstrj"
    path.write_text(first + dump_frame(5000, ids, cols, rows, bounds))
    p = load_packing(path)
    pos, L, order = expected_positions(ids, bounds, x, y)
    assert p.n_grains == len(ids)
    np.testing.assert_array_equal(p.box, L)
    np.testing.assert_allclose(p.positions, pos, rtol=0, atol=1e-12)
    np.testing.assert_allclose(p.radii, radii[order], rtol=1e-15)
    assert p.contacts is None
    assert p.metadata["timestep"] == 5000 and p.metadata["atom_ids"] == sorted(int(i) for i in ids)


def test_lammps_scaled_coordinates(tmp_path, lammps_state):
    ids, bounds, radii, x, y = lammps_state
    L = [bounds[0][1] - bounds[0][0], bounds[1][1] - bounds[1][0]]
    xs, ys = (x - bounds[0][0]) / L[0], (y - bounds[1][0]) / L[1]
    rows = [(int(i), float(a), float(b), float(r)) for i, a, b, r in zip(ids, xs, ys, radii)]
    path = tmp_path / "scaled.dump"
    path.write_text(dump_frame(10, ids, ["id", "xs", "ys", "radius"], rows, bounds))
    p = load_packing(path)
    pos, _, _ = expected_positions(ids, bounds, x, y)
    # periodic distance between expected and read positions is round-off
    d = p.positions - pos
    d -= p.box * np.round(d / p.box)
    assert np.abs(d).max() < 1e-12


def test_lammps_untilted_triclinic_box_is_the_orthogonal_box(tmp_path, lammps_state):
    """LAMMPS writes a triclinic box as 'xy xz yz pp pp pp' with 'lo_bound hi_bound tilt' lines; with zero tilts it
    is the orthogonal box, so the packing must equal the one read from the orthogonal header."""
    ids, bounds, radii, x, y = lammps_state
    rows = [(int(i), float(a), float(b), float(r)) for i, a, b, r in zip(ids, x, y, radii)]
    ortho = tmp_path / "ortho.dump"
    ortho.write_text(dump_frame(10, ids, ["id", "x", "y", "radius"], rows, bounds))
    lines = dump_frame(10, ids, ["id", "x", "y", "radius"], rows, bounds, header="xy xz yz pp pp pp").splitlines()
    for a in range(3):
        lines[5 + a] += " 0.0"
    tri = tmp_path / "tri.dump"
    tri.write_text("\n".join(lines) + "\n")
    p, q = load_packing(tri), load_packing(ortho)
    assert_same_packing(p, q)
    assert p.tilt == 0.0 and "box_tilt_xy" not in p.metadata


def tilted_state(xy, seed=5, n=12):
    """A sheared LAMMPS cell (xlo, xhi, ylo, yhi, tilt xy) and atoms at fractional coordinates (s, t), some outside
    the cell; the expected packing positions (wrapped fractional coordinates times the lattice)."""
    rng = np.random.default_rng(seed)
    ids = rng.permutation(np.arange(1, n + 1))
    xlo, xhi, ylo, yhi = -5.0, 7.0, 2.0, 11.0
    lx, ly = xhi - xlo, yhi - ylo
    s, t = rng.uniform(-0.6, 1.6, n), rng.uniform(-0.6, 1.6, n)
    x, y = xlo + s * lx + t * xy, ylo + t * ly
    order = np.argsort(ids)
    sw, tw = np.mod(s, 1.0)[order], np.mod(t, 1.0)[order]
    expected = np.column_stack([sw * lx + tw * xy, tw * ly])
    radii = 0.3 + 0.2 * rng.random(n)
    return ids, (xlo, xhi, ylo, yhi), s, t, x, y, radii, expected, order


@pytest.mark.parametrize("xy", [2.5, -4.0])
@pytest.mark.parametrize("coords", ["x y", "xs ys", "xu yu"])
def test_lammps_tilted_dump(tmp_path, xy, coords):
    """A sheared (triclinic, Lees-Edwards) 2D box: the bounds lines are the bounding box (xlo_bound = xlo + min(0, xy),
    xhi_bound = xhi + max(0, xy)) and the tilts; scaled coordinates are fractional in the lattice basis."""
    ids, (xlo, xhi, ylo, yhi), s, t, x, y, radii, expected, order = tilted_state(xy)
    cx, cy = coords.split()
    a, b = (s, t) if cx == "xs" else (x, y)
    rows = [(int(i), float(u), float(v), 0.0, float(r)) for i, u, v, r in zip(ids, a, b, radii)]
    bounds = [(xlo + min(0.0, xy), xhi + max(0.0, xy)), (ylo, yhi), (-0.5, 0.5)]
    lines = dump_frame(7, ids, ["id", cx, cy, "z", "radius"], rows, bounds, header="xy xz yz pp pp pp").splitlines()
    for k, tilt in enumerate((xy, 0.0, 0.0)):
        lines[5 + k] += f" {tilt!r}"
    path = tmp_path / "sheared.dump"
    path.write_text("\n".join(lines) + "\n")
    p = load_packing(path)
    np.testing.assert_array_equal(p.box, [xhi - xlo, yhi - ylo])
    assert p.tilt == xy and p.metadata["box_tilt_xy"] == xy
    np.testing.assert_allclose(p.lattice, [[xhi - xlo, 0.0], [xy, yhi - ylo]])
    d = p.minimum_image(p.positions - expected)
    assert np.abs(d).max() < 1e-12
    np.testing.assert_allclose(p.radii, radii[order], rtol=1e-15)


@pytest.mark.parametrize("tilts", [(0.5, 0.3, 0.0), (0.0, 0.0, -1e-3)])
def test_lammps_box_tilted_out_of_plane_is_refused(tmp_path, lammps_state, tilts):
    ids, bounds, radii, x, y = lammps_state
    rows = [(int(i), float(a), float(b), float(r)) for i, a, b, r in zip(ids, x, y, radii)]
    lines = dump_frame(10, ids, ["id", "x", "y", "radius"], rows, bounds, header="xy xz yz pp pp pp").splitlines()
    for a in range(3):
        lines[5 + a] += f" {tilts[a]!r}"
    tri = tmp_path / "tri.dump"
    tri.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=r"tilted out of the xy plane \(xy, xz, yz = .*a 2D box can only have an xy"):
        load_packing(tri)


def test_lammps_tilted_data_file(tmp_path):
    ids, (xlo, xhi, ylo, yhi), s, t, x, y, radii, expected, order = tilted_state(3.0)
    text = data_file(ids, [(xlo, xhi), (ylo, yhi), (-0.5, 0.5)], radii, x, y, tilt=(3.0, 0.0, 0.0))
    path = tmp_path / "sheared.data"
    path.write_text(text)
    p = load_packing(path)
    assert p.tilt == 3.0
    d = p.minimum_image(p.positions - expected)
    assert np.abs(d).max() < 1e-12


@pytest.mark.parametrize("zcol, z_of, pattern", [
    ("z", lambda k: 0.0, None),                      # a 2D run: every z is the same
    ("z", lambda k: 0.25, None),
    ("z", lambda k: 0.1 * k, r"the 'z' column varies \(spread .*\): this is not a 2D packing"),
    ("zs", lambda k: 0.5 + 0.01 * (k % 2), r"the 'zs' column varies"),
    ("z", lambda k: float("nan") if k == 3 else 0.0, r"the 'z' column has non-finite values"),
])
def test_lammps_dump_of_a_3d_system_is_refused(tmp_path, lammps_state, zcol, z_of, pattern):
    ids, bounds, radii, x, y = lammps_state
    rows = [(int(i), float(a), float(b), z_of(k), float(r)) for k, (i, a, b, r) in enumerate(zip(ids, x, y, radii))]
    path = tmp_path / "z.dump"
    path.write_text(dump_frame(10, ids, ["id", "x", "y", zcol, "radius"], rows, bounds))
    if pattern is None:
        assert load_packing(path).n_grains == len(ids)
    else:
        with pytest.raises(ValueError, match=pattern):
            load_packing(path)


def test_lammps_dump_with_units_and_time_items(tmp_path, lammps_state):
    """dump_modify units yes / time yes put 'ITEM: UNITS' and 'ITEM: TIME' before each frame's TIMESTEP."""
    ids, bounds, radii, x, y = lammps_state
    rows = [(int(i), float(a), float(b), float(r)) for i, a, b, r in zip(ids, x, y, radii)]
    frame = dump_frame(20, ids, ["id", "x", "y", "radius"], rows, bounds)
    plain = tmp_path / "plain.dump"
    plain.write_text(frame)
    tagged = tmp_path / "tagged.dump"
    tagged.write_text("ITEM: UNITS\nlj\nITEM: TIME\n0.5\n" + frame.replace("TIMESTEP\n20", "TIMESTEP\n10")
                      + "ITEM: TIME\n1.0\n" + frame)
    p, q = load_packing(tagged), load_packing(plain)
    assert p.metadata["timestep"] == 20
    np.testing.assert_array_equal(p.positions, q.positions)
    np.testing.assert_array_equal(p.radii, q.radii)


def test_lammps_frames_one_by_one(tmp_path, lammps_state):
    """Every frame of a trajectory, by index (negative from the end) and by iteration, plain and gzip; a frame the
    file lacks and a bad middle frame are named."""
    import gzip

    from quadrons.packing import lammps_frames

    ids, bounds, radii, x, y = lammps_state
    frames, expected = [], []
    for k in range(4):
        shift = 0.37 * k
        rows = [(int(i), float(a + shift), float(b), float(r)) for i, a, b, r in zip(ids, x, y, radii)]
        head = "ITEM: TIME\n%r\n" % (0.5 * k) if k % 2 else ""
        frames.append(head + dump_frame(1000 * k, ids, ["id", "x", "y", "radius"], rows, bounds))
        expected.append(expected_positions(ids, bounds, x + shift, y)[0])
    plain = tmp_path / "traj.lammpstrj"
    plain.write_text("".join(frames))
    packed = tmp_path / "traj.lammpstrj.gz"
    packed.write_bytes(gzip.compress("".join(frames).encode()))
    for path in (plain, packed):
        got = list(lammps_frames(path))
        assert [p.metadata["timestep"] for p in got] == [0, 1000, 2000, 3000]
        assert [p.metadata["frame"] for p in got] == [0, 1, 2, 3]
        for k, p in enumerate(got):
            np.testing.assert_allclose(p.positions, expected[k], rtol=0, atol=1e-12)
            assert load_packing(path, k).metadata["timestep"] == 1000 * k
            assert load_packing(path, k - 4).metadata["timestep"] == 1000 * k
        assert load_packing(path).metadata["timestep"] == 3000 and load_packing(path).metadata["frame"] == 3
        for bad in (4, -5):
            with pytest.raises(ValueError, match=rf"has 4 frames; frame {bad} does not exist"):
                load_packing(path, bad)
    with pytest.raises(ValueError, match=r"frame must be an integer"):
        load_packing(plain, 1.5)
    # a middle frame with a garbled atom line: the frames before it come, then its error names it
    broken = frames[:]
    broken[2] = broken[2].replace("ITEM: ATOMS id x y radius\n", "ITEM: ATOMS id x y radius\n1 2\n", 1)
    plain.write_text("".join(broken))
    it = lammps_frames(plain)
    assert [next(it).metadata["timestep"] for _ in range(2)] == [0, 1000]
    with pytest.raises(ValueError, match=r"atom line \d+ has 2 values|frame 2"):
        next(it)
    assert load_packing(plain).metadata["timestep"] == 3000  # the last frame is fine


def test_npz_holds_one_frame(tmp_path):
    from quadrons.packing import lammps_frames

    p = Packing(positions=[[1.0, 1.0], [3.0, 3.0]], radii=[0.5, 0.5], box=[6.0, 6.0])
    p.save(tmp_path / "p.npz")
    assert load_packing(tmp_path / "p.npz", 0).n_grains == 2 == load_packing(tmp_path / "p.npz", -1).n_grains
    assert [q.n_grains for q in lammps_frames(tmp_path / "p.npz")] == [2]
    with pytest.raises(ValueError, match=r"holds one packing: frame 1 does not exist"):
        load_packing(tmp_path / "p.npz", 1)


def data_file(ids, bounds, radii, x, y, *, style="sphere", images=True, tilt=None, z=None, velocities=True):
    """A LAMMPS data file as write_data writes it (atom style sphere: id type diameter density x y z ix iy iz)."""
    n = len(ids)
    lines = ["LAMMPS data file via write_data, version 29 Sep 2021, timestep = 5000", "", f"{n} atoms",
             "2 atom types", ""]
    lines += [f"{lo!r} {hi!r} {name}" for (lo, hi), name in zip(bounds, ("xlo xhi", "ylo yhi", "zlo zhi"))]
    if tilt is not None:
        lines.append(" ".join(repr(t) for t in tilt) + " xy xz yz")
    lines += ["", f"Atoms # {style}" if style else "Atoms", ""]
    L = [bounds[0][1] - bounds[0][0], bounds[1][1] - bounds[1][0]]
    for k, (i, a, b, r) in enumerate(zip(ids, x, y, radii)):
        xy = 0.0 if tilt is None else tilt[0]
        iy = int(np.floor((b - bounds[1][0]) / L[1]))
        a, b = a - iy * xy, b - iy * L[1]  # write_data wraps into the box (by lattice vectors) and records the image
        ix = int(np.floor((a - bounds[0][0] - xy * (b - bounds[1][0]) / L[1]) / L[0]))
        a = a - ix * L[0]
        zz = 0.0 if z is None else z[k]
        row = f"{int(i)} {1 + k % 2} {2 * float(r)!r} 1.909859317102744 {float(a)!r} {float(b)!r} {zz!r}"
        lines.append(row + (f" {ix} {iy} 0" if images else ""))
    if velocities:
        lines += ["", "Velocities", ""] + [f"{int(i)} 0 0 0 0 0 0" for i in ids]
    return "\n".join(lines) + "\n"


def test_lammps_data_file(tmp_path, lammps_state):
    """write_data's format (shuffled ids, an offset box, wrapped positions with image flags, a Velocities section):
    the same packing as the dump of the same state; plain or gzip, with or without image flags and style comment."""
    import gzip

    from quadrons.packing import lammps_frames

    ids, bounds, radii, x, y = lammps_state
    pos, L, order = expected_positions(ids, bounds, x, y)
    variants = {"data.lmp": data_file(ids, bounds, radii, x, y),
                "plain.data": data_file(ids, bounds, radii, x, y, style=None, images=False, velocities=False)}
    for name, text in variants.items():
        (tmp_path / name).write_text(text)
    (tmp_path / "data.lmp.gz").write_bytes(gzip.compress(variants["data.lmp"].encode()))
    for name in ("data.lmp", "plain.data", "data.lmp.gz"):
        p = load_packing(tmp_path / name)
        np.testing.assert_array_equal(p.box, L)
        np.testing.assert_allclose(p.positions, pos, rtol=0, atol=1e-12)
        np.testing.assert_allclose(p.radii, radii[order], rtol=1e-15)
        assert p.metadata["source"] == "lammps-data" and p.metadata["atom_ids"] == sorted(int(i) for i in ids)
        assert [q.n_grains for q in lammps_frames(tmp_path / name)] == [len(ids)]
    with pytest.raises(ValueError, match=r"a LAMMPS data file, which holds one packing: frame 2"):
        load_packing(tmp_path / "data.lmp", 2)


@pytest.mark.parametrize("kwargs, mutate, pattern", [
    (dict(tilt=(0.5, 0.2, 0.0)), None, r"the box is tilted out of the xy plane \(xy xz yz = 0.5 0.2 0.0\)"),
    (dict(style="atomic"), None, r"atom style 'atomic'; only 'sphere'"),
    (dict(z=[0.1 * k for k in range(12)]), None, r"the 'z' column varies .*not a 2D packing"),
    (dict(), lambda t: t.replace("12 atoms", "13 atoms"), r"truncated: its Atoms section lists 12 of 13 atoms"),
    (dict(), lambda t: t.replace("\nAtoms # sphere", "\nAtomz # sphere"), r"no 'Atoms' section"),
    (dict(), lambda t: t.replace(" ylo yhi", " ylo_yhi"), r"no 'ylo yhi' line"),
    (dict(images=False), lambda t: t.replace(" 1.909859317102744 ", " "), r"has 6 values; atom style sphere has 7"),
    (dict(), lambda t: t.replace(" 1.909859317102744 ", " -0.0 ", 1).replace("2 atom types", "2 atom types"),
     None),
])
def test_bad_lammps_data_files_name_the_problem(tmp_path, lammps_state, kwargs, mutate, pattern):
    ids, bounds, radii, x, y = lammps_state
    text = data_file(ids, bounds, radii, x, y, **kwargs)
    path = tmp_path / "bad.data"
    path.write_text(mutate(text) if mutate else text)
    if pattern is None:  # the density column is not used
        assert load_packing(path).n_grains == len(ids)
        return
    with pytest.raises(ValueError, match=pattern) as info:
        load_packing(path)
    assert "\n" not in str(info.value)


def test_lammps_coordinate_precision_is_recorded(tmp_path, lammps_state):
    """LAMMPS' default dump format (%g) keeps 6 significant digits: the reader records how many the file has."""
    ids, bounds, radii, x, y = lammps_state
    coarse = [(int(i), float("%g" % a), float("%g" % b), float(r)) for i, a, b, r in zip(ids, x, y, radii)]
    text = dump_frame(10, ids, ["id", "x", "y", "radius"], coarse, bounds)
    text = "\n".join(" ".join("%g" % float(v) if "." in v else v for v in line.split()) if line[:1].isdigit()
                     and len(line.split()) == 4 else line for line in text.splitlines()) + "\n"
    (tmp_path / "g.dump").write_text(text)
    fine = [(int(i), float(a), float(b), float(r)) for i, a, b, r in zip(ids, x, y, radii)]
    (tmp_path / "f.dump").write_text(dump_frame(10, ids, ["id", "x", "y", "radius"], fine, bounds))
    assert load_packing(tmp_path / "g.dump").metadata["coordinate_digits"] <= 6
    assert load_packing(tmp_path / "f.dump").metadata["coordinate_digits"] >= 15
    (tmp_path / "d.data").write_text(data_file(ids, bounds, radii, x, y))
    assert load_packing(tmp_path / "d.data").metadata["coordinate_digits"] >= 15


@pytest.mark.skipif(shutil.which("lmp") is None, reason="LAMMPS (Debian's lammps, executable lmp) is not installed")
def test_lammps_own_write_data_and_dump_read_back(tmp_path, lammps_state):
    """Files written by LAMMPS itself (read_data of our data file, then write_data and write_dump with 17 digits):
    both read back as the packing we gave it."""
    ids, bounds, radii, x, y = lammps_state
    (tmp_path / "in.data").write_text(data_file(ids, bounds, radii, x, y, velocities=False))
    deck = ("dimension 2\nboundary p p p\natom_style sphere\nread_data in.data\nwrite_data out.data\n"
            "write_dump all custom out.dump id type x y z radius modify format float %.17g\n")
    (tmp_path / "in.deck").write_text(deck)
    subprocess.run(["lmp", "-in", "in.deck", "-log", "none"], cwd=tmp_path, check=True, capture_output=True,
                   timeout=120)
    pos, L, order = expected_positions(ids, bounds, x, y)
    for name in ("out.data", "out.dump"):
        p = load_packing(tmp_path / name)
        np.testing.assert_allclose(p.box, L, rtol=1e-15)
        d = p.positions - pos
        d -= p.box * np.round(d / p.box)
        assert np.abs(d).max() < 1e-12, name
        np.testing.assert_allclose(p.radii, radii[order], rtol=1e-15)
        assert p.metadata["coordinate_digits"] >= 15


@pytest.mark.skipif(shutil.which("lmp") is None, reason="LAMMPS (Debian's lammps, executable lmp) is not installed")
@pytest.mark.parametrize("xy", [3.0, -2.0])
def test_lammps_own_tilted_box_read_back(tmp_path, xy):
    """A sheared box through LAMMPS itself: read_data of a tilted data file, then write_data and dumps in
    unscaled and scaled coordinates; all read back as the packing we gave it, tilt included."""
    ids, (xlo, xhi, ylo, yhi), s, t, x, y, radii, expected, order = tilted_state(xy)
    text = data_file(ids, [(xlo, xhi), (ylo, yhi), (-0.5, 0.5)], radii, x, y, tilt=(xy, 0.0, 0.0), velocities=False)
    (tmp_path / "in.data").write_text(text)
    deck = ("dimension 2\nboundary p p p\natom_style sphere\nread_data in.data\nwrite_data out.data\n"
            "write_dump all custom out.dump id type x y z radius modify format float %.17g\n"
            "write_dump all custom scaled.dump id xs ys zs diameter modify format float %.17g\n")
    (tmp_path / "in.deck").write_text(deck)
    subprocess.run(["lmp", "-in", "in.deck", "-log", "none"], cwd=tmp_path, check=True, capture_output=True,
                   timeout=120)
    for name in ("out.data", "out.dump", "scaled.dump"):
        p = load_packing(tmp_path / name)
        np.testing.assert_allclose(p.box, [xhi - xlo, yhi - ylo], rtol=1e-15)
        assert p.tilt == pytest.approx(xy, rel=1e-15), name
        assert np.abs(p.minimum_image(p.positions - expected)).max() < 1e-12, name
        np.testing.assert_allclose(p.radii, radii[order], rtol=1e-15)


def test_lammps_gzip_dump(tmp_path, lammps_state):
    """A gzip-compressed dump (LAMMPS' dump.gz) reads as the plain one; a cut-off or foreign gzip is named."""
    import gzip

    ids, bounds, radii, x, y = lammps_state
    rows = [(int(i), float(a), float(b), float(r)) for i, a, b, r in zip(ids, x, y, radii)]
    text = dump_frame(10, ids, ["id", "x", "y", "radius"], rows, bounds)
    plain = tmp_path / "p.dump"
    plain.write_text(text)
    packed = tmp_path / "p.dump.gz"
    packed.write_bytes(gzip.compress(text.encode()))
    p, q = load_packing(packed), load_packing(plain)
    assert_same_packing(p, q)
    cut = tmp_path / "cut.gz"
    cut.write_bytes(packed.read_bytes()[:40])
    with pytest.raises(ValueError, match=r"is truncated or corrupt"):
        load_packing(cut)
    other = tmp_path / "other.gz"
    other.write_bytes(gzip.compress(b"hello"))
    with pytest.raises(ValueError, match=r"holds neither a LAMMPS dump .* nor a LAMMPS data file"):
        load_packing(other)


@pytest.mark.parametrize(
    "mutate, pattern",
    [
        (lambda t: t.replace("BOX BOUNDS pp pp pp", "BOX BOUNDS xy xz yz pp pp pp"),
         r"triclinic box needs 'lo hi tilt'"),
        (lambda t: t.replace("BOX BOUNDS pp pp pp", "BOX BOUNDS pp xy pp"), r"unreadable box header"),
        (lambda t: t.replace("BOX BOUNDS pp pp pp", "BOX BOUNDS abc origin pp pp pp"),
         r"a general triclinic box \('abc origin', dump_modify triclinic/general yes\) is not read"),
        (lambda t: t.replace("BOX BOUNDS pp pp pp", "BOX BOUNDS qq pp pp"), r"unknown boundary 'qq'"),
        (lambda t: t.replace("BOX BOUNDS pp pp pp", "BOX BOUNDS pf pp pp"), r"unknown boundary 'pf'"),
        (lambda t: t.replace(" radius", " mass"), r"neither a 'radius' nor a 'diameter' column"),
        (lambda t: t.replace("ATOMS id x y", "ATOMS idx x_ y_"), r"no 'id' column|no coordinate columns"),
        (lambda t: t.replace("ATOMS id x y", "ATOMS id a b"), r"no coordinate columns"),
        (lambda t: "\n".join(t.splitlines()[:-3]) + "\n", r"truncated: the last frame lists 9 of 12 atoms"),
        (lambda t: t[: t.rindex("\n", 0, len(t) - 1)] + "\n5 0.1\n", r"atom line \d+ has 2 values"),
        (lambda t: "\n".join(t.splitlines()[:6]) + "\n", r"truncated: the last frame ends before"),
        (lambda t: t.replace("ITEM: NUMBER OF ATOMS\n12", "ITEM: NUMBER OF ATOMS\ntwelve"), r"bad number of atoms"),
        (lambda t: t + "garbage line\n", r"unexpected lines"),
        (lambda t: t.replace("ITEM: TIMESTEP", "ITEM: TIMESTEPS"), r"bad timestep|TIMESTEP"),
    ],
)
def test_bad_lammps_dumps_name_the_problem(tmp_path, lammps_state, mutate, pattern):
    ids, bounds, radii, x, y = lammps_state
    rows = [(int(i), float(a), float(b), float(r)) for i, a, b, r in zip(ids, x, y, radii)]
    text = dump_frame(10, ids, ["id", "x", "y", "radius"], rows, bounds)
    path = tmp_path / "bad.dump"
    path.write_text(mutate(text))
    with pytest.raises(ValueError, match=pattern) as info:
        load_packing(path)
    assert "\n" not in str(info.value)


def test_lammps_nan_and_negative_radius(tmp_path, lammps_state):
    ids, bounds, radii, x, y = lammps_state
    r = radii.copy()
    r[int(np.flatnonzero(ids == 4)[0])] = -0.1  # atom id 4 becomes grain 3 once sorted by id
    rows = [(int(i), float(a), float(b), float(s)) for i, a, b, s in zip(ids, x, y, r)]
    path = tmp_path / "neg.dump"
    path.write_text(dump_frame(1, ids, ["id", "x", "y", "radius"], rows, bounds))
    with pytest.raises(ValueError, match=r"radii must be positive; grain 3 has -0\.1"):
        load_packing(path)
    xx = x.copy()
    xx[0] = np.nan
    rows = [(int(i), float(a), float(b), float(s)) for i, a, b, s in zip(ids, xx, y, radii)]
    path.write_text(dump_frame(1, ids, ["id", "x", "y", "radius"], rows, bounds))
    with pytest.raises(ValueError, match=r"positions must be finite"):
        load_packing(path)


def test_lammps_repeated_ids(tmp_path, lammps_state):
    ids, bounds, radii, x, y = lammps_state
    ids = ids.copy()
    ids[1] = ids[0]
    rows = [(int(i), float(a), float(b), float(s)) for i, a, b, s in zip(ids, x, y, radii)]
    path = tmp_path / "rep.dump"
    path.write_text(dump_frame(1, ids, ["id", "x", "y", "radius"], rows, bounds))
    with pytest.raises(ValueError, match="atom ids repeat"):
        load_packing(path)
