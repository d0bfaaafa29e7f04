"""The worker side of an ensemble: numba threads per run, the shared stop flag, and what a worker does on a signal.

:func:`quadrons.ensemble.run` computes missing runs inline, on its own process pool, or on a given executor (Dask).
In its own pool each worker is set up by :func:`init_worker`: the cores are shared out as numba threads
(:func:`threads_per_run`, up to :func:`thread_ceiling`; the caller raises the share as tasks finish, read by each
run at every window through :func:`pool_threads`), SIGINT is ignored and SIGTERM only sets the shared stop flag
while the caller lives, and on Linux the kernel sends SIGTERM when the caller dies (``PR_SET_PDEATHSIG``). On a
Dask worker a run takes ``OMP_NUM_THREADS`` threads (:func:`dask_worker_threads`). The packing is the same bits for
any number of threads.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from typing import Callable

from .dem.interrupts import RunInterrupted

__all__ = ["init_worker", "pool_threads", "own_pool_threads", "own_pool_stop", "pool_stop", "not_if_stopping",
           "worker_threads", "dask_worker_threads", "thread_ceiling", "threads_per_run", "end_workers", "STOP_FAILED",
           "STOP_NOW"]


def _worker_sigterm(signum: int, frame) -> None:
    """SIGTERM in a worker of :func:`quadrons.ensemble.run`'s own pool. While the caller lives (a ``kill`` of the
    process group, or of this worker), only the shared stop flag is set: the ensemble stops as if its caller had
    been signalled, the run saving its checkpoint at the end of its window and returning to the caller. If the
    caller is gone (the kernel's parent-death signal) or asked for it (a repeated interrupt), the worker ends by
    SIGTERM, after the window's checkpoint when a run is in a window (:mod:`quadrons.dem.interrupts`)."""
    stop = _POOL_STOP
    if stop is not None and stop.value != STOP_NOW and (_POOL_PARENT is None or os.getppid() == _POOL_PARENT):
        if not stop.value:
            stop.value = int(signum)
        return
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    os.kill(os.getpid(), signal.SIGTERM)


def pool_stop() -> int:
    """In a worker of :func:`quadrons.ensemble.run`'s own pool: the signal that stops the ensemble (0: none; see
    :func:`quadrons.ensemble.run`)."""
    return int(_POOL_STOP.value) if _POOL_STOP is not None else 0


def not_if_stopping(stop: Callable[[], object] | None) -> None:
    """RunInterrupted(started=False) if ``stop`` says the ensemble is stopping: a task handed out, not begun.

    Parameters
    ----------
    stop : callable or None
        Asked once; a true value means stopping. The exception's ``signum`` is that value when it is SIGINT or
        SIGTERM, else None. None: never stopping.

    Raises
    ------
    quadrons.dem.interrupts.RunInterrupted
        ``stop()`` is true.
    """
    if stop is None:
        return
    why = stop()
    if why:
        signum = why if isinstance(why, int) and not isinstance(why, bool) and why in (signal.SIGINT,
                                                                                        signal.SIGTERM) else None
        raise RunInterrupted("not started: the ensemble is stopping", signum, started=False)


@contextlib.contextmanager
def worker_threads():
    """numba's thread count for a task on a Dask worker (:func:`dask_worker_threads`) or in
    :func:`quadrons.ensemble.run`'s own pool (:func:`pool_threads`, at the start), restored afterwards."""
    threads = dask_worker_threads()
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


def dask_worker_threads() -> int | None:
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


#: In a worker of :func:`quadrons.ensemble.run`'s own process pool: the shared count of numba threads each run may use now (the
#: caller sets it to the cores over the tasks in progress, so the last runs of an ensemble take the cores the
#: finished ones left); None elsewhere.
_POOL_THREADS = None


#: In a worker of :func:`quadrons.ensemble.run`'s own pool: the shared stop flag (a RawValue: 0, or the signal that stops the
#: ensemble), read before each window of every run (:func:`quadrons.ensemble.compute_packing`); None elsewhere.
_POOL_STOP = None


_POOL_PARENT = None  # the pid of the pool's caller, in such a worker


def pool_threads() -> int | None:
    """The numba threads :func:`quadrons.ensemble.run`'s own pool grants each of its runs at this moment (read in its
    workers by :func:`quadrons.ensemble.compute_packing` at every window of the protocol); None outside such a pool.
    The packing is the same bits for any number of threads."""
    shared = _POOL_THREADS
    return None if shared is None else max(1, int(shared.value))


def thread_ceiling() -> int:
    """Most numba threads one run of the own pool may take: the cores, or ``NUMBA_NUM_THREADS`` of the caller's
    environment where it is set (it caps every run, as on Dask workers)."""
    cores = os.cpu_count() or 1
    try:
        return max(1, min(cores, int(os.environ["NUMBA_NUM_THREADS"])))
    except (KeyError, ValueError):
        return cores


def threads_per_run(ceiling: int, workers: int, tasks: int) -> int:
    """Threads for each of ``tasks`` tasks in progress on a pool of ``workers`` (the ceiling shared out).

    Parameters
    ----------
    ceiling : int
        Threads to share (:func:`thread_ceiling`).
    workers : int
        The pool's workers.
    tasks : int
        Tasks in progress or waiting.

    Returns
    -------
    int
        ``ceiling // min(workers, tasks)`` (each count taken as at least 1), at least 1.
    """
    return max(1, ceiling // max(1, min(workers, tasks)))


def init_worker(threads: int, parent: int | None = None, shared=None, ceiling: int | None = None,
                 stop=None) -> None:
    """Process-pool initializer: share the cores between workers (set before numba is imported: ``threads`` each,
    up to ``ceiling`` later as the shared count ``shared`` grows, see :func:`pool_threads`); with the shared stop
    flag ``stop``, ignore SIGINT (a Ctrl-C reaches the whole process group: the caller takes it and stops its runs
    through the flag, see :func:`quadrons.ensemble.run`); on Linux, have the kernel send the worker SIGTERM when the
    pool's parent process ``parent`` dies, so a worker whose caller is gone saves its run's checkpoint and ends (see
    :mod:`quadrons.dem.interrupts`) instead of running on, orphaned, to a result nobody receives.

    Sets ``NUMBA_NUM_THREADS`` to ``max(threads, ceiling)`` and ``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``,
    ``MKL_NUM_THREADS`` to ``threads`` in the worker's environment.

    Parameters
    ----------
    threads : int
        Threads of each worker at the start.
    parent : int, optional
        The pool's parent process id: the parent-death signal (Linux), and, with ``stop``, SIGTERM only sets the
        flag while this process lives. None: no parent-death signal.
    shared : multiprocessing RawValue of int, optional
        The shared count of threads per run, raised by the caller as tasks finish (:func:`pool_threads`).
    ceiling : int, optional
        The most threads a run may take later; default ``threads``.
    stop : multiprocessing RawValue of int, optional
        The shared stop flag (0, or the signal that stops the ensemble); with it SIGINT is ignored and SIGTERM
        handled as the module docstring says.
    """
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


#: The stop flag's value when the caller of a pool fails (not a signal): its workers stop at their next window.
STOP_FAILED = -2


#: The stop flag's value after a repeated interrupt: a worker that gets SIGTERM then ends (:func:`_worker_sigterm`).
STOP_NOW = -1


def end_workers(pool) -> None:
    """SIGTERM to each worker process of ``pool`` (from a signal handler): each running run saves its checkpoint
    at the end of its window and the worker ends (see :mod:`quadrons.dem.interrupts`).

    A worker ends on SIGTERM only once the stop flag is :data:`STOP_NOW` (or its caller is gone): the caller sets
    it first. Workers already gone are skipped.

    Parameters
    ----------
    pool : concurrent.futures.ProcessPoolExecutor
        The own pool (its worker processes are read from its ``_processes``); anything else: nothing is sent.
    """
    try:
        procs = list((getattr(pool, "_processes", None) or {}).values())
    except RuntimeError:  # the pool changed its workers meanwhile
        return
    for proc in procs:
        try:
            os.kill(proc.pid, signal.SIGTERM)
        except (ProcessLookupError, TypeError, AttributeError):
            pass


def own_pool_stop() -> Callable[[], int] | None:
    """:func:`pool_stop` in a worker of the own pool (the run polls it before every window), None elsewhere."""
    return pool_stop if _POOL_STOP is not None else None


def own_pool_threads() -> Callable[[], int | None] | None:
    """:func:`pool_threads` in a worker of the own pool (the run reads its share of cores at every window), None
    elsewhere."""
    return pool_threads if _POOL_THREADS is not None else None
