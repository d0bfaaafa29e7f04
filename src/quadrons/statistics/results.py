"""The common base of the result types: read-only arrays and ``to_dict()``.

Holds :class:`Result`, the mixin of the frozen result dataclasses (each keeps an own, read-only copy of its
arrays and turns into a dict, nested results included), and :func:`plain`, which makes a value JSON-friendly
(arrays to lists, numpy scalars to Python numbers), and :func:`tuple_to_dict`, the ``to_dict`` the named-tuple
results share. No
equation of the paper: the result types themselves live with the functions that make them.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

__all__ = ["Result", "plain", "tuple_to_dict"]


def plain(value: Any, lists: bool) -> Any:
    """``value`` made JSON-friendly: numpy scalars to Python numbers, and numpy arrays to lists when ``lists``.

    Recurses into a :class:`Result` (its :meth:`Result.to_dict`), a dict (its values) and a plain tuple (its items,
    kept a tuple). A named tuple, a list or any other object is returned as it is, its contents unconverted.

    Parameters
    ----------
    value : object
        The value to convert.
    lists : bool
        True: numpy arrays become (nested) lists. False: arrays are returned as they are. Numpy scalars become
        Python numbers either way.

    Returns
    -------
    object
        The converted value.
    """
    if isinstance(value, Result):
        return value.to_dict(lists=lists)
    if isinstance(value, dict):
        return {k: plain(v, lists) for k, v in value.items()}
    if isinstance(value, tuple) and not hasattr(value, "_fields"):
        return tuple(plain(v, lists) for v in value)
    if isinstance(value, np.ndarray):
        return value.tolist() if lists else value
    if isinstance(value, np.generic):
        return value.item()
    return value


def tuple_to_dict(self: Any, lists: bool = False) -> dict[str, Any]:
    """The fields as a dict; ``lists=True`` turns arrays into lists (JSON-ready).

    The ``to_dict`` of the named-tuple results (``to_dict = tuple_to_dict`` in the class body: a named tuple takes
    no mixin), so the one definition serves them all.

    Parameters
    ----------
    lists : bool
        True: arrays become lists (see :func:`plain`). False (default): arrays are returned as they are.

    Returns
    -------
    dict[str, Any]
        Field name to value, in the order of the fields.
    """
    return {k: plain(v, lists) for k, v in self._asdict().items()}


class Result:
    """Mixin for the frozen result dataclasses: ``to_dict()`` and read-only arrays."""

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, field.name)
            if isinstance(value, np.ndarray):  # an own, read-only copy: never freeze a caller's array
                value = value.copy()
                value.setflags(write=False)
                object.__setattr__(self, field.name, value)

    def to_dict(self, lists: bool = False) -> dict[str, Any]:
        """The fields as a dict (nested results too); ``lists=True`` turns arrays into lists (JSON-ready).

        Parameters
        ----------
        lists : bool
            True: arrays become lists (see :func:`plain`). False (default): arrays are returned as they are (the
            read-only copies the result holds).

        Returns
        -------
        dict[str, Any]
            Field name to value, in the order of the dataclass fields; nested results become dicts too.
        """
        return {f.name: plain(getattr(self, f.name), lists) for f in dataclasses.fields(self)}  # type: ignore
