"""Interrupting an ensemble loses nothing (:mod:`quadrons.ensemble`, Interrupts; :mod:`quadrons.dem.interrupts`).

The real protocol on a tiny grid: four frictions of one initial state, 64 discs, windows of 50 steps, no
convergence (``tol_position`` out of reach), so every run ends at ``max_steps`` after the same number of steps
whatever the machine: long enough (150,000 steps, a couple of seconds) to be signalled mid-run, and the rerun can
be compared bit for bit with an uninterrupted one. Their relaxed initial state is in the cache from the start, so
the two workers are spawned together and take their first runs at once (a relaxation task first would start the
second worker only when the runs are handed out, seconds after the first one began). The ensemble is driven
through ``quadrons ensemble`` in a subprocess of its own session (start_new_session), so the parent alone or its
whole process group can be signalled, as ``kill PID`` and a terminal's Ctrl-C do.
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from fakes import fake_packing, pool_workers

import quadrons.dem.protocol as protocol
from quadrons import ensemble, presets
from quadrons.cli import main
from quadrons.dem.interrupts import DeferredSignals, RunInterrupted, StopRequests
from quadrons.dem.protocol import ProtocolError, ProtocolParams, run_protocol
from quadrons.dem.simulation import Simulation
from quadrons.ensemble import EnsembleError, EnsembleInterrupted, cache_key, run
from quadrons.packing import Packing

MAX_STEPS = 150_000
WINDOWS = MAX_STEPS // 50  # windows per run
MUS = ("0.1", "0.2", "0.5", "10")
OVERRIDES = (("check_every", 50), ("tol_position", 1e-300), ("max_steps", MAX_STEPS))
ARGS = ["ensemble", "--preset", "smoke", "--grains", "64", "--mu-values", *MUS, "--initial-phis", "0.82",
        "--workers", "2", "--no-progress"]

#: ``quadrons ensemble`` on the tiny grid (the smoke preset with OVERRIDES); argv: cache folder, summary CSV.
_DRIVER = f"""
import sys
from quadrons import presets
from quadrons.cli import main
presets.PRESETS["smoke"] = presets.PRESETS["smoke"].with_(params_overrides={OVERRIDES!r})
sys.exit(main({ARGS!r} + ["--cache", sys.argv[1], "--out", sys.argv[2]]))
"""

#: Seconds allowed for a driver to start its two runs (spawned workers, numba kernels from their cache, or
#: compiled again after an engine change) and to end after a signal (one 50-step window, then the pool's shutdown).
START_S, STOP_S = 600, 120


def tiny_specs() -> list[ProtocolParams]:
    preset = presets.PRESETS["smoke"].with_(params_overrides=OVERRIDES)
    return preset.specs(mu_values=[float(m) for m in MUS], initial_phis=[0.82], n_grains=64)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted packings of the tiny grid (inline, in this process: the same bits as on a pool), and its
    cache folder (whose initial/ holds the grid's one relaxed initial state)."""
    specs = tiny_specs()
    cache = tmp_path_factory.mktemp("reference")
    out = run(specs, cache_dir=cache, workers=1, progress=False)
    assert all(p.metadata["steps"] == MAX_STEPS and p.metadata["converged"] is False for p in out)
    assert len(list((cache / "initial").glob("*.npz"))) == 1
    REFERENCE_CACHE[0] = cache
    return {cache_key(s): p for s, p in zip(specs, out)}


REFERENCE_CACHE: list = [None]


def seed_initial_state(cache: Path) -> None:
    """Copy the grid's relaxed initial state into ``cache`` (as an earlier ensemble at other frictions left it)."""
    import shutil

    shutil.copytree(REFERENCE_CACHE[0] / "initial", cache / "initial")


def assert_same_packings(cache: Path, reference: dict) -> None:
    for key, ref in reference.items():
        got = Packing.load(cache / "packings" / f"{key}.npz")
        for name in ("positions", "radii", "box", "contacts", "forces"):
            assert getattr(got, name).tobytes() == getattr(ref, name).tobytes(), (key[:8], name)
        assert got.metadata["steps"] == ref.metadata["steps"]


def driver(cache: Path, **kw) -> subprocess.Popen:
    env = dict(os.environ, NUMBA_NUM_THREADS="1", PYTHONWARNINGS="default")
    env.pop("QUADRONS_SCHEDULER", None)
    return subprocess.Popen([sys.executable, "-c", _DRIVER, str(cache), str(cache) + ".csv"], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kw)


def checkpoints(cache: Path) -> set[str]:
    return {p.stem for p in (cache / "checkpoints").glob("*.ckpt")}


def packings(cache: Path) -> set[str]:
    return {p.stem for p in (cache / "packings").glob("*.npz")}


SIGNALS = {  # case -> (signal, to the whole process group?)
    "SIGINT-parent": (signal.SIGINT, False),
    "SIGINT-group": (signal.SIGINT, True),
    "SIGTERM-parent": (signal.SIGTERM, False),
    "SIGTERM-group": (signal.SIGTERM, True),
    "SIGKILL-parent": (signal.SIGKILL, False),
}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="process groups, /proc and PR_SET_PDEATHSIG")
@pytest.mark.parametrize("case", list(SIGNALS))
def test_an_interrupt_checkpoints_the_running_runs_starts_none_and_the_rerun_is_bit_identical(case, tmp_path,
                                                                                              reference):
    """Two workers, four runs: signalled once both runs are under way, the ensemble stops them at their next
    window with their checkpoints, starts neither queued run (the pool had them at hand before: it may not start
    them), caches nothing half-done, says so in one line (exit 128 + the signal) with no warning; killed, its
    workers save their checkpoints and end. The same command then resumes and ends with the uninterrupted
    packings, bit for bit."""
    signum, group = SIGNALS[case]
    cache = tmp_path / "cache"
    seed_initial_state(cache)
    proc = driver(cache, start_new_session=True)
    try:
        deadline = time.time() + START_S
        while len(checkpoints(cache)) < 2:
            assert proc.poll() is None, proc.communicate()
            assert time.time() < deadline, "the two runs did not start"
            time.sleep(0.02)
        running = checkpoints(cache)
        workers = pool_workers(proc.pid)
        assert len(workers) == 2
        (os.killpg if group else os.kill)(proc.pid, signum)
        _, err = proc.communicate(timeout=STOP_S)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    if signum == signal.SIGKILL:
        assert proc.returncode == -signal.SIGKILL
        deadline = time.time() + STOP_S
        while any(Path(f"/proc/{pid}").exists() for pid in workers):
            assert time.time() < deadline, "pool workers ran on after their caller was killed"
            time.sleep(0.05)
    else:
        assert proc.returncode == 128 + signum, err
        name = signal.Signals(signum).name
        assert err.strip().splitlines() == [
            f"quadrons: interrupted by {name}: 0 of 4 assemblies cached, 2 checkpointed (they resume on the next "
            f"run), 2 not started"], err
        assert not any(Path(f"/proc/{pid}").exists() and b"spawn_main" in Path(f"/proc/{pid}/cmdline").read_bytes()
                       for pid in workers)
    # nothing started after the signal, nothing finished, nothing half-written
    assert checkpoints(cache) == running and packings(cache) == set()
    assert not [p for p in cache.rglob("*") if ".tmp" in p.name]
    for key in running:
        step, meta = _checkpoint_step(cache / "checkpoints" / f"{key}.ckpt")
        assert 0 <= step < MAX_STEPS and step % 50 == 0 and meta["converged"] is False
    again = driver(cache)
    out, err = again.communicate(timeout=START_S)
    assert again.returncode == 0, err
    assert "4 assemblies" in out and checkpoints(cache) == set()
    assert_same_packings(cache, reference)


def _checkpoint_step(path: Path):
    import json

    with np.load(path, allow_pickle=False) as z:
        return int(z["step"]), json.loads(str(z["meta"]))


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_an_inline_ensemble_keeps_the_finished_run_and_checkpoints_the_running_one(signum, tmp_path, monkeypatch,
                                                                                    reference):
    """workers=1: a signal in the second run's 500th window caches the first run, checkpoints the second at the
    end of that window, starts neither of the others, and raises EnsembleInterrupted saying so; the
    handlers are put back; the rerun gives the uninterrupted packings."""
    real_run = Simulation.run
    calls = {"n": 0}

    def run_window(self, n):
        calls["n"] += 1
        out = real_run(self, n)
        if calls["n"] == WINDOWS + 500:
            os.kill(os.getpid(), signum)
        return out

    monkeypatch.setattr(Simulation, "run", run_window)
    specs = tiny_specs()
    handlers = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    with pytest.raises(EnsembleInterrupted) as info:
        run(specs, cache_dir=tmp_path, workers=1, progress=False)
    monkeypatch.setattr(Simulation, "run", real_run)
    exc = info.value
    name = signal.Signals(signum).name
    assert str(exc) == (f"interrupted by {name}: 1 of 4 assemblies cached, 1 checkpointed (they resume on the next "
                        f"run), 2 not started")
    assert (exc.signum, exc.cached, exc.checkpointed, exc.not_started) == (signum, 1, 1, 2)
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == handlers
    keys = [cache_key(s) for s in specs]
    assert packings(tmp_path) == {keys[0]} and checkpoints(tmp_path) == {keys[1]}
    assert _checkpoint_step(tmp_path / "checkpoints" / f"{keys[1]}.ckpt")[0] == 500 * 50
    run(specs, cache_dir=tmp_path, workers=1, progress=False)
    assert_same_packings(tmp_path, reference)


# ------------------------------------------------------------------------------------------------ failed runs
def failing_runner(params, checkpoint=None, progress=True):
    """Runs in a pool worker: mu = 0.2 fails at once (as a bad checkpoint did); the others take a while."""
    if params.mu == 0.2:
        raise ProtocolError(f"checkpoint {checkpoint} is unreadable (BadZipFile: File is not a zip file)\nmore")
    time.sleep(1.0)
    return fake_packing(params)


def test_a_failed_run_is_named_in_one_line_and_the_others_go_on_and_are_cached(tmp_path):
    """On the own pool: one run raises while another runs and a third waits; both others end and are cached,
    then EnsembleError names the failed assembly and its error on one line (the error is its cause)."""
    specs = [ProtocolParams(n_grains=200, mu=mu, initial_phi=0.82, seed=0) for mu in (0.5, 0.2, 10.0)]
    with pytest.raises(EnsembleError) as info:
        run(specs, cache_dir=tmp_path, runner=failing_runner, workers=2, progress=False)
    text = str(info.value)
    assert "\n" not in text
    assert text.startswith("1 of 3 runs failed: IIS-mu0.2-s0 (N=200): ProtocolError: checkpoint ")
    assert text.endswith("(2 of 3 assemblies cached, 0 not started, 1 failed)")
    assert isinstance(info.value.__cause__, ProtocolError)
    assert packings(tmp_path) == {cache_key(specs[0]), cache_key(specs[2])}


def test_the_command_names_a_failed_run_in_one_line_and_exits_1(tmp_path, monkeypatch, capsys):
    """`quadrons ensemble` inline (one worker): the failed run on one line of stderr, no traceback, exit
    status 1; the other run is cached."""
    def run_protocol_failing_at_mu_10(params, checkpoint=None, progress=True, **_):
        if params.mu == 10.0:
            raise ProtocolError(f"checkpoint {checkpoint} is unreadable")
        return fake_packing(params)

    monkeypatch.setattr(protocol, "run_protocol", run_protocol_failing_at_mu_10)
    monkeypatch.delenv("QUADRONS_SCHEDULER", raising=False)
    code = main(["ensemble", "--preset", "smoke", "--grains", "64", "--mu-values", "0.5", "10", "--initial-phis",
                 "0.76", "--workers", "1", "--no-progress", "--cache", str(tmp_path), "--out",
                 str(tmp_path / "s.csv")])
    err = capsys.readouterr().err
    assert code == 1 and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert err.startswith("quadrons: error: 1 of 2 runs failed: LIS-mu10-s0 (N=59): ProtocolError: checkpoint ")
    assert len(packings(tmp_path)) == 1 and not (tmp_path / "s.csv").exists()


# ------------------------------------------------------------------------------------------------ the pieces
def small(**kw) -> ProtocolParams:
    base = dict(n_grains=64, mu=0.5, initial_phi=0.82, seed=1, check_every=50, tol_position=1e-300,
                max_steps=1000)
    base.update(kw)
    return ProtocolParams(**base)


def test_run_interrupted_pickles_with_its_attributes():
    exc = pickle.loads(pickle.dumps(RunInterrupted("run interrupted at step 50; checkpoint x", 15, started=False)))
    assert isinstance(exc, KeyboardInterrupt)
    assert (str(exc), exc.signum, exc.started) == ("run interrupted at step 50; checkpoint x", 15, False)


def test_the_stop_hook_stops_a_run_at_its_window_with_a_checkpoint_and_the_resume_is_bit_identical(tmp_path):
    """stop() is asked before every window: true before the 4th, the run saves the state after three windows and
    raises RunInterrupted with the hook's signal; resumed, it ends as the uninterrupted run."""
    params = small()
    ref = run_protocol(params, progress=False)
    asked = []

    def stop():
        asked.append(1)
        return signal.SIGTERM if len(asked) == 4 else 0

    ckpt = tmp_path / "run.ckpt"
    with pytest.raises(RunInterrupted, match="interrupted at step 150; checkpoint") as info:
        run_protocol(params, checkpoint=ckpt, progress=False, stop=stop)
    assert info.value.signum == signal.SIGTERM and _checkpoint_step(ckpt)[0] == 150
    resumed = run_protocol(params, checkpoint=ckpt, progress=False)
    for name in ("positions", "contacts", "forces"):
        assert getattr(resumed, name).tobytes() == getattr(ref, name).tobytes(), name


def test_a_kept_checkpoint_holds_the_finished_run_which_a_rerun_returns_without_stepping(tmp_path, monkeypatch):
    """keep_checkpoint=True (how run() computes): the checkpoint stays, with the final state; if the packing never
    reached the cache (its caller killed as the run ended), the next run returns it from there, stepping nothing."""
    params = small()
    ckpt = tmp_path / "run.ckpt"
    first = run_protocol(params, checkpoint=ckpt, progress=False, keep_checkpoint=True)
    assert ckpt.is_file() and _checkpoint_step(ckpt)[0] == first.metadata["steps"] == 1000

    def no_steps(self, n):
        raise AssertionError("a finished run resumed and stepped")

    monkeypatch.setattr(Simulation, "run", no_steps)
    again = run_protocol(params, checkpoint=ckpt, progress=False)
    assert not ckpt.exists()
    for name in ("positions", "contacts", "forces"):
        assert getattr(again, name).tobytes() == getattr(first, name).tobytes(), name
    assert again.metadata["steps"] == 1000


def test_stop_requests_take_the_first_signal_and_call_the_hook_on_a_repeat():
    """Inside StopRequests SIGINT and SIGTERM only note the stop; a repeat calls on_repeat; a run's
    DeferredSignals inside it hands its signal on (RunInterrupted, not the process's end); handlers restored."""
    firsts, repeats = [], []
    handlers = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    with StopRequests(firsts.append, repeats.append) as stopping:
        os.kill(os.getpid(), signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGINT)
        with DeferredSignals() as d:
            os.kill(os.getpid(), signal.SIGINT)
            assert d.pending == [signal.SIGINT]
            with pytest.raises(RunInterrupted) as info:
                d.deliver("stopped")
        assert info.value.signum == signal.SIGINT
    assert stopping.signum == signal.SIGTERM and firsts == [signal.SIGTERM]
    assert repeats == [signal.SIGINT, signal.SIGINT]
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == handlers


def test_a_task_handed_out_after_the_stop_does_not_begin(monkeypatch):
    """In a pool worker whose ensemble is stopping, compute_packing and relax_initial_state return at once with
    RunInterrupted(started=False): no relaxation, no checkpoint."""
    from multiprocessing import RawValue

    from quadrons import workers

    flag = RawValue("i", signal.SIGINT)
    monkeypatch.setattr(workers, "_POOL_STOP", flag)

    def never(*a, **k):
        raise AssertionError("began")

    monkeypatch.setattr(protocol, "run_protocol", never)
    monkeypatch.setattr(protocol, "initial_state", never)
    for call in (lambda: ensemble.compute_packing(small(), checkpoint=None),
                 lambda: ensemble.relax_initial_state(small())):
        with pytest.raises(RunInterrupted) as info:
            call()
        assert info.value.started is False and info.value.signum == signal.SIGINT
