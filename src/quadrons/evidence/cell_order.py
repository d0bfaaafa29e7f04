"""The numbers of chapter 03: Q(e), its collapse and the truncated Gaussian (Eq. 14; Section IV B)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import statistics
from ..assemblies import MU_VALUES  # re-exported
from ..structure import record_state

__all__ = ["spread_orders", "CellOrderEvidence", "fit_order_collapse", "sigma_r_points", "sigma_r_per_assembly", "free_cut_bootstrap", "mu_tag", "QE_MUS", "qe_initial_state_ks", "cut_and_sigma_numbers", "order_collapse_metrics", "cell_order_evidence"]


def spread_orders(s: Any, rescale: bool, rng: np.random.Generator) -> np.ndarray:
    """Each quadron's cell order spread uniformly over its interval (width 1/ē² in e′ = (e - ē)/ē², 1 in e).

    A sample then has the step density ē e Q(e) (or e Q(e)) rather than atoms at positions that differ between
    assemblies: the Kolmogorov-Smirnov distance between two shifted lattices measures the shift, not the shapes.

    Parameters
    ----------
    s : SystemStructure
        A record with ``order`` (each cell's order, for ē) and ``cell_order`` (the order of each quadron's cell).
    rescale : bool
        True: spread in e′ = (e - ē)/ē² (the collapse variable, intervals of width 1/ē²); False: in e itself
        (width 1).
    rng : numpy.random.Generator
        The source of the uniform offsets (advanced by one draw per quadron).

    Returns
    -------
    (n_quadrons,) float array
        Each quadron's e′ (or e) plus a uniform offset in [-width/2, width/2).
    """
    e_mean = s.order.mean()
    width = 1.0 / e_mean**2 if rescale else 1.0
    centre = (s.cell_order - e_mean) * width if rescale else s.cell_order.astype(float)
    return centre + width * rng.uniform(-0.5, 0.5, centre.size)


@dataclass(frozen=True, eq=False)
class CellOrderEvidence:
    """The cell-order statistics of chapter 03.

    Attributes
    ----------
    sigma_fit, free_fit : FitResult
        The truncated Gaussian fitted to the collapsed ē e Q(e) (Eq. 14), cut fixed at the paper's e′ = -0.076
        and free.
    weighted : bool
        Whether the fits are weighted by the bootstrap errors (not when some point has none).
    metric_collapsed, metric_raw : CollapseMetric or None
        Collapse of ē e Q(e) against e′, and of e Q(e) against e (fewer than two assemblies: None).
    numbers : dict
    """

    sigma_fit: Any
    free_fit: Any
    weighted: bool
    metric_collapsed: Any
    metric_raw: Any
    numbers: dict = field(default_factory=dict)


def _collapsed_points(orders: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(e′, ē e Q(e)) of every assembly's cell orders, concatenated (Sec. IV B)."""
    xs, ys = [], []
    for order in orders:
        e, counts = np.unique(order, return_counts=True)
        e_mean = float(order.mean())
        xs.append(statistics.collapse_variable(e.astype(float), e_mean))
        ys.append(e_mean * e * counts / order.size)
    return np.concatenate(xs), np.concatenate(ys)


def fit_order_collapse(assemblies: Sequence[Any]) -> tuple[Any, Any, bool, np.ndarray]:
    """The truncated Gaussian (Eq. 14) fitted to the collapsed ē e Q(e) of every assembly, cut fixed at the paper's
    e′ = -0.076 and free. Reads only each record's cell orders (``order``), so digests serve as well as records.

    The fits are **unweighted** (issue 18): weighted by the bootstrap errors of 10^5-10^6 cells, σ_r would be
    decided by the best-sampled orders to a statistical precision far below the model's own systematics (at the
    paper's size 0.0761 weighted, 0.0795 unweighted); the paper fits by eye. The covariance is scaled by the
    residual variance. No bootstrap here (the fits need no errors of the points): the error of the free cut is
    :func:`free_cut_bootstrap`'s.

    Parameters
    ----------
    assemblies : sequence of SystemStructure or digest assemblies
        One per assembly (seeds pooled); only ``order`` is read.

    Returns
    -------
    sigma_fit, free_fit : FitResult
        The fit with the cut fixed at :data:`~quadrons.assemblies.PAPER_E_CUT`, and with the cut free.
    weighted : bool
        Always False (the fits are unweighted); :class:`CellOrderEvidence` and chapter 03 report it.
    e_prime : ndarray
        The points' e′, all assemblies.
    """
    x, y = _collapsed_points([np.asarray(s.order, dtype=np.int64) for s in assemblies])
    sigma_fit = statistics.fit_sigma_r(x, y, None)
    free_fit = statistics.fit_sigma_r(x, y, None, free_cut=True)
    return sigma_fit, free_fit, False, x


def sigma_r_points(assemblies: Sequence[Any], n_boot: int = 0, seed: int = 0):
    """σ_r fitted (unweighted, cut at -0.076; Eq. 14) to each assembly's own collapsed Q(e), with its
    cluster-bootstrap error: the points of the σ_r(z̄) figure (:func:`quadrons.figures.fig_sigma_r_z`).

    Parameters
    ----------
    assemblies : sequence of SystemStructure or digest assemblies
        One per assembly (seeds pooled); only ``order``, ``mu``, the initial state and ``summary["z_mean"]`` are
        read.
    n_boot : int
        Bootstrap resamples of each assembly's cells (a multinomial draw of its order counts); 0: no errors.
    seed : int
        Seed of the resampling.

    Returns
    -------
    DataFrame
        One row per assembly: ``state``, ``mu``, ``z_mean`` (nan where the record has none), ``sigma_r`` (nan
        where the fit fails), ``sigma_r_err`` (the standard deviation of the resampled fits; nan with
        ``n_boot < 2``).
    """
    import pandas as pd

    def fit(order: np.ndarray) -> float:
        x, y = _collapsed_points([order])
        try:
            return float(statistics.fit_sigma_r(x, y, None).params["sigma_r"])
        except (RuntimeError, ValueError):
            return math.nan

    rng = np.random.default_rng(seed)
    rows = []
    for k, s in enumerate(assemblies):
        order = np.asarray(s.order, dtype=np.int64)
        z = s.summary.get("z_mean") if isinstance(getattr(s, "summary", None), Mapping) else None
        err = math.nan
        if n_boot >= 2 and order.size:
            e, counts = np.unique(order, return_counts=True)
            draws = [fit(np.repeat(e, rng.multinomial(order.size, counts / order.size))) for _ in range(n_boot)]
            draws = [d for d in draws if math.isfinite(d)]
            err = float(np.std(draws, ddof=1)) if len(draws) >= 2 else math.nan
        rows.append({"state": record_state(s, k), "mu": float(s.mu),
                     "z_mean": float(z) if isinstance(z, (int, float)) else math.nan,
                     "sigma_r": fit(order), "sigma_r_err": err})
    return pd.DataFrame(rows, columns=["state", "mu", "z_mean", "sigma_r", "sigma_r_err"])


def sigma_r_per_assembly(assemblies: Sequence[Any]) -> dict[str, float]:
    """σ_r fitted (unweighted, cut at -0.076) to each assembly's own collapsed Q(e) (:func:`sigma_r_points`), and
    its trend with z̄: the slope and correlation of σ_r against z̄ over the assemblies (issue 18: the pooled value
    hides a dependence on the packing if there is one).

    Parameters
    ----------
    assemblies : sequence of SystemStructure or digest assemblies
        One per assembly (seeds pooled); only ``order``, ``mu``, the initial state and ``summary["z_mean"]`` are
        read (:func:`sigma_r_points`, without bootstrap).

    Returns
    -------
    dict
        ``sigma_r_<S>_<mu tag>`` per assembly (seeds pooled), ``sigma_r_min``, ``sigma_r_max``, ``sigma_r_z_slope``,
        ``sigma_r_z_corr`` (nan with fewer than three assemblies).
    """
    points = sigma_r_points(assemblies)
    out: dict[str, float] = {f"sigma_r_{r.state}_{mu_tag(r.mu)}": float(r.sigma_r) for r in points.itertuples()}
    ok = points[np.isfinite(points["sigma_r"]) & np.isfinite(points["z_mean"])]
    values, zs = ok["sigma_r"].tolist(), ok["z_mean"].tolist()
    out["sigma_r_min"] = float(min(values)) if values else math.nan
    out["sigma_r_max"] = float(max(values)) if values else math.nan
    if len(values) >= 3 and np.std(zs) > 0:
        out["sigma_r_z_slope"] = float(np.polyfit(zs, values, 1)[0])
        out["sigma_r_z_corr"] = float(np.corrcoef(zs, values)[0, 1]) if np.std(values) > 0 else math.nan
    else:
        out["sigma_r_z_slope"] = out["sigma_r_z_corr"] = math.nan
    return out


def free_cut_bootstrap(assemblies: Sequence[Any], n_boot: int = 200, seed: int = 0) -> float:
    """Cluster-bootstrap standard error of the freely fitted cut e′_c: each assembly's cells resampled (a
    multinomial draw of its order counts), the collapse recomputed and the free fit repeated; nan below 2
    resamples or when no resample could be fitted twice.

    Parameters
    ----------
    assemblies : sequence of SystemStructure or digest assemblies
        One per assembly (seeds pooled); only ``order`` is read.
    n_boot : int
        Bootstrap resamples (below 2: nan); a resample whose fit does not converge is left out.
    seed : int
        Seed of the resampling (``numpy.random.default_rng``).

    Returns
    -------
    float
        The standard deviation (ddof 1) of the resampled fits' e′_c, dimensionless like e′.
    """
    if n_boot < 2:
        return math.nan
    rng = np.random.default_rng(seed)
    tables = []
    for s in assemblies:
        e, counts = np.unique(np.asarray(s.order, dtype=np.int64), return_counts=True)
        tables.append((e, counts))
    cuts = []
    for _ in range(n_boot):
        orders = [np.repeat(e, rng.multinomial(int(c.sum()), c / c.sum())) for e, c in tables]
        x, y = _collapsed_points(orders)
        try:
            cuts.append(statistics.fit_sigma_r(x, y, None, free_cut=True).params["e_cut"])
        except (RuntimeError, ValueError):  # a resample the fit cannot converge on
            continue
    return float(np.std(cuts, ddof=1)) if len(cuts) >= 2 else math.nan


def mu_tag(mu: float) -> str:
    """The number-name tag of a friction coefficient: 0.01 -> ``mu001``, 0.5 -> ``mu05``, 10 -> ``mu10``.

    Parameters
    ----------
    mu : float
        The friction coefficient.

    Returns
    -------
    str
        ``"mu"`` followed by ``mu`` in ``%g`` form without its decimal point.
    """
    return "mu" + f"{float(mu):g}".replace(".", "")

#: The friction coefficients whose Q(e) the initial states are compared at (the paper's five).
QE_MUS = MU_VALUES


def _order_cdf(counts: np.ndarray) -> np.ndarray:
    c = np.cumsum(counts, axis=-1, dtype=float)
    return c / c[..., -1:]


def qe_initial_state_ks(assemblies: Sequence[Any], n_boot: int = 200, seed: int = 0) -> dict[str, float]:
    """How much Q(e) depends on the initial state at each friction (the paper's Fig. 11: "hardly dependent on the
    initial state for any mu"): at each mu of :data:`QE_MUS`, the largest Kolmogorov-Smirnov distance between the
    cell-order distributions Q(e) of two initial states, with its cluster-bootstrap standard error.

    Q(e) is the fraction of cells of order e (cells are the sampling units, so the cluster bootstrap resamples each
    assembly's cells: a multinomial draw of its order counts). The KS distance of two discrete distributions is
    the largest difference of their cumulative sums over the orders.

    Parameters
    ----------
    assemblies : sequence of SystemStructure or digest assemblies
        One per run or assembly; only ``order``, ``mu`` and the initial state are read (orders below 3 are left
        out of Q(e)).
    n_boot : int
        Bootstrap resamples of the errors (below 2: the errors are nan).
    seed : int
        Seed of the resampling (``numpy.random.default_rng``), one stream over all the mu.

    Returns
    -------
    dict
        ``qe_ks_<tag>`` and ``qe_ks_err_<tag>`` for each mu (tag :func:`mu_tag`: ``mu001`` ... ``mu10``); nan where
        fewer than two initial states are there at that mu. Seeds of one state and mu are pooled.
    """
    rng = np.random.default_rng(seed)
    out: dict[str, float] = {}
    for mu in QE_MUS:
        by_state: dict[str, list] = {}
        for k, s in enumerate(assemblies):
            if math.isclose(float(s.mu), mu, rel_tol=1e-9):
                by_state.setdefault(record_state(s, k), []).append(np.asarray(s.order, dtype=np.int64))
        tag = mu_tag(mu)
        if len(by_state) < 2:
            out[f"qe_ks_{tag}"] = out[f"qe_ks_err_{tag}"] = math.nan
            continue
        orders = {k: np.concatenate(v) for k, v in by_state.items()}
        e_max = max(int(o.max()) for o in orders.values())
        counts = {k: np.bincount(o, minlength=e_max + 1)[3:] for k, o in orders.items()}
        keys = sorted(counts)
        pairs = [(a, b) for i, a in enumerate(keys) for b in keys[i + 1:]]
        cdf = {k: _order_cdf(c) for k, c in counts.items()}
        out[f"qe_ks_{tag}"] = float(max(np.abs(cdf[a] - cdf[b]).max() for a, b in pairs))
        if n_boot >= 2:
            boot = {k: _order_cdf(rng.multinomial(int(c.sum()), c / c.sum(), size=n_boot)) for k, c in counts.items()}
            ks = np.max([np.abs(boot[a] - boot[b]).max(axis=1) for a, b in pairs], axis=0)
            out[f"qe_ks_err_{tag}"] = float(ks.std(ddof=1))
        else:
            out[f"qe_ks_err_{tag}"] = math.nan
    return out


def cut_and_sigma_numbers(assemblies: Sequence[Any], n_boot: int) -> tuple[dict[str, Any], Any, Any, bool]:
    """Chapter 03's σ_r and cut numbers from the cell orders alone (records or digests alike).

    Parameters
    ----------
    assemblies : sequence of SystemStructure or digest assemblies
        One per assembly (seeds pooled); ``order``, ``mu``, the initial state and ``summary["z_mean"]`` are read.
    n_boot : int
        Bootstrap resamples of the free cut's error (:func:`free_cut_bootstrap`, seed 0).

    Returns
    -------
    numbers : dict
        ``sigma_r``, ``sigma_r_err`` (the fit with the cut fixed, :func:`fit_order_collapse`), ``sigma_chi2`` (nan:
        the fits are unweighted), ``sigma_r_free``, ``e_cut_free``, ``e_cut_free_err`` (the free fit and its
        bootstrap error), ``e_prime_min`` (the smallest e′ of any point), ``n_below_cut`` (points with e′ below
        :data:`~quadrons.assemblies.PAPER_E_CUT`) and the numbers of :func:`sigma_r_per_assembly`.
    sigma_fit, free_fit : FitResult
        The fits with the cut fixed and free.
    weighted : bool
        Whether the fits are weighted (False).
    """
    sigma_fit, free_fit, weighted, x = fit_order_collapse(assemblies)
    numbers = dict(sigma_r=sigma_fit.params["sigma_r"], sigma_r_err=sigma_fit.errors["sigma_r"],
                   sigma_chi2=sigma_fit.reduced_chi2 if weighted else math.nan,
                   sigma_r_free=free_fit.params["sigma_r"], e_cut_free=free_fit.params["e_cut"],
                   e_cut_free_err=free_cut_bootstrap(assemblies, n_boot=n_boot), e_prime_min=float(x.min()),
                   n_below_cut=int(np.count_nonzero(x < statistics.PAPER_E_CUT)))
    numbers.update(sigma_r_per_assembly(assemblies))
    return numbers, sigma_fit, free_fit, weighted


def order_collapse_metrics(assemblies: Sequence[Any], n_boot: int) -> tuple[Any, Any]:
    """Collapse of ē e Q(e) against e′ and of e Q(e) against e (each record needs ``order``, ``cell_order`` and
    ``cell``); (None, None) below two assemblies.

    Each quadron's order is spread over its interval (:func:`spread_orders`, a generator seeded 0) and the samples
    compared by :func:`~quadrons.statistics.collapse_metric`, the cells as clusters.

    Parameters
    ----------
    assemblies : sequence of SystemStructure
        One per assembly (seeds pooled), with ``order`` (per cell), ``cell_order`` and ``cell`` (per quadron).
    n_boot : int
        Bootstrap resamples (cells resampled) of the metrics.

    Returns
    -------
    collapsed, raw : CollapseMetric or None
        The collapse of ē e Q(e) against e′ and of e Q(e) against e; both None with fewer than two assemblies.
    """
    if len(assemblies) < 2:
        return None, None
    rng = np.random.default_rng(0)
    groups = [s.cell for s in assemblies]
    collapsed = statistics.collapse_metric([spread_orders(s, True, rng) for s in assemblies], groups=groups,
                                           n_boot=n_boot)
    raw = statistics.collapse_metric([spread_orders(s, False, rng) for s in assemblies], groups=groups,
                                     n_boot=n_boot)
    return collapsed, raw


def cell_order_evidence(assemblies: Sequence[Any], n_boot: int = 200) -> CellOrderEvidence:
    """Share of large cells at the lowest and highest friction, the width σ_r of the collapse of Q(e) (Sec. IV B,
    Eq. 14; the paper's 0.082) and the collapse metrics of ē e Q(e) against e′ and e Q(e) against e.

    Parameters
    ----------
    assemblies : sequence of SystemStructure
        One per assembly (seeds pooled).
    n_boot : int
        Bootstrap resamples (cells resampled) for the errors and the collapse metrics.

    Returns
    -------
    CellOrderEvidence
        ``numbers`` holds ``mu_low``, ``mu_high``, ``large_low``, ``large_high`` (the fraction of cells of order
        >= 6, mean over the assemblies at that mu), the numbers of :func:`cut_and_sigma_numbers`,
        ``ratio_collapsed``, ``ratio_raw``, ``ks_collapsed``, ``ks_raw`` (+ ``_err``; nan below two assemblies)
        and those of :func:`qe_initial_state_ks`.
    """
    mus = np.array([float(s.mu) for s in assemblies])
    large = np.array([float(np.mean(s.order >= 6)) for s in assemblies])
    numbers: dict[str, Any] = {"mu_low": float(mus.min()), "mu_high": float(mus.max()),
                               "large_low": float(large[mus == mus.min()].mean()),
                               "large_high": float(large[mus == mus.max()].mean())}
    cut_sigma, sigma_fit, free_fit, weighted = cut_and_sigma_numbers(assemblies, n_boot)
    numbers.update(cut_sigma)
    m_collapsed, m_raw = order_collapse_metrics(assemblies, n_boot)
    numbers.update(ratio_collapsed=m_collapsed.ratio if m_collapsed else math.nan,
                   ratio_raw=m_raw.ratio if m_raw else math.nan,
                   ks_collapsed=m_collapsed.spread if m_collapsed else math.nan,
                   ks_collapsed_err=m_collapsed.spread_error if m_collapsed else math.nan,
                   ks_raw=m_raw.spread if m_raw else math.nan,
                   ks_raw_err=m_raw.spread_error if m_raw else math.nan)
    numbers.update(qe_initial_state_ks(assemblies, n_boot=n_boot))
    return CellOrderEvidence(sigma_fit=sigma_fit, free_fit=free_fit, weighted=weighted, metric_collapsed=m_collapsed,
                             metric_raw=m_raw, numbers=numbers)
