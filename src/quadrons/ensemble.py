"""Runs of the packing protocol over a parameter grid, through a content-addressed cache, on any executor.

Cache
-----
Every run goes through the content-addressed cache of :mod:`quadrons.cache` (its layout, keys and the check of a
cached packing, :func:`~quadrons.cache.check_cached_packing`). A damaged entry (truncated, random bytes, filed
under another key) is renamed ``<name>.bad-<UTC time>`` beside itself (:mod:`quadrons.quarantine`), with a one-line
RuntimeWarning naming it and what is wrong, and recomputed; :func:`status` reports it as ``"damaged"``; a
checkpoint and an initial state likewise.

Executors
---------
``run(specs, executor=None)`` accepts any :class:`concurrent.futures.Executor` (a Dask cluster through
``distributed.Client(address).get_executor()``). With no executor and ``QUADRONS_SCHEDULER`` set, the missing runs
go to that Dask scheduler (:func:`dask_client`); a task lost with a worker is rerun by Dask on another one. Without one, a single missing run (or any number with
``workers=1``) is computed inline and several go to a local :class:`~concurrent.futures.ProcessPoolExecutor`
(spawned processes; ``os.cpu_count()`` workers unless ``workers`` says otherwise; each worker gets
``cpu_count // workers`` numba/OpenMP threads, and when fewer tasks than workers are left, each takes a share of
the cores left free, from its next window: :func:`pool_threads`; ``NUMBA_NUM_THREADS`` in the caller's environment
caps a run's threads). Workers only compute and return the packing; the calling process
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

import contextlib
import csv
import dataclasses
import functools
import io
import math
import multiprocessing
import os
import signal
import sys
import time
import warnings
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

__all__ = [
    "SUMMARY_COLUMNS",
    "check_protocol_params",
    "compute_packing",
    "relax_initial_state",
    "pool_threads",
    "pack",
    "run",
    "summary_table",
    "write_summary_csv",
    "cached_free_cells",
    "RunStatus",
    "EnsembleInterrupted",
    "EnsembleError",
    "status",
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
    """
    from .dem import protocol

    if stop is None and _POOL_STOP is not None:
        stop = _pool_stop
    _not_if_stopping(stop)
    if checkpoint is not None:
        Path(checkpoint).parent.mkdir(parents=True, exist_ok=True)
    more: dict[str, Any] = {"threads": pool_threads} if _POOL_THREADS is not None else {}  # in run()'s own pool
    if stop is not None:
        more["stop"] = stop
    if keep_checkpoint:
        more["keep_checkpoint"] = True
    with _worker_threads():
        return protocol.run_protocol(params, checkpoint=checkpoint, progress=progress, initial_cache=initial_cache,
                                     initial=initial, **more)


def _worker_sigterm(signum: int, frame) -> None:
    """SIGTERM in a worker of :func:`run`'s own pool. While the caller lives (a ``kill`` of the process group, or
    of this worker), only the shared stop flag is set: the ensemble stops as if its caller had been signalled,
    the run saving its checkpoint at the end of its window and returning to the caller. If the caller is gone
    (the kernel's parent-death signal) or asked for it (a repeated interrupt), the worker ends by SIGTERM, after
    the window's checkpoint when a run is in a window (:mod:`quadrons.dem.interrupts`)."""
    stop = _POOL_STOP
    if stop is not None and stop.value != _STOP_NOW and (_POOL_PARENT is None or os.getppid() == _POOL_PARENT):
        if not stop.value:
            stop.value = int(signum)
        return
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    os.kill(os.getpid(), signal.SIGTERM)


def _pool_stop() -> int:
    """In a worker of :func:`run`'s own pool: the signal that stops the ensemble (0: none; see :func:`run`)."""
    return int(_POOL_STOP.value) if _POOL_STOP is not None else 0


def _not_if_stopping(stop: Callable[[], object] | None) -> None:
    """RunInterrupted(started=False) if ``stop`` says the ensemble is stopping: a task handed out, not begun."""
    if stop is None:
        return
    why = stop()
    if why:
        signum = why if isinstance(why, int) and not isinstance(why, bool) and why in (signal.SIGINT,
                                                                                        signal.SIGTERM) else None
        raise RunInterrupted("not started: the ensemble is stopping", signum, started=False)


def relax_initial_state(params) -> tuple:
    """The grown initial state of ``params`` (:func:`quadrons.dem.protocol.initial_state`, not cached where it
    runs: top-level, for process pools and Dask workers). :func:`run` computes it once for all the runs that share
    it (the paper's five frictions of one initial state), keeps it in the caller's cache and hands it to them."""
    from .dem import protocol

    _not_if_stopping(_pool_stop if _POOL_STOP is not None else None)
    with _worker_threads():
        return protocol.initial_state(params)


@contextlib.contextmanager
def _worker_threads():
    """numba's thread count for a task on a Dask worker (:func:`_dask_worker_threads`) or in :func:`run`'s own
    pool (:func:`pool_threads`, at the start), restored afterwards."""
    threads = _dask_worker_threads()
    if threads is None:
        threads = pool_threads()
    if threads is None:
        yield
        return
    import numba

    saved = numba.get_num_threads()  # per calling thread: tasks in a worker's other threads are not affected
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    try:
        yield
    finally:
        numba.set_num_threads(saved)


def _dask_worker_threads() -> int | None:
    """numba threads for a run on a Dask worker, None elsewhere (numba's own setting applies).

    A Dask nanny starts each worker process with ``OMP_NUM_THREADS=1`` (``distributed.nanny.pre-spawn-environ``):
    the convention that a task's compiled code runs on one core, the cluster's cores being shared out as worker
    processes and threads (``dask worker --nworkers K --nthreads 1``). numba ignores that variable and would start
    a thread per core in every worker process (four threads on two cores for two processes); a run on a worker
    therefore uses ``OMP_NUM_THREADS`` threads, unless ``NUMBA_NUM_THREADS`` is set in the worker's environment,
    which then rules as everywhere. The packing is the same bits for any number of threads.
    """
    if "NUMBA_NUM_THREADS" in os.environ or "distributed" not in sys.modules:
        return None
    try:
        from distributed import get_worker

        get_worker()
    except (ImportError, ValueError):  # not inside a Dask task
        return None
    try:
        return max(1, int(os.environ.get("OMP_NUM_THREADS", "")))
    except ValueError:
        return None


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
    n_grains, mu, initial_phi, seed
        See :class:`~quadrons.dem.protocol.ProtocolParams`; further fields go in ``params``.
    cache : bool or path
        False (default): compute directly. True: go through the default cache (:func:`~quadrons.cache.default_cache_dir`); a path:
        through that cache folder.
    checkpoint : path, optional
        Checkpoint file for a direct computation (the cache uses its own).
    progress : bool
        tqdm progress of the run.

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


#: In a worker of :func:`run`'s own process pool: the shared count of numba threads each run may use now (the
#: caller sets it to the cores over the tasks in progress, so the last runs of an ensemble take the cores the
#: finished ones left); None elsewhere.
_POOL_THREADS = None

#: In a worker of :func:`run`'s own pool: the shared stop flag (a RawValue: 0, or the signal that stops the
#: ensemble), read before each window of every run (:func:`compute_packing`); None elsewhere.
_POOL_STOP = None
_POOL_PARENT = None  # the pid of the pool's caller, in such a worker


def pool_threads() -> int | None:
    """The numba threads :func:`run`'s own pool grants each of its runs at this moment (read in its workers by
    :func:`compute_packing` at every window of the protocol); None outside such a pool. The packing is the same
    bits for any number of threads."""
    shared = _POOL_THREADS
    return None if shared is None else max(1, int(shared.value))


def _thread_ceiling() -> int:
    """Most numba threads one run of the own pool may take: the cores, or ``NUMBA_NUM_THREADS`` of the caller's
    environment where it is set (it caps every run, as on Dask workers)."""
    cores = os.cpu_count() or 1
    try:
        return max(1, min(cores, int(os.environ["NUMBA_NUM_THREADS"])))
    except (KeyError, ValueError):
        return cores


def _threads_per_run(ceiling: int, workers: int, tasks: int) -> int:
    """Threads for each of ``tasks`` tasks in progress on a pool of ``workers`` (the ceiling shared out)."""
    return max(1, ceiling // max(1, min(workers, tasks)))


def _init_worker(threads: int, parent: int | None = None, shared=None, ceiling: int | None = None,
                 stop=None) -> None:
    """Process-pool initializer: share the cores between workers (set before numba is imported: ``threads`` each,
    up to ``ceiling`` later as the shared count ``shared`` grows, see :func:`pool_threads`); with the shared stop
    flag ``stop``, ignore SIGINT (a Ctrl-C reaches the whole process group: the caller takes it and stops its runs
    through the flag, see :func:`run`); on Linux, have the kernel send the worker SIGTERM when the pool's parent
    process ``parent`` dies, so a worker whose caller is gone saves its run's checkpoint and ends (see
    :mod:`quadrons.dem.interrupts`) instead of running on, orphaned, to a result nobody receives."""
    global _POOL_THREADS, _POOL_STOP
    os.environ["NUMBA_NUM_THREADS"] = str(max(threads, ceiling or threads))
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(threads)
    _POOL_THREADS = shared
    _POOL_STOP = stop
    if stop is not None:
        global _POOL_PARENT
        _POOL_PARENT = parent
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, _worker_sigterm)
    if parent is not None and sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
        except (OSError, AttributeError):  # no prctl: the worker just outlives a killed parent, as elsewhere
            return
        if os.getppid() != parent:  # the parent died before the request was in place
            os.kill(os.getpid(), signal.SIGTERM)


def _set_aside(path: Path, seen: os.stat_result, cache: Cache, params, reason: object, then: str) -> None:
    """Move the damaged cache entry ``path`` aside and warn in one line: which file, whose, what is wrong, ``then``."""
    from .quarantine import move_aside

    moved = move_aside(path, seen)
    shown = cache.shown(path)
    where = f"moved aside to {moved.name}; " if moved is not None else ""
    label = assembly_label(params.initial_phi, params.mu, params.seed)
    warnings.warn(f"ignoring cache entry {shown} ({label}): {reason}; {where}{then}", RuntimeWarning, stacklevel=3)


def _load_cached(cache: Cache, key: str, params) -> Packing | None:
    """The cached packing of ``params`` (cache key ``key``) in ``cache``, or None if it must be computed.

    A damaged entry (unreadable, or not this run: :func:`check_cached_packing`) is moved aside with a one-line
    RuntimeWarning and recomputed. For a run to compute, its checkpoint is checked here too, in the caller (a
    worker would check it again): one that is unreadable or another run's is moved aside with a warning, so the run
    starts afresh rather than failing (:func:`quadrons.dem.protocol.usable_checkpoint`).
    """
    path = cache.packing(key)
    try:
        seen = path.stat()
    except FileNotFoundError:
        seen = None
    if seen is not None:
        try:
            return check_cached_packing(path, params)
        except DamagedEntry as exc:
            _set_aside(path, seen, cache, params, exc, "recomputing")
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
    started = time.time()
    specs = list(specs)
    for spec in specs:
        check_protocol_params(spec)
    if workers is not None:
        workers = check_int("workers", workers, 1)
    cache = Cache(cache_dir)
    default_runner = runner is None
    if default_runner:  # the cache's grown initial states are shared by the runs of one state at several mu
        runner = functools.partial(compute_packing, initial_cache=str(cache.initial))
    keys = [cache_key(s) for s in specs]
    unique: dict[str, Any] = {}
    for key, spec in zip(keys, specs):
        unique.setdefault(key, spec)

    results: dict[str, Packing] = {}
    for key in unique:
        cached = _load_cached(cache, key, unique[key])
        if cached is not None:
            results[key] = cached
    missing = [k for k in unique if k not in results]

    bar = None
    if progress:
        from .progress import progress_bar

        bar = progress_bar(total=len(unique), initial=len(results), desc="assemblies", unit="run")

    def store(key: str, packing: Packing) -> None:
        target = cache.packing(key)
        target.parent.mkdir(parents=True, exist_ok=True)
        packing.save(target)
        ckpt = cache.checkpoint(key)
        try:
            ckpt.unlink()
        except FileNotFoundError:
            pass
        results[key] = packing
        if bar is not None:
            bar.update(1)

    failures: dict[str, BaseException] = {}  # cache key -> what its run (or its state's relaxation) raised
    stopping = StopRequests()  # replaced below by the one that takes the signals while runs are out
    left_running = 0  # tasks a given executor still runs when this call stops waiting for them
    try:
        if missing:
            cache.checkpoints.mkdir(parents=True, exist_ok=True)
            ckpts = {k: str(cache.checkpoint(k)) for k in missing}
            own_pool = None
            client = None
            address = os.environ.get(SCHEDULER_ENV) if executor is None else None
            if address:
                client = dask_client(address)
                executor = client.get_executor()
            n_workers = min(workers or os.cpu_count() or 1, len(missing))
            if executor is None and n_workers == 1:
                # one run, or one worker: inline, in order (the run's own progress bar only for a single run)
                with StopRequests(on_repeat=_stop_at_once) as stopping:
                    try:
                        for key in missing:
                            if stopping.signum:
                                break
                            kw = {"keep_checkpoint": True, "stop": lambda: stopping.signum} if default_runner else {}
                            try:
                                packing = runner(unique[key], checkpoint=ckpts[key],
                                                 progress=progress and len(missing) == 1, **kw)
                            except RunInterrupted:
                                raise
                            except Exception as exc:  # noqa: BLE001 - the others go on; reported at the end
                                failures[key] = exc
                                continue
                            store(key, packing)
                    except RunInterrupted as exc:  # its checkpoint is saved; a given runner's Ctrl-C too
                        if not stopping.signum:
                            stopping.request(exc.signum or signal.SIGINT)
            else:
                shared = stop_flag = None
                if executor is None:
                    ceiling = _thread_ceiling()
                    threads = _threads_per_run(ceiling, n_workers, n_workers)
                    context = multiprocessing.get_context("spawn")
                    shared = context.RawValue("i", threads)
                    stop_flag = context.RawValue("i", 0)  # the workers' runs read it before every window
                    own_pool = ProcessPoolExecutor(
                        max_workers=n_workers,
                        mp_context=context,
                        initializer=_init_worker,
                        initargs=(threads, os.getpid(), shared, ceiling, stop_flag),
                    )
                    executor = own_pool
                futures: dict = {}  # pending future -> ("run", cache key) or ("relax", initial-state key)
                backlog: list[tuple[str, str, Any]] = []  # ("run", key, state or None) / ("relax", key, None)
                groups: dict[str, list[str]] = {}

                def submit(kind: str, key: str, initial: tuple | None = None) -> None:
                    if kind == "relax":
                        futures[executor.submit(relax_initial_state, unique[groups[key][0]])] = ("relax", key)
                        return
                    kw = {} if initial is None else {"initial": initial}
                    if default_runner:
                        kw["keep_checkpoint"] = True
                    fut = executor.submit(runner, unique[key], checkpoint=ckpts[key], progress=False, **kw)
                    futures[fut] = ("run", key)

                def pump() -> None:
                    """Hand out the backlog: to the own pool no more tasks than it has workers (a task queued in
                    the pool could no longer be withdrawn), to a given executor all; none once stopping."""
                    while backlog and not stopping.signum and (own_pool is None or len(futures) < n_workers):
                        kind, key, initial = backlog.pop(0)
                        try:
                            submit(kind, key, initial)
                        except BrokenProcessPool as exc:  # a worker died: nothing more can run here
                            for k in ([key] if kind == "run" else groups[key]):
                                failures[k] = exc
                            backlog.clear()

                def collect(done) -> None:
                    # the finished runs are kept before a failed one is looked at
                    for fut in sorted(done, key=lambda f: f.cancelled() or f.exception() is not None):
                        kind, key = futures.pop(fut)
                        if fut.cancelled():
                            continue
                        exc = fut.exception()
                        if exc is None and kind == "run":
                            store(key, fut.result())
                            continue
                        if exc is None:
                            state = fut.result()  # keep it (a later ensemble at another mu reuses it), then run
                            try:
                                protocol.store_initial_state(unique[groups[key][0]], state, cache.initial)
                            except ValueError as err:
                                exc = err
                            else:
                                backlog.extend(("run", k, state) for k in groups[key])
                                continue
                        if isinstance(exc, RunInterrupted):  # stopped: its checkpoint, if it began, is kept
                            if not stopping.signum:  # a worker was signalled (SIGTERM): the ensemble stops
                                stopping.request(exc.signum if exc.signum in (signal.SIGINT, signal.SIGTERM)
                                                 else signal.SIGTERM)
                            continue
                        if stopping.signum and isinstance(exc, BrokenProcessPool):
                            continue  # its workers ended at once (a repeated interrupt)
                        for k in ([key] if kind == "run" else groups[key]):
                            failures[k] = exc

                def on_first(signum: int) -> None:  # in the signal handler: only the flag
                    if stop_flag is not None:
                        stop_flag.value = int(signum)

                def on_repeat(signum: int) -> None:  # a second signal: end the workers now
                    stop_flag.value = _STOP_NOW
                    _end_workers(own_pool)

                with StopRequests(on_first, on_repeat if own_pool is not None else None) as stopping:
                    try:
                        if default_runner:
                            from .dem import protocol

                            first, relax, groups, states = _plan(missing, unique, ckpts, cache.initial)
                            backlog += [("relax", ikey, None) for ikey in relax]
                            backlog += [("run", key, states.get(ikey)) for key, ikey in first]
                        else:
                            backlog += [("run", key, None) for key in missing]
                        pump()
                        polled = time.monotonic()
                        while futures:
                            if stopping.signum and own_pool is None:
                                # a given executor's running tasks cannot be stopped from here: withdraw the
                                # rest, keep what is done, stop waiting
                                for fut in list(futures):
                                    fut.cancel()
                                collect([f for f in futures if f.done()])
                                left_running = len(futures)
                                break
                            if shared is not None:  # fewer tasks than workers: each takes the cores left free
                                shared.value = _threads_per_run(ceiling, n_workers, len(futures) + len(backlog))
                            done, _ = wait(futures, timeout=min(_WAKE_S, PROGRESS_POLL_S),
                                           return_when=FIRST_COMPLETED)
                            if bar is not None and (done or time.monotonic() - polled >= PROGRESS_POLL_S):
                                polled = time.monotonic()
                                running = [unique[key] for kind, key in futures.values() if kind == "run"]
                                bar.set_postfix_str(_running_postfix(running, cache, started), refresh=True)
                            collect(done)
                            pump()
                    except BaseException:
                        if stop_flag is not None:  # the caller fails: its workers stop at their next window
                            stop_flag.value = stop_flag.value or _STOP_FAILED
                        for fut in futures:
                            fut.cancel()
                        raise
                    finally:
                        if own_pool is not None:
                            own_pool.shutdown(wait=True, cancel_futures=True)
                        if client is not None:
                            client.close()
    finally:
        if bar is not None:
            bar.close()
    if stopping.signum:
        raise EnsembleInterrupted(stopping.signum, _outcome(unique, results, failures, cache, left_running))
    if failures:
        raise EnsembleError(_outcome(unique, results, failures, cache)) from next(iter(failures.values()))
    return [results[k] for k in keys]


#: Seconds between looks of :func:`run` at its stop requests while it waits for an executor.
_WAKE_S = 0.25

#: The stop flag's value when the caller of a pool fails (not a signal): its workers stop at their next window.
_STOP_FAILED = -2
#: The stop flag's value after a repeated interrupt: a worker that gets SIGTERM then ends (:func:`_worker_sigterm`).
_STOP_NOW = -1


def _stop_at_once(signum: int) -> None:
    """A repeated signal during an inline run: stop now (a run in its window still ends the window first)."""
    raise RunInterrupted("stopped at once by a repeated signal", signum)


def _end_workers(pool) -> None:
    """SIGTERM to each worker process of ``pool`` (from a signal handler): each running run saves its checkpoint
    at the end of its window and the worker ends (see :mod:`quadrons.dem.interrupts`)."""
    try:
        procs = list((getattr(pool, "_processes", None) or {}).values())
    except RuntimeError:  # the pool changed its workers meanwhile
        return
    for proc in procs:
        try:
            os.kill(proc.pid, signal.SIGTERM)
        except (ProcessLookupError, TypeError, AttributeError):
            pass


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


@dataclasses.dataclass(frozen=True)
class RunStatus:
    """Where one assembly of an ensemble stands in the cache (:func:`status`).

    Attributes
    ----------
    params : ProtocolParams
    state : str
        ``"done"`` (its packing is cached), ``"checkpointed"`` (a run has started and left a checkpoint: it runs
        now, or resumes from there next time), ``"damaged"`` (its cached packing, or its checkpoint, cannot be
        used: unreadable, or another run's; ``problem`` says why; the next ensemble moves it aside and recomputes)
        or ``"not started"``.
    steps : int or None
        Steps run (at the last checkpoint, for a checkpointed run).
    wall_s, cpu_s : float or None
        Wall-clock and CPU seconds so far (summed over resumes; see
        :func:`quadrons.dem.protocol.run_protocol`).
    converged : bool or None
        For a finished run: whether it met the tolerances (else it stopped at ``max_steps``).
    convergence : dict or None
        The last window's ``position_fluctuation``, ``force_fluctuation``, ``stress_error`` (the three figures
        the protocol compares with ``tol_position``, ``tol_force``, ``tol_stress``).
    updated : float or None
        When the packing or checkpoint was written (seconds since the epoch).
    problem : str or None
        For a damaged entry: which file (``packing`` or ``checkpoint``) and what is wrong with it.
    path : pathlib.Path or None
        The packing or checkpoint file reported on (None when not started).
    initial : dict or None
        The initial state's check and record (:func:`quadrons.dem.protocol.initial_summary`: ``initial_min_gap``
        in D0, ``initial_contact_pressure``, ``initial_sweeps``, ``initial_pressure_z``), from the packing, the
        checkpoint, or, for a run not started, the cached initial state when there is one; None if unknown.
    """

    params: Any
    state: str
    steps: int | None = None
    wall_s: float | None = None
    cpu_s: float | None = None
    converged: bool | None = None
    convergence: dict | None = None
    updated: float | None = None
    problem: str | None = None
    path: Path | None = None
    initial: dict | None = None

    @property
    def label(self) -> str:
        """``"LIS-mu0.01-s0"``: initial state, friction and seed."""
        return assembly_label(self.params.initial_phi, self.params.mu, self.params.seed)

    def ratios(self) -> dict[str, float]:
        """Each convergence figure over its tolerance (all below 1: converged); empty without figures."""
        c = self.convergence or {}
        p = self.params
        out = {}
        for name, tol in (("position_fluctuation", p.tol_position), ("force_fluctuation", p.tol_force),
                          ("stress_error", p.tol_stress)):
            if isinstance(c.get(name), (int, float)):
                out[name] = float(c[name]) / float(tol)
        return out


def status(specs: Iterable[Any], cache_dir: str | os.PathLike | None = None) -> list[RunStatus]:
    """Where each run of ``specs`` stands: done, checkpointed (with its step and convergence figures), damaged, or
    not started. Reads the cache; computes nothing, moves nothing.

    What is reported as done is checked: the packing is opened as :func:`run` would use it
    (:func:`check_cached_packing`: a readable ``.npz`` with a packing's arrays, every member's checksum, and metadata
    whose parameters and model version give its key; no tessellation). A checkpoint is read whole and checked
    against the run's parameters likewise (:func:`quadrons.dem.protocol.usable_checkpoint` would accept it). An
    entry that fails is ``"damaged"``, with the reason in ``problem``.

    Parameters
    ----------
    specs : iterable of ProtocolParams
    cache_dir : path, optional
        The cache (default :func:`~quadrons.cache.default_cache_dir`).

    Returns
    -------
    list of RunStatus
        In the order of ``specs``.
    """
    from .dem.protocol import ProtocolParams, initial_summary, read_checkpoint, read_initial_state

    cache = Cache(cache_dir)

    def cached_initial(spec):
        path = cache.initial_state(spec)
        if not path.is_file():
            return None
        try:
            return initial_summary({"initial_state": read_initial_state(path)[3]})
        except ValueError:  # damaged: the next run moves it aside and grows the state again
            return None

    out = []
    for spec in specs:
        if not isinstance(spec, ProtocolParams):
            raise TypeError(f"specs must be ProtocolParams; got {type(spec).__name__}")
        done, ckpt = cache.packing(spec), cache.checkpoint(spec)
        if done.is_file():
            updated = done.stat().st_mtime
            try:
                meta = check_cached_packing(done, spec).metadata
            except DamagedEntry as exc:
                out.append(RunStatus(spec, "damaged", updated=updated, problem=f"packing: {exc}", path=done))
                continue
            out.append(RunStatus(spec, "done", steps=meta.get("steps"), wall_s=meta.get("wall_s"),
                                 cpu_s=meta.get("cpu_s"), converged=meta.get("converged"),
                                 convergence=meta.get("convergence"), updated=updated, path=done,
                                 initial=initial_summary(meta)))
        elif ckpt.is_file():
            updated = ckpt.stat().st_mtime
            try:
                sim, meta = read_checkpoint(ckpt, spec)
            except ValueError as exc:
                reason = str(exc)
                reason = reason[3:] if reason.startswith("is ") else reason
                out.append(RunStatus(spec, "damaged", updated=updated, problem=f"checkpoint: {reason}", path=ckpt))
                continue
            out.append(RunStatus(spec, "checkpointed", steps=int(sim.step), wall_s=meta.get("wall_s"),
                                 cpu_s=meta.get("cpu_s"), convergence=meta.get("convergence"),
                                 updated=updated, path=ckpt, initial=initial_summary(meta)))
        else:
            out.append(RunStatus(spec, "not started", initial=cached_initial(spec)))
    return out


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


