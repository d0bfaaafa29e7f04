"""Shared test set-up."""

import signal

import pytest


@pytest.fixture(autouse=True, scope="session")
def small_free_cell_blocks_without_jit():
    """With numba's JIT off (the kernel coverage gate, ``test_kernel_coverage.py``), the free cell model draws its
    attempts in blocks of 256 instead of 65,536: interpreted, one block of the compiled size takes minutes. The
    draws are the same kind in smaller blocks; no test reads the block size (the stopping rule is block-size free,
    ``test_freecell.py`` checks it)."""
    import numba

    if not numba.config.DISABLE_JIT:
        yield
        return
    import quadrons.freecell as freecell

    compiled = freecell._BLOCK
    freecell._BLOCK = 256
    yield
    freecell._BLOCK = compiled


@pytest.fixture(autouse=True, scope="session")
def sigint_raises_keyboard_interrupt():
    """SIGINT as an interactive Python has it, for the tests of interrupts.

    A test run started in the background of a non-interactive shell (``bash .ci/run &``, ``nohup``) inherits SIGINT
    *ignored*, and Python then installs no KeyboardInterrupt handler; an ignored signal also stays ignored in every
    subprocess. The package leaves an ignored signal ignored (that is what the user asked for), so the tests that
    send SIGINT put Python's own handler back for the session (a handled signal is reset to the default in a
    child process, so the subprocesses the tests start take SIGINT as usual too)."""
    previous = signal.getsignal(signal.SIGINT)
    if previous is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    if previous is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.fixture
def fake(monkeypatch, tmp_path):
    """The DEM replaced by the fakes of ``fakes.py`` (run_protocol and initial_state of :mod:`quadrons.dem.protocol`,
    their records cleared) and the cache in a fresh folder, ``QUADRONS_CACHE``; returns that folder.

    ``test_cli.py`` has a ``fake`` of its own (run_protocol only, no dask scheduler), which takes this one's place
    there."""
    from fakes import CALLS, INITIAL, RELAXED, fake_initial_state, fake_run_protocol

    import quadrons.dem.protocol as protocol

    CALLS.clear()
    INITIAL.clear()
    RELAXED.clear()
    monkeypatch.setattr(protocol, "run_protocol", fake_run_protocol)
    monkeypatch.setattr(protocol, "initial_state", fake_initial_state)
    monkeypatch.setenv("QUADRONS_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


@pytest.fixture(scope="session")
def smoke_lis_assemblies():
    """The smoke preset's LIS assemblies at mu = 0.01 and mu = 10 (through the cache the notebooks share): their
    specs and packings, two lists in that order. Shared by the session: the packings are read-only."""
    from quadrons import ensemble
    from quadrons.presets import get_preset

    specs = get_preset("smoke").specs(mu_values=[0.01, 10.0], initial_phis=[0.76])
    return specs, ensemble.run(specs, progress=False)


@pytest.fixture(scope="session")
def smoke_lis_dis_assemblies():
    """The smoke preset's LIS and DIS assemblies at mu = 0.01 and 10 (through the shared cache): their specs and
    packings, two lists in the order of the preset's ``specs``."""
    from quadrons import ensemble
    from quadrons.presets import get_preset

    specs = get_preset("smoke").specs(mu_values=[0.01, 10.0], initial_phis=[0.76, 0.84])
    return specs, ensemble.run(specs, progress=False)
