"""Runs of the packing protocol over a parameter grid, through a content-addressed cache, on any executor.

Cache
-----
Every run goes through the content-addressed cache of :mod:`quadrons.cache` (its layout, keys and the check of a
cached packing, :func:`~quadrons.cache.check_cached_packing`). A damaged entry (truncated, random bytes, filed
under another key) is renamed ``<name>.bad-<UTC time>`` beside itself (:mod:`quadrons.quarantine`), with a one-line
RuntimeWarning naming it and what is wrong, and recomputed; :func:`quadrons.status.status` reports it as ``"damaged"``; a
checkpoint and an initial state likewise.

Executors
---------
``run(specs, executor=None)`` accepts any :class:`concurrent.futures.Executor` (a Dask cluster through
``distributed.Client(address).get_executor()``). With no executor and ``QUADRONS_SCHEDULER`` set, the missing runs
go to that Dask scheduler (:func:`dask_client`); a task lost with a worker is rerun by Dask on another one.
Without one, a single missing run (or any number with ``workers=1``) is computed inline and several go to a local
:class:`~concurrent.futures.ProcessPoolExecutor`
(spawned processes; ``os.cpu_count()`` workers unless ``workers`` says otherwise; each worker gets
``cpu_count // workers`` numba/OpenMP threads, and when fewer tasks than workers are left, each takes a share of
the cores left free, from its next window: :func:`quadrons.workers.pool_threads`; ``NUMBA_NUM_THREADS`` in the
caller's environment caps a run's threads). Workers only compute and return the packing; the calling process
writes the cache, so results land in the caller's cache wherever the runs ran. On an executor, each initial state
missing from the cache is grown once, by one task, before the runs that share it (the frictions of one N, phi0
and seed), and goes into the caller's ``initial/`` with the packings; each fresh run gets its state with the task,
runs that left a checkpoint resume first (:func:`_plan`). A resumed run reads its checkpoint where it runs: to
resume on a cluster, the workers must see the caller's cache folder (a shared file system).

Interrupts
----------
An interrupt loses nothing (:func:`run`). The first SIGINT or SIGTERM of the calling process (Ctrl-C in its
terminal, which also signals the workers, or ``kill`` of the caller alone) is only noted: the own pool's workers
ignore SIGINT and stop through a shared flag that each run reads before every window of ``check_every`` steps
(:func:`quadrons.dem.protocol.run_protocol`'s ``stop``), saving its checkpoint; no new run or relaxation starts
(the pool is handed no more tasks than it has workers, and a task that finds the flag set returns at once); every
run or relaxation that completes meanwhile is cached; then :func:`run` raises :class:`EnsembleInterrupted` (a
KeyboardInterrupt) whose one-line message says what was saved, and the pool is shut down cleanly. A second signal
ends the workers at once (SIGTERM: each running run still saves its checkpoint at the end of its window; a
relaxation in progress is lost). Inline runs stop the same way. If the caller dies, even by SIGKILL, its pool's
workers get SIGTERM (Linux) and save their checkpoints. A run's checkpoint is removed only once its packing is in
the cache: a run that ends while nobody waits for it leaves its final state there, and the next call takes the
packing from it without stepping (Dask workers that do not share the caller's cache folder keep these final
checkpoints in their own copy of it). On a given executor (Dask), whose running tasks cannot be stopped from here,
the pending tasks are cancelled, the finished ones kept, and :func:`run` stops waiting at once. A run that fails
does not stop the others: they go on to the end and are cached, then :class:`EnsembleError` names the failed
assemblies in one line.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import io
import math
import multiprocessing
import os
import signal
import time
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from .assemblies import assembly_label
from .atomic import atomic_write
from .cache import (
    Cache,
    DamagedEntry,
    cache_key,
    cached_free_cells,  # re-exported: the chapters call it from here
    check_cached_packing,
    initial_state_key,
)
from .checks import check_int
from .dem.interrupts import RunInterrupted, StopRequests
from .packing import Packing
from .status import RunStatus, status  # re-exported: `ensemble.status`, as before
from .workers import (
    STOP_FAILED,
    STOP_NOW,
    end_workers,
    init_worker,
    not_if_stopping,
    own_pool_stop,
    own_pool_threads,
    thread_ceiling,
    threads_per_run,
    worker_threads,
)

__all__ = [
    "SUMMARY_COLUMNS",
    "check_protocol_params",
    "compute_packing",
    "relax_initial_state",
    "jamming_densities",
    "pack",
    "run",
    "summary_table",
    "write_summary_csv",
    "cached_free_cells",
    "RunStatus",
    "status",
    "EnsembleInterrupted",
    "EnsembleError",
]

#: Columns of the ensemble summary CSV.
SUMMARY_COLUMNS = ("initial_phi", "mu", "seed", "n_grains", "phi", "z_mean", "rattler_fraction", "steps", "wall_s",
                   "initial_min_gap", "initial_contact_pressure", "initial_sweeps", "initial_pressure_z")


# ---------------------------------------------------------------------- parameters
def check_protocol_params(params) -> None:
    r"""Reject, before any computing, parameters the protocol cannot run (one-line ValueError naming the problem).

    The value checks of every field (n_grains integer >= 16, mu finite >= 0, initial_phi in (0, 0.9), seed
    integer >= 0, positive tolerances, ...) live in :class:`~quadrons.dem.protocol.ProtocolParams` itself, so an
    invalid ``params`` cannot even be built. What only the sizes can tell is checked here: the square box that holds
    the seed's discs at ``initial_phi`` (side :math:`L = \sqrt{\sum \pi r^2 / \phi_0}`, the same draw as
    :func:`quadrons.dem.protocol.initial_state`) must be longer than 4 x the largest radius, else N is too small for
    the box.

    Parameters
    ----------
    params : ProtocolParams
        The run.

    Raises
    ------
    ValueError
        ``n_grains`` too small for its box.
    """
    d = params.to_dict()
    from .sizes import lognormal_diameters

    diam = lognormal_diameters(int(d["n_grains"]), sigma=float(d.get("size_sigma", 0.2)), rng=int(d.get("seed", 0)))
    side = math.sqrt(math.pi / 4 * float((diam**2).sum()) / float(d["initial_phi"]))
    rmax = float(diam.max()) / 2
    if side <= 4 * rmax:
        raise ValueError(
            f"n_grains={d['n_grains']} is too small for its box: the box side {side:.3g} must exceed 4 x the largest "
            f"radius ({4 * rmax:.3g})"
        )


# ---------------------------------------------------------------------- running
def compute_packing(params, checkpoint: str | os.PathLike | None = None, progress: bool = False,
                    initial_cache: str | os.PathLike | None = None, initial: tuple | None = None, *,
                    keep_checkpoint: bool = False, stop: Callable[[], object] | None = None) -> Packing:
    """Run the protocol for one assembly (top-level, so it pickles to process pools and Dask workers).

    ``quadrons.dem.protocol.run_protocol`` is looked up at call time. ``initial_cache``: a folder of grown
    initial states, shared by the runs that differ only in friction; ``initial``: the grown initial state itself
    (:func:`run` hands each fresh run the state it grew once, see :func:`relax_initial_state`).
    ``keep_checkpoint``: leave the finished run's state in its checkpoint, for the caller to remove once the
    packing is cached (:func:`run` does). ``stop``: asked before each window whether to stop there (with the
    checkpoint saved, raising :class:`~quadrons.dem.interrupts.RunInterrupted`); in a worker of :func:`run`'s own
    pool it defaults to the pool's shared stop flag, and a run that finds the flag set before it begins raises
    RunInterrupted(``started=False``) at once, leaving nothing.

    Parameters
    ----------
    params : ProtocolParams
        The run.
    checkpoint : path-like, optional
        The run's checkpoint file (its folder is created); see :func:`quadrons.dem.protocol.run_protocol`.
    progress : bool
        Show the run's tqdm bar.
    initial_cache : path-like, optional
        Folder of grown initial states.
    initial : tuple, optional
        ``(positions, radii, box, info)`` as :func:`quadrons.dem.protocol.initial_state` returns it for
        ``params``.
    keep_checkpoint : bool
        Leave the final state in the checkpoint.
    stop : callable, optional
        Called before each window; a true value stops the run there.

    Returns
    -------
    Packing
        As :func:`quadrons.dem.protocol.run_protocol` returns it.
    """
    from .dem import protocol

    if stop is None:
        stop = own_pool_stop()
    not_if_stopping(stop)
    if checkpoint is not None:
        Path(checkpoint).parent.mkdir(parents=True, exist_ok=True)
    threads = own_pool_threads()  # in run()'s own pool: its share of the cores, read at every window
    more: dict[str, Any] = {"threads": threads} if threads is not None else {}
    if stop is not None:
        more["stop"] = stop
    if keep_checkpoint:
        more["keep_checkpoint"] = True
    with worker_threads():
        return protocol.run_protocol(params, checkpoint=checkpoint, progress=progress, initial_cache=initial_cache,
                                     initial=initial, **more)


def relax_initial_state(params) -> tuple:
    """The grown initial state of ``params`` (:func:`quadrons.dem.protocol.initial_state`, not cached where it
    runs: top-level, for process pools and Dask workers). :func:`run` computes it once for all the runs that share
    it (the paper's five frictions of one initial state), keeps it in the caller's cache and hands it to them.

    Parameters
    ----------
    params : ProtocolParams
        Any of the runs that share the state (only what the state depends on is read).

    Returns
    -------
    tuple
        ``(positions (N, 2), radii (N,), box (2,), info)``, length units (D0 = 1).

    Raises
    ------
    quadrons.dem.interrupts.RunInterrupted
        In a worker of :func:`run`'s own pool whose stop flag is set: not started.
    """
    from .dem import protocol

    not_if_stopping(own_pool_stop())
    with worker_threads():
        return protocol.initial_state(params)


def jamming_densities(specs: Iterable[Any], cache_dir: str | os.PathLike | None = None,
                      progress: bool = True) -> dict[tuple[float, int, int], dict]:
    """The frictionless jamming density of each initial state of ``specs`` (issue 17; the methods chapter shows
    them): :func:`quadrons.dem.protocol.initial_jamming_density`, once per initial state (the runs of one
    ``initial_phi``, ``seed`` and ``n_grains`` share it), kept beside the state in the cache's ``initial/`` folder
    and read back from there on the next call. Computed here, one after the other, on the threads numba has.

    Parameters
    ----------
    specs : iterable of ProtocolParams
        The runs (their initial states are read, or grown and kept, in the cache).
    cache_dir : path, optional
        The cache folder (default :func:`~quadrons.cache.default_cache_dir`).
    progress : bool
        A progress bar over the initial states still to compute.

    Returns
    -------
    dict
        ``(initial_phi, seed, n_grains) -> result`` (its ``phi_j``, ``phi_lo``, ``phi_hi``, ...), one entry per
        initial state, in the order of ``specs``.
    """
    from .dem import protocol
    from .progress import progress_bar

    cache = Cache(cache_dir)
    unique: dict[tuple[float, int, int], Any] = {}
    for s in specs:
        check_protocol_params(s)
        unique.setdefault((float(s.initial_phi), int(s.seed), int(s.n_grains)), s)
    folder = cache.initial
    todo = [k for k, s in unique.items() if not protocol.initial_jamming_path(s, folder).is_file()]
    out = {}
    with progress_bar(total=len(todo), desc="jamming densities", unit="state", disable=not progress or not todo) as bar:
        for k, s in unique.items():
            out[k] = protocol.initial_jamming_density(s, folder)
            if k in todo:
                bar.update(1)
    return out


def pack(
    n_grains: int,
    mu: float,
    initial_phi: float,
    seed: int = 0,
    *,
    cache: bool | str | os.PathLike = False,
    checkpoint: str | os.PathLike | None = None,
    progress: bool = True,
    **params: Any,
) -> Packing:
    """Make one assembly: a static packing of ``n_grains`` discs with friction ``mu`` compressed from ``initial_phi``.

    Parameters
    ----------
    n_grains : int
        Number of discs N (>= 16, and enough for the box: :func:`check_protocol_params`).
    mu : float
        Friction coefficient (>= 0).
    initial_phi : float
        Packing fraction of the initial state, in (0, 0.9).
    seed : int
        Seed of the sizes and the initial state (>= 0).
    cache : bool or path
        False (default): compute directly. True: go through the default cache
        (:func:`~quadrons.cache.default_cache_dir`); a path: through that cache folder.
    checkpoint : path, optional
        Checkpoint file for a direct computation (the cache uses its own).
    progress : bool
        tqdm progress of the run.
    **params
        Further fields of :class:`~quadrons.dem.protocol.ProtocolParams` (``sigma_c``, ``kt_ratio``, ...).

    Returns
    -------
    Packing
    """
    from .dem.protocol import ProtocolParams

    spec = ProtocolParams(n_grains=n_grains, mu=mu, initial_phi=initial_phi, seed=seed, **params)
    check_protocol_params(spec)
    if cache is not False:
        cache_dir = None if cache is True else cache
        return run([spec], cache_dir=cache_dir, progress=progress)[0]
    return compute_packing(spec, checkpoint=checkpoint, progress=progress)


def _load_cached(cache: Cache, key: str, params) -> Packing | None:
    """The cached packing of ``params`` (cache key ``key``) in ``cache``, or None if it must be computed.

    A damaged entry (unreadable, or not this run: :func:`check_cached_packing`) is moved aside with a one-line
    RuntimeWarning and recomputed. For a run to compute, its checkpoint is checked here too, in the caller (a
    worker would check it again): one that is unreadable or another run's is moved aside with a warning, so the run
    starts afresh rather than failing (:func:`quadrons.dem.protocol.usable_checkpoint`).
    """
    from .quarantine import read_or_set_aside

    path = cache.packing(key)
    label = assembly_label(params.initial_phi, params.mu, params.seed)
    packing = read_or_set_aside(path, lambda p: check_cached_packing(p, params),
                                f"cache entry {cache.shown(path)} ({label})", "recomputing", errors=(DamagedEntry,),
                                stacklevel=2)
    if packing is not None:
        return packing
    from .dem import protocol

    protocol.usable_checkpoint(cache.checkpoint(key), params)
    return None


def run(
    specs: Sequence,
    executor: Executor | None = None,
    cache_dir: str | os.PathLike | None = None,
    progress: bool = True,
    *,
    workers: int | None = None,
    runner: Callable[..., Packing] | None = None,
) -> list[Packing]:
    """Packings for ``specs``, reused from the cache or computed and cached.

    Parameters
    ----------
    specs : sequence of ProtocolParams
        The runs (duplicates are computed once).
    executor : concurrent.futures.Executor, optional
        Where missing runs are computed; it is not shut down. Default: inline when one run is missing or
        ``workers == 1``, else a local process pool of ``workers`` (default ``os.cpu_count()``) spawned processes.
    cache_dir : path, optional
        Cache folder (default :func:`~quadrons.cache.default_cache_dir`).
    progress : bool
        A tqdm bar over runs (and, for a single inline run, the run's own bar).
    workers : int, optional
        Size of the default process pool.
    runner : callable, optional
        ``runner(params, checkpoint=..., progress=...) -> Packing``; default :func:`compute_packing`, with the
        cache's ``initial/`` folder of grown initial states (one per N, phi0, seed, shared by every mu); on an
        executor it is also handed each fresh run's state, grown once per state by :func:`relax_initial_state`
        (a given ``runner`` gets all the missing runs at once, in order, and grows what it needs itself). Must
        be a top-level function for process pools.

    Returns
    -------
    list of Packing
        In the order of ``specs``.

    Raises
    ------
    EnsembleInterrupted
        After SIGINT or SIGTERM (see the module's Interrupts): the running runs stopped at their next window with
        their checkpoints, none started after the signal, every one that completed cached; its message says
        what was saved. A KeyboardInterrupt.
    EnsembleError
        Some runs failed (their errors named, one line); every other run went on to its end and is cached.
    """
    call = _Call(specs, cache_dir, progress, workers, runner)
    try:
        if call.missing:
            call.compute(executor)
    finally:
        if call.bar is not None:
            call.bar.close()
    return call.outcome()


class _Call:
    """One call of :func:`run`: what is asked (``unique``: cache key -> params), what is cached (``results``), what
    failed (``failures``: cache key -> what its run, or its state's growth, raised) and how it stopped
    (``stopping``), with the steps of the call as methods."""

    def __init__(self, specs, cache_dir, progress: bool, workers: int | None, runner) -> None:
        self.started = time.time()
        specs = list(specs)
        for spec in specs:
            check_protocol_params(spec)
        self.workers = check_int("workers", workers, 1) if workers is not None else None
        self.cache = Cache(cache_dir)
        self.progress = progress
        self.default_runner = runner is None
        if self.default_runner:  # the cache's grown initial states are shared by the runs of one state at several mu
            runner = functools.partial(compute_packing, initial_cache=str(self.cache.initial))
        self.runner = runner
        self.keys = [cache_key(s) for s in specs]
        self.unique: dict[str, Any] = {}
        for key, spec in zip(self.keys, specs):
            self.unique.setdefault(key, spec)
        self.results: dict[str, Packing] = {}
        for key, spec in self.unique.items():
            cached = _load_cached(self.cache, key, spec)
            if cached is not None:
                self.results[key] = cached
        self.missing = [k for k in self.unique if k not in self.results]
        self.bar = None
        if progress:
            from .progress import progress_bar

            self.bar = progress_bar(total=len(self.unique), initial=len(self.results), desc="assemblies", unit="run")
        self.failures: dict[str, BaseException] = {}
        self.stopping = StopRequests()  # replaced by the one that takes the signals while runs are out
        self.left_running = 0  # tasks a given executor still runs when this call stops waiting for them

    def store(self, key: str, packing: Packing) -> None:
        """Cache a finished run's packing, then remove its checkpoint (never before: a run loses nothing)."""
        target = self.cache.packing(key)
        target.parent.mkdir(parents=True, exist_ok=True)
        packing.save(target)
        try:
            self.cache.checkpoint(key).unlink()
        except FileNotFoundError:
            pass
        self.results[key] = packing
        if self.bar is not None:
            self.bar.update(1)

    def compute(self, executor: Executor | None) -> None:
        """Compute the missing runs: inline (one run, or one worker), else on ``executor``, the Dask scheduler of
        ``QUADRONS_SCHEDULER``, or an own process pool."""
        self.cache.checkpoints.mkdir(parents=True, exist_ok=True)
        self.ckpts = {k: str(self.cache.checkpoint(k)) for k in self.missing}
        client = None
        address = os.environ.get(SCHEDULER_ENV) if executor is None else None
        if address:
            client = dask_client(address)
            executor = client.get_executor()
        try:
            n_workers = min(self.workers or os.cpu_count() or 1, len(self.missing))
            if executor is None and n_workers == 1:
                self.inline()
            else:
                _Dispatch(self, executor, n_workers).run()
        finally:
            if client is not None:
                client.close()

    def inline(self) -> None:
        """The missing runs one after the other in this process (the run's own progress bar for a single run)."""
        with StopRequests(on_repeat=_stop_at_once) as self.stopping:
            try:
                for key in self.missing:
                    if self.stopping.signum:
                        break
                    kw = {"keep_checkpoint": True, "stop": lambda: self.stopping.signum} if self.default_runner else {}
                    try:
                        packing = self.runner(self.unique[key], checkpoint=self.ckpts[key],
                                              progress=self.progress and len(self.missing) == 1, **kw)
                    except RunInterrupted:
                        raise
                    except Exception as exc:  # noqa: BLE001 - the others go on; reported at the end
                        self.failures[key] = exc
                        continue
                    self.store(key, packing)
            except RunInterrupted as exc:  # its checkpoint is saved; a given runner's Ctrl-C too
                if not self.stopping.signum:
                    self.stopping.request(exc.signum or signal.SIGINT)

    def outcome(self) -> list[Packing]:
        """The packings in the order of the specs; or what the call saved, raised as EnsembleInterrupted (stopped)
        or EnsembleError (some runs failed)."""
        if self.stopping.signum:
            raise EnsembleInterrupted(self.stopping.signum, _outcome(self.unique, self.results, self.failures,
                                                                     self.cache, self.left_running))
        if self.failures:
            raise EnsembleError(_outcome(self.unique, self.results, self.failures, self.cache)) \
                from next(iter(self.failures.values()))
        return [self.results[k] for k in self.keys]


class _Dispatch:
    """The missing runs of a :class:`_Call` on an executor: the given one (Dask), or an own pool of ``n_workers``
    spawned processes that share the cores and a stop flag (:mod:`quadrons.workers`).

    Tasks wait in ``backlog`` as ``("run", cache key, grown state or None)`` or ``("relax", initial-state key,
    None)``; ``futures`` maps each task handed out to its ``(kind, key)``. With the default runner each initial
    state missing from the cache is grown once, by a "relax" task, before the runs that share it (:func:`_plan`).
    """

    def __init__(self, call: _Call, executor: Executor | None, n_workers: int) -> None:
        self.call = call
        self.n_workers = n_workers
        self.own_pool = None
        self.shared = self.stop_flag = None
        if executor is None:
            self.ceiling = thread_ceiling()
            threads = threads_per_run(self.ceiling, n_workers, n_workers)
            context = multiprocessing.get_context("spawn")
            self.shared = context.RawValue("i", threads)
            self.stop_flag = context.RawValue("i", 0)  # the workers' runs read it before every window
            self.own_pool = ProcessPoolExecutor(max_workers=n_workers, mp_context=context, initializer=init_worker,
                                                initargs=(threads, os.getpid(), self.shared, self.ceiling,
                                                          self.stop_flag))
            executor = self.own_pool
        self.executor = executor
        self.futures: dict = {}
        self.backlog: list[tuple[str, str, Any]] = []
        self.groups: dict[str, list[str]] = {}

    def submit(self, kind: str, key: str, initial: tuple | None = None) -> None:
        call = self.call
        if kind == "relax":
            self.futures[self.executor.submit(relax_initial_state, call.unique[self.groups[key][0]])] = ("relax", key)
            return
        kw = {} if initial is None else {"initial": initial}
        if call.default_runner:
            kw["keep_checkpoint"] = True
        fut = self.executor.submit(call.runner, call.unique[key], checkpoint=call.ckpts[key], progress=False, **kw)
        self.futures[fut] = ("run", key)

    def pump(self) -> None:
        """Hand out the backlog: to the own pool no more tasks than it has workers (a task queued in the pool could
        no longer be withdrawn), to a given executor all; none once stopping."""
        while (self.backlog and not self.call.stopping.signum
               and (self.own_pool is None or len(self.futures) < self.n_workers)):
            kind, key, initial = self.backlog.pop(0)
            try:
                self.submit(kind, key, initial)
            except BrokenProcessPool as exc:  # a worker died: nothing more can run here
                for k in ([key] if kind == "run" else self.groups[key]):
                    self.call.failures[k] = exc
                self.backlog.clear()

    def collect(self, done) -> None:
        """Take in finished tasks: cache packings, keep grown states (then queue their runs), note failures."""
        call = self.call
        # the finished runs are kept before a failed one is looked at
        for fut in sorted(done, key=lambda f: f.cancelled() or f.exception() is not None):
            kind, key = self.futures.pop(fut)
            if fut.cancelled():
                continue
            exc = fut.exception()
            if exc is None and kind == "run":
                call.store(key, fut.result())
                continue
            if exc is None:
                state = fut.result()  # keep it (a later ensemble at another mu reuses it), then run
                try:
                    from .dem import protocol

                    protocol.store_initial_state(call.unique[self.groups[key][0]], state, call.cache.initial)
                except ValueError as err:
                    exc = err
                else:
                    self.backlog.extend(("run", k, state) for k in self.groups[key])
                    continue
            if isinstance(exc, RunInterrupted):  # stopped: its checkpoint, if it began, is kept
                if not call.stopping.signum:  # a worker was signalled (SIGTERM): the ensemble stops
                    call.stopping.request(exc.signum if exc.signum in (signal.SIGINT, signal.SIGTERM)
                                          else signal.SIGTERM)
                continue
            if call.stopping.signum and isinstance(exc, BrokenProcessPool):
                continue  # its workers ended at once (a repeated interrupt)
            for k in ([key] if kind == "run" else self.groups[key]):
                call.failures[k] = exc

    def on_first(self, signum: int) -> None:
        """The first SIGINT/SIGTERM (in the signal handler): only the flag, read by the runs before every window."""
        if self.stop_flag is not None:
            self.stop_flag.value = int(signum)

    def on_repeat(self, signum: int) -> None:
        """A second signal: end the own pool's workers now."""
        self.stop_flag.value = STOP_NOW
        end_workers(self.own_pool)

    def run(self) -> None:
        call = self.call
        with StopRequests(self.on_first, self.on_repeat if self.own_pool is not None else None) as call.stopping:
            try:
                if call.default_runner:
                    first, relax, self.groups, states = _plan(call.missing, call.unique, call.ckpts,
                                                              call.cache.initial)
                    self.backlog += [("relax", ikey, None) for ikey in relax]
                    self.backlog += [("run", key, states.get(ikey)) for key, ikey in first]
                else:
                    self.backlog += [("run", key, None) for key in call.missing]
                self.pump()
                self.wait()
            except BaseException:
                if self.stop_flag is not None:  # the caller fails: its workers stop at their next window
                    self.stop_flag.value = self.stop_flag.value or STOP_FAILED
                for fut in self.futures:
                    fut.cancel()
                raise
            finally:
                if self.own_pool is not None:
                    self.own_pool.shutdown(wait=True, cancel_futures=True)

    def wait(self) -> None:
        """Until every task is done, or a stop leaves a given executor's running tasks behind: collect what
        finishes, hand out the backlog, share the cores left free, show the running runs' steps."""
        call = self.call
        polled = time.monotonic()
        while self.futures:
            if call.stopping.signum and self.own_pool is None:
                # a given executor's running tasks cannot be stopped from here: withdraw the rest, keep what is
                # done, stop waiting
                for fut in list(self.futures):
                    fut.cancel()
                self.collect([f for f in self.futures if f.done()])
                call.left_running = len(self.futures)
                break
            if self.shared is not None:  # fewer tasks than workers: each takes the cores left free
                self.shared.value = threads_per_run(self.ceiling, self.n_workers,
                                                    len(self.futures) + len(self.backlog))
            done, _ = wait(self.futures, timeout=min(_WAKE_S, PROGRESS_POLL_S), return_when=FIRST_COMPLETED)
            if call.bar is not None and (done or time.monotonic() - polled >= PROGRESS_POLL_S):
                polled = time.monotonic()
                running = [call.unique[key] for kind, key in self.futures.values() if kind == "run"]
                call.bar.set_postfix_str(_running_postfix(running, call.cache, call.started), refresh=True)
            self.collect(done)
            self.pump()


#: Seconds between looks of :func:`run` at its stop requests while it waits for an executor.
_WAKE_S = 0.25


def _stop_at_once(signum: int) -> None:
    """A repeated signal during an inline run: stop now (a run in its window still ends the window first)."""
    raise RunInterrupted("stopped at once by a repeated signal", signum)


@dataclasses.dataclass(frozen=True)
class _Outcome:
    """What an ensemble call left in the cache: labels of the failed runs with their errors, and counts."""

    total: int
    cached: int
    checkpointed: int
    not_started: int
    failed: dict
    left_running: int = 0

    def describe(self) -> str:
        parts = [f"{self.cached} of {self.total} assemblies cached"]
        if self.checkpointed:
            parts.append(f"{self.checkpointed} checkpointed (they resume on the next run)")
        if self.left_running:
            parts.append(f"{self.left_running} left running on the executor")
        parts.append(f"{self.not_started} not started")
        if self.failed:
            parts.append(f"{len(self.failed)} failed")
        return ", ".join(parts)


def _outcome(unique: dict, results: dict, failures: dict, cache: Cache, left_running: int = 0) -> _Outcome:
    failed = {}
    for key, exc in failures.items():
        text = str(exc).strip().splitlines()
        p = unique[key]
        failed[f"{assembly_label(p.initial_phi, p.mu, p.seed)} (N={p.n_grains})"] = \
            f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__
    rest = [k for k in unique if k not in results and k not in failures]
    ckpt = sum(cache.checkpoint(k).exists() for k in rest)
    return _Outcome(total=len(unique), cached=sum(k in results for k in unique), checkpointed=ckpt,
                    not_started=len(rest) - ckpt, failed=failed, left_running=left_running)


class EnsembleInterrupted(KeyboardInterrupt):
    """:func:`run` stopped by SIGINT or SIGTERM, with everything it had saved (see the module's Interrupts).

    ``str()`` is one line: ``"interrupted by SIGINT: 3 of 15 assemblies cached, 2 checkpointed (they resume on the
    next run), 10 not started"``. Attributes: ``signum`` (the signal), ``cached``, ``checkpointed``,
    ``not_started``, ``total`` (counts over the call's distinct runs), ``failed`` (label -> error, for runs that
    had failed before the stop).

    Parameters
    ----------
    signum : int
        The signal that stopped the call.
    outcome : _Outcome
        What the call left in the cache (its counts and failed runs).
    """

    def __init__(self, signum: int, outcome: _Outcome) -> None:
        from .dem.interrupts import signal_name

        self.signum = int(signum)
        self.total, self.cached, self.checkpointed = outcome.total, outcome.cached, outcome.checkpointed
        self.not_started, self.failed = outcome.not_started, dict(outcome.failed)
        text = f"interrupted by {signal_name(signum)}: {outcome.describe()}"
        if self.failed:
            text += "; failed: " + "; ".join(f"{k}: {v}" for k, v in self.failed.items())
        super().__init__(text)


class EnsembleError(RuntimeError):
    """Runs of :func:`run` that failed (raised after every other run has ended and been cached).

    ``str()`` is one line naming each failed assembly and its error, then what the call cached; ``failed`` maps
    each label to its error; the first run's exception is the ``__cause__``.

    Parameters
    ----------
    outcome : _Outcome
        What the call left in the cache: its counts and the failed runs (label -> ``"Type: first line"``).
    """

    def __init__(self, outcome: _Outcome) -> None:
        self.failed = dict(outcome.failed)
        self.total, self.cached = outcome.total, outcome.cached
        by_error: dict[str, list[str]] = {}  # runs with the same error (a broken pool's) named once
        for label, error in self.failed.items():
            by_error.setdefault(error, []).append(label)
        runs = "; ".join(f"{', '.join(labels)}: {error}" for error, labels in by_error.items())
        super().__init__(f"{len(self.failed)} of {outcome.total} runs failed: {runs} ({outcome.describe()})")


#: Seconds between looks at the running runs' checkpoints for the progress bar of :func:`run` on an executor.
PROGRESS_POLL_S = 30.0


def _running_postfix(specs: list, cache: Cache, since: float, shown: int = 3) -> str:
    """``"LIS-mu0.1-s0 506,000 steps, ..."``: the runs whose checkpoint was written since ``since`` (running, on a
    worker that shares the cache folder), furthest first, at most ``shown`` of them and how many more."""
    live = [s for s in status(specs, cache) if s.state == "checkpointed" and s.steps is not None
            and s.updated is not None and s.updated >= since]
    live.sort(key=lambda s: -s.steps)
    text = ", ".join(f"{s.label} {s.steps:,} steps" for s in live[:shown])
    return text + (f" (+{len(live) - shown} more)" if len(live) > shown else "")


def _plan(missing: list[str], unique: dict[str, Any], ckpts: dict[str, str], initial_dir: Path):
    """The order in which :func:`run` sends the missing runs to an executor.

    A run with a checkpoint resumes (it needs no initial state). The others are grouped by initial state
    (:func:`quadrons.cache.initial_state_key`: the paper's five frictions of one N, phi0 and seed share one);
    a group whose state is in the caller's cache gets it with each run; for any other group one task relaxes the
    state first (:func:`relax_initial_state`) and its runs are sent when it is back, with it. So a state is relaxed
    once, not once per friction on as many workers at a time (200,000 FIRE iterations each for the paper's DIS),
    and the workers need not share a file system. Relaxations go first (each unblocks several runs), then the
    resumed runs (an interrupted ensemble finishes what it began), then the rest, each in the order of ``specs``.

    Returns
    -------
    first : list of (cache key, initial-state key or None)
        Runs to send at once (with ``states[initial-state key]`` where it is there).
    relax : list of initial-state keys
        States to relax first; ``groups[key]`` are the runs waiting for each.
    groups : dict, initial-state key -> list of cache keys
    states : dict, initial-state key -> the cached state
    """
    from .dem import protocol

    resume = [k for k in missing if Path(ckpts[k]).exists()]
    resumed = set(resume)
    groups: dict[str, list[str]] = {}
    for k in missing:
        if k not in resumed:
            groups.setdefault(initial_state_key(unique[k]), []).append(k)
    states: dict[str, tuple] = {}
    for ikey, members in groups.items():
        state = protocol.cached_initial_state(unique[members[0]], initial_dir)
        if state is not None:
            states[ikey] = state
    relax = [ikey for ikey in groups if ikey not in states]
    first = [(k, None) for k in resume]
    first += [(k, ikey) for ikey, members in groups.items() if ikey in states for k in members]
    position = {k: i for i, k in enumerate(missing)}
    first.sort(key=lambda item: (item[1] is not None, position[item[0]]))
    return first, relax, groups, states


#: Environment variable naming a Dask scheduler (``tcp://host:8786``): :func:`run` then sends missing runs there
#: when no executor is given, so a notebook (and ``make book``) uses the cluster without code changes.
SCHEDULER_ENV = "QUADRONS_SCHEDULER"


def dask_client(address: str, timeout: str = "30s"):
    """A ``distributed.Client`` connected to ``address``; a one-line ValueError if it cannot be reached."""
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover - distributed is in the lock
        raise ValueError("the Dask scheduler needs the 'distributed' package") from None
    try:
        return Client(address, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"cannot reach the Dask scheduler at {address}: {exc}") from None


# ---------------------------------------------------------------------- summary
def summary_table(packings: Iterable[Packing]) -> list[dict[str, Any]]:
    """One row per packing with :data:`SUMMARY_COLUMNS`.

    ``initial_phi``, ``mu``, ``seed`` come from ``metadata["params"]``, ``steps`` and ``wall_s`` from the metadata
    (None where absent); ``phi`` is total disc area / box area; ``z_mean`` and ``rattler_fraction`` are over the
    force-carrying network with rattlers removed iteratively (:func:`quadrons.network.contact_network`); the
    ``initial_*`` columns are the initial state's check and record (:func:`quadrons.dem.protocol.initial_summary`).

    Parameters
    ----------
    packings : iterable of Packing
        The packings (each one's contact network and rattlers are computed here).

    Returns
    -------
    list of dict
        One row per packing, in order.
    """
    from .dem.protocol import initial_summary
    from .network import contact_network

    rows = []
    for p in packings:
        meta = p.metadata or {}
        params = meta.get("params", {}) or {}
        net = contact_network(p)
        rows.append(
            {
                "initial_phi": params.get("initial_phi"),
                "mu": params.get("mu"),
                "seed": params.get("seed"),
                "n_grains": p.n_grains,
                "phi": p.phi,
                "z_mean": net.z_mean,
                "rattler_fraction": net.rattler_fraction,
                "steps": meta.get("steps"),
                "wall_s": meta.get("wall_s"),
                **initial_summary(meta),
            }
        )
    return rows


def write_summary_csv(rows: Iterable[dict[str, Any]] | Iterable[Packing], path: str | os.PathLike) -> Path:
    """Write the summary CSV (header :data:`SUMMARY_COLUMNS`) atomically; accepts rows or packings.

    Floats are written with ``repr`` (shortest exact round trip); missing values as empty fields.

    Parameters
    ----------
    rows : iterable of dict, or iterable of Packing
        Rows as :func:`summary_table` makes them (keys beyond :data:`SUMMARY_COLUMNS` are ignored), or packings
        (when the first item is a Packing), summarised by :func:`summary_table`.
    path : path-like
        The CSV file.

    Returns
    -------
    Path
        ``path``.
    """
    rows = list(rows)
    if rows and isinstance(rows[0], Packing):
        rows = summary_table(rows)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(SUMMARY_COLUMNS), extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in SUMMARY_COLUMNS})
    path = Path(path)
    with atomic_write(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(buf.getvalue())
    return path


