"""Validation of the inputs of :mod:`quadrons.statistics`, each failure a one-line :class:`ValueError`.

Package-internal (its names are public so that the modules of the package can share them): arrays of floats or
integers (:func:`float_1d`, :func:`int_1d`), positive scalars, equal lengths, the number of bootstrap resamples,
the random generator from a seed (:func:`make_rng`), cluster labels as dense codes (:func:`group_codes`), and the
bins of a histogram (:func:`bin_edges`, :func:`bin_index`, which assigns values as ``numpy.histogram`` does). No
equation of the paper.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "float_1d",
    "int_1d",
    "positive_scalar",
    "same_length",
    "check_n_boot",
    "make_rng",
    "group_codes",
    "bin_edges",
    "bin_index",
]


def float_1d(
    x: Any, name: str, *, positive: bool = False, nonnegative: bool = False, allow_empty: bool = False
) -> np.ndarray:
    """``x`` as a 1-D float64 array, finite, optionally > 0 or >= 0; a one-line ValueError otherwise."""
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers") from None
    if arr.ndim != 1:
        raise ValueError(f"{name} must be 1-D; got shape {arr.shape}")
    if arr.size == 0 and not allow_empty:
        raise ValueError(f"{name} is empty")
    bad = ~np.isfinite(arr)
    if bad.any():
        k = int(np.argmax(bad))
        raise ValueError(f"{name} must be finite; element {k} is {arr[k]}")
    if positive and (arr <= 0).any():
        k = int(np.argmax(arr <= 0))
        raise ValueError(f"{name} must be > 0; element {k} is {arr[k]}")
    if nonnegative and (arr < 0).any():
        k = int(np.argmax(arr < 0))
        raise ValueError(f"{name} must be >= 0; element {k} is {arr[k]}")
    return arr


def int_1d(x: Any, name: str, *, minimum: int | None = None) -> np.ndarray:
    """``x`` as a 1-D int64 array of integer values (>= ``minimum``); a one-line ValueError otherwise."""
    raw = np.asarray(x)
    if raw.ndim != 1:
        raise ValueError(f"{name} must be 1-D; got shape {raw.shape}")
    if raw.size == 0:
        raise ValueError(f"{name} is empty")
    if raw.dtype.kind not in "iu":
        if raw.dtype.kind not in "fb":
            raise ValueError(f"{name} must be integers; got dtype {raw.dtype}")
        f = raw.astype(float)
        bad = ~np.isfinite(f) | (f != np.round(f))
        if bad.any():
            k = int(np.argmax(bad))
            raise ValueError(f"{name} must be integers; element {k} is {f[k]}")
    arr = raw.astype(np.int64)
    if minimum is not None and (arr < minimum).any():
        k = int(np.argmax(arr < minimum))
        raise ValueError(f"{name} must be >= {minimum}; element {k} is {arr[k]}")
    return arr


def positive_scalar(x: Any, name: str) -> float:
    try:
        value = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number; got {x!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be > 0 and finite; got {value!r}")
    return value


def same_length(a: np.ndarray, b: np.ndarray, name_a: str, name_b: str) -> None:
    if a.shape[0] != b.shape[0]:
        raise ValueError(f"{name_a} and {name_b} must have the same length; got {a.shape[0]} and {b.shape[0]}")


def check_n_boot(n_boot: Any) -> int:
    if isinstance(n_boot, bool) or int(n_boot) != n_boot or n_boot < 0 or n_boot == 1:
        raise ValueError(f"n_boot must be 0 or an integer >= 2; got {n_boot!r}")
    return int(n_boot)


def make_rng(seed: Any) -> np.random.Generator:
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


def group_codes(groups: Any, n: int) -> tuple[np.ndarray | None, int]:
    """Dense codes 0..G-1 for ``groups`` (or None and n when no groups)."""
    if groups is None:
        return None, n
    g = int_1d(groups, "groups")
    if g.shape[0] != n:
        raise ValueError(f"groups must have one entry per value; got {g.shape[0]} for {n} values")
    _, codes = np.unique(g, return_inverse=True)
    codes = codes.reshape(-1).astype(np.intp)
    return codes, int(codes.max()) + 1


def bin_edges(x: np.ndarray, bins: Any, range_: Any) -> np.ndarray:
    """Bin edges from ``bins`` (an int, a numpy rule name, or edges) and ``range`` (lo, hi)."""
    if range_ is not None:
        try:
            lo, hi = (float(r) for r in range_)
        except (TypeError, ValueError):
            raise ValueError(f"range must be a pair (lo, hi); got {range_!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"range must be finite with lo < hi; got {range_!r}")
        range_ = (lo, hi)
    if isinstance(bins, str):
        return np.histogram_bin_edges(x, bins=bins, range=range_)
    if np.ndim(bins) == 0:
        if isinstance(bins, bool) or int(bins) != bins or bins < 1:
            raise ValueError(f"bins must be a positive integer or an array of edges; got {bins!r}")
        return np.histogram_bin_edges(x, bins=int(bins), range=range_)
    edges = float_1d(bins, "bins (edges)")
    if edges.size < 2:
        raise ValueError(f"bins (edges) needs at least 2 edges; got {edges.size}")
    if (np.diff(edges) <= 0).any():
        k = int(np.argmax(np.diff(edges) <= 0))
        raise ValueError(
            f"bins (edges) must increase strictly; edges {k} and {k + 1} are {edges[k]} and {edges[k + 1]}"
        )
    return edges


def bin_index(x: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Bin of each value as numpy.histogram assigns it (last bin closed); -1 outside."""
    nb = edges.size - 1
    idx = np.searchsorted(edges, x, side="right") - 1
    idx[x == edges[-1]] = nb - 1
    idx[(idx < 0) | (idx >= nb)] = -1
    return idx
