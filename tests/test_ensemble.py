"""Ensemble: content-addressed cache, executors, checkpoints, summary CSV, parameter checks.

The DEM is replaced by a fake runner (a small synthetic packing: ``fakes.py``, installed by the ``fake`` fixture of
``conftest.py``) so these tests do not depend on the engine; one slow test runs the real protocol at tiny N.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from fakes import (
    CALLS,
    INITIAL,
    RELAXED,
    fake_initial_state,
    fake_packing,
    fake_run_protocol,
    pool_workers,
    same_packing,
    spec,
)

import quadrons.dem.protocol as protocol
from quadrons import ensemble, workers
from quadrons.cache import Cache, cache_key, default_cache_dir, fcm_cache_key, fcm_params, initial_state_key
from quadrons.dem.protocol import ProtocolParams
from quadrons.ensemble import (
    SUMMARY_COLUMNS,
    check_protocol_params,
    run,
    summary_table,
    write_summary_csv,
)
from quadrons.network import contact_network
from quadrons.packing import Packing

# ---------------------------------------------------------------- cache key
#: Fields that change the packing only together with another (ProtocolParams.to_dict leaves them out otherwise):
#: each is varied with its companion switched on.
NEEDS = {"relax_stress": {"relax_damping": 0.7}}


def test_cache_key_changes_with_every_parameter_and_the_model_version():
    k0 = cache_key(spec())
    assert len(k0) == 64 and k0 == cache_key(spec())
    for f in dataclasses.fields(ProtocolParams):
        s = dataclasses.replace(spec(), **NEEDS.get(f.name, {}))
        k0 = cache_key(s)
        v = getattr(s, f.name)
        if isinstance(v, bool):
            new = not v
        elif isinstance(v, int):
            new = v + 1
        else:
            new = v * 0.9 + 1e-3  # stays valid for every field
        assert cache_key(dataclasses.replace(s, **{f.name: new})) != k0, f.name
    s = spec()
    assert cache_key(s, model_version="dem-other") != cache_key(s)
    # without its companion such a field makes the same packing, so the same key
    assert cache_key(dataclasses.replace(s, relax_stress=0.05)) == cache_key(s)


def test_cache_key_follows_the_module_model_version(monkeypatch):
    k0 = cache_key(spec())
    from quadrons.dem import params as dem_params

    monkeypatch.setattr(dem_params, "DEM_MODEL_VERSION", dem_params.DEM_MODEL_VERSION + "-bumped")
    assert cache_key(spec()) != k0


def test_cache_key_is_canonical_over_numeric_types():
    assert cache_key(spec(mu=10)) == cache_key(spec(mu=10.0)) == cache_key(spec(mu=np.float64(10)))
    assert cache_key(spec(n_grains=np.int64(200), seed=np.int64(0))) == cache_key(spec())


# ---------------------------------------------------------------- run + cache
def test_second_run_computes_nothing(fake):
    first = run([spec()], progress=False)
    assert len(CALLS) == 1
    entry = fake / "packings" / f"{cache_key(spec())}.npz"
    assert entry.is_file()
    second = run([spec()], progress=False)
    assert len(CALLS) == 1
    assert same_packing(first[0], second[0])


def test_results_follow_spec_order_and_duplicates_run_once(fake):
    specs = [spec(mu=m, seed=s) for m in (0.01, 10.0) for s in (0, 1)]
    with ThreadPoolExecutor(2) as pool:
        out = run(specs + [specs[0]], executor=pool, progress=False)
    assert len(CALLS) == 4
    assert [(p.metadata["params"]["mu"], p.metadata["params"]["seed"]) for p in out] == [
        (0.01, 0), (0.01, 1), (10.0, 0), (10.0, 1), (0.01, 0)
    ]
    # a mixed call: cached entries are loaded, only the new one computed
    CALLS.clear()
    more = run(specs + [spec(mu=0.2)], workers=1, progress=True)
    assert [c[0] for c in CALLS] == [spec(mu=0.2)]
    assert all(same_packing(a, b) for a, b in zip(out[:4], more[:4]))


def test_an_executor_relaxes_each_initial_state_once_and_hands_it_to_its_runs(fake):
    """Three frictions of two initial states on a pool: two relaxations (not six), kept in the cache's initial/;
    every run gets its own state; a later ensemble at another mu relaxes nothing."""
    specs = [spec(initial_phi=phi, mu=mu) for phi in (0.76, 0.82) for mu in (0.01, 0.5, 10.0)]
    with ThreadPoolExecutor(3) as pool:
        out = run(specs, executor=pool, progress=False)
    assert sorted(p.initial_phi for p in RELAXED) == [0.76, 0.82]
    assert len(CALLS) == 6 and [p.metadata["params"]["mu"] for p in out] == [0.01, 0.5, 10.0] * 2
    for s in specs:
        x, radii, box, info = INITIAL[s]
        want = fake_initial_state(s)
        assert radii.tobytes() == want[1].tobytes() and box.tobytes() == want[2].tobytes(), s
        assert x.tobytes() == want[0].tobytes()
        assert {k: v for k, v in info.items() if k != "wall_s"} == {k: v for k, v in want[3].items() if k != "wall_s"}
    RELAXED.clear()
    files = sorted((fake / "initial").glob("*.npz"))
    assert [f.stem for f in files] == sorted({initial_state_key(s) for s in specs})
    with ThreadPoolExecutor(2) as pool:
        run([spec(initial_phi=0.82, mu=0.2), spec(initial_phi=0.82, mu=0.1)], executor=pool, progress=False)
    assert RELAXED == []  # both from the cached state, not relaxed again
    assert INITIAL[spec(initial_phi=0.82, mu=0.2)][0].tobytes() == INITIAL[specs[3]][0].tobytes()
    # a given runner is left to relax what it needs: no relaxation task, all runs at once
    with ThreadPoolExecutor(2) as pool:
        run([spec(initial_phi=0.5, mu=0.3)], executor=pool, runner=fake_run_protocol, progress=False)
    assert RELAXED == [] and INITIAL[spec(initial_phi=0.5, mu=0.3)] is None


def test_plan_sends_relaxations_then_resumed_runs_then_runs_with_a_cached_state(fake):
    """Order on an executor: relaxation tasks, runs with a checkpoint (no initial state), runs whose state is
    cached (with it); the runs of a state being relaxed wait for it."""
    specs = [spec(initial_phi=phi, mu=mu) for phi in (0.76, 0.82, 0.84) for mu in (0.1, 10.0)]
    keys = [cache_key(s) for s in specs]
    unique = dict(zip(keys, specs))
    ckpts = {k: str(fake / "checkpoints" / f"{k}.ckpt") for k in keys}
    Path(ckpts[keys[5]]).parent.mkdir(parents=True)
    Path(ckpts[keys[5]]).write_bytes(b"state")  # DIS mu = 10 resumes
    protocol.store_initial_state(specs[2], fake_initial_state(specs[2]), fake / "initial")  # IIS is cached
    first, relax, groups, states = ensemble._plan(keys, unique, ckpts, fake / "initial")
    lis, iis, dis = (initial_state_key(specs[i]) for i in (0, 2, 4))
    assert first == [(keys[5], None), (keys[2], iis), (keys[3], iis)]
    assert relax == [lis, dis] and groups[lis] == keys[:2] and groups[dis] == [keys[4]]
    assert list(states) == [iis] and states[iis][1].tobytes() == fake_initial_state(specs[2])[1].tobytes()


def test_the_progress_bar_shows_the_running_runs_steps_from_their_checkpoints(fake, monkeypatch, capsys):
    """On an executor the bar's postfix names the runs whose checkpoints are being written, with their steps
    (furthest first); a stale checkpoint of a run not started again is not shown."""
    monkeypatch.setattr(ensemble, "PROGRESS_POLL_S", 0.05)
    go = threading.Event()
    stale = spec(mu=0.3)
    old_ckpt = Cache(fake).checkpoint(stale)
    old_ckpt.parent.mkdir(parents=True)

    def write_checkpoint(path, params, step):  # a real checkpoint (status reads it whole and checks its run)
        x, radii, box, _ = fake_initial_state(params)
        sim = protocol._make_simulation(params, x, radii, box)
        sim.step = step
        protocol._save_checkpoint(Path(path), sim, {"params": params.to_dict(),
                                                    "model_version": protocol.DEM_MODEL_VERSION})

    write_checkpoint(old_ckpt, stale, 7)
    os.utime(old_ckpt, (1.0, 1.0))  # written by an earlier call

    def runner(params, checkpoint=None, progress=True):
        if params != stale:
            write_checkpoint(checkpoint, params, int(params.mu * 1000))
            go.wait(timeout=30)
        return fake_packing(params)

    def release():
        import time

        time.sleep(1.0)
        go.set()

    threading.Thread(target=release).start()
    with ThreadPoolExecutor(2) as pool:
        run([spec(mu=0.5), spec(mu=0.25), stale], executor=pool, runner=runner, progress=True)
    err = capsys.readouterr().err
    assert "IIS-mu0.5-s0 500 steps, IIS-mu0.25-s0 250 steps" in err
    assert "7 steps" not in err


def test_checkpoint_is_passed_and_removed_after_caching(fake):
    seen = []

    def runner(params, checkpoint=None, progress=True):
        seen.append(Path(checkpoint))
        Path(checkpoint).write_bytes(b"state")  # as the protocol would
        return fake_packing(params)

    run([spec()], runner=runner, progress=False)
    key = cache_key(spec())
    assert seen == [fake / "checkpoints" / f"{key}.ckpt"]
    assert not seen[0].exists()


def test_a_failing_run_leaves_no_entry_but_keeps_finished_ones(fake):
    def runner(params, checkpoint=None, progress=True):
        if params.mu == 0.2:
            raise RuntimeError("diverged")
        return fake_packing(params)

    good, bad = spec(mu=0.1), spec(mu=0.2)
    with ThreadPoolExecutor(1) as pool:
        with pytest.raises(RuntimeError, match="diverged"):
            run([good, bad], executor=pool, runner=runner, progress=False)
    assert (fake / "packings" / f"{cache_key(good)}.npz").is_file()
    assert not (fake / "packings" / f"{cache_key(bad)}.npz").exists()
    assert not [p for p in (fake / "packings").iterdir() if p.suffix != ".npz"]  # no temp files left


def test_concurrent_writers_of_one_key_leave_one_complete_entry(fake):
    barrier = threading.Barrier(4)

    def runner(params, checkpoint=None, progress=True):
        barrier.wait(timeout=30)  # all four finish together and race to write the same entry
        return fake_packing(params)

    with ThreadPoolExecutor(4) as pool:
        outs = list(pool.map(lambda _: run([spec()], runner=runner, progress=False)[0], range(4)))
    files = sorted(p.name for p in (fake / "packings").iterdir())
    assert files == [f"{cache_key(spec())}.npz"]
    assert same_packing(Packing.load(fake / "packings" / files[0]), outs[0])


def test_corrupt_entry_is_recomputed(fake):
    run([spec()], progress=False)
    entry = fake / "packings" / f"{cache_key(spec())}.npz"
    entry.write_bytes(entry.read_bytes()[:100])
    with pytest.warns(RuntimeWarning, match="recomputing"):
        out = run([spec()], progress=False)
    assert len(CALLS) == 2 and same_packing(out[0], fake_packing(spec()))


def test_cache_dir_argument_beats_environment(fake, tmp_path):
    other = tmp_path / "other"
    run([spec()], cache_dir=other, progress=False)
    assert (other / "packings" / f"{cache_key(spec())}.npz").is_file()
    assert not (fake / "packings").exists()


def test_default_cache_dir(monkeypatch, tmp_path):
    monkeypatch.setenv("QUADRONS_CACHE", str(tmp_path / "x"))
    assert default_cache_dir() == tmp_path / "x"
    monkeypatch.delenv("QUADRONS_CACHE")
    root = Path(ensemble.__file__).resolve().parents[2]
    expected = root / "data" / "cache" if (root / "pyproject.toml").is_file() else Path.cwd() / "data" / "cache"
    assert default_cache_dir() == expected


def test_local_process_pool(fake):
    specs = [spec(seed=1), spec(seed=2)]
    out = run(specs, runner=fake_run_protocol, workers=2, progress=False)
    assert CALLS == []  # computed in the spawned workers, not here
    assert [p.metadata["steps"] for p in out] == [101, 102]
    assert all((fake / "packings" / f"{cache_key(s)}.npz").is_file() for s in specs)


_ORPHAN_SCRIPT = """
import sys
from quadrons import ensemble
from quadrons.dem.protocol import ProtocolParams
specs = [ProtocolParams(n_grains=60, mu=mu, initial_phi=0.78, seed=3, check_every=37, tol_position=1e-300,
                        max_steps=10**9) for mu in (0.1, 0.5)]  # never converge
ensemble.run(specs, cache_dir=sys.argv[1], workers=2, progress=False)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_pool_workers_of_a_killed_caller_save_their_checkpoints_and_end(tmp_path):
    """SIGKILL the process that runs an ensemble on its own pool: its workers do not run on, orphaned, to results
    nobody receives; each saves its run's checkpoint (after the kill) and ends, and a new call resumes them."""
    import subprocess
    import time

    cache = tmp_path / "cache"
    parent = subprocess.Popen([sys.executable, "-c", _ORPHAN_SCRIPT, str(cache)])
    try:
        deadline = time.time() + 120
        while len(list((cache / "checkpoints").glob("*.ckpt"))) < 2 or len(pool_workers(parent.pid)) < 2:
            assert time.time() < deadline and parent.poll() is None, "the two runs did not start"
            time.sleep(0.2)
        workers = pool_workers(parent.pid)
        time.sleep(1.0)
    finally:
        killed = time.time()
        parent.kill()
        parent.wait(timeout=30)
    deadline = killed + 60
    while any(Path(f"/proc/{pid}").exists() for pid in workers):
        assert time.time() < deadline, "pool workers ran on after their caller was killed"
        time.sleep(0.1)
    ckpts = sorted((cache / "checkpoints").glob("*.ckpt"))
    assert len(ckpts) == 2 and all(c.stat().st_mtime >= killed - 0.05 for c in ckpts)  # saved after it
    for c in ckpts:
        with np.load(c, allow_pickle=False) as z:
            assert json.loads(str(z["meta"]))["converged"] is False
    assert not [f for f in cache.rglob("*") if f.name.endswith(".tmp")]


def threads_seen_runner(params, checkpoint=None, progress=True):
    """Runs in a pool worker: what pool_threads() grants it at the start and, for the long run (mu = 0.5), once
    the short one has finished."""
    import time

    seen = [workers.pool_threads()]
    if params.mu == 0.5:
        deadline = time.time() + 60
        while workers.pool_threads() == seen[0] and time.time() < deadline:
            time.sleep(0.02)
        seen.append(workers.pool_threads())
    p = fake_packing(params)
    return dataclasses.replace(p, metadata={**p.metadata, "threads_seen": seen})


def test_the_last_run_of_a_pool_takes_the_cores_the_finished_ones_left(fake, monkeypatch):
    """Four cores, two workers: each run gets 2 threads while both run, the one left gets 4; NUMBA_NUM_THREADS in
    the caller's environment caps them."""
    monkeypatch.setattr(os, "cpu_count", lambda: 4)
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    assert workers.pool_threads() is None  # not in a pool worker
    out = run([spec(mu=0.1), spec(mu=0.5)], runner=threads_seen_runner, workers=2, progress=False)
    assert out[0].metadata["threads_seen"] == [2]
    assert out[1].metadata["threads_seen"] == [2, 4]
    assert [workers.threads_per_run(4, 2, k) for k in (5, 2, 1, 0)] == [2, 2, 4, 4]
    monkeypatch.setenv("NUMBA_NUM_THREADS", "3")
    assert workers.thread_ceiling() == 3 and workers.threads_per_run(3, 2, 2) == 1


def test_pack_direct_and_cached(fake):
    from quadrons import pack

    p = pack(200, 0.5, 0.82, seed=3, progress=False)
    assert len(CALLS) == 1 and CALLS[0][1] is None
    assert not fake.exists()
    q = pack(200, 0.5, 0.82, seed=3, cache=True, progress=False)
    r = pack(200, 0.5, 0.82, seed=3, cache=True, progress=False)
    assert len(CALLS) == 2 and same_packing(p, q) and same_packing(q, r)


# ---------------------------------------------------------------- parameter checks
def test_box_too_small_for_the_seed_sizes_is_caught_before_running():
    # 16 discs with sigma = 1: the seed-0 draw has a disc too large for its own periodic box
    bad = spec(n_grains=16, initial_phi=0.84, size_sigma=1.0)
    with pytest.raises(ValueError, match=r"n_grains=16 is too small for its box") as info:
        check_protocol_params(bad)
    assert "\n" not in str(info.value)
    # the engine draws the same sizes and refuses the same run
    with pytest.raises(ValueError, match="too small"):
        protocol.initial_state(bad)
    check_protocol_params(spec(n_grains=16, initial_phi=0.84, size_sigma=1.0, seed=1))
    check_protocol_params(spec(n_grains=30, initial_phi=0.84))


def test_run_rejects_bad_specs_before_computing(fake):
    with pytest.raises(ValueError, match="too small for its box"):
        run([spec(), spec(n_grains=16, initial_phi=0.84, size_sigma=1.0)], progress=False)
    assert CALLS == []


# ---------------------------------------------------------------- summary
def test_summary_table_and_csv(fake, tmp_path):
    specs = [spec(mu=0.01), spec(mu=10.0, seed=4)]
    packings = run(specs, workers=1, progress=False)
    rows = summary_table(packings)
    assert [tuple(r) for r in rows] == [SUMMARY_COLUMNS] * 2
    net = contact_network(packings[1])
    assert rows[1]["mu"] == 10.0 and rows[1]["seed"] == 4 and rows[1]["initial_phi"] == 0.82
    assert rows[1]["n_grains"] == 25 and rows[1]["z_mean"] == 6.0 == net.z_mean
    assert rows[1]["rattler_fraction"] == pytest.approx(1 / 25)
    assert rows[1]["steps"] == 104 and rows[1]["wall_s"] == 0.25
    assert rows[1]["phi"] == packings[1].phi

    out = write_summary_csv(packings, tmp_path / "summary.csv")
    with open(out, newline="") as fh:
        read = list(csv.DictReader(fh))
    assert list(read[0]) == list(SUMMARY_COLUMNS)
    assert float(read[1]["phi"]) == rows[1]["phi"]  # repr round-trips exactly
    assert float(read[0]["mu"]) == 0.01
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".summary")] == []


def test_summary_of_foreign_packing_has_empty_protocol_fields(tmp_path):
    p = Packing(positions=[[1, 1], [2, 1]], radii=[0.5, 0.5], box=[6.0, 6.0])
    row = summary_table([p])[0]
    assert row["mu"] is None and row["steps"] is None and row["n_grains"] == 2
    write_summary_csv([row], tmp_path / "s.csv")
    assert (tmp_path / "s.csv").read_text().splitlines()[1].startswith(",,,2,")


# ---------------------------------------------------------------- the real engine
@pytest.mark.slow
def test_real_protocol_tiny_assembly_through_the_cache(tmp_path):
    s = ProtocolParams(n_grains=100, mu=0.5, initial_phi=0.82, seed=0)
    first = run([s], cache_dir=tmp_path, progress=False)[0]
    again = run([s], cache_dir=tmp_path, progress=False)[0]
    assert first.n_grains == 100 and 0.8 < first.phi < 0.9
    assert first.metadata["params"] == s.to_dict()
    assert first.metadata["model_version"] == protocol.DEM_MODEL_VERSION
    assert same_packing(first, again)
    assert first.contacts is not None and first.forces is not None
    net = contact_network(first)
    assert 3.0 <= net.z_mean <= 4.2
    # the relaxed initial state went to the cache's initial/, keyed by what it depends on
    assert [p.name for p in (tmp_path / "initial").glob("*.npz")] == [f"{initial_state_key(s)}.npz"]


def test_real_protocol_on_the_own_pool_gives_the_inline_packings(tmp_path):
    """Two frictions of one initial state on a two-worker pool (one relaxation task, the state handed to both runs,
    the threads hook at every window) against the same runs inline, one after the other: the same bits."""
    specs = [ProtocolParams(n_grains=60, mu=mu, initial_phi=0.82, seed=2) for mu in (0.5, 10.0)]
    inline = run(specs, cache_dir=tmp_path / "inline", progress=False, workers=1)
    pooled = run(specs, cache_dir=tmp_path / "pool", progress=False, workers=2)
    for a, b in zip(inline, pooled):
        for name in ("positions", "radii", "box", "contacts", "forces"):
            assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
        assert a.metadata["steps"] == b.metadata["steps"]
    assert sorted(p.name for p in (tmp_path / "pool" / "initial").iterdir()) == \
        [f"{initial_state_key(specs[0])}.npz"]


# ---------------------------------------------------------------- free cells
def same_free_cells(a, b) -> bool:
    arrays = ("radii", "angles", "area_centre", "area_centroid", "closure_residual")
    return all(np.array_equal(getattr(a, k), getattr(b, k)) and getattr(a, k).dtype == getattr(b, k).dtype
               for k in arrays) and all(getattr(a, k) == getattr(b, k) for k in (
                   "order", "n_attempts", "rejected", "vertex", "mean_grain_area", "parameters"))


def test_cached_free_cells_are_stored_once_and_read_back_bit_for_bit(tmp_path, monkeypatch):
    from quadrons import freecell

    cache = tmp_path / "cache"
    direct = freecell.free_cells(5, 300, seed=3)
    first = ensemble.cached_free_cells(5, 300, seed=3, cache_dir=cache)
    entry = Cache(cache).free_cells(5, 300, seed=3)
    assert entry.parent == cache / "fcm" and entry.is_file() and len(entry.stem) == 64
    assert [p.name for p in entry.parent.iterdir()] == [entry.name]  # no temporary file left behind
    assert same_free_cells(first, direct)

    def refuse(*args, **kwargs):
        raise AssertionError("free_cells called although the entry is cached")

    monkeypatch.setattr(freecell, "free_cells", refuse)
    second = ensemble.cached_free_cells(5, 300, seed=3, cache_dir=cache)  # read from the file
    assert same_free_cells(second, direct)
    assert second.summary() == direct.summary()
    assert not second.radii.flags.writeable
    # the other vertex reads the same entry: both vertices' areas are stored
    other = ensemble.cached_free_cells(5, 300, seed=3, cache_dir=cache, vertex="centroid")
    assert other.vertex == "centroid" and other.parameters["vertex"] == "centroid"
    assert np.array_equal(other.v, np.abs(direct.area_centroid).ravel() / direct.mean_grain_area)
    # defaults spelled out, and numpy integers, are the same key
    assert Cache(cache).free_cells(5, 300, seed=3, sigma=0.2, angles="simplex", solved="consecutive",
                                   vertex="centroid", progress=False) == entry
    assert Cache(cache).free_cells(np.int64(5), np.int64(300), seed=np.int64(3)) == entry


def test_free_cell_cache_key_changes_with_every_parameter_and_the_model_version(monkeypatch):
    from quadrons import freecell

    base = fcm_params(6, 100, seed=1)
    k0 = fcm_cache_key(base)
    changes = {"order": 7, "n_cells": 101, "seed": 2, "sigma": 0.25, "median": 1.1, "angles": "uniform",
               "solved": "spread"}
    assert set(changes) == set(base)
    keys = {fcm_cache_key({**base, name: value}) for name, value in changes.items()}
    assert len(keys) == len(changes) and k0 not in keys
    assert fcm_cache_key(base, model_version="fcm-other") != k0
    monkeypatch.setattr(freecell, "FCM_MODEL_VERSION", "fcm-bumped")
    assert fcm_cache_key(base) != k0


def test_cached_free_cells_a_different_parameter_is_a_different_entry(tmp_path):
    cache = tmp_path / "cache"
    a = ensemble.cached_free_cells(4, 200, seed=0, cache_dir=cache)
    b = ensemble.cached_free_cells(4, 200, seed=0, cache_dir=cache, angles="uniform")
    assert len(list((cache / "fcm").glob("*.npz"))) == 2
    assert b.parameters["angles"] == "uniform" and not np.array_equal(a.angles, b.angles)


def test_corrupt_free_cell_entry_is_recomputed(tmp_path):
    cache = tmp_path / "cache"
    good = ensemble.cached_free_cells(4, 50, seed=0, cache_dir=cache)
    entry = Cache(cache).free_cells(4, 50, seed=0)
    entry.write_bytes(b"not an npz")
    with pytest.warns(RuntimeWarning, match="unreadable free-cell cache entry"):
        again = ensemble.cached_free_cells(4, 50, seed=0, cache_dir=cache)
    assert same_free_cells(good, again)
    assert same_free_cells(ensemble.cached_free_cells(4, 50, seed=0, cache_dir=cache), good)  # rewritten


@pytest.mark.parametrize("kwargs, message", [
    ({"order": 2}, "order"), ({"n_cells": 0}, "n_cells"), ({"seed": -1}, "seed"), ({"sigma": -0.1}, "sigma"),
    ({"median": 0.0}, "median"), ({"angles": "gaussian"}, "angles"), ({"solved": "first"}, "solved"),
    ({"vertex": "corner"}, "vertex"), ({"colour": "red"}, "unknown free-cell parameter"),
])
def test_cached_free_cells_bad_arguments(tmp_path, kwargs, message):
    args = {"order": 5, "n_cells": 10, **kwargs}
    with pytest.raises(ValueError, match=message):
        ensemble.cached_free_cells(cache_dir=tmp_path, **args)
    assert not (tmp_path / "fcm").exists()


# ------------------------------------------------------------------------------------------------ Dask clusters
def _summary_rows(path):
    import csv as _csv

    with open(path, newline="") as fh:
        rows = list(_csv.DictReader(fh))
    for r in rows:
        r.pop("wall_s")
    return rows


def _cache_files(cache):
    return sorted(p.name for p in (cache / "packings").glob("*.npz"))


TINY = ["ensemble", "--preset", "smoke", "--grains", "60", "--mu-values", "0.5", "10", "--initial-phis", "0.76",
        "0.82", "--no-progress"]


def test_local_dask_cluster_gives_the_local_summary(tmp_path):
    """A distributed.LocalCluster (2 worker processes, loopback): the same packings and summary, bit for bit."""
    distributed = pytest.importorskip("distributed")
    from quadrons.cli import main

    local = tmp_path / "local"
    assert main([*TINY, "--cache", str(local), "--workers", "1", "--out", str(tmp_path / "local.csv")]) == 0
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        dask_cache = tmp_path / "dask"
        assert main([*TINY, "--cache", str(dask_cache), "--scheduler", cluster.scheduler_address,
                     "--out", str(tmp_path / "dask.csv")]) == 0
        assert _summary_rows(tmp_path / "dask.csv") == _summary_rows(tmp_path / "local.csv")
        assert _cache_files(dask_cache) == _cache_files(local)
        for name in _cache_files(local):
            a = Packing.load(local / "packings" / name)
            b = Packing.load(dask_cache / "packings" / name)
            assert np.array_equal(a.positions, b.positions) and np.array_equal(a.forces, b.forces)
        # a second call reuses the cache: nothing is recomputed or rewritten
        mtimes = {n: (dask_cache / "packings" / n).stat().st_mtime_ns for n in _cache_files(dask_cache)}
        assert main([*TINY, "--cache", str(dask_cache), "--scheduler", cluster.scheduler_address,
                     "--out", str(tmp_path / "again.csv")]) == 0
        assert {n: (dask_cache / "packings" / n).stat().st_mtime_ns for n in _cache_files(dask_cache)} == mtimes
        assert _summary_rows(tmp_path / "again.csv") == _summary_rows(tmp_path / "local.csv")
        # a run on a worker takes the nanny's OMP_NUM_THREADS (1), not a numba thread per core (unless the workers
        # inherit a NUMBA_NUM_THREADS, which rules); here, numba's own
        with distributed.Client(cluster) as client:
            from quadrons.workers import dask_worker_threads

            want = None if "NUMBA_NUM_THREADS" in os.environ else 1
            assert client.submit(dask_worker_threads, pure=False).result() == want
        assert dask_worker_threads() is None


def testdask_worker_threads_honour_numba_num_threads(monkeypatch):
    """NUMBA_NUM_THREADS in a worker's environment rules; OMP_NUM_THREADS only caps numba inside a Dask task."""
    from quadrons.workers import dask_worker_threads

    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert dask_worker_threads() is None  # not in a Dask task
    monkeypatch.setenv("NUMBA_NUM_THREADS", "2")
    assert dask_worker_threads() is None


def test_scheduler_and_worker_as_separate_processes(tmp_path, monkeypatch):
    """`dask scheduler` and `dask worker` started as processes; ensemble.run finds them through QUADRONS_SCHEDULER."""
    pytest.importorskip("distributed")
    import socket
    import subprocess
    import sys
    import time

    from quadrons.cli import main

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    dask = Path(sys.executable).with_name("dask")
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    procs = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--dashboard-address", ":0"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              env=env)]
    try:
        procs.append(subprocess.Popen([str(dask), "worker", address, "--nworkers", "2", "--nthreads", "1",
                                       "--dashboard-address", ":0"], stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL, env=env, cwd=str(tmp_path)))
        from distributed import Client

        deadline = time.time() + 60
        with Client(address, timeout="60s") as client:
            while len(client.scheduler_info()["workers"]) < 2:
                assert time.time() < deadline, "the dask workers did not connect"
                time.sleep(0.2)
        local = tmp_path / "local"
        assert main([*TINY, "--cache", str(local), "--workers", "1", "--out", str(tmp_path / "local.csv")]) == 0
        monkeypatch.setenv("QUADRONS_SCHEDULER", address)
        monkeypatch.setenv("QUADRONS_CACHE", str(tmp_path / "remote"))
        from quadrons import ensemble as ens
        from quadrons.presets import get_preset

        specs = get_preset("smoke").specs(mu_values=[0.5, 10.0], initial_phis=[0.76, 0.82], n_grains=60)
        packings = ens.run(specs, progress=False)  # no executor: QUADRONS_SCHEDULER sends the runs to the cluster
        ens.write_summary_csv(packings, tmp_path / "remote.csv")
        assert _summary_rows(tmp_path / "remote.csv") == _summary_rows(tmp_path / "local.csv")
        assert _cache_files(tmp_path / "remote") == _cache_files(local)
    finally:
        for p in procs[::-1]:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_a_worker_killed_mid_run_is_retried_and_nothing_is_half_written(tmp_path):
    """Kill the worker computing a run: Dask reruns it on the other worker; the cache holds only complete files."""
    distributed = pytest.importorskip("distributed")
    import signal
    import threading
    import time

    from quadrons import ensemble as ens
    from quadrons.presets import get_preset

    specs = get_preset("smoke").specs(mu_values=[0.01], initial_phis=[0.76], n_grains=300)
    reference = ens.run(specs, cache_dir=tmp_path / "ref", progress=False, workers=1)[0]
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        out = {}

        def go():
            out["packings"] = ens.run(specs, executor=client.get_executor(), cache_dir=tmp_path / "c",
                                      progress=False)

        th = threading.Thread(target=go)
        th.start()
        victim = None
        deadline = time.time() + 60
        while victim is None and time.time() < deadline:
            processing = client.processing()
            busy = [w for w, tasks in processing.items() if tasks]
            if busy:
                victim = busy[0]
            time.sleep(0.05)
        assert victim is not None, "no worker started the run"
        time.sleep(1.0)  # mid-run
        pids = client.run(os.getpid)
        os.kill(pids[victim], signal.SIGKILL)
        th.join(timeout=300)
        assert not th.is_alive()
    got = out["packings"][0]
    assert np.array_equal(got.positions, reference.positions) and np.array_equal(got.forces, reference.forces)
    files = list((tmp_path / "c").rglob("*"))
    assert not [f for f in files if f.name.endswith(".tmp")], "a temporary file was left behind"
    assert _cache_files(tmp_path / "c") == _cache_files(tmp_path / "ref")


# ---------------------------------------------------------------- status
def test_status_reports_done_checkpointed_and_not_started(tmp_path, monkeypatch, capsys):
    """A real (small) protocol run interrupted after its second checkpoint, a finished one and one never started:
    status reads each from the cache (the checkpoint's step and figures are those the run had reached)."""
    from quadrons.cli import main
    from quadrons.dem.simulation import Simulation

    cache = tmp_path / "cache"
    done, stopped, never = (ProtocolParams(n_grains=60, mu=0.5, initial_phi=0.82, seed=s, check_every=200)
                            for s in (1, 2, 3))
    ensemble.run([done], cache_dir=cache, progress=False)
    ckpt = Cache(cache).checkpoint(stopped)
    ckpt.parent.mkdir(parents=True, exist_ok=True)
    real_run, calls = Simulation.run, {"n": 0}

    def interrupted(self, n):
        calls["n"] += 1
        if calls["n"] == 5:
            raise KeyboardInterrupt
        return real_run(self, n)

    monkeypatch.setattr(Simulation, "run", interrupted)
    with pytest.raises(KeyboardInterrupt):
        protocol.run_protocol(stopped, checkpoint=ckpt, progress=False, checkpoint_every=2)
    monkeypatch.setattr(Simulation, "run", real_run)

    rows = ensemble.status([done, stopped, never], cache_dir=cache)
    assert [r.state for r in rows] == ["done", "checkpointed", "not started"]
    finished = Packing.load(Cache(cache).packing(done))
    assert rows[0].steps == finished.metadata["steps"] and rows[0].converged is True
    assert all(v < 1 for v in rows[0].ratios().values()) and len(rows[0].ratios()) == 3  # converged: all below 1
    assert rows[1].steps == 4 * 200 and rows[1].wall_s > 0  # the last checkpoint: after window 4 of 200 steps
    assert rows[1].convergence["stress_error"] >= 0 and rows[1].label == "IIS-mu0.5-s2"
    assert rows[2].steps is None and rows[2].ratios() == {}
    # the initial state's check, from the packing and from the checkpoint; unknown for a run whose state is not grown
    for r in rows[:2]:
        assert r.initial["initial_min_gap"] > 0 and r.initial["initial_contact_pressure"] == 0.0
        assert r.initial["initial_sweeps"] > 0 and r.initial["initial_pressure_z"] > 1
    assert rows[0].initial["initial_min_gap"] == finished.metadata["initial_state"]["min_gap"]
    assert rows[2].initial is None
    protocol.initial_state(never, cache_dir=cache / "initial")  # grown: now status reports its check
    assert ensemble.status([never], cache_dir=cache)[0].initial["initial_min_gap"] > 0
    with pytest.raises(TypeError, match="specs must be ProtocolParams"):
        ensemble.status([{"mu": 0.5}])
    # the command line: one line per assembly of the preset and a count
    assert main(["status", "--preset", "smoke", "--cache", str(cache), "--mu-values", "0.5"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 1 + 3 + 1 and out[-1].startswith("0 done, 0 checkpointed, 3 not started, of 3 assemblies")
    assert "gap0/D0" in out[0]


def test_jamming_densities_computes_each_initial_state_once_into_the_caches_initial_folder(tmp_path, monkeypatch):
    calls = []

    def fake(params, folder):  # the real one is tested in test_dem_protocol; here only the grouping and the folder
        calls.append((params.initial_phi, params.seed, params.n_grains, Path(folder)))
        return {"phi_j": 0.8 + params.initial_phi / 100}

    monkeypatch.setattr(protocol, "initial_jamming_density", fake)
    specs = [ProtocolParams(n_grains=n, mu=mu, initial_phi=phi, seed=seed)
             for phi, n in ((0.76, 64), (0.84, 70)) for mu in (0.01, 10.0) for seed in (0, 1)]
    out = ensemble.jamming_densities(specs, cache_dir=tmp_path, progress=False)
    assert list(out) == [(0.76, 0, 64), (0.76, 1, 64), (0.84, 0, 70), (0.84, 1, 70)]  # one per state, in order
    assert len(calls) == 4 and {c[3] for c in calls} == {Cache(tmp_path).initial}
    assert out[(0.84, 1, 70)] == {"phi_j": 0.8 + 0.84 / 100}
