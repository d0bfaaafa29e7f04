"""A cache that is checked: damaged or foreign entries are moved aside and recomputed, never used or crashed on.

Each kind of damage (a packing filed under another assembly's key, one whose metadata was removed or names another
model version, a truncated file, random bytes; a truncated, random or foreign checkpoint) is made on purpose, then:
``ensemble.run`` warns in one line, moves the file aside (``<name>.bad-<time>``, :mod:`quadrons.quarantine`) and
recomputes, bit-identically to a clean run; ``status`` reports it as damaged with the reason and moves nothing; the
command line shows the warning as one ``quadrons: warning:`` line. (The digest's side is in ``test_digest.py``.)
"""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from fakes import CALLS, fake_initial_state, fake_packing, same_packing, spec

import quadrons.dem.protocol as protocol
from quadrons import ensemble
from quadrons.cache import Cache, cache_key
from quadrons.cli import main
from quadrons.dem.protocol import ProtocolParams
from quadrons.dem.simulation import Simulation
from quadrons.ensemble import run, status
from quadrons.packing import Packing
from quadrons.presets import get_preset


def entry(cache: Path, params) -> Path:
    return cache / "packings" / f"{cache_key(params)}.npz"


def strip_metadata(path: Path) -> None:
    """Rewrite the packing at ``path`` without its ``metadata`` (a user's file, or an old writer's)."""
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k != "metadata"}
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


def set_model_version(path: Path, version: str) -> None:
    p = Packing.load(path)
    Packing(positions=p.positions, radii=p.radii, box=p.box, contacts=p.contacts, forces=p.forces,
            metadata={**p.metadata, "model_version": version}).save(path)


def truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def random_bytes(path: Path) -> None:
    data = np.random.default_rng(0).bytes(4096)
    assert not data.startswith(b"PK")
    path.write_bytes(data)


# ---------------------------------------------------------------- packings
def test_a_packing_filed_under_another_key_is_moved_aside_and_recomputed(fake):
    """The mu = 0.1 packing copied under the mu = 0.5 key: not served as mu = 0.5 (the summary would show 0.1's
    numbers under 0.5's label); one warning saying what it holds, the file kept aside, the right packing computed."""
    run([spec(mu=0.1), spec(mu=0.5)], progress=False, workers=1)  # inline: the fake runner
    wrong = entry(fake, spec(mu=0.1)).read_bytes()
    target = entry(fake, spec(mu=0.5))
    target.write_bytes(wrong)
    CALLS.clear()
    with pytest.warns(RuntimeWarning, match=rf"^ignoring cache entry packings/{target.name} \(IIS-mu0.5-s0\): it "
                                            rf"holds mu=0.1, not mu=0.5; moved aside to {target.name}.bad-\d{{8}}T"
                                            r"\d{6}Z; recomputing$"):
        out = run([spec(mu=0.5)], progress=False)
    assert len(CALLS) == 1 and same_packing(out[0], fake_packing(spec(mu=0.5)))
    assert ensemble.summary_table(out)[0]["mu"] == 0.5
    (aside,) = (fake / "packings").glob(f"{target.name}.bad-*")
    assert aside.read_bytes() == wrong  # kept for inspection, not deleted
    with warnings.catch_warnings():  # the fresh entry is used as it is: no warning, nothing computed
        warnings.simplefilter("error")
        again = run([spec(mu=0.5)], progress=False)
    assert len(CALLS) == 1 and same_packing(again[0], out[0])


def test_a_cached_packing_without_metadata_is_refused_but_a_users_file_without_it_is_analysed(fake, tmp_path,
                                                                                                capsys):
    run([spec()], progress=False)
    path = entry(fake, spec())
    strip_metadata(path)
    users = tmp_path / "mine.npz"
    shutil.copy(path, users)
    CALLS.clear()
    with pytest.warns(RuntimeWarning, match=r"it has no metadata \(its parameters and model version are unknown\)"):
        out = run([spec()], progress=False)
    assert len(CALLS) == 1 and out[0].metadata["params"] == spec().to_dict()
    # only the cache is strict: the same file as a user's packing reads and analyses as ever
    assert Packing.load(users).metadata == {}
    assert main(["analyze", str(users), "--out", str(tmp_path / "a")]) == 0
    assert (tmp_path / "a" / "summary.json").is_file()
    capsys.readouterr()


def test_a_cached_packing_of_another_model_version_is_refused(fake):
    run([spec()], progress=False)
    set_model_version(entry(fake, spec()), "dem-0")
    with pytest.warns(RuntimeWarning, match=rf"its model version is 'dem-0', not '{protocol.DEM_MODEL_VERSION}'"):
        out = run([spec()], progress=False)
    assert len(CALLS) == 2 and out[0].metadata["model_version"] == protocol.DEM_MODEL_VERSION


@pytest.mark.parametrize("damage, reason", [(truncate, "truncated or corrupt"),
                                            (random_bytes, r"not an \.npz archive \(foreign or random bytes\)"),
                                            (lambda p: p.write_bytes(b""), "empty")])
def test_an_unreadable_packing_is_moved_aside_and_recomputed_bit_identically(fake, damage, reason):
    first = run([spec()], progress=False)[0]
    damage(entry(fake, spec()))
    with pytest.warns(RuntimeWarning, match=rf"ignoring cache entry packings/.*\(IIS-mu0.5-s0\): {reason}"):
        out = run([spec()], progress=False)
    assert len(CALLS) == 2 and same_packing(out[0], first)
    assert same_packing(Packing.load(entry(fake, spec())), first)
    assert len(list((fake / "packings").glob("*.bad-*"))) == 1


# ---------------------------------------------------------------- checkpoints (the real protocol, small)
SMALL = ProtocolParams(n_grains=60, mu=0.5, initial_phi=0.82, seed=3, check_every=200)


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """The packing of SMALL from an untouched cache, and a checkpoint its run left when interrupted at step 400."""
    cache = tmp_path_factory.mktemp("clean")
    ref = run([SMALL], cache_dir=cache, progress=False)[0]
    ckpt = tmp_path_factory.mktemp("ckpt") / "run.ckpt"
    real_run, calls = Simulation.run, {"n": 0}

    def interrupted(self, n):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real_run(self, n)

    Simulation.run = interrupted
    try:
        with pytest.raises(KeyboardInterrupt):
            protocol.run_protocol(SMALL, checkpoint=ckpt, progress=False, checkpoint_every=2)
    finally:
        Simulation.run = real_run
    return ref, ckpt.read_bytes()


def same_bits(a: Packing, b: Packing) -> bool:
    return all(getattr(a, k).tobytes() == getattr(b, k).tobytes() for k in ("positions", "radii", "box", "contacts",
                                                                              "forces")) \
        and a.metadata["steps"] == b.metadata["steps"]


@pytest.mark.parametrize("damage, reason", [(truncate, r"truncated or corrupt \("),
                                            (random_bytes, r"not an \.npz archive")])
def test_an_unreadable_checkpoint_is_moved_aside_and_the_run_restarts_bit_identically(clean, tmp_path, damage,
                                                                                      reason):
    ref, good = clean
    ckpt = Cache(tmp_path).checkpoint(SMALL)
    ckpt.parent.mkdir(parents=True)
    ckpt.write_bytes(good)
    damage(ckpt)
    broken = ckpt.read_bytes()
    with pytest.raises(protocol.ProtocolError, match=rf"checkpoint .*{ckpt.name} is {reason}"):
        protocol._load_checkpoint(ckpt, SMALL)  # what crashed `quadrons ensemble` before
    assert status([SMALL], tmp_path)[0].state == "damaged"
    with pytest.warns(RuntimeWarning, match=rf"ignoring checkpoint .*{ckpt.name}: it is {reason}.*; moved aside to "
                                            rf"{ckpt.name}\.bad-.*; the run starts afresh"):
        out = run([SMALL], cache_dir=tmp_path, progress=False)[0]
    assert same_bits(out, ref) and not ckpt.exists()
    (aside,) = ckpt.parent.glob("*.bad-*")
    assert aside.read_bytes() == broken
    assert status([SMALL], tmp_path)[0].state == "done"


def test_the_protocol_itself_moves_a_damaged_checkpoint_aside(clean, tmp_path):
    """A worker that finds a damaged checkpoint (the caller did not vet it): the same, inside run_protocol."""
    ref, good = clean
    ckpt = tmp_path / "run.ckpt"
    ckpt.write_bytes(good[:1000])
    with pytest.warns(RuntimeWarning, match=r"ignoring checkpoint .*run.ckpt: it is truncated or corrupt"):
        out = protocol.run_protocol(SMALL, checkpoint=ckpt, progress=False)
    assert same_bits(out, ref) and [p.name[:13] for p in tmp_path.iterdir()] == ["run.ckpt.bad-"]
    ckpt.write_bytes(good)  # an intact one is resumed from, as before, to the same bits
    assert same_bits(protocol.run_protocol(SMALL, checkpoint=ckpt, progress=False), ref)


def test_the_cli_ensemble_warns_in_one_line_and_finishes_after_a_random_byte_checkpoint(clean, tmp_path, capsys):
    """What crashed `quadrons ensemble` with a 38-line traceback on every rerun: now one warning line, exit 0."""
    smoke = get_preset("smoke").specs(mu_values=[0.5], initial_phis=[0.82], seeds=[3], n_grains=60)
    assert len(smoke) == 1
    ckpt = Cache(tmp_path / "c").checkpoint(smoke[0])
    ckpt.parent.mkdir(parents=True)
    random_bytes(ckpt)
    argv = ["ensemble", "--preset", "smoke", "--grains", "60", "--mu-values", "0.5", "--initial-phis", "0.82",
            "--seeds", "3", "--workers", "1", "--no-progress", "--cache", str(tmp_path / "c"),
            "--out", str(tmp_path / "s.csv")]
    assert main(argv) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"quadrons: warning: ignoring checkpoint {ckpt}: it is not an .npz")
    assert "Warning" not in err[0] and ".py:" not in err[0]
    ref = run(smoke, cache_dir=tmp_path / "ref", progress=False)[0]
    assert same_bits(Packing.load(Cache(tmp_path / "c").packing(smoke[0])), ref)
    assert main(argv) == 0 and capsys.readouterr().err == ""  # the rerun: from the cache, nothing to say


# ---------------------------------------------------------------- status
def _damaged_cache(cache: Path) -> list:
    """Ten runs of one grid in ``cache``: done; five damaged packings; two damaged and one foreign checkpoint; a
    good checkpoint; not started."""
    specs = [spec(seed=k) for k in range(10)]
    run(specs[:5], progress=False, workers=1)  # inline: the fake runner
    shutil.copy(entry(cache, specs[0]), entry(cache, specs[1]))          # another assembly's packing
    strip_metadata(entry(cache, specs[2]))
    truncate(entry(cache, specs[3]))
    random_bytes(entry(cache, specs[4]))
    for k in (5, 6, 7):
        x, radii, box, _ = fake_initial_state(specs[k])
        sim = protocol._make_simulation(specs[k], x, radii, box)
        sim.step = 1000 * k
        protocol._save_checkpoint(Cache(cache).checkpoint(specs[k]), sim, {
            "params": specs[k].to_dict(), "model_version": protocol.DEM_MODEL_VERSION, "wall_s": 1.5})
    truncate(Cache(cache).checkpoint(specs[5]))
    random_bytes(Cache(cache).checkpoint(specs[6]))
    shutil.copy(Cache(cache).checkpoint(specs[7]), Cache(cache).checkpoint(specs[8]))
    return specs


def test_status_checks_what_it_reports_as_done(fake, capsys):
    specs = _damaged_cache(fake)
    before = sorted(p.name for p in fake.rglob("*"))
    rows = status(specs, fake)
    assert [r.state for r in rows] == ["done"] + ["damaged"] * 4 + ["damaged"] * 2 + ["checkpointed", "damaged",
                                                                                      "not started"]
    problems = [r.problem for r in rows]
    assert problems[0] is None and rows[0].steps == 100
    assert problems[1] == "packing: it holds seed=0, not seed=1"
    assert problems[2] == "packing: it has no metadata (its parameters and model version are unknown)"
    assert problems[3].startswith("packing: truncated or corrupt")
    assert problems[4] == "packing: not an .npz archive (foreign or random bytes)"
    assert problems[5].startswith("checkpoint: truncated or corrupt")
    assert problems[6] == "checkpoint: not an .npz archive (foreign or random bytes)"
    assert rows[7].steps == 7000 and rows[7].wall_s == 1.5 and problems[7] is None
    assert problems[8] == "checkpoint: belongs to other parameters (seed=7, not seed=8)"
    assert rows[9].path is None and rows[3].path == entry(fake, specs[3])
    assert sorted(p.name for p in fake.rglob("*")) == before  # status moves nothing
    # the command line: the reason in place of the figures, and a count of the damaged
    assert get_preset("smoke").specs(mu_values=[0.5], initial_phis=[0.82], seeds=list(range(10)),
                                     n_grains=200) == specs
    assert main(["status", "--preset", "smoke", "--grains", "200", "--mu-values", "0.5", "--initial-phis", "0.82",
                 "--seeds", *map(str, range(10))]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[2].split() == ["IIS-mu0.5-s1", "200", "damaged", "(packing:", "it", "holds", "seed=0,", "not",
                              "seed=1)"]
    assert out[1].split()[2] == "done" and out[8].split()[2] == "checkpointed"
    assert sum(" damaged (" in line for line in out) == 7
    assert out[-2].startswith("1 done, 1 checkpointed, 1 not started, 7 damaged, of 10 assemblies")
    assert "moves each damaged file aside" in out[-1]


def test_the_next_ensemble_recomputes_every_damaged_entry_with_one_warning_line_each(fake, capsys):
    specs = _damaged_cache(fake)
    CALLS.clear()
    argv = ["ensemble", "--preset", "smoke", "--grains", "200", "--mu-values", "0.5", "--initial-phis", "0.82",
            "--seeds", *map(str, range(10)), "--workers", "1", "--no-progress", "--out", str(fake.parent / "s.csv")]
    assert main(argv) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 7 and all(line.startswith("quadrons: warning: ignoring ") for line in err), err
    assert not any("RuntimeWarning" in line or ".py:" in line for line in err)
    assert sorted(c[0].seed for c in CALLS) == list(range(1, 10))
    assert [r.state for r in status(specs, fake)] == ["done"] * 10
    assert len(list(fake.rglob("*.bad-*"))) == 7
    for s in specs:
        assert same_packing(Packing.load(entry(fake, s)), fake_packing(s))


def test_the_command_line_shows_a_warning_as_one_line_and_puts_the_default_back(capsys):
    """Not ``cli.py:289: RuntimeWarning: ...`` and the source line under it: ``quadrons: warning: ...``, one line."""
    import quadrons.cli as cli

    cli._show_warning(RuntimeWarning("ignoring this\n  and that"), RuntimeWarning, "/x/cli.py", 289)
    assert capsys.readouterr().err == "quadrons: warning: ignoring this and that\n"
    shown = warnings.showwarning
    assert main(["status", "--preset", "no-such-preset"]) == 2
    assert warnings.showwarning is shown
    capsys.readouterr()
