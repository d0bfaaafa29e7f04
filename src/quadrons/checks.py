"""Checks of arguments that name the problem in one line (``ValueError: seed must be >= 0; got -1``)."""

from __future__ import annotations

from typing import Any

__all__ = ["check_int"]


def check_int(name: str, value: Any, minimum: int) -> int:
    """``value`` as an int if it is a whole number (an int, or a float or numpy scalar without a fraction) of at least
    ``minimum``; else a one-line ValueError naming ``name``. A bool is refused.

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
