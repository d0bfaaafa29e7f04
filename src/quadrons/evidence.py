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
  ``ks_u``, ``ks_v`` and their cluster-bootstrap errors ``ks_u_err``, ``ks_v_err`` (over the paper's states LIS
  and DIS where present);
- ``03_cell_order`` (:func:`cell_order_evidence`): ``mu_low``, ``mu_high``, ``large_low``, ``large_high``,
  ``sigma_r``, ``sigma_r_err``, ``sigma_chi2``, ``sigma_r_free``, ``e_cut_free``, ``n_below_cut``,
  ``ratio_collapsed``, ``ratio_raw``, ``ks_collapsed``, ``ks_raw`` (+ ``_err``); ``qe_ks_<mu>``, ``qe_ks_err_<mu>`` (:func:`qe_initial_state_ks`);
- ``04_conditional_pdfs`` (:func:`conditional_evidence`): ``n_points``, ``n_above_rpc``, ``mu_low``, ``mu_high``,
  ``gamma_low_e<e>``/``gamma_high_e<e>`` (e = 4, 5, 6), ``argmin_low``, ``argmin_high``, ``ratio_e<e>``
  and ``ks_e<e>`` (+ ``_err``) (e = 3 ... 10), ``ratio_u``, ``ratio_eq``, ``r_within``, ``r_within_lo``, ``r_within_hi``, ``r_pooled``.

Chapters 05 and 06 compare the packings with the free cell model (:data:`FCM_CHAPTERS`). Their numbers need what
the records do not keep: each packing tessellated with both grain vertices (:func:`tessellate_runs`) and the free
cells themselves. :func:`free_cell_evidence` and :func:`uniform_measure_evidence` compute them from those, and
:func:`fcm_evidence` draws the free cells (through the cache) and computes both, as the digest does:

- ``05_free_cell_model`` (:func:`free_cell_evidence`): the FCM's ``gamma_fcm_e<e>``, its minimum; the grain
  vertex in the packings (``dem_vertex_e3``, ...), against the model-packing gap (``fcm_dem_gap_e3``, ...); the
  disc sizes around the cells (``size_lo``, ``size_hi``); the mean P(v|e) differences at mu = 10
  (``d20_centroid_e<e>``, ``d20_centre_e<e>``); the minima of γ(e) (``argmin_centroid_low``, ...); the bound on v̄
  (``n_below``, ``n_assemblies``, ...);
- ``06_uniform_measure`` (:func:`uniform_measure_evidence`): the divergences from the model against their noise
  nulls (``n_above_v``, ...) and the equal-volume tests (``n_tests``, ``n_bonf``, ``n_bonf_own``,
  ``n_p05_calib``, ``n_rounder``, ``d_aspect_median``, ...).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import statistics
from .assemblies import INITIAL_STATES, PAPER_MU001, PAPER_STATES  # re-exported
from .verdicts import THRESHOLDS

__all__ = ["PAPER_MU001", "PAPER_STATES", "CHAPTERS", "packing_numbers", "z_phi_scatter", "PuEvidence",
           "pu_evidence", "CellOrderEvidence", "fit_order_collapse", "cell_order_evidence", "qe_initial_state_ks",
           "digest_evidence", "free_cut_bootstrap", "sigma_r_per_assembly", "sigma_r_points", "pu_tail_numbers", "cluster_mean_error", "fcm_gamma_error",
           "fcm_rises", "marginal_roundness", "ROUND_ORDERS", "gamma_minimum_sets", "GAMMA_MIN_CELLS", "rpc_violations", "rpc_bound_gammas", "rpc_bound_numbers",
           "mu_tag", "QE_MUS", "ConditionalEvidence",
           "conditional_evidence", "evidence", "FCM_CHAPTERS", "FCM_ORDERS", "UNIFORM_ORDERS", "TessellatedRun",
           "tessellate_runs", "FreeCellEvidence", "free_cell_evidence", "UniformMeasureEvidence", "centre_cells",
           "uniform_measure_evidence", "fcm_evidence", "FreeCellMeans"]

#: The chapters whose numbers :func:`evidence` computes, in order.
CHAPTERS = ("01_packing", "02_phi_prime", "03_cell_order", "04_conditional_pdfs")

_STATES = tuple(INITIAL_STATES)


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


def pu_tail_numbers(pdfs: Sequence[Any]) -> dict[str, float]:
    """Is the tail of P(u) exponential, with one rate for all assemblies? (the paper's eq. 8, judged by issue 18's
    rule, from histograms alone: records and digests give the same numbers on the same bins).

    Over the tail bins (u above the pooled density's maximum) where the pooled density lies between
    ``lo`` and ``hi`` times its maximum (:data:`quadrons.verdicts.THRESHOLDS` ``pu_tail``), ln P(u) is fitted by a
    straight line and by a parabola (unweighted least squares on the bin centres): ``pu_tail_curvature`` is how far
    the parabola departs from its chord over the range, |c| (u_hi - u_lo)^2 / 4, in units of ln P;
    ``pu_tail_slope`` the pooled line's slope (-alpha); ``pu_tail_slope_dev`` the largest relative departure of one
    assembly's slope (its own line on the same bins) from the pooled one; ``pu_tail_lo``, ``pu_tail_hi`` the range.

    Parameters
    ----------
    pdfs : sequence of Pdf
        Each assembly's P(u) on common bins (``quadrons.digest.U_EDGES``), with counts.
    """
    t = THRESHOLDS["pu_tail"]
    nan = {k: math.nan for k in ("pu_tail_curvature", "pu_tail_slope", "pu_tail_slope_dev", "pu_tail_lo",
                                 "pu_tail_hi")}
    if not pdfs:
        return nan
    edges = np.asarray(pdfs[0].edges, dtype=float)
    widths = np.diff(edges)
    centres = 0.5 * (edges[1:] + edges[:-1])
    counts = np.sum([np.asarray(p.counts, dtype=float) for p in pdfs], axis=0)
    dens = counts / (sum(int(p.n) for p in pdfs) * widths)
    peak = int(np.argmax(dens))
    tail = (np.arange(dens.size) > peak) & (dens >= t["lo"] * dens[peak]) & (dens <= t["hi"] * dens[peak])
    if np.count_nonzero(tail) < 4:
        return nan
    u, y = centres[tail], np.log(dens[tail])
    slope = float(np.polyfit(u, y, 1)[0])
    curvature = float(abs(np.polyfit(u, y, 2)[0]) * (u[-1] - u[0]) ** 2 / 4)
    devs = []
    for p in pdfs:
        c = np.asarray(p.counts, dtype=float)
        sel = tail & (c > 0)
        if np.count_nonzero(sel) >= 3:
            own = np.polyfit(centres[sel], np.log(c[sel] / (int(p.n) * widths[sel])), 1)[0]
            devs.append(abs(own / slope - 1.0))
    return {"pu_tail_curvature": curvature, "pu_tail_slope": slope,
            "pu_tail_slope_dev": float(max(devs)) if devs else math.nan, "pu_tail_lo": float(u[0]),
            "pu_tail_hi": float(u[-1])}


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
               "ks_u": m_u.spread if m_u else math.nan, "ks_v": m_v.spread if m_v else math.nan,
               "ks_u_err": m_u.spread_error if m_u else math.nan, "ks_v_err": m_v.spread_error if m_v else math.nan}
    numbers.update(pu_tail_numbers([statistics.histogram_pdf(s.u, statistics.U_EDGES, n_boot=0) for s in shown]))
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


def _collapsed_points(orders: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(e′, ē e Q(e)) of every assembly's cell orders, concatenated (Sec. IV B)."""
    xs, ys = [], []
    for order in orders:
        e, counts = np.unique(order, return_counts=True)
        e_mean = float(order.mean())
        xs.append(statistics.collapse_variable(e.astype(float), e_mean))
        ys.append(e_mean * e * counts / order.size)
    return np.concatenate(xs), np.concatenate(ys)


def fit_order_collapse(assemblies: Sequence[Any], n_boot: int = 200) -> tuple[Any, Any, bool, np.ndarray]:
    """The truncated Gaussian (Eq. 14) fitted to the collapsed ē e Q(e) of every assembly, cut fixed at the paper's
    e′ = -0.076 and free. Reads only each record's cell orders (``order``), so digests serve as well as records.

    The fits are **unweighted** (issue 18): weighted by the bootstrap errors of 10^5-10^6 cells, σ_r would be
    decided by the best-sampled orders to a statistical precision far below the model's own systematics (at the
    paper's size 0.0761 weighted, 0.0795 unweighted); the paper fits by eye. The covariance is scaled by the
    residual variance.

    Returns
    -------
    sigma_fit, free_fit : FitResult
    weighted : bool
        False (the fits are unweighted; kept for the callers that report it).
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
    for s in assemblies:
        order = np.asarray(s.order, dtype=np.int64)
        z = s.summary.get("z_mean") if isinstance(getattr(s, "summary", None), Mapping) else None
        err = math.nan
        if n_boot >= 2 and order.size:
            e, counts = np.unique(order, return_counts=True)
            draws = [fit(np.repeat(e, rng.multinomial(order.size, counts / order.size))) for _ in range(n_boot)]
            draws = [d for d in draws if math.isfinite(d)]
            err = float(np.std(draws, ddof=1)) if len(draws) >= 2 else math.nan
        rows.append({"state": _state_of(s), "mu": float(s.mu),
                     "z_mean": float(z) if isinstance(z, (int, float)) else math.nan,
                     "sigma_r": fit(order), "sigma_r_err": err})
    return pd.DataFrame(rows, columns=["state", "mu", "z_mean", "sigma_r", "sigma_r_err"])


def sigma_r_per_assembly(assemblies: Sequence[Any]) -> dict[str, float]:
    """σ_r fitted (unweighted, cut at -0.076) to each assembly's own collapsed Q(e) (:func:`sigma_r_points`), and
    its trend with z̄: the slope and correlation of σ_r against z̄ over the assemblies (issue 18: the pooled value
    hides a dependence on the packing if there is one).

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
    resamples or when no resample could be fitted twice."""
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
    """The number-name tag of a friction coefficient: 0.01 -> ``mu001``, 0.5 -> ``mu05``, 10 -> ``mu10``."""
    return "mu" + f"{float(mu):g}".replace(".", "")


#: The friction coefficients whose Q(e) the initial states are compared at (the paper's five).
QE_MUS = (0.01, 0.1, 0.2, 0.5, 10.0)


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
        for s in assemblies:
            if math.isclose(float(s.mu), mu, rel_tol=1e-9):
                by_state.setdefault(_state_of(s), []).append(np.asarray(s.order, dtype=np.int64))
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


def digest_evidence(d: Any, n_boot: int = 200) -> dict:
    """A digest's evidence (``d.evidence``, computed on the full records when it was made), completed with the
    numbers that its own tables decide and that it predates: those read from the cell orders alone, from each
    assembly's order counts, which the digest keeps whole (chapter 03's σ_r and cut fits as
    :func:`fit_order_collapse` now makes them, with :func:`free_cut_bootstrap`, and :func:`qe_initial_state_ks`).
    A digest that already has them is left as it is."""
    ev = {k: dict(v) for k, v in (d.evidence or {}).items()}
    if "03_cell_order" in ev and "e_cut_free_err" not in ev["03_cell_order"]:
        # the order-only numbers of chapter 03, by the rules in force (unweighted fits, the cut's bootstrap error)
        ev["03_cell_order"].update(_cut_and_sigma_numbers(list(d), n_boot)[0])
    if "02_phi_prime" in ev and "pu_tail_curvature" not in ev["02_phi_prime"]:
        ev["02_phi_prime"].update(pu_tail_numbers([a.pdf("u") for a in _paper_subset(list(d))]))
    if "03_cell_order" in ev and "ks_collapsed" not in ev["03_cell_order"]:
        # the collapse of Q(e): a digest keeps every cell's order, and a cell of order e has e quadrons, so the
        # per-quadron orders and their cells are rebuilt exactly
        class _Cells:
            def __init__(self, a):
                self.order = a.order
                self.cell_order = np.repeat(self.order, self.order)
                self.cell = np.repeat(np.arange(self.order.size), self.order)

        mc, mr = _order_collapse_metrics([_Cells(a) for a in d], n_boot)
        if mc is not None:
            ev["03_cell_order"].update(ks_collapsed=mc.spread, ks_collapsed_err=mc.spread_error, ks_raw=mr.spread,
                                       ks_raw_err=mr.spread_error)
    if "03_cell_order" in ev and not any(k.startswith("qe_ks_") for k in ev["03_cell_order"]):
        ev["03_cell_order"].update(qe_initial_state_ks(list(d), n_boot=n_boot))
    if "04_conditional_pdfs" in ev and "gamma_hit_LIS" not in ev["04_conditional_pdfs"]:
        # γ(e) from the digest's conditional means (with their bootstrap errors, cells resampled)
        gammas = [statistics.gamma_ratio(a.conditional.e[a.conditional.e >= 3], a.conditional.mean[a.conditional.e >= 3],
                                         a.conditional.error[a.conditional.e >= 3]) for a in d]
        ev["04_conditional_pdfs"].update(gamma_minimum_sets([a.initial_state for a in d], gammas,
                                                            [a.order for a in d]))
    if "04_conditional_pdfs" in ev and "n_above_rpc_sig" not in ev["04_conditional_pdfs"]:
        # the digest's conditional means at the orders the chapter uses (at least 5 cells)
        kept = []
        for a in d:
            counts = np.bincount(a.order)
            keep = np.array([e >= 3 and e < counts.size and counts[e] >= 5 for e in a.conditional.e], dtype=bool)
            kept.append(statistics.gamma_ratio(a.conditional.e[keep], a.conditional.mean[keep],
                                               a.conditional.error[keep]))
        ev["04_conditional_pdfs"]["n_above_rpc_sig"] = rpc_violations(kept)
    return ev


def _cut_and_sigma_numbers(assemblies: Sequence[Any], n_boot: int) -> tuple[dict[str, Any], Any, Any, bool]:
    """Chapter 03's σ_r and cut numbers from the cell orders alone (records or digests alike)."""
    sigma_fit, free_fit, weighted, x = fit_order_collapse(assemblies, n_boot=n_boot)
    numbers = dict(sigma_r=sigma_fit.params["sigma_r"], sigma_r_err=sigma_fit.errors["sigma_r"],
                   sigma_chi2=sigma_fit.reduced_chi2 if weighted else math.nan,
                   sigma_r_free=free_fit.params["sigma_r"], e_cut_free=free_fit.params["e_cut"],
                   e_cut_free_err=free_cut_bootstrap(assemblies, n_boot=n_boot), e_prime_min=float(x.min()),
                   n_below_cut=int(np.count_nonzero(x < statistics.PAPER_E_CUT)))
    numbers.update(sigma_r_per_assembly(assemblies))
    return numbers, sigma_fit, free_fit, weighted


def _order_collapse_metrics(assemblies: Sequence[Any], n_boot: int) -> tuple[Any, Any]:
    """Collapse of ē e Q(e) against e′ and of e Q(e) against e (each record needs ``order``, ``cell_order`` and
    ``cell``); (None, None) below two assemblies."""
    if len(assemblies) < 2:
        return None, None
    rng = np.random.default_rng(0)
    groups = [s.cell for s in assemblies]
    collapsed = statistics.collapse_metric([_spread_orders(s, True, rng) for s in assemblies], groups=groups,
                                           n_boot=n_boot)
    raw = statistics.collapse_metric([_spread_orders(s, False, rng) for s in assemblies], groups=groups,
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
    """
    mus = np.array([float(s.mu) for s in assemblies])
    large = np.array([float(np.mean(s.order >= 6)) for s in assemblies])
    numbers: dict[str, Any] = {"mu_low": float(mus.min()), "mu_high": float(mus.max()),
                               "large_low": float(large[mus == mus.min()].mean()),
                               "large_high": float(large[mus == mus.max()].mean())}
    cut_sigma, sigma_fit, free_fit, weighted = _cut_and_sigma_numbers(assemblies, n_boot)
    numbers.update(cut_sigma)
    m_collapsed, m_raw = _order_collapse_metrics(assemblies, n_boot)
    numbers.update(ratio_collapsed=m_collapsed.ratio if m_collapsed else math.nan,
                   ratio_raw=m_raw.ratio if m_raw else math.nan,
                   ks_collapsed=m_collapsed.spread if m_collapsed else math.nan,
                   ks_collapsed_err=m_collapsed.spread_error if m_collapsed else math.nan,
                   ks_raw=m_raw.spread if m_raw else math.nan,
                   ks_raw_err=m_raw.spread_error if m_raw else math.nan)
    numbers.update(qe_initial_state_ks(assemblies, n_boot=n_boot))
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


def cluster_mean_error(values: Any, clusters: Any) -> float:
    """Standard error of the mean of ``values`` when they come in clusters (the quadrons of one cell): the
    cluster-robust (linearised ratio) estimator, sqrt(C / (C - 1) sum_c (S_c - m n_c)^2) / N, with S_c and n_c the
    sum and count of cluster c, m the mean, N the number of values, C the number of clusters."""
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
    (a point without an error counts if it lies above at all)."""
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
    by ``suffix`` (chapter 05 gives the disc-centre vertex's as ``_centre``)."""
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
    """
    import pandas as pd

    gammas = rpc_bound_gammas(assemblies, n_boot=n_boot, min_cells=min_cells)
    points = pd.DataFrame([{"mu": s.mu, "state": s.initial_state, "e": int(e), "gamma": g}
                           for s, gr in zip(assemblies, gammas) for e, g in zip(gr.e, gr.gamma)],
                          columns=["mu", "state", "e", "gamma"])
    numbers: dict[str, Any] = rpc_bound_numbers(gammas)
    numbers.update(gamma_minimum_sets([_state_of(s) for s in assemblies], gammas, [s.order for s in assemblies]))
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


# ------------------------------------------------------------------------ 05 free cell model, 06 uniform measure
#: The chapters whose numbers need the free cell model and both grain vertices (:func:`free_cell_evidence`,
#: :func:`uniform_measure_evidence`): computed from the packings themselves, not from their records.
FCM_CHAPTERS = ("05_free_cell_model", "06_uniform_measure")

#: Cell orders of the free cell model in chapter 05 (and the digest), and those compared in chapter 06.
FCM_ORDERS = (3, 4, 5, 6, 7, 8, 9, 10, 11, 12)
UNIFORM_ORDERS = (3, 4, 5, 6, 7, 8)


@dataclass(frozen=True, eq=False)
class TessellatedRun:
    """What chapters 05 and 06 need of one packing tessellated with both grain vertices (:func:`tessellate_runs`).

    The tessellations themselves are not kept (some 45 MB at 20,000 discs); these fields are about a tenth of it,
    so that the digest of a large ensemble holds every run at once.

    Attributes
    ----------
    mu, initial_phi : float
    seed : int
    record : SystemStructure
        :func:`~quadrons.structure.structure_of` with ``tessellate(packing)``: the grain vertex at the centroid of
        the grain's contact points (the paper's analysis, chapters 01-04).
    record_centre : SystemStructure
        The same with ``tessellate(packing, grain_vertex="centre")``: the disc centre, as in v_RPC and the free
        cell model.
    n_negative : int
        Quadrons of negative signed area in the two tessellations together.
    disc_area_visits : dict
        e -> (grain visits around the cells of order e, the sum of their disc areas over the mean disc area), all
        cells of the centroid-vertex tessellation.
    cells : dict
        The disc-centre tessellation's non-wrapping cells: per quadron ``v`` (V_q over the mean disc area) and
        ``quadron_order``; per cell ``volume`` (area over the mean disc area), ``own`` (area over the mean area
        of its own discs), ``aspect`` (aspect ratio) and ``order``.
    """

    mu: float
    initial_phi: float
    seed: int
    record: Any = field(repr=False)
    record_centre: Any = field(repr=False)
    n_negative: int = 0
    disc_area_visits: dict = field(default_factory=dict, repr=False)
    cells: dict = field(default_factory=dict, repr=False)


def _disc_area_visits(t: Any) -> dict[int, tuple[int, float]]:
    area = np.pi * t.radii[t.grain] ** 2 / t.mean_grain_area
    out = {}
    for e in np.unique(t.cell_order):
        sel = t.cell_order == e
        out[int(e)] = (int(sel.sum()), float(area[sel].sum()))
    return out


def _centre_cell_arrays(t: Any) -> dict[str, np.ndarray]:
    keep = ~np.asarray(t.wraps)
    q = keep[t.cell]
    own = np.bincount(t.cell, weights=np.pi * t.radii[t.grain] ** 2, minlength=t.n_cells) / t.order  # its discs' area
    return {"v": t.area[q] / t.mean_grain_area, "quadron_order": t.cell_order[q],
            "volume": t.cell_area[keep] / t.mean_grain_area, "own": t.cell_area[keep] / own[keep],
            "aspect": t.aspect_ratio[keep], "order": t.order[keep]}


def tessellate_runs(packings: Sequence[Any], specs: Sequence[Any] | None = None) -> list[TessellatedRun]:
    """Tessellate each packing with both grain vertices and keep what chapters 05 and 06 need.

    Parameters
    ----------
    packings : sequence of Packing
    specs : sequence of ProtocolParams, optional
        Their parameters (mu, initial_phi, seed); default each packing's ``metadata["params"]``.

    Returns
    -------
    list of TessellatedRun
    """
    from .structure import assembly_params, structure_of
    from .tessellation import tessellate

    packings = list(packings)
    specs = [None] * len(packings) if specs is None else list(specs)
    if len(specs) != len(packings):
        raise ValueError(f"{len(packings)} packings but {len(specs)} specs")
    out = []
    for p, s in zip(packings, specs):
        mu, phi0, seed = assembly_params(p, s)
        t_centroid, t_centre = tessellate(p), tessellate(p, grain_vertex="centre")
        out.append(TessellatedRun(
            mu=mu, initial_phi=phi0, seed=seed, record=structure_of(p, s, tessellation=t_centroid),
            record_centre=structure_of(p, s, tessellation=t_centre),
            n_negative=int(np.count_nonzero(t_centre.signed_area < 0) + np.count_nonzero(t_centroid.signed_area < 0)),
            disc_area_visits=_disc_area_visits(t_centroid), cells=_centre_cell_arrays(t_centre)))
    return out


@dataclass(frozen=True, eq=False)
class FreeCellEvidence:
    """The free cell model against the packings (chapter 05, the paper's Section V).

    Attributes
    ----------
    assemblies, assemblies_centre : list of SystemStructure
        The assemblies (seeds pooled) with the centroid vertex and with the disc centre.
    vertex : DataFrame
        One row per (assembly, e) with at least ``min_cells`` cells: γ(e) with each vertex and their difference.
    by_order : DataFrame
        ``vertex`` averaged per order (``assemblies``, ``centroid``, ``centre``, ``mean_difference``, ``smallest``,
        ``largest``).
    sizes : DataFrame
        Mean disc area per grain visit around the cells of each order over the mean disc area, per mu (rows) and e
        (columns); nan where an order has fewer than 5 e visits.
    means : DataFrame
        Mean quadron volume per order at ``mu20``: the packings pooled (both vertices) and the FCM, and the
        differences FCM - DEM.
    gamma_table : DataFrame
        γ(e) per mu (rows) and e (columns), both vertices, mean over the initial states.
    prediction : DataFrame
        Per assembly: v̄ (DEM), the FCM prediction of Fig. 21 with the assembly's own Q(e), their ratio, coverage.
    mu20 : float
        The friction of the paper's Fig. 20 (10, else the highest).
    numbers : dict
    """

    assemblies: list
    assemblies_centre: list
    vertex: Any
    by_order: Any
    sizes: Any
    means: Any
    gamma_table: Any
    prediction: Any
    mu20: float
    numbers: dict = field(default_factory=dict)


def _gamma_points(records: Sequence[Any], column: str, min_cells: int):
    """γ(e) of every assembly at the orders with at least ``min_cells`` cells (a DataFrame)."""
    import pandas as pd

    rows = []
    for s in records:
        m = statistics.conditional_means(s.v, s.cell_order, groups=s.cell, n_boot=0)
        for e, vbar in zip(m.e, m.mean):
            cells = int(np.count_nonzero(s.order == e))
            if e >= 3 and cells >= min_cells:
                rows.append({"assembly": s.label, "mu": s.mu, "state": s.initial_state, "e": int(e), "cells": cells,
                             column: vbar / statistics.v_rpc(int(e))})
    return pd.DataFrame(rows, columns=["assembly", "mu", "state", "e", "cells", column])


def fcm_gamma_error(fc: Any) -> float:
    """Standard error of a free-cell ensemble's γ_FCM(e): the cluster-robust error of its mean quadron volume
    (each cell's e quadrons a cluster; the cells are independent draws) over v_RPC(e). A :class:`FreeCellMeans`
    carries it as ``gamma_error``."""
    if hasattr(fc, "gamma_error"):
        return float(fc.gamma_error)
    if not fc.n_cells:
        return math.nan
    return cluster_mean_error(fc.v, np.repeat(np.arange(fc.n_cells), fc.order)) / fc.v_rpc


def fcm_rises(gamma: Mapping[int, float], errors: Mapping[int, float],
              n_errors: float = THRESHOLDS["fcm_gamma"]["n_errors"]) -> int:
    """Orders after the minimum of γ_FCM(e) where it lies above the minimum by more than ``n_errors`` errors (of
    the difference); nan errors count as zero."""
    es = sorted(gamma)
    j = min(es, key=lambda e: gamma[e])
    err = {e: (errors.get(e) if errors.get(e) is not None and math.isfinite(errors.get(e)) else 0.0) for e in es}
    return int(sum(gamma[e] - gamma[j] > n_errors * math.hypot(err[e], err[j]) for e in es if e > j))


def free_cell_evidence(runs: Sequence[TessellatedRun], free_cells: Mapping[int, Any],
                       min_cells: int = 5, n_boot: int = 200) -> FreeCellEvidence:
    """The numbers of chapter 05: the FCM's γ(e), the grain vertex and the disc sizes next to the model-packing
    gap, P(v|e) means at mu = 10 (Fig. 20), the minima of γ(e) (Fig. 17) and the bound on v̄ (Fig. 21).

    Parameters
    ----------
    runs : sequence of TessellatedRun
        Every run (:func:`tessellate_runs`); seeds are pooled here.
    free_cells : mapping int -> FreeCells
        The free cell model (disc-centre vertex, the chapter's sampling rule) at each order (only ``gamma`` and
        ``v_mean`` are read: a :class:`FreeCellMeans` will do).
    min_cells : int
        Fewest cells of an order for a point of γ(e).
    n_boot : int
        Bootstrap resamples (cells resampled) for the errors of γ(e) with the disc-centre vertex, whose points
        above the RPC value are counted as chapter 04 counts those of the contact-point centroid.

    Returns
    -------
    FreeCellEvidence
        ``numbers`` holds ``e_lo``, ``e_hi``, ``gamma_fcm_e<e>``, ``gamma_fcm_min``, ``gamma_fcm_argmin``,
        ``vbar_change``, ``n_negative``, ``dem_vertex_e3``/``e4`` (and ``_rel_``), ``dem_vertex_high_lo``/``_hi``,
        ``dem_vertex_max``, ``fcm_dem_gap_e3``/``e4``, ``size_lo``, ``size_hi``, ``size_e3``, ``size_e8``, ``mu20``,
        ``n_orders20``, ``n_fcm_lower_centroid``/``_centre``, ``d20_centroid_e<e>``, ``d20_centre_e<e>``
        (e = 3 ... 8), ``mu_low``, ``mu_high``, ``argmin_<vertex>_<low|high>``, ``gmin_<vertex>_<low|high>``,
        ``n_assemblies``, ``n_below``, ``n_above_fcm_sig`` (assemblies whose FCM prediction exceeds the DEM's v̄
        by more than 2 errors), ``ratio_mean``, ``ratio_min``, ``ratio_max``, ``coverage_min``; ``n_points_centre``,
        ``n_above_rpc_centre``, ``n_above_rpc_sig_centre`` (:func:`rpc_bound_numbers` with the disc centre as the
        grain vertex: the ``rpc_bound`` rule's second convention, shown beside its verdict).
    """
    import pandas as pd

    from .structure import pool_seeds

    runs = list(runs)
    if not runs:
        raise ValueError("runs is empty: no packings to compare with the free cell model")
    if not free_cells:
        raise ValueError("free_cells is empty: no free cell model to compare with")
    main = {int(e): free_cells[e] for e in sorted(free_cells)}
    numbers: dict[str, Any] = {"e_lo": min(main), "e_hi": max(main)}
    gamma_fcm = pd.Series({e: float(fc.gamma) for e, fc in main.items()})
    for e, g in gamma_fcm.items():
        numbers[f"gamma_fcm_e{e}"] = float(g)
    numbers["gamma_fcm_min"] = float(gamma_fcm.min())
    numbers["gamma_fcm_argmin"] = int(gamma_fcm.idxmin())
    gamma_err = {e: fcm_gamma_error(fc) for e, fc in main.items()}
    for e, g in gamma_err.items():
        numbers[f"gamma_fcm_err_e{e}"] = float(g)
    numbers["fcm_gamma_rises"] = fcm_rises(dict(gamma_fcm.items()), gamma_err)

    # the grain vertex in the packings
    assemblies = pool_seeds([r.record for r in runs])
    assemblies_centre = pool_seeds([r.record_centre for r in runs])
    vertex = _gamma_points(assemblies, "gamma (centroid)", min_cells).merge(
        _gamma_points(assemblies_centre, "gamma (centre)", min_cells)[["assembly", "e", "gamma (centre)"]],
        on=["assembly", "e"])
    vertex["difference"] = vertex["gamma (centre)"] - vertex["gamma (centroid)"]
    by_e = vertex.groupby("e").agg(assemblies=("difference", "size"), centroid=("gamma (centroid)", "mean"),
                                   centre=("gamma (centre)", "mean"), mean_difference=("difference", "mean"),
                                   smallest=("difference", "min"), largest=("difference", "max"))
    numbers["vbar_change"] = float(max(abs(a.summary["v_mean"] - b.summary["v_mean"])
                                       for a, b in zip(assemblies, assemblies_centre)))
    numbers["n_negative"] = int(sum(r.n_negative for r in runs))
    for e in (3, 4):
        numbers[f"dem_vertex_e{e}"] = float(by_e["mean_difference"].get(e, np.nan))
        numbers[f"dem_vertex_rel_e{e}"] = float((by_e["mean_difference"] / by_e["centroid"]).get(e, np.nan))
    high = by_e[by_e.index >= 5]
    numbers["dem_vertex_high_lo"] = float(high["mean_difference"].min()) if len(high) else math.nan
    numbers["dem_vertex_high_hi"] = float(high["mean_difference"].max()) if len(high) else math.nan
    numbers["dem_vertex_max"] = float(vertex["difference"].abs().max()) if len(vertex) else math.nan
    # the RPC bound with the disc centre as grain vertex (v_RPC's own convention), counted as chapter 04 counts
    # the contact-point centroid's
    numbers.update(rpc_bound_numbers(rpc_bound_gammas(assemblies_centre, n_boot=n_boot, min_cells=min_cells),
                                     "_centre"))
    for e in (3, 4):
        numbers[f"fcm_dem_gap_e{e}"] = (float(main[e].gamma - by_e["centroid"].get(e, np.nan)) if e in main
                                        else math.nan)

    # the disc sizes around the cells of each order
    size_rows = []
    for r in runs:
        for e, (visits, area) in r.disc_area_visits.items():
            size_rows.append({"mu": float(r.mu), "e": e, "visits": visits, "area": area})
    sizes = pd.DataFrame(size_rows, columns=["mu", "e", "visits", "area"]).groupby(["mu", "e"]).sum()
    sizes = (sizes["area"] / sizes["visits"]).where(sizes["visits"] >= 5 * sizes.index.get_level_values("e")).unstack()
    low = sizes[[e for e in sizes.columns if 3 <= e <= 8]]
    ratios = low.to_numpy()
    known = ratios[np.isfinite(ratios)]
    numbers["size_lo"] = float(known.min()) if known.size else math.nan
    numbers["size_hi"] = float(known.max()) if known.size else math.nan
    for e in (3, 8):
        numbers[f"size_e{e}"] = float(low[e].mean()) if e in low else math.nan

    # P(v|e) of the FCM against the packings at mu = 10 (Fig. 20)
    mus = sorted({s.mu for s in assemblies})
    mu20 = 10.0 if any(np.isclose(m, 10.0) for m in mus) else mus[-1]
    rows = []
    for e in [e for e in range(3, 9) if e in main]:
        v_cd = np.concatenate([s.v[s.cell_order == e] for s in assemblies if np.isclose(s.mu, mu20)])
        v_cc = np.concatenate([s.v[s.cell_order == e] for s in assemblies_centre if np.isclose(s.mu, mu20)])
        rows.append({"e": e, "quadrons": v_cd.size, "DEM (centroid)": v_cd.mean() if v_cd.size else np.nan,
                     "DEM (centre)": v_cc.mean() if v_cc.size else np.nan, "FCM": main[e].v_mean})
    means = pd.DataFrame(rows, columns=["e", "quadrons", "DEM (centroid)", "DEM (centre)", "FCM"]).set_index("e")
    means["FCM - DEM (centroid)"] = means["FCM"] - means["DEM (centroid)"]
    means["FCM - DEM (centre)"] = means["FCM"] - means["DEM (centre)"]
    known = means.dropna()
    numbers["mu20"] = float(mu20)
    numbers["n_orders20"] = len(known)
    numbers["n_fcm_lower_centroid"] = int((known["FCM - DEM (centroid)"] < 0).sum())
    numbers["n_fcm_lower_centre"] = int((known["FCM - DEM (centre)"] < 0).sum())
    for e in range(3, 9):
        numbers[f"d20_centroid_e{e}"] = float(means["FCM - DEM (centroid)"].get(e, np.nan))
        numbers[f"d20_centre_e{e}"] = float(means["FCM - DEM (centre)"].get(e, np.nan))

    # the minima of gamma(e), both vertices, at the lowest and highest friction (Fig. 17)
    table = vertex.groupby(["mu", "e"])[["gamma (centroid)", "gamma (centre)"]].mean().unstack()
    mu_low, mu_high = float(min(mus)), float(max(mus))
    numbers["mu_low"] = mu_low
    numbers["mu_high"] = mu_high
    for col, key in (("gamma (centroid)", "centroid"), ("gamma (centre)", "centre")):
        for mu, name in ((mu_low, "low"), (mu_high, "high")):
            g = table[col].loc[mu].dropna() if mu in table.index else pd.Series(dtype=float)
            numbers[f"argmin_{key}_{name}"] = int(g.idxmin()) if len(g) else math.nan
            numbers[f"gmin_{key}_{name}"] = float(g.min()) if len(g) else math.nan

    # the bound on the mean quadron volume (Fig. 21)
    fcm_vbar = {e: fc.v_mean for e, fc in main.items()}
    rows = []
    for s in assemblies:
        pred = statistics.vbar_prediction(s.order, fcm_vbar)
        rows.append({"assembly": s.label, "z_mean": s.summary["z_mean"], "v_mean (DEM)": float(s.v.mean()),
                     "v_mean error (DEM)": cluster_mean_error(s.v, s.cell),
                     "v_mean (FCM prediction)": pred.vbar, "coverage": pred.coverage})
    prediction = pd.DataFrame(rows)
    prediction["ratio"] = prediction["v_mean (FCM prediction)"] / prediction["v_mean (DEM)"]
    prediction["ratio error"] = prediction["ratio"] * prediction["v_mean error (DEM)"] / prediction["v_mean (DEM)"]
    numbers["n_assemblies"] = len(prediction)
    numbers["n_below"] = int((prediction["ratio"] < 1).sum())
    n_err = THRESHOLDS["fcm_bound"]["n_errors"]
    numbers["n_above_fcm_sig"] = int((prediction["ratio"] - 1 > n_err * prediction["ratio error"]).sum())
    numbers["ratio_mean"] = float(prediction["ratio"].mean())
    numbers["ratio_min"] = float(prediction["ratio"].min())
    numbers["ratio_max"] = float(prediction["ratio"].max())
    numbers["coverage_min"] = float(prediction["coverage"].min())
    return FreeCellEvidence(assemblies=assemblies, assemblies_centre=assemblies_centre, vertex=vertex, by_order=by_e,
                            sizes=sizes, means=means, gamma_table=table, prediction=prediction, mu20=float(mu20),
                            numbers=numbers)


@dataclass(frozen=True, eq=False)
class UniformMeasureEvidence:
    """The packings' cells against the free cell model, order by order and friction by friction (chapter 06).

    Attributes
    ----------
    dem : dict
        mu -> pooled arrays of the non-wrapping cells (disc-centre vertex): ``v``, ``quadron_order`` (per
        quadron), ``volume`` (cell area over the mean disc area), ``own`` (cell area over its own discs' mean
        area), ``aspect``, ``order`` (per cell).
    fcm : dict
        e -> the free cells' ``v``, ``volume``, ``own``, ``aspect``.
    counts : DataFrame
        Cells with an aspect ratio per order (rows) and friction (columns).
    pairs : list of (e, mu)
        The comparisons made (at least ``min_cells`` cells).
    divergences : DataFrame
        One row per (variable, e, mu): the Jensen-Shannon divergence, its bootstrap interval and noise null.
    tests : list of dict
        ``{"e", "mu", "test"}`` with the :class:`~quadrons.uniform_measure.EqualVolumeTest` of each pair.
    equal_volume : DataFrame
        One row per pair: the equal-volume test and its three checks (finer volume bins, free cells as packings,
        volumes in units of the cell's own discs).
    numbers : dict
    """

    dem: dict
    fcm: dict
    counts: Any
    pairs: list
    divergences: Any
    tests: list
    equal_volume: Any
    numbers: dict = field(default_factory=dict)


def centre_cells(runs: Sequence[TessellatedRun]) -> dict[float, dict[str, np.ndarray]]:
    """Per friction, the pooled arrays of the non-wrapping cells and their quadrons, disc-centre vertex (see
    :class:`UniformMeasureEvidence`; the initial states and seeds of one friction pooled, in run order)."""
    dem: dict[float, dict[str, list]] = {}
    for r in runs:
        d = dem.setdefault(float(r.mu), {k: [] for k in r.cells})
        for k, v in r.cells.items():
            d[k].append(v)
    return {mu: {k: np.concatenate(v) for k, v in d.items()} for mu, d in sorted(dem.items())}


def uniform_measure_evidence(runs: Sequence[TessellatedRun], free_cells: Mapping[int, Any],
                             orders: Sequence[int] = UNIFORM_ORDERS, bins: int = 30, shape_bins: int = 20,
                             volume_bins: int = 8, n_boot: int = 200, n_null: int = 1000, min_cells: int = 20,
                             fcm_factor: int = 10, fcm_seed: int = 0) -> UniformMeasureEvidence:
    """The numbers of chapter 06: divergences of P(v|e) and of the cells' aspect ratio from the free cell model,
    and the equal-volume test of the uniform measure (:mod:`quadrons.uniform_measure`) with its checks.

    Parameters
    ----------
    runs : sequence of TessellatedRun
        Every run (:func:`tessellate_runs`); the disc-centre tessellations are used.
    free_cells : mapping int -> FreeCells
        The free cell model at (at least) each of ``orders``; the first half of each ensemble is the reference of
        the calibration check, the second half its synthetic packings.
    orders, bins, shape_bins, volume_bins, n_boot, n_null, min_cells, fcm_factor, fcm_seed
        The chapter's parameters of the same names.

    Returns
    -------
    UniformMeasureEvidence
        ``numbers`` holds ``n_pairs``; ``n_above_<k>``, ``js_max_<k>``, ``js_max_<k>_e``, ``js_max_<k>_mu``,
        ``js_median_<k>``, ``ratio_median_<k>`` for k = ``v``, ``aspect``; ``n_tests``, ``bonferroni``, ``p_min``,
        ``n_p05``, ``n_bonf``, ``n_p05_finer``, ``n_p05_calib``, ``n_p05_expected``, ``n_p05_own``, ``n_bonf_own``,
        ``n_null``, ``covered_min``, ``volume_bins_finer``, ``p_max_e<e>``, ``n_rounder``, ``n_rounder_own``,
        ``d_aspect_median``, ``d_aspect_median_own``; the marginal comparison of :func:`marginal_roundness`; the
        calibration ``n_calib_trials``, ``n_calib_rejections``, ``false_rejection_rate`` (free cells against free
        cells, :func:`quadrons.uniform_measure.calibrate_equal_volume`, at least the rule's number of trials, at
        the packings' sample sizes).
    """
    import pandas as pd

    from . import uniform_measure

    orders = sorted(int(e) for e in orders)
    missing = [e for e in orders if e not in free_cells]
    if missing:
        raise ValueError(f"free_cells has no ensemble of order(s) {missing}")
    runs = list(runs)
    if not runs:
        raise ValueError("runs is empty: no packings to compare with the free cell model")
    dem = centre_cells(runs)
    fcm = {}
    for e in orders:
        fc = free_cells[e]
        area, aspect = fc.cell_shapes("centre")
        fcm[e] = {"v": fc.v, "volume": area / fc.mean_grain_area, "own": area / (np.pi * fc.radii**2).mean(axis=1),
                  "aspect": aspect}
    counts = pd.DataFrame({f"mu = {mu:g}": {e: int(np.count_nonzero((d["order"] == e) & np.isfinite(d["aspect"])))
                                            for e in orders} for mu, d in dem.items()})
    counts.index.name = "e"

    def fcm_sample(x, n_dem):
        """The first values of the model's sample, at most fcm_factor per packing value and at least 10,000."""
        return x[: min(x.size, max(10_000, fcm_factor * n_dem))]

    rows, pairs = [], []
    for e in orders:
        for mu, d in dem.items():
            cells = (d["order"] == e) & np.isfinite(d["aspect"])
            if np.count_nonzero(cells) < min_cells:
                continue
            pairs.append((e, mu))
            samples = {"v": (d["v"][d["quadron_order"] == e], fcm[e]["v"]),
                       "aspect_ratio": (d["aspect"][cells], fcm[e]["aspect"][np.isfinite(fcm[e]["aspect"])])}
            for variable, (x_dem, x_fcm) in samples.items():
                div = uniform_measure.divergence(x_dem, fcm_sample(x_fcm, x_dem.size), bins=bins, n_boot=n_boot,
                                                 seed=e)
                rows.append({"variable": variable, "e": e, "mu": mu, "n_dem": div.n_dem, "n_fcm": div.n_fcm,
                             "js": div.js, "ci_low": div.ci_low, "ci_high": div.ci_high, "null_q95": div.null_q95,
                             "above null": div.js > div.null_q95})
    divergences = pd.DataFrame(rows, columns=["variable", "e", "mu", "n_dem", "n_fcm", "js", "ci_low", "ci_high",
                                              "null_q95", "above null"])
    numbers: dict[str, Any] = {"n_pairs": len(pairs)}
    for variable, key in (("v", "v"), ("aspect_ratio", "aspect")):
        sub = divergences[divergences["variable"] == variable]
        numbers[f"n_above_{key}"] = int(sub["above null"].sum())
        numbers[f"js_max_{key}"] = float(sub["js"].max()) if len(sub) else math.nan
        top = sub.loc[sub["js"].idxmax()] if len(sub) else None
        numbers[f"js_max_{key}_e"] = int(top["e"]) if top is not None else math.nan
        numbers[f"js_max_{key}_mu"] = float(top["mu"]) if top is not None else math.nan
        numbers[f"js_median_{key}"] = float(sub["js"].median()) if len(sub) else math.nan
        numbers[f"ratio_median_{key}"] = float((sub["js"] / sub["null_q95"]).median()) if len(sub) else math.nan

    tests, rows = [], []
    finer_col = f"p ({2 * volume_bins} volume bins)"
    for k, (e, mu) in enumerate(pairs):
        d, f = dem[mu], fcm[e]
        half = free_cells[e].n_cells // 2
        cells = (d["order"] == e) & np.isfinite(d["aspect"])
        ok = np.isfinite(f["aspect"])
        fv, fs = f["volume"][ok], f["aspect"][ok]
        test = uniform_measure.equal_volume_test(d["volume"][cells], d["aspect"][cells], fv, fs,
                                                 volume_bins=volume_bins, shape_bins=shape_bins, n_boot=n_null, seed=k)
        own = uniform_measure.equal_volume_test(d["own"][cells], d["aspect"][cells], f["own"][ok], fs,
                                                volume_bins=volume_bins, shape_bins=shape_bins, n_boot=n_null, seed=k)
        finer = uniform_measure.equal_volume_test(d["volume"][cells], d["aspect"][cells], fv, fs,
                                                  volume_bins=2 * volume_bins, shape_bins=shape_bins, n_boot=n_boot,
                                                  seed=k)
        n = int(cells.sum())
        ref = slice(0, ok[:half].sum())  # the first half of the free cells as the reference ...
        fake = np.random.default_rng([fcm_seed, e, k]).integers(ref.stop, fv.size, n)  # ... the second half
        calib = uniform_measure.equal_volume_test(fv[fake], fs[fake], fv[ref], fs[ref], volume_bins=volume_bins,
                                                  shape_bins=shape_bins, n_boot=n_boot, seed=k)
        tests.append({"e": e, "mu": mu, "test": test})
        rows.append({"e": e, "mu": mu, "cells": n, "js_raw": test.js_raw, "js": test.js, "null_q95": test.null_q95,
                     "p": test.p_value, finer_col: finer.p_value, "p (free cells as packings)": calib.p_value,
                     "p (own discs)": own.p_value, "covered": test.covered,
                     "packings - model, mean aspect": float(np.nanmean(test.dem_shape_by_volume
                                                                       - test.fcm_shape_by_volume)),
                     "packings - model, mean aspect (own discs)": float(np.nanmean(own.dem_shape_by_volume
                                                                                    - own.fcm_shape_by_volume))})
    equal_volume = pd.DataFrame(rows, columns=["e", "mu", "cells", "js_raw", "js", "null_q95", "p", finer_col,
                                               "p (free cells as packings)", "p (own discs)", "covered",
                                               "packings - model, mean aspect",
                                               "packings - model, mean aspect (own discs)"])
    # calibration (issue 18): at least THRESHOLDS' trials free cells against free cells, at the sizes used (round
    # robin over the pairs, each trial's test sample as large as that pair's packing sample)
    need = int(THRESHOLDS["uniform_measure"]["trials"])
    per_pair = -(-need // len(pairs)) if pairs else 0
    p_calib = []
    for k, (e, mu) in enumerate(pairs):
        f = fcm[e]
        ok = np.isfinite(f["aspect"])
        n = int(np.count_nonzero((dem[mu]["order"] == e) & np.isfinite(dem[mu]["aspect"])))
        if n >= ok.sum() - 2:
            continue  # fewer free cells than packing cells: no disjoint reference
        cal = uniform_measure.calibrate_equal_volume(f["volume"][ok], f["aspect"][ok], n_test=n, trials=per_pair,
                                                     volume_bins=volume_bins, shape_bins=shape_bins,
                                                     n_boot=CALIBRATION_NULL, seed=int(fcm_seed) * 1000 + k)
        p_calib.append(cal.p_values)
    p_calib = np.concatenate(p_calib) if p_calib else np.zeros(0)
    numbers.update(n_calib_trials=int(p_calib.size), n_calib_rejections=int(np.count_nonzero(p_calib < 0.05)),
                   false_rejection_rate=float(np.mean(p_calib < 0.05)) if p_calib.size else math.nan)
    n_tests = len(equal_volume)
    bonferroni = 0.05 / n_tests if n_tests else math.nan
    numbers.update(
        n_tests=n_tests, bonferroni=bonferroni, p_min=1.0 / (n_null + 1), n_null=int(n_null),
        n_p05=int((equal_volume["p"] < 0.05).sum()), n_bonf=int((equal_volume["p"] < bonferroni).sum()),
        n_p05_finer=int((equal_volume[finer_col] < 0.05).sum()),
        n_p05_calib=int((equal_volume["p (free cells as packings)"] < 0.05).sum()),
        n_p05_expected=0.05 * n_tests, n_p05_own=int((equal_volume["p (own discs)"] < 0.05).sum()),
        n_bonf_own=int((equal_volume["p (own discs)"] < bonferroni).sum()),
        covered_min=float(equal_volume["covered"].min()) if n_tests else math.nan,
        volume_bins_finer=2 * volume_bins,
        n_rounder=int((equal_volume["packings - model, mean aspect"] < 0).sum()),
        n_rounder_own=int((equal_volume["packings - model, mean aspect (own discs)"] < 0).sum()),
        d_aspect_median=float(equal_volume["packings - model, mean aspect"].median()) if n_tests else math.nan,
        d_aspect_median_own=(float(equal_volume["packings - model, mean aspect (own discs)"].median()) if n_tests
                             else math.nan))
    for e in orders:
        sub = equal_volume[equal_volume["e"] == e]
        numbers[f"p_max_e{e}"] = float(sub["p"].max()) if len(sub) else math.nan
    numbers.update(marginal_roundness(dem, fcm))
    return UniformMeasureEvidence(dem=dem, fcm=fcm, counts=counts, pairs=pairs, divergences=divergences, tests=tests,
                                  equal_volume=equal_volume, numbers=numbers)


#: Null rounds of each calibration trial of the equal-volume test (p resolved to 1/51: enough at the 5% level).
CALIBRATION_NULL = 50

#: Orders at which the packings' cell shapes are compared with the free cells' without conditioning on volume.
ROUND_ORDERS = (5, 6, 7, 8)


def _mean_and_error(x: np.ndarray) -> tuple[float, float]:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size < 2:
        return math.nan, math.nan
    return float(x.mean()), float(x.std(ddof=1) / math.sqrt(x.size))


def marginal_roundness(dem: Mapping[float, Mapping[str, np.ndarray]], fcm: Mapping[int, Mapping[str, np.ndarray]],
                       orders: Sequence[int] = ROUND_ORDERS, min_cells: int = 20,
                       n_errors: float = THRESHOLDS["round_cells"]["n_errors"]) -> dict[str, float]:
    """Are the packings' cells rounder than the free cells', order by order, and do they elongate with mu?
    (Sec. V: "stability favours round cells"; compared on the marginal shape distributions, not at equal volume,
    which would remove the paper's mechanism: rounder cells are larger.)

    Each cell's aspect ratio (>= 1; 1 for a regular polygon) is one sample (cells are the units, so the error of a
    mean is the standard deviation over the square root of the number of cells).

    Returns
    -------
    dict
        ``n_round_orders`` (orders with at least ``min_cells`` packing cells and free cells), ``n_rounder_marginal``
        (of them, where the packings' mean aspect ratio, all mu pooled, lies below the free cells' by more than
        ``n_errors`` errors of the difference), ``d_aspect_marginal_e<e>`` (packings minus model), ``n_trend_orders``
        and ``n_elongating`` (orders where the mean aspect ratio at the highest mu exceeds that at the lowest by
        more than ``n_errors`` errors).
    """
    mus = sorted(dem)
    out: dict[str, float] = {}
    n_orders = n_rounder = n_trend = n_elong = 0
    for e in orders:
        pooled = np.concatenate([np.asarray(dem[mu]["aspect"])[np.asarray(dem[mu]["order"]) == e] for mu in mus]) \
            if mus else np.zeros(0)
        model = np.asarray(fcm[e]["aspect"]) if e in fcm else np.zeros(0)
        out[f"d_aspect_marginal_e{e}"] = math.nan
        if pooled.size >= min_cells and model.size >= min_cells:
            (m_d, e_d), (m_f, e_f) = _mean_and_error(pooled), _mean_and_error(model)
            out[f"d_aspect_marginal_e{e}"] = m_d - m_f
            n_orders += 1
            n_rounder += int(m_f - m_d > n_errors * math.hypot(e_d, e_f))
        if len(mus) >= 2:
            lo = np.asarray(dem[mus[0]]["aspect"])[np.asarray(dem[mus[0]]["order"]) == e]
            hi = np.asarray(dem[mus[-1]]["aspect"])[np.asarray(dem[mus[-1]]["order"]) == e]
            if lo.size >= min_cells and hi.size >= min_cells:
                (m_l, e_l), (m_h, e_h) = _mean_and_error(lo), _mean_and_error(hi)
                n_trend += 1
                n_elong += int(m_h - m_l > n_errors * math.hypot(e_l, e_h))
    out.update(n_round_orders=n_orders, n_rounder_marginal=n_rounder, n_trend_orders=n_trend, n_elongating=n_elong)
    return out


def fcm_evidence(runs: Sequence[TessellatedRun], fcm_cells: int, fcm_seed: int = 0, cache_dir: Any = None,
                 n_boot: int = 200, progress: bool = False) -> dict[str, dict[str, Any]]:
    """Every number of :data:`FCM_CHAPTERS`, as chapters 05 and 06 compute them with their default parameters.

    Parameters
    ----------
    runs : sequence of TessellatedRun
        Every run (:func:`tessellate_runs`).
    fcm_cells : int
        Accepted free cells per order (the chapters' ``fcm_cells``), drawn for the orders of :data:`FCM_ORDERS`
        with the chapters' sampling rule (simplex free angles, consecutive solved angles), through the cache
        (:func:`quadrons.cache.cached_free_cells`; the chapters reuse them).
    fcm_seed : int
        Seed of the free cells.
    cache_dir : path, optional
        The cache of the free cells.
    n_boot : int
        Bootstrap resamples of chapter 06's divergences and of the checks of its equal-volume test.
    progress : bool
        A tqdm bar over the orders of the free cell model.

    Returns
    -------
    dict
        ``{chapter: {name: value}}`` for the chapters of :data:`FCM_CHAPTERS`.
    """
    from .cache import cached_free_cells
    from .progress import progress_bar

    free: dict[int, Any] = {}
    for e in progress_bar(iterable=FCM_ORDERS, disable=not progress, desc="free cells", unit="order"):
        fc = cached_free_cells(e, int(fcm_cells), seed=fcm_seed, cache_dir=cache_dir, angles="simplex",
                               solved="consecutive")
        # chapter 06 needs the cells of its orders; chapter 05 only the means of the others (e = 12 alone holds
        # some 400 MB at 1,000,000 cells)
        free[e] = fc if e in UNIFORM_ORDERS else FreeCellMeans(order=e, gamma=fc.gamma, v_mean=fc.v_mean,
                                                               gamma_error=fcm_gamma_error(fc))
        del fc
    runs = list(runs)
    return {"05_free_cell_model": free_cell_evidence(runs, free).numbers,
            "06_uniform_measure": uniform_measure_evidence(runs, {e: free[e] for e in UNIFORM_ORDERS}, n_boot=n_boot,
                                                           fcm_seed=fcm_seed).numbers}


@dataclass(frozen=True)
class FreeCellMeans:
    """The numbers chapter 05 reads of a free-cell ensemble of one order (in place of the ensemble, whose arrays
    are large): its γ_FCM(e), its standard error (:func:`fcm_gamma_error`) and its mean quadron volume v̄_FCM(e)
    (disc-centre vertex)."""

    order: int
    gamma: float
    v_mean: float
    gamma_error: float = math.nan
