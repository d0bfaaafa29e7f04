"""The numbers the paper's claims are judged by, computed from the assemblies' records (one function per chapter).

Chapters 01-04 of the book compute, besides their figures, the few numbers that decide each of the paper's
statistical claims (the rules are in :mod:`quadrons.verdicts`). They are computed here, once, so that the same code
gives them at any scale: the chapters call these functions on the records they tessellate, and
:func:`quadrons.digest.digest_ensemble` calls them on the paper-scale records and stores the result
(``evidence.json`` of a digest), from which the verdicts chapter judges the claims at the paper's own size.

Each function takes :class:`~quadrons.structure.SystemStructure` records (or, for :func:`packing_numbers`, rows
with ``initial_state``, ``mu``, ``z_mean``, ``phi``) and returns a dataclass whose ``numbers`` dict holds the values
under the names the chapters glue; the other fields are the objects the chapters draw (fits, metrics). A number a
record set cannot give (no assembly at mu = 0.01, an order too rare) is ``nan``.

The keys, by chapter:

- ``01_packing`` (:func:`packing_numbers`): ``z_<S>_mu001``, ``phi_<S>_mu001``, ``z_<S>_mu10``, ``phi_<S>_mu10``
  for S = LIS, IIS, DIS (means over seeds);
- ``02_phi_prime`` (:func:`z_phi_scatter`, :func:`pu_evidence`): ``zfit_rms_phi``, ``zfit_rms_phi_prime``,
  ``zfit_ratio``; ``pu_form``, ``alpha``, ``alpha_err``, ``pu_chi2``, ``pu_ks``, ``ratio_u``, ``ratio_v``,
  ``ks_u``, ``ks_v`` (over the paper's states LIS and DIS where present);
- ``03_cell_order`` (:func:`cell_order_evidence`): ``mu_low``, ``mu_high``, ``large_low``, ``large_high``,
  ``sigma_r``, ``sigma_r_err``, ``sigma_chi2``, ``sigma_r_free``, ``e_cut_free``, ``n_below_cut``,
  ``ratio_collapsed``, ``ratio_raw``;
- ``04_conditional_pdfs`` (:func:`conditional_evidence`): ``n_points``, ``n_above_rpc``, ``mu_low``, ``mu_high``,
  ``gamma_low_e<e>``/``gamma_high_e<e>`` (e = 4, 5, 6), ``argmin_low``, ``argmin_high``, ``ratio_e<e>``
  (e = 3 ... 10), ``ratio_u``, ``ratio_eq``, ``r_within``, ``r_within_lo``, ``r_within_hi``, ``r_pooled``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import statistics

__all__ = ["PAPER_MU001", "PAPER_STATES", "CHAPTERS", "packing_numbers", "z_phi_scatter", "PuEvidence",
           "pu_evidence", "CellOrderEvidence", "fit_order_collapse", "cell_order_evidence", "ConditionalEvidence",
           "conditional_evidence", "evidence"]

#: The paper's only printed (z_mean, phi) values: the three mu = 0.01 assemblies (Section III).
PAPER_MU001 = {"LIS": (3.941, 0.840), "IIS": (3.944, 0.842), "DIS": (3.943, 0.843)}

#: The paper's systems of Figs. 6, 10 and 11 ("all the 10 systems generated from LIS and DIS").
PAPER_STATES = ("LIS", "DIS")

#: The chapters whose numbers :func:`evidence` computes, in order.
CHAPTERS = ("01_packing", "02_phi_prime", "03_cell_order", "04_conditional_pdfs")

_STATES = ("LIS", "IIS", "DIS")


def _get(row: Any, key: str) -> Any:
    if isinstance(row, Mapping):
        return row[key]
    if hasattr(row, key):
        return getattr(row, key)
    return row.summary[key]  # a SystemStructure (or digest) keeps z_mean and phi in its summary


def _state_of(row: Any) -> str:
    if isinstance(row, Mapping) and "initial_state" in row:
        return str(row["initial_state"])
    return str(getattr(row, "initial_state"))


def packing_numbers(rows: Any) -> dict[str, float]:
    """z̄ and φ of each initial state at mu = 0.01 and at mu = 10, means over seeds (nan where absent).

    Parameters
    ----------
    rows : DataFrame, sequence of mappings, or records (SystemStructure, AssemblyDigest)
        With ``initial_state`` (``"LIS"``, ``"IIS"``, ``"DIS"``), ``mu``, ``z_mean`` and ``phi`` (one per run).

    Returns
    -------
    dict
        ``z_<S>_mu001``, ``phi_<S>_mu001``, ``z_<S>_mu10``, ``phi_<S>_mu10``.
    """
    if hasattr(rows, "to_dict") and hasattr(rows, "columns"):  # a pandas DataFrame
        rows = rows.to_dict("records")
    rows = list(rows)
    out: dict[str, float] = {}
    for tag, mu in (("mu001", 0.01), ("mu10", 10.0)):
        for state in _STATES:
            sel = [r for r in rows if _state_of(r) == state and math.isclose(float(_get(r, "mu")), mu, rel_tol=1e-9)]
            out[f"z_{state}_{tag}"] = float(np.mean([float(_get(r, "z_mean")) for r in sel])) if sel else math.nan
            out[f"phi_{state}_{tag}"] = float(np.mean([float(_get(r, "phi")) for r in sel])) if sel else math.nan
    return out


def _rms_about_one_curve(x: np.ndarray, z: np.ndarray) -> float:
    """Root-mean-square scatter of z about one least-squares quadratic in x (a line for 2 points)."""
    if x.size < 2:
        return math.nan
    coef = np.polyfit(x, z, deg=min(2, x.size - 1))
    return float(np.sqrt(np.mean((z - np.polyval(coef, x)) ** 2)))


def z_phi_scatter(systems: Sequence[Any]) -> dict[str, float]:
    """Is z̄ one function of φ′ for all initial states (Sec. IV A)? The scatter of z̄ about one quadratic in φ′
    against the same in φ, over all runs.

    Returns
    -------
    dict
        ``zfit_rms_phi``, ``zfit_rms_phi_prime`` and their ratio ``zfit_ratio`` (below 1: φ′ orders the runs
        better than φ).
    """
    z = np.array([float(s.summary["z_mean"]) for s in systems])
    rms_phi = _rms_about_one_curve(np.array([float(s.summary["phi"]) for s in systems]), z)
    rms_phi_prime = _rms_about_one_curve(np.array([float(s.summary["phi_prime"]) for s in systems]), z)
    ratio = rms_phi_prime / rms_phi if rms_phi > 0 else math.nan
    return {"zfit_rms_phi": rms_phi, "zfit_rms_phi_prime": rms_phi_prime, "zfit_ratio": ratio}


def _paper_subset(assemblies: Sequence[Any]) -> list:
    present = {s.initial_state for s in assemblies}
    states = [s for s in PAPER_STATES if s in present]
    return [s for s in assemblies if not states or s.initial_state in states]


@dataclass(frozen=True, eq=False)
class PuEvidence:
    """The fit of P(u) and its collapse (chapter 02).

    Attributes
    ----------
    shown : list
        The assemblies used (the paper's states LIS and DIS where present, else all).
    fits : dict
        :class:`~quadrons.statistics.PuFit` per rational form tried.
    fit : PuFit
        The form with the smallest reduced chi-square.
    metric_u, metric_v : CollapseMetric
        The collapse of P(u) and, for contrast, of P(v) over ``shown``.
    numbers : dict
    """

    shown: list
    fits: dict
    fit: Any
    metric_u: Any
    metric_v: Any
    numbers: dict = field(default_factory=dict)


def pu_evidence(assemblies: Sequence[Any], bins: Any = 50, n_boot: int = 200, pu_form: str | None = None) -> PuEvidence:
    """Fit :math:`P(u) = f(u) e^{-\\alpha u}` to the pooled u of the paper's states (Sec. IV A, Fig. 5) and measure
    the collapse of P(u) and P(v) across assemblies (:func:`~quadrons.statistics.collapse_metric`).

    Parameters
    ----------
    assemblies : sequence of SystemStructure
        One per assembly (seeds pooled).
    bins, n_boot : see :func:`~quadrons.statistics.fit_pu`
    pu_form : str, optional
        A key of :data:`~quadrons.statistics.PU_FORMS`; None tries them all and keeps the best.
    """
    from .structure import pooled

    shown = _paper_subset(assemblies)
    u, cells = pooled(shown, "u")
    forms = [pu_form] if pu_form else list(statistics.PU_FORMS)
    fits = {form: statistics.fit_pu(u, bins=bins, groups=cells, n_boot=n_boot, form=form) for form in forms}
    fit = min(fits.values(), key=lambda f: f.reduced_chi2)
    groups = [s.cell for s in shown]
    if len(shown) >= 2:
        m_u = statistics.collapse_metric([s.u for s in shown], groups=groups, n_boot=n_boot)
        m_v = statistics.collapse_metric([s.v for s in shown], groups=groups, n_boot=n_boot)
    else:
        m_u = m_v = None
    numbers = {"pu_form": fit.form, "alpha": fit.alpha, "alpha_err": fit.alpha_error, "pu_chi2": fit.reduced_chi2,
               "pu_ks": fit.ks, "ratio_u": m_u.ratio if m_u else math.nan, "ratio_v": m_v.ratio if m_v else math.nan,
               "ks_u": m_u.spread if m_u else math.nan, "ks_v": m_v.spread if m_v else math.nan}
    return PuEvidence(shown=shown, fits=fits, fit=fit, metric_u=m_u, metric_v=m_v, numbers=numbers)


def _spread_orders(s: Any, rescale: bool, rng: np.random.Generator) -> np.ndarray:
    """Each quadron's cell order spread uniformly over its interval (width 1/ē² in e′ = (e - ē)/ē², 1 in e).

    A sample then has the step density ē e Q(e) (or e Q(e)) rather than atoms at positions that differ between
    assemblies: the Kolmogorov-Smirnov distance between two shifted lattices measures the shift, not the shapes.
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


def fit_order_collapse(assemblies: Sequence[Any], n_boot: int = 200) -> tuple[Any, Any, bool, np.ndarray]:
    """The truncated Gaussian (Eq. 14) fitted to the collapsed ē e Q(e) of every assembly, cut fixed at the paper's
    e′ = -0.076 and free. Reads only each record's cell orders (``order``), so digests serve as well as records.

    Returns
    -------
    sigma_fit, free_fit : FitResult
    weighted : bool
        Whether the fits are weighted by the bootstrap errors (orders seen in a single cell have none: unweighted).
    e_prime : ndarray
        The points' e′, all assemblies.
    """
    collapsed = [statistics.collapsed_order_density(statistics.cell_order_distribution(s.order, n_boot=n_boot))
                 for s in assemblies]
    x, y, y_err = (np.concatenate(parts) for parts in zip(*collapsed))
    weighted = bool(np.all(y_err > 0))
    sigma_fit = statistics.fit_sigma_r(x, y, y_err if weighted else None)
    free_fit = statistics.fit_sigma_r(x, y, y_err if weighted else None, free_cut=True)
    return sigma_fit, free_fit, weighted, x


def cell_order_evidence(assemblies: Sequence[Any], n_boot: int = 200) -> CellOrderEvidence:
    """Share of large cells at the lowest and highest friction, the width σ_r of the collapse of Q(e) (Sec. IV B,
    Eq. 14; the paper's 0.082) and the collapse metrics of ē e Q(e) against e′ and e Q(e) against e.

    Parameters
    ----------
    assemblies : sequence of SystemStructure
        One per assembly (seeds pooled).
    n_boot : int
        Bootstrap resamples (cells resampled) for the errors and the collapse metrics.
    """
    mus = np.array([float(s.mu) for s in assemblies])
    large = np.array([float(np.mean(s.order >= 6)) for s in assemblies])
    numbers: dict[str, Any] = {"mu_low": float(mus.min()), "mu_high": float(mus.max()),
                               "large_low": float(large[mus == mus.min()].mean()),
                               "large_high": float(large[mus == mus.max()].mean())}
    sigma_fit, free_fit, weighted, x = fit_order_collapse(assemblies, n_boot=n_boot)
    numbers.update(sigma_r=sigma_fit.params["sigma_r"], sigma_r_err=sigma_fit.errors["sigma_r"],
                   sigma_chi2=sigma_fit.reduced_chi2 if weighted else math.nan,
                   sigma_r_free=free_fit.params["sigma_r"], e_cut_free=free_fit.params["e_cut"],
                   n_below_cut=int(np.count_nonzero(x < statistics.PAPER_E_CUT)))
    m_collapsed = m_raw = None
    if len(assemblies) >= 2:
        rng = np.random.default_rng(0)
        groups = [s.cell for s in assemblies]
        m_collapsed = statistics.collapse_metric([_spread_orders(s, True, rng) for s in assemblies], groups=groups,
                                                 n_boot=n_boot)
        m_raw = statistics.collapse_metric([_spread_orders(s, False, rng) for s in assemblies], groups=groups,
                                           n_boot=n_boot)
    numbers.update(ratio_collapsed=m_collapsed.ratio if m_collapsed else math.nan,
                   ratio_raw=m_raw.ratio if m_raw else math.nan)
    return CellOrderEvidence(sigma_fit=sigma_fit, free_fit=free_fit, weighted=weighted, metric_collapsed=m_collapsed,
                             metric_raw=m_raw, numbers=numbers)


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
    """
    import pandas as pd

    gammas, points = [], []
    for s in assemblies:
        means = statistics.conditional_means(s.v, s.cell_order, groups=s.cell, n_boot=n_boot)
        keep = np.array([np.count_nonzero(s.order == e) >= min_cells for e in means.e], dtype=bool) & (means.e >= 3)
        gammas.append(statistics.gamma_ratio(means.e[keep], means.mean[keep], means.error[keep]))
        points += [{"mu": s.mu, "state": s.initial_state, "e": int(e), "gamma": g}
                   for e, g in zip(gammas[-1].e, gammas[-1].gamma)]
    points = pd.DataFrame(points, columns=["mu", "state", "e", "gamma"])
    numbers: dict[str, Any] = {"n_points": len(points), "n_above_rpc": int(np.count_nonzero(points["gamma"] > 1))}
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
        e_prime = [_spread_orders(s, True, rng) for s in assemblies]  # each order spread over its interval of e'
        e_metric = statistics.collapse_metric(e_prime, groups=groups, n_boot=n_boot)
        rows.append({"collapse": "ē e Q(e)", "ratio": e_metric.ratio, "spread": e_metric.spread,
                     "systems": len(assemblies)})
    for e in range(3, 11):
        chosen = [s for s in assemblies if np.count_nonzero(s.cell_order == e) >= min_quadrons]
        ratio = math.nan
        if len(chosen) >= 2:
            m = statistics.collapse_metric([s.v[s.cell_order == e] for s in chosen],
                                           groups=[s.cell[s.cell_order == e] for s in chosen], n_boot=n_boot)
            rows.append({"collapse": f"P(v|e = {e})", "ratio": m.ratio, "spread": m.spread, "systems": len(chosen)})
            ratio = m.ratio
        numbers[f"ratio_e{e}"] = ratio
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


def evidence(systems: Sequence[Any], n_boot: int = 200, pu_bins: Any = 50, pu_form: str | None = None,
             min_cells: int = 5, min_quadrons: int = 30) -> dict[str, dict[str, Any]]:
    """Every number of :data:`CHAPTERS`, as the chapters compute them with their default parameters.

    Parameters
    ----------
    systems : sequence of SystemStructure
        One per run (seeds are pooled here, as the chapters pool them).
    n_boot, pu_bins, pu_form, min_cells, min_quadrons
        The chapters' parameters of the same names (``pu_bins`` is chapter 02's ``bins``).

    Returns
    -------
    dict
        ``{chapter: {name: value}}`` for the chapters of :data:`CHAPTERS`.
    """
    from .structure import pool_seeds

    systems = list(systems)
    if not systems:
        raise ValueError("systems is empty: no evidence to compute")
    assemblies = pool_seeds(systems)
    return {
        "01_packing": packing_numbers(systems),
        "02_phi_prime": {**z_phi_scatter(systems), **pu_evidence(assemblies, bins=pu_bins, n_boot=n_boot,
                                                                  pu_form=pu_form).numbers},
        "03_cell_order": cell_order_evidence(assemblies, n_boot=n_boot).numbers,
        "04_conditional_pdfs": conditional_evidence(assemblies, n_boot=n_boot, min_cells=min_cells,
                                                    min_quadrons=min_quadrons).numbers,
    }
