"""Checks of arguments that name the problem in one line (``ValueError: seed must be >= 0; got -1``)."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["check_int", "one_line", "first_bad_row"]


def check_int(name: str, value: Any, minimum: int) -> int:
    """``value`` as an int if it is a whole number (an int, or a float or numpy scalar without a fraction) of at least
    ``minimum``; else a one-line ValueError naming ``name``. A bool is refused.

    Parameters
    ----------
    name : str
        How the message names the value (``"seed"``, ``"order (the cell order e)"``).
    value : object
        The value to check.
    minimum : int
        The smallest value accepted.

    Returns
    -------
    int
        ``int(value)``.

    Raises
    ------
    ValueError
        ``value`` is a bool, not a whole number, or below ``minimum``.

    Examples
    --------
    >>> check_int("workers", 2.0, 1)
    2
    """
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


def one_line(exc: BaseException) -> str:
    """First line of an exception's message (our errors are one line long).

    Parameters
    ----------
    exc : BaseException
        The exception.

    Returns
    -------
    str
        The first line of ``str(exc)`` stripped, or the exception's class name if the message is empty.
    """
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]


def first_bad_row(mask: np.ndarray) -> int:
    """Index of the first grain (row) where ``mask`` is true.

    Parameters
    ----------
    mask : ndarray of bool, shape (N, ...)
        One row per grain; a row counts if any of its entries is true.

    Returns
    -------
    int
        The row's index. IndexError if no entry is true.

    Examples
    --------
    >>> first_bad_row(np.array([[False, False], [False, True], [True, True]]))
    1
    """
    rows = np.flatnonzero(mask.reshape(mask.shape[0], -1).any(axis=1))
    return int(rows[0])
