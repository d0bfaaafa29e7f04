"""The collapse metric: how far apart several systems' distributions are, against their own sampling noise.

Beyond the paper (no equation of it). Holds :class:`CollapseMetric`, :data:`KS_GRID`, :func:`ks_distance` (the
two-sample Kolmogorov-Smirnov statistic) and :func:`collapse_metric` (largest pairwise KS or L1 distance, its null
from bootstrap resamples and its cluster-bootstrap error).
"""

from __future__ import annotations

import builtins
import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ._validation import bin_edges, bin_index, check_n_boot, float_1d, group_codes, int_1d, make_rng, same_length
from .bootstrap import Resampler
from .results import Result

__all__ = ["CollapseMetric", "KS_GRID", "ks_distance", "collapse_metric"]


# ----------------------------------------------------------------------------------------------------------------
# Result type
# ----------------------------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class CollapseMetric(Result):
    """How far apart several systems' distributions are, against their own sampling noise (see :func:`collapse_metric`).

    Attributes
    ----------
    metric : str
        ``"ks"`` or ``"l1"``.
    spread : float
        The largest pairwise distance between the systems.
    pairwise : ndarray, shape (k, k)
        All pairwise distances (symmetric, zero diagonal).
    worst_pair : tuple[int, int]
        The pair that gives ``spread``.
    null : ndarray, shape (n_null,)
        The same distance under the null of "one distribution" (see ``null_kind``).
    null_kind : str
        ``"self"``: distance between two independent bootstrap resamples of one system, pooled over the systems
        (``k * n_boot`` values). ``"pooled"``: the largest pairwise distance among k resamples of the pooled data,
        of the systems' sizes (``n_boot`` values; accounts for taking the maximum over pairs).
    null_q95 : float
        95th percentile of ``null``.
    ratio : float
        ``spread / null_q95``: at or below about 1 the systems collapse to within sampling noise.
    p_value : float
        Fraction of ``null`` at or above ``spread`` (0 means below ``1/len(null)``).
    spread_error : float
        Cluster-bootstrap standard error of ``spread`` (every system resampled by its groups; for ``"ks"`` the
        distances of a resample are taken on a grid of :data:`KS_GRID` quantiles of the pooled data, which
        resolves them to 1/KS_GRID); the error of the effect size that the verdicts read.
    """

    metric: str
    spread: float
    pairwise: np.ndarray
    worst_pair: tuple
    null: np.ndarray
    null_kind: str
    null_q95: float
    ratio: float
    p_value: float
    spread_error: float = math.nan


# ----------------------------------------------------------------------------------------------------------------
# Collapse metric (beyond the paper)
# ----------------------------------------------------------------------------------------------------------------


def ks_distance(a: Any, b: Any) -> float:
    """Two-sample Kolmogorov–Smirnov statistic :math:`\\sup_x |F_a(x) - F_b(x)|` (in [0, 1]).

    Parameters
    ----------
    a, b : array_like, shapes (n,), (m,)
        Samples (finite).
    """
    a = np.sort(float_1d(a, "a"))
    b = np.sort(float_1d(b, "b"))
    return _ks_sorted(a, b)


def _ks_sorted(a: np.ndarray, b: np.ndarray) -> float:
    grid = np.concatenate([a, b])
    fa = np.searchsorted(a, grid, side="right") / a.size
    fb = np.searchsorted(b, grid, side="right") / b.size
    return float(np.max(np.abs(fa - fb)))


class _System:
    """One system's data prepared for distances: sorted values, run ends, bins, bootstrap units."""

    def __init__(self, x: np.ndarray, groups: Any, edges: np.ndarray | None):
        self.x = x
        order = np.argsort(x, kind="stable")
        self.sorted = x[order]
        codes, self.n_units = group_codes(groups, x.size)
        self.codes = codes
        self.codes_sorted = None if codes is None else codes[order]
        self.run_end = np.flatnonzero(np.append(self.sorted[1:] != self.sorted[:-1], True))
        if edges is not None:
            self.idx = bin_index(x, edges)


def _weighted_ecdf_at_run_ends(weights_sorted: np.ndarray, run_end: np.ndarray) -> np.ndarray:
    c = np.cumsum(weights_sorted)
    return c[run_end] / c[-1]


def collapse_metric(
    samples: Sequence[Any],
    groups: Sequence[Any] | None = None,
    metric: str = "ks",
    bins: Any = None,
    range: Any = None,  # noqa: A002
    n_boot: int = 200,
    seed: Any = 0,
    null: str = "self",
) -> CollapseMetric:
    """Do several systems' distributions collapse onto one curve to within sampling noise? (beyond the paper)

    ``spread`` is the largest pairwise distance between the systems' samples; it is compared with the distance
    expected from sampling noise alone (``null``).

    Parameters
    ----------
    samples : sequence of array_like
        k >= 2 samples (e.g. u of each system), 1-D, finite.
    groups : sequence of (array_like or None), optional
        Per sample, the cluster labels for the bootstrap (e.g. cell ids); None resamples values.
    metric : {"ks", "l1"}
        ``"ks"``: two-sample Kolmogorov–Smirnov statistic (no bins). ``"l1"``: :math:`\\int |p_i - p_j|\\,dx`
        between histogram densities on common bins (in [0, 2]).
    bins, range : see :func:`histogram_pdf`
        For ``"l1"`` only; default 50 bins over the pooled data's range.
    n_boot : int
        Bootstrap rounds (>= 2).
    seed : int or numpy.random.Generator or None
    null : {"self", "pooled"}
        ``"self"``: for each system, the distance between two independent bootstrap resamples of it, of its size;
        pooled over the systems (k * n_boot values). It is the noise of one pair; as ``spread`` is a maximum over
        k(k-1)/2 pairs, ``ratio`` a little above 1 is still consistent with a collapse when k is large.
        ``"pooled"``: each round draws k resamples, of the systems' sizes, from all the data pooled, and takes the
        largest pairwise distance: the null "one distribution", max over pairs included (n_boot values).

    Returns
    -------
    CollapseMetric
        ``ratio = spread / q95(null)``: about 1 or below means "collapses to within sampling noise".

    Notes
    -----
    Cost per round: O(total number of values) (weighted cumulative sums; nothing is re-sorted).
    """
    if metric not in ("ks", "l1"):
        raise ValueError(f"metric must be 'ks' or 'l1'; got {metric!r}")
    if null not in ("self", "pooled"):
        raise ValueError(f"null must be 'self' or 'pooled'; got {null!r}")
    if isinstance(samples, np.ndarray) and samples.ndim == 1:
        raise ValueError("samples must be a sequence of arrays (one per system), not one array")
    samples = list(samples)
    k = len(samples)
    if k < 2:
        raise ValueError(f"samples must hold at least 2 systems; got {k}")
    xs = [float_1d(s, f"samples[{i}]") for i, s in enumerate(samples)]
    if groups is None:
        groups = [None] * k
    groups = list(groups)
    if len(groups) != k:
        raise ValueError(f"groups must have one entry per sample; got {len(groups)} for {k} samples")
    n_boot = check_n_boot(n_boot)
    if n_boot == 0:
        raise ValueError("n_boot must be >= 2 for collapse_metric: the null distribution needs resamples")
    rng = make_rng(seed)
    pooled_x = np.concatenate(xs)
    edges = widths = None
    if metric == "l1":
        edges = bin_edges(pooled_x, 50 if bins is None else bins, range)
        widths = np.diff(edges)
    systems = []
    for i, (x, g) in enumerate(zip(xs, groups)):
        if g is not None:
            g = int_1d(g, f"groups[{i}]")
            same_length(x, g, f"samples[{i}]", f"groups[{i}]")
        systems.append(_System(x, g, edges))

    def l1(d1: np.ndarray, d2: np.ndarray) -> float:
        return float(np.sum(np.abs(d1 - d2) * widths))

    # spread
    pair = np.zeros((k, k))
    if metric == "l1":
        dens = [np.bincount(s.idx[s.idx >= 0], minlength=widths.size) / (s.x.size * widths) for s in systems]
    for i in builtins.range(k):
        for j in builtins.range(i + 1, k):
            d = _ks_sorted(systems[i].sorted, systems[j].sorted) if metric == "ks" else l1(dens[i], dens[j])
            pair[i, j] = pair[j, i] = d
    worst = np.unravel_index(int(np.argmax(pair)), pair.shape)
    spread = float(pair[worst])

    # null
    if null == "self":
        values = np.empty(k * n_boot)
        for i, s in enumerate(systems):
            codes = s.codes_sorted if metric == "ks" else s.codes
            res = Resampler(s.x.size, codes, s.n_units, rng)
            for b in builtins.range(n_boot):
                w1, w2 = res.weights(), res.weights()
                if metric == "ks":
                    f1 = _weighted_ecdf_at_run_ends(w1, s.run_end)
                    d = np.max(np.abs(f1 - _weighted_ecdf_at_run_ends(w2, s.run_end)))
                else:
                    inside = s.idx >= 0
                    d1 = np.bincount(s.idx[inside], weights=w1[inside], minlength=widths.size) / (w1.sum() * widths)
                    d2 = np.bincount(s.idx[inside], weights=w2[inside], minlength=widths.size) / (w2.sum() * widths)
                    d = l1(d1, d2)
                values[i * n_boot + b] = d
    else:
        values = _pooled_null(systems, metric, edges, widths, n_boot, rng)
    q95 = float(np.percentile(values, 95))
    ratio = spread / q95 if q95 > 0 else (math.inf if spread > 0 else math.nan)
    spread_error = _spread_bootstrap(systems, metric, widths, n_boot, rng)
    return CollapseMetric(
        metric=metric,
        spread=spread,
        pairwise=pair,
        worst_pair=(int(worst[0]), int(worst[1])),
        null=values,
        null_kind=null,
        null_q95=q95,
        ratio=float(ratio),
        p_value=float(np.mean(values >= spread)),
        spread_error=spread_error,
    )


#: Quantiles of the pooled data at which the bootstrap of a KS spread evaluates the resampled distributions.
KS_GRID = 4096


def _spread_bootstrap(systems, metric, widths, n_boot, rng) -> float:
    """Standard error of the largest pairwise distance under the cluster bootstrap (each system resampled)."""
    k = len(systems)
    if metric == "ks":
        pooled = np.concatenate([s.sorted for s in systems])
        grid = np.unique(np.quantile(pooled, np.linspace(0.0, 1.0, KS_GRID + 1)))
        at = [np.searchsorted(s.sorted, grid, side="right") for s in systems]  # values <= each grid point
    spreads = np.empty(n_boot)
    res = [Resampler(s.x.size, s.codes_sorted if metric == "ks" else s.codes, s.n_units, rng) for s in systems]
    for b in builtins.range(n_boot):
        curves = []
        for s, r, i in zip(systems, res, builtins.range(k)):
            w = r.weights()
            if metric == "ks":
                c = np.concatenate([[0.0], np.cumsum(w)])
                curves.append(c[at[i]] / c[-1])
            else:
                inside = s.idx >= 0
                curves.append(np.bincount(s.idx[inside], weights=w[inside], minlength=widths.size)
                              / (w.sum() * widths))
        best = 0.0
        for i in builtins.range(k):
            for j in builtins.range(i + 1, k):
                d = np.abs(curves[i] - curves[j])
                best = max(best, float(d.max() if metric == "ks" else np.sum(d * widths)))
        spreads[b] = best
    return float(spreads.std(ddof=1))


def _pooled_null(systems, metric, edges, widths, n_boot, rng) -> np.ndarray:
    """Largest pairwise distance among k resamples (of the systems' sizes, in units) of the pooled data."""
    x = np.concatenate([s.x for s in systems])
    # bootstrap units of the pooled data: each system's groups, made distinct across systems
    unit_codes, offset, units_per_system = [], 0, []
    for s in systems:
        c = np.arange(s.x.size) if s.codes is None else s.codes
        unit_codes.append(c + offset)
        offset += s.n_units
        units_per_system.append(s.n_units)
    codes = np.concatenate(unit_codes)
    n_units = offset
    if metric == "ks":
        order = np.argsort(x, kind="stable")
        xs = x[order]
        codes = codes[order]
        run_end = np.flatnonzero(np.append(xs[1:] != xs[:-1], True))
    else:
        idx = bin_index(x, edges)
        inside = idx >= 0
    out = np.empty(n_boot)
    for b in range(n_boot):
        curves = []
        for m in units_per_system:
            w_units = np.bincount(rng.integers(0, n_units, size=m), minlength=n_units).astype(float)
            w = w_units[codes]
            if w.sum() == 0:  # pragma: no cover - only with empty draws
                continue
            if metric == "ks":
                curves.append(_weighted_ecdf_at_run_ends(w, run_end))
            else:
                curves.append(np.bincount(idx[inside], weights=w[inside], minlength=widths.size) / (w.sum() * widths))
        if metric == "ks":
            stack = np.vstack(curves)
            out[b] = float(np.max(stack.max(axis=0) - stack.min(axis=0)))
        else:
            out[b] = max(
                float(np.sum(np.abs(curves[i] - curves[j]) * widths))
                for i in builtins.range(len(curves))
                for j in builtins.range(i + 1, len(curves))
            )
    return out
