"""Runs of the packing protocol over a parameter grid, through a content-addressed cache, on any executor.

Cache
-----
One assembly is identified by its :class:`~quadrons.dem.protocol.ProtocolParams` and the engine's
:data:`~quadrons.dem.protocol.DEM_MODEL_VERSION`: the key is the SHA-256 of the canonical JSON (sorted keys, no
spaces) of ``{"model_version": ..., "params": params.to_dict()}``, with every field cast to its declared type (so
``mu=10`` and ``mu=10.0`` are one run). Layout::

    <cache>/packings/<key>.npz       the packing (DESIGN.md's .npz), written atomically: complete or absent
    <cache>/checkpoints/<key>.ckpt   the run's checkpoint while it runs (deleted once the packing is cached)
    <cache>/initial/<key>.npz        a relaxed initial state, shared by the runs of one N, phi0 and seed at every mu
                                     (key: :func:`quadrons.dem.protocol.initial_state_key`), written atomically
    <cache>/fcm/<key>.npz            an ensemble of free cells, radii and angles (:func:`cached_free_cells`; key: the
                                     SHA-256 of the canonical free-cell parameters + ``FCM_MODEL_VERSION``)

The cache folder is, in order: the ``cache_dir`` argument; the ``QUADRONS_CACHE`` environment variable;
``data/cache`` in the source checkout when the package is imported from one (``<repo>/src/quadrons`` next to
``<repo>/pyproject.toml``, the editable install of this project), so notebooks executed from any folder share it;
otherwise ``data/cache`` under the current working directory.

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
missing from the cache is relaxed once, by one task, before the runs that share it (the frictions of one N, phi0
and seed), and goes into the caller's ``initial/`` with the packings; each fresh run gets its state with the task,
runs that left a checkpoint resume first (:func:`_plan`). A resumed run reads its checkpoint where it runs: to
resume on a cluster, the workers must see the caller's cache folder (a shared file system).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import functools
import hashlib
import io
import json
import math
import multiprocessing
import os
import sys
import time
import warnings
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from .atomic import atomic_write
from .packing import Packing

__all__ = [
    "SUMMARY_COLUMNS",
    "cache_key",
    "cached_packing_path",
    "canonical_params",
    "check_protocol_params",
    "default_cache_dir",
    "packing_path",
    "checkpoint_path",
    "compute_packing",
    "relax_initial_state",
    "pool_threads",
    "pack",
    "run",
    "summary_table",
    "write_summary_csv",
    "fcm_params",
    "fcm_cache_key",
    "fcm_path",
    "cached_free_cells",
    "RunStatus",
    "status",
]

#: Columns of the ensemble summary CSV.
SUMMARY_COLUMNS = ("initial_phi", "mu", "seed", "n_grains", "phi", "z_mean", "rattler_fraction", "steps", "wall_s")


# ---------------------------------------------------------------------- parameters
def _field_kind(f: dataclasses.Field) -> str | None:
    t = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")
    t = t.replace(" ", "")
    if t in ("int",):
        return "int"
    if t in ("float",):
        return "float"
    return None


def canonical_params(params) -> dict[str, Any]:
    """``params.to_dict()`` with int and float fields cast to their declared types (numpy scalars too)."""
    d = params.to_dict()
    for f in dataclasses.fields(params):
        if f.name not in d:
            continue
        kind = _field_kind(f)
        v = d[f.name]
        if kind == "int" and not isinstance(v, bool) and float(v) == int(v):
            d[f.name] = int(v)
        elif kind == "float" and not isinstance(v, bool):
            d[f.name] = float(v)
    return d


def cache_key(params, model_version: str | None = None) -> str:
    """SHA-256 hex digest naming one assembly: canonical parameters + DEM model version."""
    if model_version is None:
        from .dem.protocol import DEM_MODEL_VERSION as model_version
    doc = {"model_version": str(model_version), "params": canonical_params(params)}
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _check_int(name: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool):
        raise ValueError(f"{name} must be an integer; got {value!r}")
    try:
        ok = float(value) == int(value)
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ValueError(f"{name} must be an integer; got {value!r}")
    if int(value) < minimum:
        raise ValueError(f"{name} must be >= {minimum}; got {value!r}")
    return int(value)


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


# ---------------------------------------------------------------------- cache layout
def _repo_root() -> Path | None:
    here = Path(__file__).resolve()
    if here.parent.parent.name == "src":
        root = here.parents[2]
        if (root / "pyproject.toml").is_file():
            return root
    return None


def cached_packing_path(params, cache_dir: str | os.PathLike | None = None) -> Path:
    """Where the cache keeps (or would keep) the packing of ``params``: ``<cache>/packings/<key>.npz``."""
    return _cache_dir(cache_dir) / "packings" / f"{cache_key(params)}.npz"


def default_cache_dir() -> Path:
    """``$QUADRONS_CACHE``, else ``<repo>/data/cache`` from a source checkout, else ``./data/cache``."""
    env = os.environ.get("QUADRONS_CACHE")
    if env:
        return Path(env).expanduser()
    root = _repo_root()
    return (root if root is not None else Path.cwd()) / "data" / "cache"


def _cache_dir(cache_dir: str | os.PathLike | None) -> Path:
    return Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()


def packing_path(params, cache_dir: str | os.PathLike | None = None) -> Path:
    """Where the cache keeps the packing of ``params``."""
    return _cache_dir(cache_dir) / "packings" / f"{cache_key(params)}.npz"


def checkpoint_path(params, cache_dir: str | os.PathLike | None = None) -> Path:
    """Where the run of ``params`` keeps its checkpoint."""
    return _cache_dir(cache_dir) / "checkpoints" / f"{cache_key(params)}.ckpt"


# ---------------------------------------------------------------------- running
def compute_packing(params, checkpoint: str | os.PathLike | None = None, progress: bool = False,
                    initial_cache: str | os.PathLike | None = None, initial: tuple | None = None) -> Packing:
    """Run the protocol for one assembly (top-level, so it pickles to process pools and Dask workers).

    ``quadrons.dem.protocol.run_protocol`` is looked up at call time. ``initial_cache``: a folder of relaxed
    initial states, shared by the runs that differ only in friction; ``initial``: the relaxed initial state itself
    (:func:`run` hands each fresh run the state it relaxed once, see :func:`relax_initial_state`).
    """
    from .dem import protocol

    if checkpoint is not None:
        Path(checkpoint).parent.mkdir(parents=True, exist_ok=True)
    more = {"threads": pool_threads} if _POOL_THREADS is not None else {}  # in run()'s own pool
    with _worker_threads():
        return protocol.run_protocol(params, checkpoint=checkpoint, progress=progress, initial_cache=initial_cache,
                                     initial=initial, **more)


def relax_initial_state(params) -> tuple:
    """The relaxed initial state of ``params`` (:func:`quadrons.dem.protocol.initial_state`, not cached where it
    runs: top-level, for process pools and Dask workers). :func:`run` computes it once for all the runs that share
    it (the paper's five frictions of one initial state), keeps it in the caller's cache and hands it to them."""
    from .dem import protocol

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
        False (default): compute directly. True: go through the default cache (:func:`default_cache_dir`); a path:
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


def _init_worker(threads: int, parent: int | None = None, shared=None, ceiling: int | None = None) -> None:
    """Process-pool initializer: share the cores between workers (set before numba is imported: ``threads`` each,
    up to ``ceiling`` later as the shared count ``shared`` grows, see :func:`pool_threads`); on Linux, have the
    kernel send the worker SIGTERM when the pool's parent process ``parent`` dies, so a worker whose caller is
    gone saves its run's checkpoint and ends (see :mod:`quadrons.dem._interrupts`) instead of running on, orphaned,
    to a result nobody receives."""
    global _POOL_THREADS
    os.environ["NUMBA_NUM_THREADS"] = str(max(threads, ceiling or threads))
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(threads)
    _POOL_THREADS = shared
    if parent is not None and sys.platform.startswith("linux"):
        import ctypes
        import signal

        PR_SET_PDEATHSIG = 1
        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
        except (OSError, AttributeError):  # no prctl: the worker just outlives a killed parent, as elsewhere
            return
        if os.getppid() != parent:  # the parent died before the request was in place
            os.kill(os.getpid(), signal.SIGTERM)


def _load_cached(path: Path) -> Packing | None:
    if not path.is_file():
        return None
    try:
        return Packing.load(path)
    except ValueError as exc:  # should not happen with atomic writes; recompute rather than fail
        warnings.warn(f"ignoring unreadable cache entry ({exc}); recomputing", RuntimeWarning, stacklevel=3)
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
        Cache folder (default :func:`default_cache_dir`).
    progress : bool
        A tqdm bar over runs (and, for a single inline run, the run's own bar).
    workers : int, optional
        Size of the default process pool.
    runner : callable, optional
        ``runner(params, checkpoint=..., progress=...) -> Packing``; default :func:`compute_packing`, with the
        cache's ``initial/`` folder of relaxed initial states (one per N, phi0, seed, shared by every mu); on an
        executor it is also handed each fresh run's state, relaxed once per state by :func:`relax_initial_state`
        (a given ``runner`` gets all the missing runs at once, in order, and relaxes what it needs itself). Must
        be a top-level function for process pools.

    Returns
    -------
    list of Packing
        In the order of ``specs``.
    """
    started = time.time()
    specs = list(specs)
    for spec in specs:
        check_protocol_params(spec)
    if workers is not None:
        workers = _check_int("workers", workers, 1)
    root = _cache_dir(cache_dir)
    default_runner = runner is None
    if default_runner:  # the cache's relaxed initial states are shared by the runs of one state at several mu
        runner = functools.partial(compute_packing, initial_cache=str(root / "initial"))
    keys = [cache_key(s) for s in specs]
    unique: dict[str, Any] = {}
    for key, spec in zip(keys, specs):
        unique.setdefault(key, spec)

    results: dict[str, Packing] = {}
    for key in unique:
        cached = _load_cached(root / "packings" / f"{key}.npz")
        if cached is not None:
            results[key] = cached
    missing = [k for k in unique if k not in results]

    bar = None
    if progress:
        from .progress import progress_bar

        bar = progress_bar(total=len(unique), initial=len(results), desc="assemblies", unit="run")

    def store(key: str, packing: Packing) -> None:
        target = root / "packings" / f"{key}.npz"
        target.parent.mkdir(parents=True, exist_ok=True)
        packing.save(target)
        ckpt = root / "checkpoints" / f"{key}.ckpt"
        try:
            ckpt.unlink()
        except FileNotFoundError:
            pass
        results[key] = packing
        if bar is not None:
            bar.update(1)

    try:
        if missing:
            (root / "checkpoints").mkdir(parents=True, exist_ok=True)
            ckpts = {k: str(root / "checkpoints" / f"{k}.ckpt") for k in missing}
            own_pool = None
            client = None
            address = os.environ.get(SCHEDULER_ENV) if executor is None else None
            if address:
                client = dask_client(address)
                executor = client.get_executor()
            n_workers = min(workers or os.cpu_count() or 1, len(missing))
            if executor is None and n_workers == 1:
                # one run, or one worker: inline, in order (the run's own progress bar only for a single run)
                for key in missing:
                    store(key, runner(unique[key], checkpoint=ckpts[key], progress=progress and len(missing) == 1))
            else:
                shared = None
                if executor is None:
                    ceiling = _thread_ceiling()
                    threads = _threads_per_run(ceiling, n_workers, n_workers)
                    context = multiprocessing.get_context("spawn")
                    shared = context.RawValue("i", threads)
                    own_pool = ProcessPoolExecutor(
                        max_workers=n_workers,
                        mp_context=context,
                        initializer=_init_worker,
                        initargs=(threads, os.getpid(), shared, ceiling),
                    )
                    executor = own_pool
                futures: dict = {}  # pending future -> ("run", cache key) or ("relax", initial-state key)

                def submit(key: str, initial: tuple | None = None) -> None:
                    kw = {} if initial is None else {"initial": initial}
                    fut = executor.submit(runner, unique[key], checkpoint=ckpts[key], progress=False, **kw)
                    futures[fut] = ("run", key)

                try:
                    if default_runner:
                        from .dem import protocol

                        first, relax, groups, states = _plan(missing, unique, ckpts, root / "initial")
                        for ikey in relax:
                            futures[executor.submit(relax_initial_state, unique[groups[ikey][0]])] = ("relax", ikey)
                        for key, ikey in first:
                            submit(key, states.get(ikey))
                    else:
                        for key in missing:
                            submit(key)
                    while futures:
                        if shared is not None:  # fewer tasks than workers: each takes the cores left free
                            shared.value = _threads_per_run(ceiling, n_workers, len(futures))
                        done, _ = wait(futures, timeout=PROGRESS_POLL_S if bar is not None else None,
                                       return_when=FIRST_COMPLETED)
                        if bar is not None:
                            running = [unique[key] for kind, key in futures.values() if kind == "run"]
                            bar.set_postfix_str(_running_postfix(running, root, started), refresh=True)
                        # the finished runs are kept before a failed one raises
                        for fut in sorted(done, key=lambda f: f.exception() is not None):
                            kind, key = futures.pop(fut)
                            if kind == "run":
                                store(key, fut.result())
                                continue
                            state = fut.result()  # keep it (a later ensemble at another mu reuses it), then run
                            protocol.store_initial_state(unique[groups[key][0]], state, root / "initial")
                            for k in groups[key]:
                                submit(k, state)
                except BaseException:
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
    return [results[k] for k in keys]


#: Seconds between looks at the running runs' checkpoints for the progress bar of :func:`run` on an executor.
PROGRESS_POLL_S = 30.0


def _running_postfix(specs: list, root: Path, since: float, shown: int = 3) -> str:
    """``"LIS-mu0.1-s0 506,000 steps, ..."``: the runs whose checkpoint was written since ``since`` (running, on a
    worker that shares the cache folder), furthest first, at most ``shown`` of them and how many more."""
    live = [s for s in status(specs, root) if s.state == "checkpointed" and s.steps is not None
            and s.updated is not None and s.updated >= since]
    live.sort(key=lambda s: -s.steps)
    text = ", ".join(f"{s.label} {s.steps:,} steps" for s in live[:shown])
    return text + (f" (+{len(live) - shown} more)" if len(live) > shown else "")


def _plan(missing: list[str], unique: dict[str, Any], ckpts: dict[str, str], initial_dir: Path):
    """The order in which :func:`run` sends the missing runs to an executor.

    A run with a checkpoint resumes (it needs no initial state). The others are grouped by initial state
    (:func:`quadrons.dem.protocol.initial_state_key`: the paper's five frictions of one N, phi0 and seed share one);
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
            groups.setdefault(protocol.initial_state_key(unique[k]), []).append(k)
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
        now, or resumes from there next time) or ``"not started"``.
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
    """

    params: Any
    state: str
    steps: int | None = None
    wall_s: float | None = None
    cpu_s: float | None = None
    converged: bool | None = None
    convergence: dict | None = None
    updated: float | None = None

    @property
    def label(self) -> str:
        """``"LIS-mu0.01-s0"``: initial state, friction and seed."""
        from .digest import _assembly_key, _state

        return _assembly_key(_state(self.params.initial_phi), float(self.params.mu), int(self.params.seed))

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


def _npz_members(path: Path, *names: str) -> list:
    """Some arrays of an .npz (a zip: only those members are read); None for a missing one."""
    import numpy as np

    with np.load(path, allow_pickle=False) as z:
        return [z[name] if name in z.files else None for name in names]


def status(specs: Iterable[Any], cache_dir: str | os.PathLike | None = None) -> list[RunStatus]:
    """Where each run of ``specs`` stands: done, checkpointed (with its step and convergence figures), or not
    started. Reads only the metadata of the cached packings and checkpoints; computes nothing.

    Parameters
    ----------
    specs : iterable of ProtocolParams
    cache_dir : path, optional
        The cache (default :func:`default_cache_dir`).

    Returns
    -------
    list of RunStatus
        In the order of ``specs``. A file that cannot be read (being replaced, foreign) gives ``state`` with
        ``steps`` None.
    """
    from .dem.protocol import ProtocolParams

    out = []
    for spec in specs:
        if not isinstance(spec, ProtocolParams):
            raise TypeError(f"specs must be ProtocolParams; got {type(spec).__name__}")
        done, ckpt = cached_packing_path(spec, cache_dir), checkpoint_path(spec, cache_dir)
        if done.is_file():
            try:
                meta = json.loads(str(_npz_members(done, "metadata")[0]))
            except Exception:  # noqa: BLE001 - report what can be read
                meta = {}
            out.append(RunStatus(spec, "done", steps=meta.get("steps"), wall_s=meta.get("wall_s"),
                                 cpu_s=meta.get("cpu_s"), converged=meta.get("converged"),
                                 convergence=meta.get("convergence"), updated=done.stat().st_mtime))
        elif ckpt.is_file():
            try:
                raw, step = _npz_members(ckpt, "meta", "step")
                meta, steps = json.loads(str(raw)), int(step)
            except Exception:  # noqa: BLE001
                meta, steps = {}, None
            out.append(RunStatus(spec, "checkpointed", steps=steps, wall_s=meta.get("wall_s"),
                                 cpu_s=meta.get("cpu_s"), convergence=meta.get("convergence"),
                                 updated=ckpt.stat().st_mtime))
        else:
            out.append(RunStatus(spec, "not started"))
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
    force-carrying network with rattlers removed iteratively (:func:`quadrons.network.contact_network`).
    """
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


# ---------------------------------------------------------------------- free cells
#: Arrays of a cached :class:`~quadrons.freecell.FreeCells` (all float64, stored bit for bit).
#: What the free-cell cache stores: radii and angles; the areas and residuals are recomputed on reading by the
#: generating kernel (:func:`quadrons.freecell.cell_areas`), bit for bit, which halves the cache.
_FCM_ARRAYS = ("radii", "angles")


def fcm_params(order: int, n_cells: int, seed: int = 0, sigma: float | None = None, median: float = 1.0,
               angles: str = "simplex", solved: str = "consecutive") -> dict[str, Any]:
    """The canonical parameters naming one free-cell ensemble (the arguments of
    :func:`quadrons.freecell.free_cells` that change its cells), checked and cast to their types.

    ``vertex`` is not among them (both vertex choices' areas are stored; it only selects
    :attr:`~quadrons.freecell.FreeCells.v`), nor are ``max_attempts`` and ``progress`` (they change whether a
    request succeeds, not the cells it gives).

    Returns
    -------
    dict
        order, n_cells, seed (int), sigma, median (float), angles, solved (str).

    Raises
    ------
    ValueError
        A value :func:`~quadrons.freecell.free_cells` would refuse (one line naming it).
    """
    from .freecell import ANGLE_SCHEMES, SOLVED_SCHEMES
    from .sizes import DEFAULT_SIGMA

    sigma = DEFAULT_SIGMA if sigma is None else sigma
    out = {
        "order": _check_int("order (the cell order e)", order, 3),
        "n_cells": _check_int("n_cells", n_cells, 1),
        "seed": _check_int("seed", seed, 0),
    }
    for name, value, positive in (("sigma", sigma, False), ("median", median, True)):
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a number; got {value!r}") from None
        if isinstance(value, bool) or not math.isfinite(x) or x < 0 or (positive and x == 0):
            raise ValueError(f"{name} must be finite and {'> 0' if positive else '>= 0'}; got {value!r}")
        out[name] = x
    for name, value, allowed in (("angles", angles, ANGLE_SCHEMES), ("solved", solved, SOLVED_SCHEMES)):
        if value not in allowed:
            raise ValueError(f"{name} must be one of {', '.join(allowed)}; got {value!r}")
        out[name] = str(value)
    return out


def fcm_cache_key(params: dict[str, Any], model_version: str | None = None) -> str:
    """SHA-256 hex digest naming one free-cell ensemble: :func:`fcm_params` + the FCM model version
    (default :data:`quadrons.freecell.FCM_MODEL_VERSION`)."""
    if model_version is None:
        from .freecell import FCM_MODEL_VERSION as model_version
    doc = {"model_version": str(model_version), "params": fcm_params(**params)}
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _split_fcm_kwargs(order, n_cells, seed, kwargs) -> tuple[dict[str, Any], dict[str, Any]]:
    extra = dict(kwargs)
    unknown = set(extra) - {"sigma", "median", "angles", "solved", "vertex", "max_attempts", "progress"}
    if unknown:
        raise ValueError(f"unknown free-cell parameter(s): {', '.join(sorted(unknown))}")
    key_args = {k: extra.pop(k) for k in ("sigma", "median", "angles", "solved") if k in extra}
    return fcm_params(order, n_cells, seed, **key_args), extra


def fcm_path(order: int, n_cells: int, seed: int = 0, cache_dir: str | os.PathLike | None = None,
             **kwargs: Any) -> Path:
    """Where the cache keeps the free cells of these arguments (those of :func:`cached_free_cells`)."""
    params, _ = _split_fcm_kwargs(order, n_cells, seed, kwargs)
    return _cache_dir(cache_dir) / "fcm" / f"{fcm_cache_key(params)}.npz"


def _save_free_cells(fc, params: dict[str, Any], path: Path) -> None:
    from .freecell import FCM_MODEL_VERSION
    import numpy as np

    meta = {"model_version": FCM_MODEL_VERSION, "params": params, "order": int(fc.order),
            "n_attempts": int(fc.n_attempts), "rejected": {k: int(v) for k, v in fc.rejected.items()},
            "mean_grain_area": float(fc.mean_grain_area)}
    arrays = {name: np.ascontiguousarray(getattr(fc, name), dtype=np.float64) for name in _FCM_ARRAYS}
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path, "wb") as fh:
        np.savez(fh, metadata=np.array(json.dumps(meta, sort_keys=True, allow_nan=False)), **arrays)


def _load_free_cells(path: Path, params: dict[str, Any], vertex: str):
    """The cached FreeCells at ``path`` with ``vertex`` selected, or None if absent or unreadable."""
    import numpy as np

    from .freecell import FCM_MODEL_VERSION, FreeCells

    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["metadata"][()]))
            arrays = {name: np.array(data[name]) for name in _FCM_ARRAYS}
        if meta.get("model_version") != FCM_MODEL_VERSION or meta.get("params") != params:
            raise ValueError("its parameters or model version do not match its key")
        n, e = arrays["radii"].shape
        if e != params["order"] or n != params["n_cells"]:
            raise ValueError(f"it holds {n} cells of order {e}")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        warnings.warn(f"ignoring unreadable free-cell cache entry {path.name} ({exc}); recomputing",
                      RuntimeWarning, stacklevel=3)
        return None
    from .freecell import cell_areas

    arrays["area_centre"], arrays["area_centroid"], arrays["closure_residual"] = cell_areas(
        arrays["radii"], arrays["angles"])
    for a in arrays.values():
        a.setflags(write=False)
    return FreeCells(order=int(meta["order"]), n_attempts=int(meta["n_attempts"]),
                     rejected={k: int(v) for k, v in meta["rejected"].items()}, vertex=vertex,
                     mean_grain_area=float(meta["mean_grain_area"]), parameters={**params, "vertex": vertex},
                     **arrays)


def cached_free_cells(order: int, n_cells: int, seed: int = 0, cache_dir: str | os.PathLike | None = None,
                      **kwargs: Any):
    """:func:`quadrons.freecell.free_cells` through the content-addressed cache.

    The ensemble is stored as ``<cache>/fcm/<key>.npz`` (:func:`fcm_path`; ``key`` from :func:`fcm_params` and
    :data:`~quadrons.freecell.FCM_MODEL_VERSION`), written atomically: the arrays ``radii`` and ``angles``
    (float64) and ``metadata`` (a JSON string: model version, parameters, attempts, rejections by reason, the mean
    grain area). Reading recomputes ``area_centre``, ``area_centroid`` and ``closure_residual`` with the kernel that
    made them (:func:`quadrons.freecell.cell_areas`), bit for bit, so the cache holds half the bytes. A second call
    with the same parameters reads the file; one with another ``vertex`` reads the same file (both vertices' areas
    are recomputed). An unreadable entry is recomputed, with a warning.

    Parameters
    ----------
    order, n_cells, seed
        As in :func:`~quadrons.freecell.free_cells`.
    cache_dir : path, optional
        Cache folder (default :func:`default_cache_dir`).
    **kwargs
        The other arguments of :func:`~quadrons.freecell.free_cells`: ``sigma``, ``median``, ``angles``,
        ``solved`` (part of the key), ``vertex``, ``max_attempts``, ``progress`` (not part of it).

    Returns
    -------
    quadrons.freecell.FreeCells
        Equal, array for array, to what ``free_cells(order, n_cells, seed, **kwargs)`` returns.
    """
    from . import freecell

    params, extra = _split_fcm_kwargs(order, n_cells, seed, kwargs)
    vertex = extra.pop("vertex", "centre")
    if vertex not in freecell.VERTICES:
        raise ValueError(f"vertex must be one of {', '.join(freecell.VERTICES)}; got {vertex!r}")
    path = _cache_dir(cache_dir) / "fcm" / f"{fcm_cache_key(params)}.npz"
    cached = _load_free_cells(path, params, vertex)
    if cached is not None:
        return cached
    fc = freecell.free_cells(vertex=vertex, **params, **extra)
    _save_free_cells(fc, params, path)
    return fc
