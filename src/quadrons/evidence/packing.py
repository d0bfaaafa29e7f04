"""The numbers of chapters 01 (the final states, Section III) and 02 (phi', P(u): Section IV A)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import statistics
from ..structure import record_scalar, record_state
from ..verdicts import THRESHOLDS
from ._rows import STATES, paper_subset

__all__ = ["packing_numbers", "z_phi_scatter", "PuEvidence", "pu_tail_numbers", "pu_evidence"]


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
        for state in STATES:
            sel = [k for k, r in enumerate(rows)
                   if record_state(r, k) == state and math.isclose(record_scalar(r, "mu", k), mu, rel_tol=1e-9)]
            for name, key in (("z", "z_mean"), ("phi", "phi")):
                out[f"{name}_{state}_{tag}"] = (float(np.mean([record_scalar(rows[k], key, k) for k in sel]))
                                                if sel else math.nan)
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

    Parameters
    ----------
    systems : sequence of SystemStructure
        One per run, with ``summary["z_mean"]``, ``summary["phi"]`` and ``summary["phi_prime"]`` (the curves are
        least-squares quadratics, a line with two runs; fewer than two runs: nan).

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

    Returns
    -------
    dict
        ``pu_tail_curvature``, ``pu_tail_slope``, ``pu_tail_slope_dev``, ``pu_tail_lo``, ``pu_tail_hi``; all nan
        without a pdf or with fewer than 4 tail bins (``pu_tail_slope_dev`` nan when no assembly has 3 occupied
        tail bins).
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

    Returns
    -------
    PuEvidence
        ``numbers`` holds ``pu_form``, ``alpha``, ``alpha_err``, ``pu_chi2``, ``pu_ks``, ``ratio_u``, ``ratio_v``,
        ``ks_u``, ``ks_v``, ``ks_u_err``, ``ks_v_err`` (the collapse metrics nan below two assemblies shown) and
        the numbers of :func:`pu_tail_numbers`.
    """
    from ..structure import pooled

    shown = paper_subset(assemblies)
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
