"""Interrupts that wait for the end of a window: a run saves its checkpoint before it stops.

:func:`quadrons.dem.protocol.run_protocol` advances in windows of ``check_every`` steps, each one compiled call.
While it runs in a process's main thread, SIGINT (Ctrl-C) and SIGTERM (``kill``, a batch scheduler's notice, the
parent of a pool worker dying) only mark the request; the run stops at the end of the current window, writes its
checkpoint, and then the signal takes its usual course (:class:`RunInterrupted`, a KeyboardInterrupt, for SIGINT;
for SIGTERM whatever handler was there before, by default the end of the process). Further signals while one
waits are not stacked. Outside the main thread (a Dask or thread-pool worker) Python cannot take signals, and
nothing changes.

A process that hands runs out (:func:`quadrons.ensemble.run`) takes the signals with :class:`StopRequests`: the
first SIGINT or SIGTERM is only noted (the ensemble then stops its runs at their next window, through the
``stop`` hook of :func:`~quadrons.dem.protocol.run_protocol`, and starts no new one); a repeated one calls a hook
(the ensemble then ends its workers at once).
"""

from __future__ import annotations

import signal
import threading
from typing import Callable

#: The signals a run defers to the end of its window.
DEFERRED = (signal.SIGINT, signal.SIGTERM)


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by a signal or by its ``stop`` hook, its checkpoint saved (or not started at all).

    Parameters
    ----------
    message : str
        What happened (``"run interrupted at step 12,000; checkpoint PATH"``).
    signum : int or None
        The signal that stopped it, where known.
    started : bool
        False for a run that was stopped before it began (it left no checkpoint).

    A KeyboardInterrupt, so code that handles Ctrl-C handles it; it pickles with its attributes (a process-pool
    worker hands it back to the caller).
    """

    def __init__(self, message: str = "", signum: int | None = None, started: bool = True) -> None:
        super().__init__(message)
        self.signum = signum
        self.started = started

    def __reduce__(self):
        return (type(self), (str(self), self.signum, self.started))

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


def signal_name(signum: int | None) -> str:
    """``"SIGINT"`` for 2, ...; ``"a signal"`` for None."""
    if signum is None:
        return "a signal"
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


class DeferredSignals:
    """Context manager: while inside, :data:`DEFERRED` signals are recorded in ``pending``, not acted on.

    ``deliver()`` restores the previous handlers and acts on the first recorded signal as they would have; leaving
    the block restores them too (a signal still pending is then dropped: call ``deliver()`` first)."""

    def __init__(self) -> None:
        self.pending: list[int] = []
        self._saved: dict[int, object] = {}

    def __enter__(self) -> "DeferredSignals":
        if threading.current_thread() is threading.main_thread():
            for signum in DEFERRED:
                previous = signal.getsignal(signum)
                if previous is signal.SIG_IGN:  # ignored before: stays ignored
                    continue
                self._saved[signum] = previous
                signal.signal(signum, self._record)
        return self

    def __exit__(self, *exc) -> bool:
        self._restore()
        return False

    def _record(self, signum: int, frame) -> None:
        if not self.pending:
            self.pending.append(signum)

    def _restore(self) -> None:
        for signum, previous in self._saved.items():
            # None: a handler not installed from Python; the default is the closest we can put back
            signal.signal(signum, previous if previous is not None else signal.SIG_DFL)
        self._saved = {}

    def deliver(self, message: str) -> None:
        """Act on the first pending signal as the previous handler would; if that returns (a handler that only
        notes it, such as :class:`StopRequests`'), stop anyway with :class:`RunInterrupted` (``message``)."""
        self._restore()
        signum = self.pending[0]
        if signum == signal.SIGINT and signal.getsignal(signum) is signal.default_int_handler:
            raise RunInterrupted(message, signum)
        signal.raise_signal(signum)  # runs a Python handler at once; the default action ends the process
        raise RunInterrupted(message, signum)


class StopRequests:
    """Context manager for a process that hands out runs: SIGINT and SIGTERM only note a request to stop.

    The first of them sets :attr:`signum` and calls ``on_first(signum)``; each later one calls
    ``on_repeat(signum)`` (which may raise). Both hooks run in the signal handler: they must be quick and must not
    take locks the interrupted code may hold (setting a shared flag or sending a signal is fine). A signal ignored
    before stays ignored. Leaving the block restores the previous handlers. Outside the main thread (where Python
    takes no signals) it installs nothing and :attr:`signum` stays None.
    """

    def __init__(self, on_first: Callable[[int], None] | None = None,
                 on_repeat: Callable[[int], None] | None = None) -> None:
        self.signum: int | None = None
        self.count = 0
        self._on_first, self._on_repeat = on_first, on_repeat
        self._saved: dict[int, object] = {}

    def __enter__(self) -> "StopRequests":
        if threading.current_thread() is threading.main_thread():
            for signum in DEFERRED:
                previous = signal.getsignal(signum)
                if previous is signal.SIG_IGN:
                    continue
                self._saved[signum] = previous
                signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc) -> bool:
        for signum, previous in self._saved.items():
            signal.signal(signum, previous if previous is not None else signal.SIG_DFL)
        self._saved = {}
        return False

    def request(self, signum: int) -> None:
        """Note a stop as the signal ``signum`` would (also called by the handler)."""
        self.count += 1
        if self.signum is None:
            self.signum = signum
            if self._on_first is not None:
                self._on_first(signum)
        elif self._on_repeat is not None:
            self._on_repeat(signum)

    def _handle(self, signum: int, frame) -> None:
        self.request(signum)
