"""The numbers of chapter 04: P(v|e), the conditional means and gamma(e) (Section IV C)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import statistics
from ..structure import record_state
from ..verdicts import THRESHOLDS
from .cell_order import spread_orders

__all__ = ["ConditionalEvidence", "cluster_mean_error", "GAMMA_MIN_CELLS", "gamma_minimum_sets", "rpc_violations", "rpc_bound_gammas", "rpc_bound_numbers", "conditional_evidence"]


@dataclass(frozen=True, eq=False)
class ConditionalEvidence:
    """The conditional statistics of chapter 04.

    Attributes
    ----------
    gammas : list of GammaRatio
        γ(e) = v̄(e)/v_RPC(e) per assembly (orders with at least ``min_cells`` cells).
    points : DataFrame
        One row per (assembly, e): ``mu``, ``state``, ``e``, ``gamma``.
    by_mu : DataFrame
        γ(e) averaged over the initial states, one row per mu.
    metrics : DataFrame
        The collapse metrics (``collapse``, ``ratio``, ``spread``, ``systems``): P(u), ē e Q(e), P(v|e) per order.
    correlation : ShapeGammaCorrelation or None
        γ(e) against the mean aspect ratio of the cells, over the orders with at least 10 cells in at least three
        assemblies (None without such an order; its numbers are then nan).
    numbers : dict
    """

    gammas: list
    points: Any
    by_mu: Any
    metrics: Any
    correlation: Any
    numbers: dict = field(default_factory=dict)


def cluster_mean_error(values: Any, clusters: Any) -> float:
    """Standard error of the mean of ``values`` when they come in clusters (the quadrons of one cell): the
    cluster-robust (linearised ratio) estimator, sqrt(C / (C - 1) sum_c (S_c - m n_c)^2) / N, with S_c and n_c the
    sum and count of cluster c, m the mean, N the number of values, C the number of clusters.

    Parameters
    ----------
    values : (n,) float array_like
        The values (e.g. quadron volumes v).
    clusters : (n,) array_like
        The cluster of each value (e.g. its cell's id); any labels ``numpy.unique`` can sort.

    Returns
    -------
    float
        The standard error of the mean of ``values``, in their units; nan with fewer than two clusters.
    """
    x = np.asarray(values, dtype=float)
    _, codes = np.unique(np.asarray(clusters), return_inverse=True)
    c = int(codes.max()) + 1 if codes.size else 0
    if c < 2:
        return math.nan
    m = float(x.mean())
    resid = np.bincount(codes, weights=x - m, minlength=c)
    return float(math.sqrt(c / (c - 1) * float(np.sum(resid**2))) / x.size)

#: Fewest cells of an order in every assembly of an initial state for that order to enter its γ(e) minimum (the
#: rule's value, :data:`quadrons.verdicts.THRESHOLDS`).
GAMMA_MIN_CELLS = int(THRESHOLDS["gamma_min"]["min_cells"])


def gamma_minimum_sets(states: Sequence[str], gammas: Sequence[Any], orders: Sequence[np.ndarray],
                       min_cells: int = GAMMA_MIN_CELLS,
                       n_errors: float = THRESHOLDS["gamma_min"]["n_errors"]) -> dict[str, Any]:
    """Where γ(e) is smallest, per initial state, with its uncertainty (issue 18's rule for the paper's "minimum
    between e = 5 and 6").

    For each initial state: γ_S(e), the mean over its assemblies (all μ) of γ(e), at the orders with at least
    ``min_cells`` cells in every one of them (so that the membership does not change with e), its error the
    combined standard error; the *accepted set* is every order whose γ_S lies within ``n_errors`` errors of the
    smallest (the error of the difference).

    Parameters
    ----------
    states : sequence of str
        Each assembly's initial state.
    gammas : sequence of GammaRatio
        Each assembly's γ(e) (:func:`quadrons.statistics.gamma_ratio`).
    orders : sequence of ndarray
        Each assembly's cell orders (one per cell).
    min_cells : int
        Fewest cells of an order in every assembly of a state for the order to enter that state's γ_S(e)
        (default :data:`GAMMA_MIN_CELLS`, the rule's).
    n_errors : float
        The width of the accepted set, in standard errors of the difference from the smallest (default the
        ``gamma_min`` rule's, :data:`quadrons.verdicts.THRESHOLDS`).

    Returns
    -------
    dict
        ``gamma_argmin_<S>`` (the order of the smallest γ_S), ``gamma_set_<S>`` (the accepted orders, "5,6"),
        ``gamma_hit_<S>`` (1.0 if the set meets {5, 6}, else 0.0); nan (and "") for a state with no order left.
    """
    out: dict[str, Any] = {}
    for state in ("LIS", "IIS", "DIS"):
        idx = [k for k, st in enumerate(states) if st == state]
        out[f"gamma_argmin_{state}"] = out[f"gamma_hit_{state}"] = math.nan
        out[f"gamma_set_{state}"] = ""
        if not idx:
            continue
        common = None
        for k in idx:
            counts = np.bincount(np.asarray(orders[k], dtype=np.int64))
            ok = {int(e) for e in gammas[k].e if e < counts.size and counts[e] >= min_cells}
            common = ok if common is None else common & ok
        es = sorted(common or ())
        if not es:
            continue
        g = np.array([[float(gammas[k].gamma[list(gammas[k].e).index(e)]) for e in es] for k in idx])
        err = np.array([[float(gammas[k].error[list(gammas[k].e).index(e)]) for e in es] for k in idx])
        mean = g.mean(axis=0)
        se = np.sqrt(np.sum(err**2, axis=0)) / len(idx)
        j = int(np.argmin(mean))
        accepted = [e for e, m, sd in zip(es, mean, se) if m - mean[j] <= n_errors * math.hypot(sd, se[j])]
        out[f"gamma_argmin_{state}"] = float(es[j])
        out[f"gamma_set_{state}"] = ",".join(str(e) for e in accepted)
        out[f"gamma_hit_{state}"] = 1.0 if {5, 6} & set(accepted) else 0.0
    return out


def rpc_violations(gammas: Sequence[Any], n_errors: float = THRESHOLDS["rpc_bound"]["n_errors"]) -> int:
    """Points (assembly, e) whose γ(e) lies above the RPC bound γ = 1 by more than ``n_errors`` standard errors
    (a point without an error counts if it lies above at all).

    Parameters
    ----------
    gammas : sequence of GammaRatio
        Each assembly's γ(e) with its errors (:func:`rpc_bound_gammas`, :func:`quadrons.statistics.gamma_ratio`).
    n_errors : float
        Standard errors above 1 a point must lie to count (default the ``rpc_bound`` rule's,
        :data:`quadrons.verdicts.THRESHOLDS`).

    Returns
    -------
    int
        The number of such points (assembly, e), over all assemblies.
    """
    n = 0
    for g in gammas:
        err = np.where(np.isfinite(g.error), g.error, 0.0)
        n += int(np.count_nonzero(g.gamma - 1.0 > n_errors * err))
    return n


def rpc_bound_gammas(assemblies: Sequence[Any], n_boot: int = 200, min_cells: int = 5) -> list[Any]:
    """γ(e) = v̄(e) / v_RPC(e) of each assembly with its cluster-bootstrap error (cells resampled), at the orders
    e ≥ 3 with at least ``min_cells`` cells: the points the ``rpc_bound`` rule counts (:func:`rpc_bound_numbers`).

    Parameters
    ----------
    assemblies : sequence of SystemStructure
        One per assembly (seeds pooled), tessellated with either grain vertex.
    n_boot : int
        Bootstrap resamples for the errors.
    min_cells : int
        Fewest cells of an order for a point.

    Returns
    -------
    list of GammaRatio
        One per assembly.
    """
    out = []
    for s in assemblies:
        means = statistics.conditional_means(s.v, s.cell_order, groups=s.cell, n_boot=n_boot)
        keep = np.array([np.count_nonzero(s.order == e) >= min_cells for e in means.e], dtype=bool) & (means.e >= 3)
        out.append(statistics.gamma_ratio(means.e[keep], means.mean[keep], means.error[keep]))
    return out


def rpc_bound_numbers(gammas: Sequence[Any], suffix: str = "") -> dict[str, int]:
    """The counts the ``rpc_bound`` rule reads, from :func:`rpc_bound_gammas`: ``n_points`` (assembly, e),
    ``n_above_rpc`` (γ > 1 at all) and ``n_above_rpc_sig`` (γ > 1 beyond the rule's errors), each name followed
    by ``suffix`` (chapter 05 gives the disc-centre vertex's as ``_centre``).

    Parameters
    ----------
    gammas : sequence of GammaRatio
        Each assembly's γ(e) with its errors (:func:`rpc_bound_gammas`).
    suffix : str
        Appended to each name (default none: the contact-point centroid's counts, chapter 04's).

    Returns
    -------
    dict
        ``n_points<suffix>``, ``n_above_rpc<suffix>`` and ``n_above_rpc_sig<suffix>`` (:func:`rpc_violations`
        with the rule's ``n_errors``), each an int.
    """
    return {f"n_points{suffix}": int(sum(len(g.gamma) for g in gammas)),
            f"n_above_rpc{suffix}": int(sum(np.count_nonzero(g.gamma > 1) for g in gammas)),
            f"n_above_rpc_sig{suffix}": rpc_violations(gammas)}


def conditional_evidence(assemblies: Sequence[Any], n_boot: int = 200, min_cells: int = 5,
                         min_quadrons: int = 30) -> ConditionalEvidence:
    """γ(e) against the RPC bound (Sec. IV C), its minimum and its trend with mu; the collapse of P(v|e) per order;
    the correlation of γ(e) with the cells' elongation.

    Parameters
    ----------
    assemblies : sequence of SystemStructure
        One per assembly (seeds pooled).
    n_boot : int
        Bootstrap resamples (cells resampled).
    min_cells : int
        Fewest cells of an order for a point of γ(e).
    min_quadrons : int
        Fewest quadrons of an order in an assembly for it to enter the collapse metric of P(v|e).

    Returns
    -------
    ConditionalEvidence
        ``numbers`` holds the counts of :func:`rpc_bound_numbers`, the minima of :func:`gamma_minimum_sets`,
        ``mu_low``, ``mu_high``, ``gamma_low_e<e>``, ``gamma_high_e<e>`` (e = 4, 5, 6), ``argmin_low``,
        ``argmin_high``, ``ratio_e<e>``, ``ks_e<e>``, ``ks_e<e>_err`` (e = 3 ... 10), ``ratio_u``, ``ratio_eq``,
        ``r_within``, ``r_within_lo``, ``r_within_hi``, ``r_pooled`` (nan where the records cannot give them).
    """
    import pandas as pd

    gammas = rpc_bound_gammas(assemblies, n_boot=n_boot, min_cells=min_cells)
    points = pd.DataFrame([{"mu": s.mu, "state": s.initial_state, "e": int(e), "gamma": g}
                           for s, gr in zip(assemblies, gammas) for e, g in zip(gr.e, gr.gamma)],
                          columns=["mu", "state", "e", "gamma"])
    numbers: dict[str, Any] = rpc_bound_numbers(gammas)
    states = [record_state(s, k) for k, s in enumerate(assemblies)]
    numbers.update(gamma_minimum_sets(states, gammas, [s.order for s in assemblies]))
    by_mu = points.groupby(["mu", "e"])["gamma"].mean().unstack()  # mean over initial states
    numbers.update({k: math.nan for k in ("mu_low", "mu_high", "argmin_low", "argmin_high")})
    numbers.update({f"gamma_{side}_e{e}": math.nan for side in ("low", "high") for e in (4, 5, 6)})
    if len(by_mu):
        mu_low, mu_high = float(by_mu.index.min()), float(by_mu.index.max())
        numbers.update(mu_low=mu_low, mu_high=mu_high)
        for e in (4, 5, 6):
            numbers[f"gamma_low_e{e}"] = float(by_mu.loc[mu_low].get(e, np.nan))
            numbers[f"gamma_high_e{e}"] = float(by_mu.loc[mu_high].get(e, np.nan))
        numbers["argmin_low"] = int(by_mu.loc[mu_low].idxmin())
        numbers["argmin_high"] = int(by_mu.loc[mu_high].idxmin())

    groups = [s.cell for s in assemblies]
    rows = []
    several = len(assemblies) >= 2
    u_metric = statistics.collapse_metric([s.u for s in assemblies], groups=groups, n_boot=n_boot) if several else None
    if u_metric is not None:
        rows.append({"collapse": "P(u)", "ratio": u_metric.ratio, "spread": u_metric.spread,
                     "systems": len(assemblies)})
    rng = np.random.default_rng(0)
    e_metric = None
    if several:
        e_prime = [spread_orders(s, True, rng) for s in assemblies]  # each order spread over its interval of e'
        e_metric = statistics.collapse_metric(e_prime, groups=groups, n_boot=n_boot)
        rows.append({"collapse": "ē e Q(e)", "ratio": e_metric.ratio, "spread": e_metric.spread,
                     "systems": len(assemblies)})
    for e in range(3, 11):
        chosen = [s for s in assemblies if np.count_nonzero(s.cell_order == e) >= min_quadrons]
        ratio = ks = ks_err = math.nan
        if len(chosen) >= 2:
            m = statistics.collapse_metric([s.v[s.cell_order == e] for s in chosen],
                                           groups=[s.cell[s.cell_order == e] for s in chosen], n_boot=n_boot)
            rows.append({"collapse": f"P(v|e = {e})", "ratio": m.ratio, "spread": m.spread, "systems": len(chosen)})
            ratio, ks, ks_err = m.ratio, m.spread, m.spread_error
        numbers[f"ratio_e{e}"] = ratio
        numbers[f"ks_e{e}"] = ks
        numbers[f"ks_e{e}_err"] = ks_err
    numbers["ratio_u"] = u_metric.ratio if u_metric is not None else math.nan
    numbers["ratio_eq"] = e_metric.ratio if e_metric is not None else math.nan
    metrics = pd.DataFrame(rows, columns=["collapse", "ratio", "spread", "systems"])

    orders = [e for e in range(3, 11) if sum(np.count_nonzero(s.order == e) >= 10 for s in assemblies) >= 3]
    corr = None
    numbers.update(r_within=math.nan, r_within_lo=math.nan, r_within_hi=math.nan, r_pooled=math.nan)
    if orders:
        corr = statistics.shape_gamma_correlation(orders, gammas, [s.order for s in assemblies],
                                                  [s.aspect_ratio for s in assemblies], min_cells=10, n_boot=n_boot)
        numbers.update(r_within=corr.within_e, r_within_lo=float(corr.within_e_interval[0]),
                       r_within_hi=float(corr.within_e_interval[1]), r_pooled=corr.pooled)
    return ConditionalEvidence(gammas=gammas, points=points, by_mu=by_mu, metrics=metrics, correlation=corr,
                               numbers=numbers)
