"""The ``quadrons`` command line: outputs, files written, and one-line errors with exit status 2."""

from __future__ import annotations

import csv
import os
import subprocess
import sys

import numpy as np
import pytest

import quadrons.dem.protocol as protocol
from quadrons import ensemble
from quadrons.cli import main
from quadrons.packing import Packing, load_packing

from test_ensemble import CALLS, fake_packing, fake_run_protocol


@pytest.fixture
def fake(monkeypatch, tmp_path):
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
