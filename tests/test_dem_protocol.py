"""The packing protocol: final states are static, have the paper's coordination, and are reproducible."""

import json
import math
import os
import signal

import numpy as np
import pytest
from naive import pair_gaps

from quadrons.cache import cache_key, initial_state_key
from quadrons.dem import protocol
from quadrons.dem.protocol import ProtocolParams, run_protocol
from quadrons.dem.simulation import Simulation
from quadrons.network import contact_network


@pytest.fixture(scope="module")
def smoke_lis(smoke_lis_assemblies):
    """The smoke preset's LIS assemblies at mu = 0.01 and mu = 10 (through the cache the notebooks share), by mu
    (``conftest.py``)."""
    return dict(zip([0.01, 10.0], smoke_lis_assemblies[1]))


def _static_residuals(p):
    """Net force and torque on every non-rattler, relative to the mean contact force (and mean radius)."""
    net = contact_network(p)
    c, f = p.contacts, p.forces
    i, j = c[:, 0], c[:, 1]
    l = p.positions[j] - p.positions[i]
    l -= p.box * np.floor(l / p.box + 0.5)
    d = np.hypot(l[:, 0], l[:, 1])
    n = l / d[:, None]
    delta = p.radii[i] + p.radii[j] - d
    force = np.zeros((p.n_grains, 2))
    np.add.at(force, i, f)
    np.add.at(force, j, -f)
    cross = n[:, 0] * f[:, 1] - n[:, 1] * f[:, 0]
    torque = np.zeros(p.n_grains)
    np.add.at(torque, i, (p.radii[i] - delta / 2) * cross)
    np.add.at(torque, j, (p.radii[j] - delta / 2) * cross)
    fmean = np.mean(np.hypot(f[:, 0], f[:, 1]))
    alive = ~net.rattlers
    fn = -np.sum(f * n, axis=1)
    ft = np.abs(cross)
    return (np.abs(force[alive]).max() / fmean, np.abs(torque[alive]).max() / (fmean * p.radii.mean()), fn, ft,
            delta, net)


@pytest.mark.parametrize("mu, z_range, phi_range", [(0.01, (3.85, 4.0), (0.82, 0.86)), (10.0, (3.0, 3.4), (0.76, 0.86))])
def test_final_state_coordination_and_packing_fraction(smoke_lis, mu, z_range, phi_range):
    """mu = 0.01: near the frictionless isostatic z = 4 and near frictionless jamming (0.84 +- finite size at 200
    discs); mu = 10: near the infinite-friction isostatic z = 3, denser than its start (the box only shrinks) and
    looser than the nearly frictionless assembly of the same start."""
    p = smoke_lis[mu]
    net = contact_network(p)
    assert p.metadata["converged"], p.metadata["convergence"]
    assert z_range[0] <= net.z_mean <= z_range[1]
    assert phi_range[0] <= p.phi <= phi_range[1]
    if mu > 0.01:
        assert p.phi < smoke_lis[0.01].phi and net.z_mean < contact_network(smoke_lis[0.01]).z_mean


@pytest.mark.parametrize("mu", [0.01, 10.0])
def test_final_state_is_static(smoke_lis, mu):
    p = smoke_lis[mu]
    fres, tres, fn, ft, delta, net = _static_residuals(p)
    # Not a bound of the method: the convergence criteria bound per-step changes (displacements, contact forces), not
    # the net forces, which depend on the packing's bits (another CPU makes another packing). Measured 1.5e-5 to
    # 1.9e-5 (mu = 10; 2e-7 at mu = 0.01); 1e-3 is generous and still static (a moving state has residuals of O(1))
    assert fres < 1e-3
    assert tres < 1e-3
    assert np.all(fn > 0)
    assert np.all(ft <= mu * fn * (1 + 1e-9))  # every contact inside its friction cone
    # the target stress sets the overlaps: mean overlap ~ sigma_c / kn in units of D (here 1e-5)
    assert 2e-6 < delta.mean() / (2 * p.radii.mean()) < 3e-5
    conv = p.metadata["convergence"]
    assert conv["position_fluctuation"] < 1e-9 and conv["force_fluctuation"] < 1e-6 and conv["stress_error"] < 1e-3
    # the contact stress of the stored forces is the target stress
    c = p.contacts
    l = p.positions[c[:, 1]] - p.positions[c[:, 0]]
    l -= p.box * np.floor(l / p.box + 0.5)
    sigma = -(p.forces[:, :, None] * l[:, None, :]).sum(axis=0) / p.box_area
    np.testing.assert_allclose(np.diag(sigma), p.metadata["params"]["sigma_c"], rtol=1e-3)


def test_friction_lowers_coordination_and_density(smoke_lis):
    lo, hi = smoke_lis[0.01], smoke_lis[10.0]
    assert contact_network(hi).z_mean < contact_network(lo).z_mean - 0.4
    assert hi.phi < lo.phi


def _small(**kw):
    base = dict(n_grains=60, mu=0.5, initial_phi=0.82, seed=3, check_every=200)
    base.update(kw)
    return ProtocolParams(**base)


def test_same_seed_gives_bit_identical_packing():
    a = run_protocol(_small(), progress=False)
    b = run_protocol(_small(), progress=False)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.radii, b.radii)
    assert np.array_equal(a.contacts, b.contacts) and np.array_equal(a.forces, b.forces)
    c = run_protocol(_small(seed=4), progress=False)
    assert not np.array_equal(a.radii, c.radii)


def test_initial_state_cache_is_shared_across_mu_and_gives_the_same_packing(tmp_path, monkeypatch):
    """An initial state is grown once for every mu of one (N, phi0, seed), and the packings made from
    the cached state are the packings made without the cache, bit for bit (metadata included but for wall times)."""
    from quadrons.dem import protocol

    relaxations = []
    real_relax = protocol.grow_event_driven

    def counting(*args, **kwargs):
        relaxations.append(1)
        return real_relax(*args, **kwargs)

    monkeypatch.setattr(protocol, "grow_event_driven", counting)
    cache = tmp_path / "initial"
    direct = run_protocol(_small(mu=0.5), progress=False)
    via = [run_protocol(_small(mu=mu), progress=False, initial_cache=cache) for mu in (0.5, 10.0)]
    assert len(relaxations) == 2  # the direct run, then once for both mu
    assert len(list(cache.glob("*.npz"))) == 1
    a, b = direct, via[0]
    assert a.positions.tobytes() == b.positions.tobytes() and a.forces.tobytes() == b.forces.tobytes()
    assert a.contacts.tobytes() == b.contacts.tobytes() and a.radii.tobytes() == b.radii.tobytes()
    ma, mb = dict(a.metadata), dict(b.metadata)
    for m in (ma, mb):
        m.pop("wall_s"), m.pop("cpu_s"), m["initial_state"].pop("wall_s")
    assert ma == mb
    # another seed or phi0 is another entry; a damaged or foreign file is recomputed, not used
    run_protocol(_small(seed=4), progress=False, initial_cache=cache)
    assert len(list(cache.glob("*.npz"))) == 2 and len(relaxations) == 3
    path = cache / f"{initial_state_key(_small())}.npz"
    path.write_bytes(b"not an npz")
    with pytest.warns(RuntimeWarning, match=r"ignoring cached initial state initial/.*: not an .npz archive"):
        again = run_protocol(_small(mu=0.5), progress=False, initial_cache=cache)
    assert len(list(cache.glob("*.npz.bad-*"))) == 1  # moved aside, and the fresh state stored in its place
    assert len(relaxations) == 4 and again.positions.tobytes() == a.positions.tobytes()


def test_a_given_initial_state_gives_the_same_packing_and_a_foreign_one_is_refused(tmp_path):
    """run_protocol(initial=...) uses the state as relaxing would have made it (same bits, metadata but wall times);
    the state of another seed or phi0, or a damaged one, is a ValueError that says so; store/cached round trip."""
    params = _small(mu=10.0)
    state = protocol.initial_state(params)
    direct = run_protocol(params, progress=False)
    given = run_protocol(params, progress=False, initial=state)
    for name in ("positions", "radii", "contacts", "forces"):
        assert getattr(direct, name).tobytes() == getattr(given, name).tobytes(), name
    ma, mb = dict(direct.metadata), dict(given.metadata)
    for m in (ma, mb):
        m.pop("wall_s"), m.pop("cpu_s"), m["initial_state"].pop("wall_s")  # two relaxations, timed apart
    assert ma == mb
    other = protocol.initial_state(_small(seed=4))
    with pytest.raises(ValueError, match="initial is not the initial state of these parameters.*seed = 3"):
        run_protocol(params, progress=False, initial=other)
    x, r, box, info = state
    for bad in ((x[:-1], r, box, info), (x, r * (1 + 1e-16 * 4), box, info), (x, r, box * 1.01, info),
                (x, r, box, {**info, "phi0": 0.76}), (np.full_like(x, np.nan), r, box, info), "junk"):
        with pytest.raises(ValueError, match="not the initial state"):
            run_protocol(params, progress=False, initial=bad)
    # the cache file: written atomically, read back bit for bit; the mu does not enter its key
    assert protocol.cached_initial_state(params, tmp_path) is None
    path = protocol.store_initial_state(params, state, tmp_path)
    assert path == tmp_path / f"{initial_state_key(_small(mu=0.01))}.npz"
    back = protocol.cached_initial_state(_small(mu=0.01), tmp_path)
    assert all(np.asarray(a).tobytes() == np.asarray(b).tobytes() for a, b in zip(back[:3], state[:3]))
    assert back[3] == json.loads(json.dumps(info))
    assert protocol.cached_initial_state(_small(seed=4), tmp_path) is None
    with pytest.raises(ValueError, match="state is not the initial state"):
        protocol.store_initial_state(params, other, tmp_path)
    path.write_bytes(b"damaged")
    with pytest.warns(RuntimeWarning, match="not an .npz archive"):
        assert protocol.cached_initial_state(params, tmp_path) is None
    assert not path.exists()  # moved aside: not read again


def _interrupted_run(params, ckpt, monkeypatch, at_call):
    """Run the protocol with checkpoints every 2 windows, interrupted (KeyboardInterrupt) at window ``at_call``."""
    real_run = Simulation.run
    calls = {"n": 0}

    def interrupted(self, n):
        calls["n"] += 1
        if calls["n"] == at_call:
            raise KeyboardInterrupt
        return real_run(self, n)

    monkeypatch.setattr(Simulation, "run", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_protocol(params, checkpoint=ckpt, progress=False, checkpoint_every=2)
    monkeypatch.setattr(Simulation, "run", real_run)


def test_checkpoint_resume_is_bit_identical(tmp_path, monkeypatch):
    params = _small(mu=0.1, initial_phi=0.78)
    ref = run_protocol(params, progress=False)
    assert ref.metadata["steps"] > 2000  # long enough to be interrupted after several windows
    ckpt = tmp_path / "run.ckpt"
    _interrupted_run(params, ckpt, monkeypatch, at_call=7)
    assert ckpt.exists()
    resumed = run_protocol(params, checkpoint=ckpt, progress=False, checkpoint_every=2)
    assert not ckpt.exists()
    assert resumed.metadata["steps"] == ref.metadata["steps"]
    for k in ("positions", "radii", "box", "contacts", "forces"):
        assert np.array_equal(getattr(resumed, k), getattr(ref, k)), k
    assert resumed.metadata["cpu_s"] > 0  # summed over the interrupted part and the resumed one


def _signalling_run(params, ckpt, monkeypatch, at_call, signals=(signal.SIGINT,)):
    """run_protocol whose window ``at_call`` sends the process ``signals`` while it runs (after its steps)."""
    real_run = Simulation.run
    calls = {"n": 0}

    def run(self, n):
        calls["n"] += 1
        out = real_run(self, n)
        if calls["n"] == at_call:
            for signum in signals:
                os.kill(os.getpid(), signum)
        return out

    monkeypatch.setattr(Simulation, "run", run)
    try:
        return run_protocol(params, checkpoint=ckpt, progress=False, checkpoint_every=1000)
    finally:
        monkeypatch.setattr(Simulation, "run", real_run)


def _checkpoint_step(ckpt):
    with np.load(ckpt, allow_pickle=False) as z:
        return Simulation.from_state({k: z[k] for k in z.files if k != "meta"}).step, json.loads(str(z["meta"]))


def test_ctrl_c_stops_at_the_end_of_the_window_with_a_checkpoint_and_the_resume_is_bit_identical(tmp_path,
                                                                                                  monkeypatch):
    """SIGINT (twice, within one window) in the 5th window: the run saves that window's state (no periodic
    checkpoint is due) and raises one KeyboardInterrupt; the handlers are put back; the resume is the same bits."""
    params = _small(mu=0.1, initial_phi=0.78)
    ref = run_protocol(params, progress=False)
    assert ref.metadata["steps"] > 5 * params.check_every
    ckpt = tmp_path / "run.ckpt"
    with pytest.raises(KeyboardInterrupt, match=f"interrupted at step {5 * params.check_every:,}; checkpoint"):
        _signalling_run(params, ckpt, monkeypatch, at_call=5, signals=(signal.SIGINT, signal.SIGINT))
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    step, meta = _checkpoint_step(ckpt)
    assert step == 5 * params.check_every and meta["converged"] is False
    resumed = run_protocol(params, checkpoint=ckpt, progress=False)
    assert resumed.metadata["steps"] == ref.metadata["steps"] and not ckpt.exists()
    for k in ("positions", "radii", "box", "contacts", "forces"):
        assert getattr(resumed, k).tobytes() == getattr(ref, k).tobytes(), k
    # a run without a checkpoint file stops the same way and says it kept nothing
    with pytest.raises(KeyboardInterrupt, match="no checkpoint kept"):
        _signalling_run(params, None, monkeypatch, at_call=2)


def test_an_interrupt_in_the_converging_window_keeps_the_finished_run(tmp_path, monkeypatch):
    """Interrupted in its last window, a run checkpoints its converged state; resumed, it runs no step and gives
    the packing of the uninterrupted run."""
    params = _small(mu=10.0)
    ref = run_protocol(params, progress=False)
    windows = ref.metadata["steps"] // params.check_every
    ckpt = tmp_path / "run.ckpt"
    with pytest.raises(KeyboardInterrupt):
        _signalling_run(params, ckpt, monkeypatch, at_call=windows)
    step, meta = _checkpoint_step(ckpt)
    assert step == ref.metadata["steps"] and meta["converged"] is True

    def no_steps(self, n):
        raise AssertionError("a finished run resumed and stepped")

    monkeypatch.setattr(Simulation, "run", no_steps)
    again = run_protocol(params, checkpoint=ckpt, progress=False)
    assert again.metadata["converged"] and again.metadata["steps"] == ref.metadata["steps"]
    assert again.positions.tobytes() == ref.positions.tobytes() and again.forces.tobytes() == ref.forces.tobytes()


_SIGTERM_SCRIPT = """
import os, signal, sys
from quadrons.dem.protocol import ProtocolParams, run_protocol
from quadrons.dem.simulation import Simulation
real = Simulation.run
calls = [0]
def run(self, n):
    calls[0] += 1
    out = real(self, n)
    if calls[0] == 4:
        os.kill(os.getpid(), signal.SIGTERM)
    return out
Simulation.run = run
run_protocol(ProtocolParams(n_grains=60, mu=0.1, initial_phi=0.78, seed=3, check_every=200), checkpoint=sys.argv[1],
             progress=False)
print("not stopped")
"""


def test_sigterm_ends_the_process_after_the_window_with_its_checkpoint(tmp_path):
    """`kill` (SIGTERM) of a process running the protocol: it saves the window's state and dies of SIGTERM, as it
    would have at once; the resume is the uninterrupted run, bit for bit."""
    import subprocess
    import sys

    params = _small(mu=0.1, initial_phi=0.78)
    ckpt = tmp_path / "run.ckpt"
    proc = subprocess.run([sys.executable, "-c", _SIGTERM_SCRIPT, str(ckpt)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == -signal.SIGTERM, proc.stderr
    assert "not stopped" not in proc.stdout
    step, _ = _checkpoint_step(ckpt)
    assert step == 4 * params.check_every
    resumed = run_protocol(params, checkpoint=ckpt, progress=False)
    ref = run_protocol(params, progress=False)
    assert resumed.positions.tobytes() == ref.positions.tobytes() and resumed.forces.tobytes() == ref.forces.tobytes()


def test_the_threads_hook_sets_numba_threads_before_each_window_and_keeps_the_bits(monkeypatch):
    """run_protocol(threads=...) is asked before every window and numba follows (capped at NUMBA_NUM_THREADS);
    at N = 1,200 (two force blocks: the parallel kernels run when there are threads) the packing is the bits of a
    run on one thread."""
    import numba

    params = _small(n_grains=1200, max_steps=1500, check_every=250)  # six windows, not converged
    state = protocol.initial_state(params)
    saved = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        ref = run_protocol(params, progress=False, initial=state)
        asked, used = [], []
        real_run = Simulation.run

        def run(self, n):
            used.append(numba.get_num_threads())
            return real_run(self, n)

        def threads():
            asked.append(1 + len(asked) % 2)
            return asked[-1] if len(asked) != 3 else None  # None: leave the count as it is

        monkeypatch.setattr(Simulation, "run", run)
        hooked = run_protocol(params, progress=False, threads=threads, initial=state)
    finally:
        numba.set_num_threads(saved)
    cap = numba.config.NUMBA_NUM_THREADS
    assert len(asked) == 6 and used == [min(1, cap), min(2, cap), min(2, cap), min(2, cap), min(1, cap), min(2, cap)]
    for name in ("positions", "contacts", "forces"):
        assert getattr(hooked, name).tobytes() == getattr(ref, name).tobytes(), name


def test_interrupts_are_left_alone_outside_the_main_thread():
    """A run in a worker thread (Dask, thread pools) cannot take signals: the handlers are not touched."""
    import threading

    from quadrons.dem.interrupts import DeferredSignals

    seen = {}

    def body():
        with DeferredSignals():
            seen["inside"] = signal.getsignal(signal.SIGINT)

    t = threading.Thread(target=body)
    t.start()
    t.join()
    assert seen["inside"] is signal.default_int_handler
    with DeferredSignals() as d:  # in the main thread it records instead
        assert signal.getsignal(signal.SIGINT) == d._record
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_cpu_time_is_unknown_for_a_checkpoint_that_did_not_record_it(tmp_path, monkeypatch):
    """A checkpoint written before cpu_s was recorded: the run resumes, and its CPU time is None, not a part."""
    params = _small(mu=0.1, initial_phi=0.78)
    ckpt = tmp_path / "run.ckpt"
    _interrupted_run(params, ckpt, monkeypatch, at_call=3)
    with np.load(ckpt, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"]))
    assert meta["cpu_s"] > 0
    del meta["cpu_s"]
    arrays["meta"] = np.array(json.dumps(meta))
    with open(ckpt, "wb") as fh:
        np.savez(fh, **arrays)
    resumed = run_protocol(params, checkpoint=ckpt, progress=False)
    assert resumed.metadata["cpu_s"] is None and resumed.metadata["wall_s"] > 0


def test_checkpoint_of_other_parameters_is_moved_aside_and_the_run_starts_afresh(tmp_path, monkeypatch):
    """A checkpoint of another run (mu = 0.5) where the mu = 0.2 run keeps its own: never resumed from; renamed
    ``run.ckpt.bad-<time>`` with one warning saying what differs, and the run ends bit-identical to a clean one."""
    ckpt = tmp_path / "run.ckpt"
    real_run = Simulation.run

    def stop(self, n):
        raise KeyboardInterrupt

    monkeypatch.setattr(Simulation, "run", stop)
    with pytest.raises(KeyboardInterrupt):
        run_protocol(_small(), checkpoint=ckpt, progress=False)
    monkeypatch.setattr(Simulation, "run", real_run)
    foreign = ckpt.read_bytes()
    with pytest.raises(protocol.ProtocolError, match=r"belongs to other parameters \(mu=0.5, not mu=0.2\)"):
        protocol._load_checkpoint(ckpt, _small(mu=0.2))
    with pytest.warns(RuntimeWarning, match=r"ignoring checkpoint .*run.ckpt: it belongs to other parameters "
                                            r"\(mu=0.5, not mu=0.2\); moved aside to run.ckpt.bad-"):
        got = run_protocol(_small(mu=0.2), checkpoint=ckpt, progress=False)
    ref = run_protocol(_small(mu=0.2), progress=False)
    for k in ("positions", "radii", "box", "contacts", "forces"):
        assert getattr(got, k).tobytes() == getattr(ref, k).tobytes(), k
    assert got.metadata["steps"] == ref.metadata["steps"] and not ckpt.exists()
    (aside,) = tmp_path.glob("run.ckpt.bad-*")
    assert aside.read_bytes() == foreign  # kept as it was, for inspection


def test_metadata_records_convergence_steps_and_wall_time():
    p = run_protocol(_small(), progress=False)
    m = p.metadata
    assert m["model_version"] == protocol.DEM_MODEL_VERSION
    assert m["params"] == _small().to_dict()
    assert m["steps"] > 0 and m["wall_s"] > 0
    # CPU time of the process over the run: positive, and no more than the wall time times the threads (+ slack)
    import numba

    assert 0 < m["cpu_s"] <= m["wall_s"] * numba.get_num_threads() + 0.5
    for k in ("position_fluctuation", "force_fluctuation", "stress_error"):
        assert math.isfinite(m["convergence"][k])
    init = m["initial_state"]
    assert init["method"] == "event-driven-growth" and init["events_per_disc"] > 0
    assert init["min_gap"] > 0 and init["contact_pressure"] == 0.0 and init["max_contact_force"] == 0.0
    assert abs(init["phi"] / _small().initial_phi - 1) <= protocol.PHI_ROUNDING


@pytest.mark.parametrize("phi0", [0.76, 0.82, 0.84])
def test_initial_states_are_hard_discs_at_phi0(phi0):
    """The paper's three initial states (300 discs): no pair overlaps or touches (checked here by brute force over
    all pairs), no force under the DEM contact law, phi = phi0 to rounding, the check recorded in the info."""
    params = ProtocolParams(n_grains=300, mu=0.5, initial_phi=phi0, seed=3)
    x, r, box, info = protocol.initial_state(params)
    gaps = pair_gaps(x, r, box)
    assert gaps.min() > 0 and info["min_gap"] == pytest.approx(gaps.min(), rel=1e-9)
    assert info["contact_pressure"] == 0.0 and info["max_contact_force"] == 0.0 and info["contacts"] == 0
    assert abs(math.pi * np.sum(r**2) / (box[0] * box[1]) / phi0 - 1) <= protocol.PHI_ROUNDING
    assert info["phi0"] == phi0 and info["pressure_z"] > 1 and info["events_per_disc"] > 50
    assert np.all((x >= 0) & (x < box))
    assert json.loads(json.dumps(info)) == info  # plain JSON: it goes into the metadata and the cache


def test_initial_state_pressure_rises_towards_jamming():
    """Z = PA/(N kT) of the grown states rises steeply with phi0 (a liquid at 0.76, near its jamming divergence at
    0.84): at least 3 times per step here."""
    z = [protocol.initial_state(ProtocolParams(n_grains=300, mu=0.5, initial_phi=phi, seed=3))[3]["pressure_z"]
         for phi in (0.76, 0.82, 0.84)]
    assert z[1] > 3 * z[0] and z[2] > 3 * z[1]


def test_check_initial_state_refuses_an_overlap_a_contact_and_a_wrong_phi():
    params = ProtocolParams(n_grains=100, mu=0.5, initial_phi=0.8, seed=1)
    x, r, box, info = protocol.initial_state(params)
    protocol.check_initial_state(x, r, box, 0.8)
    touching = x.copy()
    d = touching[1] - touching[0]
    d -= box * np.round(d / box)
    touching[1] = touching[0] + d / np.hypot(*d) * (r[0] + r[1]) * (1 - 1e-6)  # an overlap of 1e-6 (r0 + r1)
    with pytest.raises(protocol.InitialStateError, match=r"discs overlap or touch .*contacts carry force"):
        protocol.check_initial_state(touching, r, box, 0.8)
    with pytest.raises(protocol.InitialStateError, match=r"phi = 0\.[78][0-9]*, not phi0 = 0\.81"):
        protocol.check_initial_state(x, r, box, 0.81)
    # handed to a run, a state that fails the check is refused, never used
    with pytest.raises(protocol.InitialStateError, match="fails its check"):
        run_protocol(params, initial=(touching, r, box, info), progress=False)


def test_unreachable_phi0_is_one_clear_error_and_writes_nothing(tmp_path):
    """phi0 = 0.88 lies beyond what the growth reaches (these discs jam near 0.84): one ValueError naming the phi
    reached; no checkpoint and no cached initial state are written."""
    params = ProtocolParams(n_grains=100, mu=0.5, initial_phi=0.88, seed=0)
    ckpt, cache = tmp_path / "run.ckpt.npz", tmp_path / "initial"
    with pytest.raises(ValueError, match=r"no initial state at N = 100, phi0 = 0\.88, seed = 0: .*stopped at phi = "
                                         r"0\.8[0-9]+ .*the discs jam"):
        run_protocol(params, checkpoint=ckpt, initial_cache=cache, progress=False)
    assert not ckpt.exists()
    assert not cache.exists() or not any(cache.iterdir())


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(n_grains=-5), "n_grains"),
        (dict(n_grains=3), "n_grains"),
        (dict(mu=-0.1), "mu must be >= 0"),
        (dict(mu=float("nan")), "mu must be finite"),
        (dict(initial_phi=0.95), "initial_phi"),
        (dict(initial_phi=0.0), "initial_phi"),
        (dict(size_sigma=-0.2), "size_sigma"),
        (dict(size_sigma=float("inf")), "size_sigma"),
        (dict(sigma_c=0.0), "sigma_c"),
        (dict(dt_factor=2.0), "dt_factor"),
        (dict(seed=-1), "seed"),
    ],
)
def test_bad_parameters_name_the_problem(kw, match):
    with pytest.raises(ValueError, match=match):
        _small(**kw)


def test_too_few_grains_for_the_box():
    # 16 grains of a very wide distribution: the box is smaller than 4 of the largest radius
    with pytest.raises(ValueError, match="too small for the box"):
        run_protocol(_small(n_grains=16, size_sigma=1.5, initial_phi=0.8), progress=False)


# ----------------------------------------------------------------------------- protocol candidates (issue 17)
def test_the_candidates_fields_stay_out_of_the_key_while_they_are_off():
    """Fields added for the protocol candidates leave every earlier packing's key as it was: absent from
    ``to_dict`` (the cache key's input) at the value that switches them off, present once on."""
    base = _small()
    d = base.to_dict()
    assert not {"relax_damping", "relax_stress", "servo_gain_dev"} & set(d)
    assert _small(relax_stress=0.05).to_dict() == d  # means nothing without the damping: the same packing
    assert cache_key(_small(relax_stress=0.05)) == cache_key(base)
    on = _small(relax_damping=0.7).to_dict()
    assert on["relax_damping"] == 0.7 and on["relax_stress"] == 0.01
    assert _small(servo_gain_dev=3.0).to_dict()["servo_gain_dev"] == 3.0
    assert len({cache_key(p) for p in (base, _small(relax_damping=0.7), _small(servo_gain_dev=3.0))}) == 3


@pytest.mark.parametrize("kw, match", [
    (dict(relax_damping=1.0), "relax_damping must be < 1.0"),
    (dict(relax_damping=-0.1), "relax_damping must be >= 0"),
    (dict(relax_stress=0.0), "relax_stress must be > 0"),
    (dict(servo_gain_dev=-1.0), "servo_gain_dev must be >= 0"),
    (dict(relax_damping=0.7, fire=True), "relax_damping and fire exclude each other"),
])
def test_bad_candidate_parameters_name_the_problem(kw, match):
    with pytest.raises(ValueError, match=match):
        _small(**kw)


def test_the_relaxation_stage_starts_after_the_compaction_and_ends_static(tmp_path, monkeypatch):
    """With ``relax_damping`` the local damping is switched on at the first window whose stress is within
    ``relax_stress`` of the target; the run still meets the paper's criteria, the switch is recorded, and an
    interrupted run resumes bit-identical (the switch is part of the saved state)."""
    params = _small(mu=0.1, initial_phi=0.78, relax_damping=0.7)
    ref = run_protocol(params, progress=False)
    meta = ref.metadata
    assert meta["converged"]
    damping = meta["protocol"]["damping"]
    assert damping["relax_damping"] == 0.7 and 0 < damping["relax_step"] < meta["steps"]
    assert damping["relax_step"] % params.check_every == 0
    force, torque, *_ = _static_residuals(ref)
    assert force < 1e-3 and torque < 1e-3
    ckpt = tmp_path / "run.ckpt"
    at_call = damping["relax_step"] // params.check_every + 3  # interrupted after the switch
    _interrupted_run(params, ckpt, monkeypatch, at_call=at_call)
    resumed = run_protocol(params, checkpoint=ckpt, progress=False, checkpoint_every=2)
    assert resumed.metadata["protocol"]["damping"]["relax_step"] == damping["relax_step"]
    for k in ("positions", "radii", "box", "contacts", "forces"):
        assert np.array_equal(getattr(resumed, k), getattr(ref, k)), k


def test_initial_jamming_density_is_kept_beside_the_state_and_a_damaged_or_stale_file_is_recomputed(tmp_path):
    params = ProtocolParams(n_grains=64, mu=0.5, initial_phi=0.82, seed=3)
    first = protocol.initial_jamming_density(params, tmp_path)
    # the bracket: unjammed below, jammed above, as narrow as the settings ask; above phi0, below close packing
    assert first["phi_lo"] < first["phi_j"] < first["phi_hi"]
    assert first["phi_hi"] - first["phi_lo"] <= protocol.JAMMING_SETTINGS["tol"]
    assert 0.82 < first["phi_lo"] and first["phi_hi"] < 0.9069
    path = protocol.initial_jamming_path(params, tmp_path)
    assert path.is_file() and path.name == f"{initial_state_key(params)}.jamming.json"
    assert (tmp_path / f"{initial_state_key(params)}.npz").is_file()  # the state it was computed from, kept too
    # the same initial state at another mu reads the kept result: nothing computed (same wall time recorded)
    again = protocol.initial_jamming_density(ProtocolParams(n_grains=64, mu=10.0, initial_phi=0.82, seed=3), tmp_path)
    assert again == first
    # a damaged file and one made with other settings are moved aside and computed again (deterministic: the same)
    for n_bad, damage in enumerate(("{not json", json.dumps({**first, "settings": {**first["settings"], "tol": 1e-3}})), 1):
        path.write_text(damage)
        with pytest.warns(RuntimeWarning, match="ignoring kept jamming density"):
            redone = protocol.initial_jamming_density(params, tmp_path)
        assert redone["phi_j"] == first["phi_j"] and redone["settings"] == protocol.JAMMING_SETTINGS
        assert len(list(tmp_path.glob("*.jamming.json.bad-*"))) == n_bad
        assert json.loads(path.read_text()) == redone
