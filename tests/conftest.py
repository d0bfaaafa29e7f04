"""Shared test set-up."""

import signal

import pytest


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
