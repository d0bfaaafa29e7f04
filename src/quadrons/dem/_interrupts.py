"""Interrupts that wait for the end of a window: a run saves its checkpoint before it stops.

:func:`quadrons.dem.protocol.run_protocol` advances in windows of ``check_every`` steps, each one compiled call.
While it runs in a process's main thread, SIGINT (Ctrl-C) and SIGTERM (``kill``, a batch scheduler's notice, the
parent of a pool worker dying) only mark the request; the run stops at the end of the current window, writes its
checkpoint, and then the signal takes its usual course (KeyboardInterrupt for SIGINT; for SIGTERM whatever handler
was there before, by default the end of the process). Further signals while one waits are not stacked. Outside
the main thread (a Dask or thread-pool worker) Python cannot take signals, and nothing changes.
"""

from __future__ import annotations

import signal
import threading

#: The signals a run defers to the end of its window.
DEFERRED = (signal.SIGINT, signal.SIGTERM)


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
        notes it), stop anyway with KeyboardInterrupt(``message``)."""
        self._restore()
        signum = self.pending[0]
        if signum == signal.SIGINT and signal.getsignal(signum) is signal.default_int_handler:
            raise KeyboardInterrupt(message)
        signal.raise_signal(signum)  # runs a Python handler at once; the default action ends the process
        raise KeyboardInterrupt(message)
