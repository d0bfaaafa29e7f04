"""The ``quadrons`` command line: outputs, files written, and one-line errors with exit status 2."""

from __future__ import annotations

import contextlib
import csv
import errno
import os
import shutil
import stat
import subprocess
import sys

import numpy as np
import pytest
from fakes import CALLS, fake_packing, fake_run_protocol

import quadrons.dem.protocol as protocol
from quadrons import ensemble
from quadrons.cli import main
from quadrons.packing import Packing, load_packing


@pytest.fixture
def fake(monkeypatch, tmp_path):
    """In place of ``conftest.py``'s ``fake``: the fake runner of ``fakes.py`` (the initial states are the
    protocol's own), the cache in a fresh folder, no dask scheduler from the environment."""
    CALLS.clear()
    monkeypatch.setattr(protocol, "run_protocol", fake_run_protocol)
    monkeypatch.setenv("QUADRONS_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("QUADRONS_SCHEDULER", raising=False)
    return tmp_path / "cache"


def error_line(capsys, argv):
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("quadrons: error: ")
    assert "Traceback" not in err
    return lines[0]


PACK = ["pack", "--grains", "200", "--mu", "0.5", "--initial-phi", "0.82", "--seed", "0", "--no-progress"]


def pack_args(out, **changes):
    args = list(PACK) + ["--out", str(out)]
    for flag, value in changes.items():
        args[args.index("--" + flag.replace("_", "-")) + 1] = value
    return args


def test_pack_writes_the_packing_and_prints_its_figures(fake, tmp_path, capsys):
    out = tmp_path / "p.npz"
    assert main(pack_args(out)) == 0
    printed = dict(line.split(None, 1) for line in capsys.readouterr().out.strip().splitlines())
    p = load_packing(out)
    expected = fake_packing(protocol.ProtocolParams(n_grains=200, mu=0.5, initial_phi=0.82))
    assert np.array_equal(p.positions, expected.positions) and p.metadata == expected.metadata
    assert int(printed["n_grains"]) == p.n_grains
    assert float(printed["phi"]) == pytest.approx(p.phi, abs=1e-6)
    assert float(printed["z_mean"]) == 6.0
    assert float(printed["rattler_fraction"]) == pytest.approx(1 / 25, abs=1e-6)
    assert printed["steps"] == "100" and float(printed["wall_s"]) == 0.25
    # through the cache: a second call computes nothing
    assert main(pack_args(tmp_path / "q.npz")) == 0
    assert len(CALLS) == 1
    assert main(pack_args(tmp_path / "r.npz") + ["--no-cache"]) == 0
    assert len(CALLS) == 2


@pytest.mark.parametrize(
    "change, pattern",
    [
        (dict(grains="-5"), "n_grains must be >= "),
        (dict(grains="abc"), "not an integer"),
        (dict(grains="nan"), "not an integer"),
        (dict(grains="8"), "n_grains must be >= "),
        (dict(mu="-0.1"), "mu must be >= 0"),
        (dict(mu="nan"), "must be finite"),
        (dict(mu="inf"), "must be finite"),
        (dict(initial_phi="0.95"), "initial_phi must be < 0.9"),
        (dict(initial_phi="0"), "initial_phi must be > 0"),
        (dict(initial_phi="-0.5"), "initial_phi must be > 0"),
        (dict(seed="-1"), "seed must be a non-negative integer"),
    ],
)
def test_pack_bad_input(fake, tmp_path, capsys, change, pattern):
    line = error_line(capsys, pack_args(tmp_path / "p.npz", **change))
    assert pattern in line
    assert CALLS == [] and not (tmp_path / "p.npz").exists()


def test_pack_missing_output_folder(fake, tmp_path, capsys):
    line = error_line(capsys, pack_args(tmp_path / "nowhere" / "p.npz"))
    assert "does not exist" in line and CALLS == []


def test_usage_errors_are_one_line(capsys):
    assert "required" in error_line(capsys, ["pack", "--mu", "0.5"])
    assert "invalid choice" in error_line(capsys, ["bake"])
    assert "required" in error_line(capsys, [])


def test_ensemble_writes_the_summary(fake, tmp_path, capsys, monkeypatch):
    out = tmp_path / "summary.csv"
    assert main(["ensemble", "--preset", "smoke", "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    assert len(CALLS) == 15
    with open(out, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == list(ensemble.SUMMARY_COLUMNS)
    assert {(float(r["initial_phi"]), float(r["mu"])) for r in rows} == {
        (phi, mu) for phi in (0.76, 0.82, 0.84) for mu in (0.01, 0.1, 0.2, 0.5, 10.0)
    }
    assert all(float(r["z_mean"]) == 6.0 for r in rows)
    # again: all 15 from the cache; then with --cache naming an empty folder: all 15 run
    assert main(["ensemble", "--preset", "smoke", "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    assert len(CALLS) == 15
    assert main(["ensemble", "--preset", "smoke", "--out", str(out), "--workers", "1", "--no-progress",
                 "--cache", str(tmp_path / "c2")]) == 0
    assert len(CALLS) == 30


def test_ensemble_bad_input(fake, tmp_path, capsys):
    line = error_line(capsys, ["ensemble", "--preset", "huge", "--out", str(tmp_path / "s.csv")])
    assert "unknown preset 'huge'; valid presets: smoke, default, paper" in line
    line = error_line(capsys, ["ensemble", "--preset", "smoke", "--out", str(tmp_path / "s.csv"), "--workers", "0"])
    assert "--workers must be >= 1" in line
    line = error_line(capsys, ["ensemble", "--preset", "smoke", "--out", str(tmp_path / "no" / "s.csv")])
    assert "does not exist" in line
    assert CALLS == []


def test_ensemble_on_a_dask_cluster(fake, tmp_path, capsys):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as lc:
        out = tmp_path / "s.csv"
        code = main(["ensemble", "--preset", "smoke", "--out", str(out), "--scheduler", lc.scheduler_address,
                     "--no-progress"])
    assert code == 0
    assert len(CALLS) == 15  # in-process workers share the monkeypatched runner
    assert len(list((fake / "packings").glob("*.npz"))) == 15


def test_info_reads_packings_and_reports_bad_files(tmp_path, capsys):
    lat = fake_packing(protocol.ProtocolParams(n_grains=200, mu=0.5, initial_phi=0.82))
    bare = Packing(positions=lat.positions, radii=lat.radii, box=lat.box)
    bare.save(tmp_path / "bare.npz")
    assert main(["info", str(tmp_path / "bare.npz")]) == 0
    printed = dict(line.split(None, 1) for line in capsys.readouterr().out.strip().splitlines())
    assert printed["contacts"].endswith("(from geometry)")
    assert float(printed["z_mean"]) == 6.0 and printed["n_rattlers"].startswith("1 ")

    lat.save(tmp_path / "full.npz")
    data = (tmp_path / "full.npz").read_bytes()
    (tmp_path / "cut.npz").write_bytes(data[: len(data) // 2])
    assert "truncated or corrupt" in error_line(capsys, ["info", str(tmp_path / "cut.npz")])
    assert "does not exist" in error_line(capsys, ["info", str(tmp_path / "none.npz")])
    with open(tmp_path / "nan.npz", "wb") as fh:
        np.savez(fh, positions=np.full((3, 2), np.nan), radii=np.ones(3), box=np.array([9.0, 9.0]))
    assert "positions must be finite; grain 0" in error_line(capsys, ["info", str(tmp_path / "nan.npz")])

    # a two-frame LAMMPS dump: --frame picks one, the output names it
    def frame(ts, grains):
        lines = ["ITEM: TIMESTEP", str(ts), "ITEM: NUMBER OF ATOMS", str(grains), "ITEM: BOX BOUNDS pp pp pp",
                 f"0 {float(lat.box[0])!r}", f"0 {float(lat.box[1])!r}", "-0.5 0.5", "ITEM: ATOMS id x y radius"]
        lines += [f"{k + 1} {float(x)!r} {float(y)!r} {float(r)!r}"
                  for k, ((x, y), r) in enumerate(zip(lat.positions[:grains], lat.radii[:grains]))]
        return "\n".join(lines) + "\n"

    half = lat.n_grains // 2
    (tmp_path / "two.dump").write_text(frame(0, half) + frame(50, lat.n_grains))
    for argv, n, which in ((["--frame", "0"], half, "0 (timestep 0)"), ([], lat.n_grains, "1 (timestep 50)")):
        assert main(["info", str(tmp_path / "two.dump"), *argv]) == 0
        printed = dict(line.split(None, 1) for line in capsys.readouterr().out.strip().splitlines())
        assert int(printed["n_grains"]) == n and printed["frame"] == which
    assert "frame 2 does not exist" in error_line(capsys, ["info", str(tmp_path / "two.dump"), "--frame", "2"])


def test_console_script_error_has_no_traceback(tmp_path):
    env = dict(os.environ, QUADRONS_CACHE=str(tmp_path / "cache"))
    proc = subprocess.run(
        [sys.executable, "-m", "quadrons.cli", *pack_args(tmp_path / "p.npz", mu="-1")],
        capture_output=True, text=True, env=env, timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()]
    assert proc.stderr.startswith("quadrons: error: mu must be >= 0")
    assert proc.stdout == ""


# ---------------------------------------------------------------------------------------------- quadrons analyze
@pytest.fixture(scope="module")
def dem_packing():
    """The smoke preset's IIS mu = 0.5 assembly (a real DEM packing, from the shared cache)."""
    from quadrons.presets import get_preset

    spec = get_preset("smoke").specs(mu_values=[0.5], initial_phis=[0.82])
    return ensemble.run(spec, progress=False)[0]


def _read_table(path):
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return rows


def _analyze(tmp_path, capsys, packing_file, *extra):
    out = tmp_path / ("out_" + os.path.basename(str(packing_file)))
    assert main(["analyze", str(packing_file), "--out", str(out), *extra]) == 0
    printed = capsys.readouterr().out
    import json

    summary = json.loads((out / "summary.json").read_text())
    return out, summary, printed


def _multiset(rows):
    keys = np.array([(int(r["cell_order"]), float(r["area"])) for r in rows])
    keys[:, 1] = np.round(keys[:, 1], 9)
    return keys[np.lexsort((keys[:, 1], keys[:, 0]))]


def test_analyze_our_packing(tmp_path, capsys, dem_packing):
    from quadrons.tessellation import tessellate

    f = tmp_path / "p.npz"
    dem_packing.save(f)
    out, s, printed = _analyze(tmp_path, capsys, f)
    t = tessellate(dem_packing)
    rows = _read_table(out / "quadrons.csv")
    assert list(rows[0]) == ["grain", "cell", "cell_order", "area", "rx", "ry", "Rx", "Ry"]
    assert len(rows) == s["n_quadrons"] == t.n_quadrons
    areas = np.array([float(r["area"]) for r in rows])
    assert areas.sum() == pytest.approx(s["sum_area"], rel=1e-12) and s["sum_area"] == pytest.approx(s["box_area"])
    for key in ("n_grains", "n_rattlers", "rattler_fraction", "z_mean", "phi", "phi_prime", "n_cells", "e_mean",
                "n_quadrons", "mean_grain_area", "v_mean", "sum_area", "box_area"):
        assert key in s
    assert s["v_mean"] == pytest.approx(areas.mean() / s["mean_grain_area"], rel=1e-12)
    assert s["mean_grain_area"] == pytest.approx(np.pi * np.mean(dem_packing.radii**2), rel=1e-14)
    assert s["phi_prime"] < s["phi"]
    # r x R reproduces the area (the CSV carries enough digits)
    rx, ry, Rx, Ry = (np.array([float(r[k]) for r in rows]) for k in ("rx", "ry", "Rx", "Ry"))
    assert np.allclose(0.5 * np.abs(rx * Ry - ry * Rx), areas, rtol=1e-12)
    cells = _read_table(out / "cells.csv")
    assert len(cells) == s["n_cells"]
    orders = np.array([int(c["order"]) for c in cells])
    assert orders.mean() == pytest.approx(s["e_mean"]) and s["e_mean"] == pytest.approx(s["e_mean_euler"])
    assert "n_quadrons" in printed and "e_mean" in printed


def test_analyze_without_contacts_and_from_a_lammps_dump(tmp_path, capsys, dem_packing):
    """The same packing as an .npz without contacts and as a LAMMPS dump (shuffled ids, offset box, diameters)."""
    bare = Packing(positions=dem_packing.positions, radii=dem_packing.radii, box=dem_packing.box)
    bare.save(tmp_path / "bare.npz")
    out_bare, s_bare, _ = _analyze(tmp_path, capsys, tmp_path / "bare.npz")
    assert s_bare["contacts_from_geometry"] is True

    rng = np.random.default_rng(5)
    n = dem_packing.n_grains
    ids = rng.permutation(np.arange(1, n + 1)) * 3  # ids need not be contiguous
    lo = np.array([-7.25, 3.5])
    pos = dem_packing.positions + lo
    lines = ["ITEM: TIMESTEP", "0", "ITEM: NUMBER OF ATOMS", "1", "ITEM: BOX BOUNDS pp pp pp",
             "0 1", "0 1", "-0.5 0.5", "ITEM: ATOMS id x y", "1 0.5 0.5"]  # an earlier frame, ignored
    lines += ["ITEM: TIMESTEP", "1000", "ITEM: NUMBER OF ATOMS", str(n), "ITEM: BOX BOUNDS pp pp pp",
              f"{lo[0]:.17g} {lo[0] + dem_packing.box[0]:.17g}", f"{lo[1]:.17g} {lo[1] + dem_packing.box[1]:.17g}",
              "-0.5 0.5",
              "ITEM: ATOMS id type x y z diameter"]
    # grain k of the packing has id ids[k]; the atoms are written in a random order
    for k in rng.permutation(n):
        lines.append(f"{ids[k]} 1 {pos[k, 0]:.17g} {pos[k, 1]:.17g} 0.0 {2 * dem_packing.radii[k]:.17g}")
    (tmp_path / "dump.lammpstrj").write_text("\n".join(lines) + "\n")
    out_dump, s_dump, _ = _analyze(tmp_path, capsys, tmp_path / "dump.lammpstrj")
    for key in ("n_grains", "n_rattlers", "z_mean", "n_cells", "n_quadrons"):
        assert s_dump[key] == s_bare[key], key
    assert s_dump["phi"] == pytest.approx(s_bare["phi"], rel=1e-12)
    assert np.allclose(_multiset(_read_table(out_dump / "quadrons.csv")), _multiset(_read_table(out_bare / "quadrons.csv")),
                       atol=1e-8)
    # grains.csv maps the 0-based grain index to the dump's atom id (ascending)
    grains = _read_table(out_dump / "grains.csv")
    assert [int(g["file_id"]) for g in grains] == sorted(ids.tolist())
    # geometric contacts of a DEM packing (overlap > -1e-6 D): the force-carrying ones, perhaps plus pairs closer
    # than 1e-6 D; at sigma_c / kn = 1e-5 every force-carrying contact overlaps by ~1e-5 D
    assert s_bare["n_contacts"] >= dem_packing.contacts.shape[0]
    # the geometric network adds the force-free pairs closer than the tolerance: each adds 2 / n_live to z directly
    # and may turn its two grains from rattlers into network grains (a factor 3, generously, for that). How many
    # there are depends on the packing's bits (this one has one pair, at 9.2e-7 D, and z differs by 0.011; a
    # packing made on another CPU may have none or several), so they are counted here, not fitted
    from quadrons.network import DEFAULT_TOL_FACTOR, contact_network

    x, r, box = dem_packing.positions, dem_packing.radii, dem_packing.box
    i, j = np.triu_indices(r.size, k=1)
    d = x[j] - x[i]
    d -= box * np.round(d / box)
    gap = np.hypot(d[:, 0], d[:, 1]) - r[i] - r[j]
    n_near = int(np.sum((gap >= 0) & (gap < DEFAULT_TOL_FACTOR * 2 * r.mean())))
    net = contact_network(dem_packing)
    n_live = dem_packing.n_grains - net.n_rattlers
    assert s_bare["z_mean"] == pytest.approx(net.z_mean, rel=1e-12, abs=6.0 * n_near / n_live)


def test_analyze_a_sheared_lammps_dump(tmp_path, capsys, dem_packing):
    """A Lees-Edwards box from LAMMPS: three copies of the packing in the tilted cell spanned by (3 Lx, 0) and
    (Lx, Ly), a sublattice of its own periodicity, written as a triclinic dump (bounding-box bounds, tilt xy = Lx):
    the same infinite packing as its orthogonal 3 x 1 replica, so the same statistics and quadrons."""
    lx, ly = dem_packing.box
    n = dem_packing.n_grains
    pos = np.vstack([dem_packing.positions + [k * lx, 0.0] for k in range(3)])
    radii = np.tile(dem_packing.radii, 3)
    xy = lx
    lines = ["ITEM: TIMESTEP", "500", "ITEM: NUMBER OF ATOMS", str(3 * n), "ITEM: BOX BOUNDS xy xz yz pp pp pp",
             f"0 {3 * lx + xy:.17g} {xy:.17g}", f"0 {ly:.17g} 0", "-0.5 0.5 0", "ITEM: ATOMS id x y z radius"]
    lines += [f"{k + 1} {x:.17g} {y:.17g} 0 {r:.17g}" for k, ((x, y), r) in enumerate(zip(pos, radii))]
    (tmp_path / "sheared.dump").write_text("\n".join(lines) + "\n")
    out_t, s_t, printed = _analyze(tmp_path, capsys, tmp_path / "sheared.dump")
    assert s_t["box_tilt"] == pytest.approx(lx, rel=1e-14)
    assert "box tilt" in printed and "sheared" in printed
    flat = dem_packing.replicate(3, 1)
    Packing(positions=flat.positions, radii=flat.radii, box=flat.box).save(tmp_path / "flat.npz")
    out_f, s_f, _ = _analyze(tmp_path, capsys, tmp_path / "flat.npz")
    assert s_f["box_tilt"] == 0.0
    for key in ("n_grains", "n_rattlers", "n_contacts", "n_cells", "n_quadrons", "euler_characteristic"):
        assert s_t[key] == s_f[key], key
    for key in ("z_mean", "phi", "phi_prime", "e_mean", "v_mean", "sum_area", "box_area", "signed_area_sum"):
        assert s_t[key] == pytest.approx(s_f[key], rel=1e-11), key
    assert s_t["euler_characteristic"] == 0 and s_t["n_wrapping_cells"] == 0
    assert np.allclose(_multiset(_read_table(out_t / "quadrons.csv")), _multiset(_read_table(out_f / "quadrons.csv")),
                       atol=1e-8)
    assert main(["info", str(tmp_path / "sheared.dump")]) == 0
    assert f"(tilted: xy = {lx:.6g})" in capsys.readouterr().out


def test_analyze_a_bounded_packing(tmp_path, capsys, dem_packing):
    """A field of view (grains of a window of the replicated packing; the file says 'periodic': no, no) and the same
    grains given as a doubly periodic file with --boundary ff: the same bounded analysis; the outer face dropped,
    boundary cells flagged in cells.csv, the interior statistics printed."""
    big = dem_packing.replicate(3, 3)
    lo, hi = 0.2 * big.box, 0.8 * big.box
    inside = np.all((big.positions > lo) & (big.positions < hi), axis=1)
    w = Packing(positions=big.positions[inside] - lo, radii=big.radii[inside], box=hi - lo, periodic=(False, False))
    w.save(tmp_path / "view.npz")
    out, s, printed = _analyze(tmp_path, capsys, tmp_path / "view.npz")
    assert s["box_periodic"] == "ff" and s["n_outer_faces"] == 1
    assert s["euler_characteristic"] == s["euler_expected"] == 1
    assert 0 < s["n_interior_cells"] < s["n_cells"] and s["n_boundary_cells"] + s["n_interior_cells"] == s["n_cells"]
    assert s["box_area"] == pytest.approx(float(np.prod(hi - lo)))
    for word in ("boundary", "ff (p periodic, f bounded): 1 outer face(s) dropped", "interior", "Euler"):
        assert word in printed
    cells = _read_table(out / "cells.csv")
    assert list(cells[0])[-1] == "boundary"
    assert sum(int(c["boundary"]) for c in cells) == s["n_boundary_cells"]
    orders = np.array([int(c["order"]) for c in cells if c["boundary"] == "0"])
    assert orders.mean() == pytest.approx(s["e_mean_interior"], rel=1e-12)
    # the same grains in a file that says nothing of the boundary, with --boundary ff
    Packing(positions=w.positions, radii=w.radii, box=w.box + 10.0).save(tmp_path / "plain.npz")
    assert main(["analyze", str(tmp_path / "plain.npz"), "--out", str(tmp_path / "o2"), "--boundary", "ff"]) == 0
    capsys.readouterr()
    import json

    s2 = json.loads((tmp_path / "o2" / "summary.json").read_text())
    for key in ("n_cells", "n_quadrons", "n_interior_cells", "e_mean_interior", "v_mean_interior", "z_mean"):
        assert s2[key] == s[key], key
    assert main(["info", str(tmp_path / "plain.npz"), "--boundary", "pf"]) == 0
    assert "(bounded: pf, p periodic, f bounded)" in capsys.readouterr().out


def _bad_files(tmp_path, dem_packing):
    files = {}
    with open(tmp_path / "nan.npz", "wb") as fh:
        np.savez(fh, positions=np.full((3, 2), np.nan), radii=np.ones(3), box=np.array([9.0, 9.0]))
    files["nan.npz"] = "positions must be finite; grain 0"
    radii = dem_packing.radii.copy()
    radii[17] = -0.3
    with open(tmp_path / "negative.npz", "wb") as fh:
        np.savez(fh, positions=dem_packing.positions, radii=radii, box=dem_packing.box)
    files["negative.npz"] = "radii must be positive; grain 17 has -0.3"
    with open(tmp_path / "nokey.npz", "wb") as fh:
        np.savez(fh, positions=dem_packing.positions, box=dem_packing.box)
    files["nokey.npz"] = "lacks 'radii'"
    dem_packing.save(tmp_path / "full.npz")
    data = (tmp_path / "full.npz").read_bytes()
    (tmp_path / "cut.npz").write_bytes(data[: len(data) // 2])
    files["cut.npz"] = "truncated or corrupt"
    Packing(positions=dem_packing.positions, radii=2 * dem_packing.radii, box=dem_packing.box).save(tmp_path / "fat.npz")
    files["fat.npz"] = "overlap by"
    with open(tmp_path / "smallbox.npz", "wb") as fh:
        np.savez(fh, positions=np.zeros((2, 2)) + 0.1, radii=np.ones(2), box=np.array([3.0, 3.0]))
    files["smallbox.npz"] = "too small"
    Packing(positions=dem_packing.positions, radii=0.3 * dem_packing.radii, box=dem_packing.box).save(tmp_path / "gas.npz")
    files["gas.npz"] = "no contacts at all"
    (tmp_path / "dump.txt").write_text("ITEM: TIMESTEP\n5\nITEM: NUMBER OF ATOMS\n3\nITEM: BOX BOUNDS pp pp pp\n0 10\n")
    files["dump.txt"] = "truncated"
    return files


def test_analyze_bad_files_write_nothing(tmp_path, capsys, dem_packing):
    for name, pattern in _bad_files(tmp_path, dem_packing).items():
        out = tmp_path / f"out_{name}"
        line = error_line(capsys, ["analyze", str(tmp_path / name), "--out", str(out)])
        assert pattern in line, (name, line)
        assert not out.exists(), name


def test_analyze_keeps_previous_results_when_it_fails(tmp_path, capsys, dem_packing):
    f = tmp_path / "p.npz"
    dem_packing.save(f)
    out = tmp_path / "res"
    assert main(["analyze", str(f), "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    Packing(positions=dem_packing.positions, radii=2 * dem_packing.radii, box=dem_packing.box).save(tmp_path / "fat.npz")
    error_line(capsys, ["analyze", str(tmp_path / "fat.npz"), "--out", str(out)])
    after = {p.name: p.read_bytes() for p in out.iterdir()}
    assert before == after  # no temporary file left, nothing half-replaced
    assert sorted(before) == ["cells.csv", "grains.csv", "quadrons.csv", "summary.json"]


def test_analyze_several_packings_into_one_table(tmp_path, capsys, dem_packing):
    """A batch: each file's four files in DIR/NAME/ (the same bytes as analysing it alone), one summary.csv row per
    file in the order given, the DESIGN keys first; a bad file gets its error in its row and on stderr, the others
    are still analysed, and the exit status is 2."""
    import gzip
    import json

    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    dem_packing.save(a)
    bare = Packing(positions=dem_packing.positions[::-1], radii=dem_packing.radii[::-1], box=dem_packing.box)
    bare.save(b)
    lines = ["ITEM: TIMESTEP", "7", "ITEM: NUMBER OF ATOMS", str(dem_packing.n_grains), "ITEM: BOX BOUNDS pp pp pp",
             f"0 {float(dem_packing.box[0])!r}", f"0 {float(dem_packing.box[1])!r}", "-0.5 0.5",
             "ITEM: ATOMS id x y radius"]
    lines += [f"{k + 1} {float(x)!r} {float(y)!r} {float(r)!r}"
              for k, ((x, y), r) in enumerate(zip(dem_packing.positions, dem_packing.radii))]
    c = tmp_path / "c.dump.gz"
    c.write_bytes(gzip.compress(("\n".join(lines) + "\n").encode()))
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"PK garbage")
    out = tmp_path / "batch"
    argv = ["analyze", str(a), str(b), str(bad), str(c), "--out", str(out), "--no-progress"]
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err.count("quadrons: error:") == 1 and "bad.npz" in captured.err
    assert "3 of 4 packings analysed" in captured.out
    assert sorted(p.name for p in out.iterdir()) == ["a", "b", "c", "summary.csv"]
    rows = _read_table(out / "summary.csv")
    assert [r["name"] for r in rows] == ["a", "b", "bad", "c"]
    assert list(rows[0])[:18] == ["file", "name", "frame", "timestep", "error", "n_grains", "n_rattlers",
                                  "rattler_fraction", "z_mean", "phi", "phi_prime", "n_cells", "e_mean",
                                  "n_quadrons", "mean_grain_area", "v_mean", "sum_area", "box_area"]
    assert rows[2]["error"] and rows[2]["z_mean"] == "" and not (out / "bad").exists()
    for row, name in zip([rows[0], rows[1], rows[3]], ["a", "b", "c"]):
        s = json.loads((out / name / "summary.json").read_text())
        assert row["error"] == "" and int(row["n_grains"]) == s["n_grains"] and float(row["z_mean"]) == s["z_mean"]
        assert float(row["phi"]) == s["phi"] and float(row["e_mean"]) == s["e_mean"]
    # the batch writes what a single analysis writes (but the source path in summary.json)
    single = tmp_path / "single"
    assert main(["analyze", str(a), "--out", str(single)]) == 0
    for name in ("quadrons.csv", "cells.csv", "grains.csv"):
        assert (single / name).read_bytes() == (out / "a" / name).read_bytes()
    # the same packing from geometry (b, reversed order) and from a gzip dump (c) gives the same numbers
    assert rows[1]["z_mean"] == rows[3]["z_mean"] and rows[1]["n_cells"] == rows[3]["n_cells"]
    assert rows[3]["timestep"] == "7" and rows[3]["frame"] == "0" and rows[0]["timestep"] == ""


def test_analyze_every_frame_of_a_trajectory(tmp_path, capsys, dem_packing):
    """--all-frames: one folder and one summary.csv row per frame, each the same as --frame K alone; a frame cut
    off at the end (a run still writing) gets its error row after the complete frames."""
    import json

    n = dem_packing.n_grains
    box = dem_packing.box

    def frame(ts, shift):
        lines = ["ITEM: TIMESTEP", str(ts), "ITEM: NUMBER OF ATOMS", str(n), "ITEM: BOX BOUNDS pp pp pp",
                 f"0 {float(box[0])!r}", f"0 {float(box[1])!r}", "-0.5 0.5", "ITEM: ATOMS id x y z radius"]
        pos = np.mod(dem_packing.positions + shift, box)
        lines += [f"{k + 1} {float(x)!r} {float(y)!r} 0 {float(r)!r}"
                  for k, ((x, y), r) in enumerate(zip(pos, dem_packing.radii))]
        return "\n".join(lines) + "\n"

    traj = tmp_path / "run.lammpstrj"
    traj.write_text(frame(0, 0.0) + frame(500, 1.25) + frame(1000, 2.5) + frame(1500, 0.0)[:300])
    out = tmp_path / "frames"
    assert main(["analyze", str(traj), "--all-frames", "--out", str(out), "--no-progress"]) == 2
    captured = capsys.readouterr()
    assert "3 of 4 packings analysed" in captured.out and "truncated" in captured.err
    rows = _read_table(out / "summary.csv")
    assert [r["name"] for r in rows] == ["run_t0", "run_t500", "run_t1000", "run_frame3"]
    assert [r["timestep"] for r in rows[:3]] == ["0", "500", "1000"] and rows[3]["error"]
    # a translated packing has the same tessellation numbers
    assert rows[0]["z_mean"] == rows[1]["z_mean"] == rows[2]["z_mean"]
    assert float(rows[0]["e_mean"]) == pytest.approx(float(rows[2]["e_mean"]), rel=1e-12)
    one = tmp_path / "one"
    assert main(["analyze", str(traj), "--frame", "1", "--out", str(one)]) == 0
    assert (one / "cells.csv").read_bytes() == (out / "run_t500" / "cells.csv").read_bytes()
    assert json.loads((out / "run_t500" / "summary.json").read_text())["n_cells"] == int(rows[1]["n_cells"])
    line = error_line(capsys, ["analyze", str(traj), "--frame", "7", "--out", str(tmp_path / "none")])
    assert "frame 7 does not exist" in line or "truncated" in line


def test_analyze_warns_of_coarse_coordinates(tmp_path, capsys, dem_packing):
    """A dump in LAMMPS' default %g format (6 digits) gets a warning (contacts come from geometry); 17 digits none."""
    n, box = dem_packing.n_grains, dem_packing.box

    def dump(fmt):
        lines = ["ITEM: TIMESTEP", "0", "ITEM: NUMBER OF ATOMS", str(n), "ITEM: BOX BOUNDS pp pp pp",
                 f"0 {float(box[0])!r}", f"0 {float(box[1])!r}", "-0.5 0.5", "ITEM: ATOMS id x y radius"]
        lines += [f"{k + 1} {fmt % x} {fmt % y} {float(r)!r}"
                  for k, ((x, y), r) in enumerate(zip(dem_packing.positions, dem_packing.radii))]
        return "\n".join(lines) + "\n"

    (tmp_path / "g.dump").write_text(dump("%g"))
    (tmp_path / "f.dump").write_text(dump("%.17g"))
    assert main(["analyze", str(tmp_path / "g.dump"), "--out", str(tmp_path / "g")]) == 0
    assert "coordinates with 6 significant digits" in capsys.readouterr().out
    assert main(["analyze", str(tmp_path / "f.dump"), "--out", str(tmp_path / "f")]) == 0
    assert "significant digits" not in capsys.readouterr().out
    assert main(["analyze", str(tmp_path / "g.dump"), str(tmp_path / "f.dump"), "--out", str(tmp_path / "b"),
                 "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "warning: g: the file prints coordinates with 6" in err and "warning: f:" not in err
    rows = _read_table(tmp_path / "b" / "summary.csv")
    assert rows[0]["coordinate_digits"] == "6" and int(rows[1]["coordinate_digits"]) >= 15


def test_analyze_a_lammps_data_file_says_it_read_it_as_periodic(tmp_path, capsys, dem_packing):
    n, box = dem_packing.n_grains, dem_packing.box
    lines = ["LAMMPS data file via write_data", "", f"{n} atoms", "1 atom types", "",
             f"0 {float(box[0])!r} xlo xhi", f"0 {float(box[1])!r} ylo yhi", "-0.5 0.5 zlo zhi", "",
             "Atoms # sphere", ""]
    lines += [f"{k + 1} 1 {2 * float(r)!r} 1.0 {float(x)!r} {float(y)!r} 0 0 0 0"
              for k, ((x, y), r) in enumerate(zip(dem_packing.positions, dem_packing.radii))]
    (tmp_path / "s.data").write_text("\n".join(lines) + "\n")
    bare = Packing(positions=dem_packing.positions, radii=dem_packing.radii, box=box)
    bare.save(tmp_path / "bare.npz")
    out_d, s_d, printed = _analyze(tmp_path, capsys, tmp_path / "s.data")
    assert "read as periodic" in printed
    out_b, s_b, _ = _analyze(tmp_path, capsys, tmp_path / "bare.npz")
    assert (out_d / "cells.csv").read_bytes() == (out_b / "cells.csv").read_bytes()
    assert s_d["z_mean"] == s_b["z_mean"] and s_d["n_quadrons"] == s_b["n_quadrons"]


def test_analyze_batch_refuses_two_files_of_one_name(tmp_path, capsys, dem_packing):
    (tmp_path / "x").mkdir()
    dem_packing.save(tmp_path / "p.npz")
    dem_packing.save(tmp_path / "x" / "p.npz")
    out = tmp_path / "o"
    line = error_line(capsys, ["analyze", str(tmp_path / "p.npz"), str(tmp_path / "x" / "p.npz"), "--out", str(out)])
    assert "would both be written to" in line and not out.exists()


# ---------------------------------------------------------------------------------------------- quadrons fcm
def test_fcm_writes_quadrons_and_summary(tmp_path, capsys):
    import json

    from quadrons.freecell import free_cells, v_rpc

    out = tmp_path / "fcm"
    assert main(["fcm", "--order", "5", "--cells", "300", "--seed", "9", "--out", str(out), "--no-progress"]) == 0
    s = json.loads((out / "summary.json").read_text())
    rows = _read_table(out / "quadrons.csv")
    assert list(rows[0]) == ["cell", "disc", "area", "v"]
    assert len(rows) == 5 * 300 == 5 * s["n_cells"]
    v = np.array([float(r["v"]) for r in rows])
    area = np.array([float(r["area"]) for r in rows])
    assert np.allclose(v, area / s["mean_grain_area"], rtol=1e-12)
    assert s["v_mean"] == pytest.approx(v.mean(), rel=1e-12)
    assert s["v_rpc"] == pytest.approx(v_rpc(5)) and s["gamma"] == pytest.approx(s["v_mean"] / s["v_rpc"])
    for key in ("order", "n_cells", "acceptance_rate", "v_mean", "v_rpc", "gamma", "seed", "sigma", "angles",
                "solved", "vertex"):
        assert key in s
    assert s["vertex"] == "centre"
    ref = free_cells(5, 300, seed=9)
    assert np.allclose(area.reshape(300, 5), ref.area, rtol=1e-15)  # the CLI is the library, same seed
    assert "gamma" in capsys.readouterr().out

    out2 = tmp_path / "fcm_centroid"
    assert main(["fcm", "--order", "5", "--cells", "300", "--seed", "9", "--out", str(out2), "--vertex", "centroid",
                 "--no-progress"]) == 0
    s2 = json.loads((out2 / "summary.json").read_text())
    assert s2["vertex"] == "centroid" and s2["v_mean"] < s["v_mean"]


@pytest.mark.parametrize(
    "args, pattern",
    [
        (["--order", "2", "--cells", "10"], "order (the cell order e) must be an integer >= 3"),
        (["--order", "6", "--cells", "0"], "n_cells must be an integer >= 1"),
        (["--order", "6", "--cells", "10", "--sigma", "-1"], "sigma must be finite and >= 0"),
        (["--order", "6", "--cells", "10", "--vertex", "middle"], "invalid choice"),
    ],
)
def test_fcm_bad_arguments_write_nothing(tmp_path, capsys, args, pattern):
    out = tmp_path / "fcm"
    line = error_line(capsys, ["fcm", *args, "--out", str(out), "--no-progress"])
    assert pattern in line
    assert not out.exists()


# ---------------------------------------------------------------------------------------------- writes and --out
def _refuse_writes_in(monkeypatch, folder, err=errno.EACCES):
    """Make file creation in ``folder`` fail as on a read-only folder. Tests run as root, which ignores permission
    bits (a chmod 0500 folder stays writable to it), so the probe's and atomic_write's mkstemp is refused there."""
    import tempfile

    real = tempfile.mkstemp

    def mkstemp(*args, dir=None, **kwargs):
        if dir is not None and os.path.abspath(dir) == os.path.abspath(folder):
            raise OSError(err, os.strerror(err))
        return real(*args, dir=dir, **kwargs)

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)


def _no_space_on_fsync(monkeypatch):
    import quadrons.atomic as atomic

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(atomic.os, "fsync", full)


def test_pack_checks_out_is_writable_before_the_simulation(fake, tmp_path, capsys, monkeypatch):
    ro = tmp_path / "ro"
    ro.mkdir()
    _refuse_writes_in(monkeypatch, ro)
    for extra in ([], ["--no-cache"]):
        line = error_line(capsys, pack_args(ro / "p.npz") + extra)
        assert line == f"quadrons: error: cannot write {ro / 'p.npz'}: Permission denied"
    assert CALLS == []  # no simulation ran
    # a read-only cache (the packing not there yet) is refused before the simulation too, naming the cache file
    cache = tmp_path / "rocache"
    cache.mkdir()
    _refuse_writes_in(monkeypatch, cache)
    line = error_line(capsys, pack_args(tmp_path / "p.npz") + ["--cache", str(cache)])
    assert line.startswith(f"quadrons: error: cannot write {cache}{os.sep}packings{os.sep}") and "Permission" in line
    assert CALLS == [] and not (tmp_path / "p.npz").exists()
    # a path under a regular file (ENOTDIR), and --out naming a folder
    (tmp_path / "afile").write_text("")
    assert "does not exist" in error_line(capsys, pack_args(tmp_path / "afile" / "p.npz"))
    assert "is a folder" in error_line(capsys, pack_args(tmp_path))
    assert CALLS == []


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root ignores permission bits")
def test_pack_into_a_read_only_folder_by_its_permission_bits(fake, tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        line = error_line(capsys, pack_args(ro / "p.npz") + ["--no-cache"])
    finally:
        ro.chmod(0o700)
    assert line == f"quadrons: error: cannot write {ro / 'p.npz'}: Permission denied" and CALLS == []


def test_pack_on_a_full_disk_names_out_not_the_temporary_file(fake, tmp_path, capsys, monkeypatch):
    out = tmp_path / "p.npz"
    _no_space_on_fsync(monkeypatch)
    line = error_line(capsys, pack_args(out) + ["--no-cache"])
    assert line == f"quadrons: error: cannot write {out}: No space left on device"
    assert sorted(os.listdir(tmp_path)) == []  # neither the file nor a temporary one
    line = error_line(capsys, pack_args(out))  # the cache file fails first: it is named
    assert line.startswith(f"quadrons: error: cannot write {fake}{os.sep}packings{os.sep}") and ".tmp" not in line


def test_fcm_and_analyze_check_out_before_computing(tmp_path, capsys, monkeypatch, dem_packing):
    import quadrons.freecell as freecell

    def never(*args, **kwargs):
        raise AssertionError("computed before checking --out")

    monkeypatch.setattr(freecell, "free_cells", never)
    f = tmp_path / "p.npz"
    dem_packing.save(f)
    ro = tmp_path / "ro"
    ro.mkdir()
    _refuse_writes_in(monkeypatch, ro)
    line = error_line(capsys, ["fcm", "--order", "5", "--cells", "10", "--out", str(ro / "fcm"), "--no-progress"])
    assert line == f"quadrons: error: cannot write {ro / 'fcm'}: Permission denied"
    import quadrons.tessellation as tessellation

    monkeypatch.setattr(tessellation, "tessellate", never)
    for packings in ([f], [f, f.with_name("q.npz")]):
        line = error_line(capsys, ["analyze", *map(str, packings), "--out", str(ro / "res"), "--no-progress"])
        assert line == f"quadrons: error: cannot write {ro / 'res'}: Permission denied"
    assert sorted(os.listdir(ro)) == []


def _read_only_folder_and_no_work(monkeypatch, tmp_path, module, name):
    """``tmp_path/ro``, refusing writes, and ``module.name`` replaced by a function that fails if called."""

    def never(*args, **kwargs):
        raise AssertionError(f"{name} ran before --out was checked")

    monkeypatch.setattr(module, name, never)
    ro = tmp_path / "ro"
    ro.mkdir()
    _refuse_writes_in(monkeypatch, ro)
    return ro


def test_ensemble_checks_out_and_the_cache_before_running(tmp_path, capsys, monkeypatch):
    import quadrons.ensemble as ensemble

    ro = _read_only_folder_and_no_work(monkeypatch, tmp_path, ensemble, "run")
    line = error_line(capsys, ["ensemble", "--preset", "smoke", "--out", str(ro / "s.csv"), "--no-progress",
                               "--cache", str(tmp_path / "cache")])
    assert line == f"quadrons: error: cannot write {ro / 's.csv'}: Permission denied"
    line = error_line(capsys, ["ensemble", "--preset", "smoke", "--out", str(tmp_path / "s.csv"), "--no-progress",
                               "--cache", str(ro / "cache")])
    assert line == f"quadrons: error: cannot write {ro / 'cache' / 'packings'}: Permission denied"


def test_digest_checks_out_before_reading_the_cache(tmp_path, capsys, monkeypatch):
    import quadrons.digest as digest

    ro = _read_only_folder_and_no_work(monkeypatch, tmp_path, digest, "digest_ensemble")
    line = error_line(capsys, ["digest", "--preset", "smoke", "--out", str(ro / "d" / "e"), "--no-progress"])
    assert line == f"quadrons: error: cannot write {ro / 'd' / 'e'}: Permission denied"


def test_analyze_a_failing_write_leaves_the_folder_exactly_as_before(tmp_path, capsys, monkeypatch, dem_packing):
    """ENOSPC on the third of the four files (single) or in the middle of a batch: DIR as it was, byte for byte, no
    temporary sibling left, and the error names the file under DIR (not the temporary folder)."""
    import quadrons.atomic as atomic

    f, g = tmp_path / "p.npz", tmp_path / "q.npz"
    dem_packing.save(f)
    Packing(positions=dem_packing.positions, radii=dem_packing.radii, box=dem_packing.box).save(g)
    for argv in (["analyze", str(f)], ["analyze", str(f), str(g), "--no-progress"]):
        out = tmp_path / "res"
        assert main([*argv, "--out", str(out)]) == 0
        before = {p.relative_to(out).as_posix(): p.read_bytes() for p in out.rglob("*") if p.is_file()}
        real = atomic.atomic_write
        calls = []

        @contextlib.contextmanager
        def failing(path, *args, **kwargs):
            calls.append(path)
            with real(path, *args, **kwargs) as fh:
                if len(calls) == 3:  # as fh.write raises on a full disk
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                yield fh

        monkeypatch.setattr(atomic, "atomic_write", failing)
        line = error_line(capsys, [*argv, "--out", str(out)])
        monkeypatch.setattr(atomic, "atomic_write", real)
        rel = os.path.relpath(calls[2], calls[0].parent.parent if len(argv) > 2 else calls[0].parent)
        assert line == f"quadrons: error: cannot write {out / rel}: No space left on device", line
        after = {p.relative_to(out).as_posix(): p.read_bytes() for p in out.rglob("*") if p.is_file()}
        assert after == before
        assert sorted(p.name for p in tmp_path.iterdir()) == ["p.npz", "q.npz", "res"]
        shutil.rmtree(out)


def test_analyze_replaces_its_folder_as_a_whole_and_keeps_foreign_files(tmp_path, capsys, dem_packing):
    import json

    f = tmp_path / "p.npz"
    dem_packing.save(f)
    out = tmp_path / "res"
    assert main(["analyze", str(f), "--out", str(out)]) == 0
    (out / ".cells.csv.abc123.tmp").write_text("a leftover temporary file of an older writer")
    assert main(["analyze", str(f), "--out", str(out)]) == 0  # an earlier result is replaced
    assert sorted(p.name for p in out.iterdir()) == ["cells.csv", "grains.csv", "quadrons.csv", "summary.json"]
    assert json.loads((out / "summary.json").read_text())["n_grains"] == dem_packing.n_grains
    assert stat.S_IMODE(out.stat().st_mode) == 0o777 & ~_umask()  # not mkdtemp's 0700
    assert stat.S_IMODE((out / "cells.csv").stat().st_mode) == 0o666 & ~_umask()  # not mkstemp's 0600
    # the user's own files in DIR (notes, the packing itself, a folder) stay, the same inodes (hard links)
    (out / "notes.txt").write_text("mine")
    (out / "mine").mkdir()
    (out / "mine" / "a.txt").write_text("deep")
    inside = out / "p.npz"
    dem_packing.save(inside)
    inode = inside.stat().st_ino
    assert main(["analyze", str(inside), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["cells.csv", "grains.csv", "mine", "notes.txt", "p.npz",
                                                     "quadrons.csv", "summary.json"]
    assert (out / "notes.txt").read_text() == "mine" and (out / "mine" / "a.txt").read_text() == "deep"
    assert inside.stat().st_ino == inode
    cwd = os.getcwd()
    os.chdir(out)
    try:
        assert "is the current folder" in error_line(capsys, ["analyze", str(f), "--out", "."])
    finally:
        os.chdir(cwd)


def _umask() -> int:
    from quadrons.atomic import current_umask

    return current_umask()


@pytest.mark.parametrize("value", ["-1", "1", "1.5", "-0.01"])
def test_analyze_refuses_a_max_overlap_outside_0_1(tmp_path, capsys, dem_packing, value):
    f = tmp_path / "p.npz"
    dem_packing.save(f)
    line = error_line(capsys, ["analyze", str(f), "--out", str(tmp_path / "o"), "--max-overlap", value])
    assert "--max-overlap must be in [0, 1)" in line and not (tmp_path / "o").exists()


def test_analyze_refuses_random_discs(tmp_path, capsys):
    """Random discs (not a packing): overlapping everywhere they are refused, by default at the worst pair; with a
    --max-overlap that lets them through, because their contact edges cross and the cells do not tile the box
    (V - E + F != 0 on the torus); too dilute, for want of a force-carrying network. Never exit 0."""
    rng = np.random.default_rng(3)
    n = 1500
    for name, side in (("dense", 30.0), ("dilute", 300.0)):
        np.savez(tmp_path / f"{name}.npz", positions=rng.uniform(0, side, (n, 2)), radii=rng.uniform(0.4, 0.6, n),
                 box=np.array([side, side]))
    dense = str(tmp_path / "dense.npz")
    line = error_line(capsys, ["analyze", dense, "--out", str(tmp_path / "a")])
    assert "overlap by" in line and "more than 10%" in line and "grains " in line
    line = error_line(capsys, ["analyze", dense, "--out", str(tmp_path / "b"), "--max-overlap", "0.999"])
    assert "the contacts cross each other" in line and "V - E + F" in line and "most overlapping pair, grains" in line
    line = error_line(capsys, ["analyze", str(tmp_path / "dilute.npz"), "--out", str(tmp_path / "c")])
    assert "no force-carrying network" in line or "no contacts" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dense.npz", "dilute.npz"]


def test_initial_writes_the_checked_hard_disc_state(tmp_path, capsys, monkeypatch):
    """`quadrons initial` writes the very state `pack` starts from (through the cache's initial/), a packing with no
    contacts, and prints its check; a second call takes it from the cache."""
    monkeypatch.setenv("QUADRONS_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "init.npz"
    argv = ["initial", "--grains", "120", "--initial-phi", "0.82", "--seed", "2", "--out", str(out)]
    assert main(argv) == 0
    printed = dict(line.split(None, 1) for line in capsys.readouterr().out.strip().splitlines())
    p = load_packing(out)
    params = protocol.ProtocolParams(n_grains=120, mu=0.0, initial_phi=0.82, seed=2)
    x, r, box, info = protocol.initial_state(params)
    assert p.positions.tobytes() == x.tobytes() and p.radii.tobytes() == r.tobytes()
    assert p.contacts.shape == (0, 2) and p.metadata["model_version"] == protocol.DEM_MODEL_VERSION
    assert p.metadata["initial_state"]["min_gap"] == info["min_gap"] > 0
    assert float(printed["phi"]) == pytest.approx(0.82, rel=1e-12) and float(printed["contact_pressure"]) == 0.0
    assert float(printed["min_gap_D0"]) == pytest.approx(info["min_gap"], rel=1e-3)
    assert printed["source"] == "computed (now cached)"
    assert main(argv) == 0 and "source              cache" in capsys.readouterr().out
    assert len(list((tmp_path / "cache" / "initial").glob("*.npz"))) == 1


def test_initial_unreachable_phi_is_one_error_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "init.npz"
    line = error_line(capsys, ["initial", "--grains", "100", "--initial-phi", "0.88", "--out", str(out),
                               "--cache", str(tmp_path / "cache")])
    assert "phi0 = 0.88" in line and "stopped at phi = 0.8" in line
    assert not out.exists() and not any((tmp_path / "cache" / "initial").glob("*"))
    line = error_line(capsys, ["initial", "--grains", "100", "--initial-phi", "0.95", "--out", str(out)])
    assert "initial_phi must be < 0.9" in line
