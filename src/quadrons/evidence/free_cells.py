"""The numbers of chapter 05: the free cell model against the packings (Section V)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import statistics
from ..verdicts import THRESHOLDS
from .conditional import cluster_mean_error, rpc_bound_gammas, rpc_bound_numbers
from .runs import TessellatedRun

__all__ = ["FreeCellEvidence", "fcm_gamma_error", "fcm_rises", "free_cell_evidence", "FreeCellMeans"]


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
    carries it as ``gamma_error``.

    Parameters
    ----------
    fc : FreeCells or FreeCellMeans
        The ensemble of one order (:class:`quadrons.freecell.FreeCells`: its ``v``, ``n_cells``, ``order`` and
        ``v_rpc`` are read), or its means, whose ``gamma_error`` is returned as it is.

    Returns
    -------
    float
        The standard error of γ_FCM(e) (:func:`cluster_mean_error` of the quadron volumes over v_RPC(e),
        dimensionless); nan for an empty ensemble.
    """
    if hasattr(fc, "gamma_error"):
        return float(fc.gamma_error)
    if not fc.n_cells:
        return math.nan
    return cluster_mean_error(fc.v, np.repeat(np.arange(fc.n_cells), fc.order)) / fc.v_rpc


def fcm_rises(gamma: Mapping[int, float], errors: Mapping[int, float],
              n_errors: float = THRESHOLDS["fcm_gamma"]["n_errors"]) -> int:
    """Orders after the minimum of γ_FCM(e) where it lies above the minimum by more than ``n_errors`` errors (of
    the difference); nan errors count as zero.

    Parameters
    ----------
    gamma : mapping int -> float
        γ_FCM(e) per order e.
    errors : mapping int -> float
        Its standard error per order (:func:`fcm_gamma_error`); a missing or nan error counts as zero.
    n_errors : float
        Standard errors of the difference (the two errors in quadrature) a rise must exceed (default the
        ``fcm_gamma`` rule's, :data:`quadrons.verdicts.THRESHOLDS`).

    Returns
    -------
    int
        The number of orders above the argmin of γ_FCM whose γ_FCM exceeds the minimum by more than that.
    """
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

    from ..structure import pool_seeds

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


@dataclass(frozen=True)
class FreeCellMeans:
    """The numbers chapter 05 reads of a free-cell ensemble of one order (in place of the ensemble, whose arrays
    are large): its γ_FCM(e), its standard error (:func:`fcm_gamma_error`) and its mean quadron volume v̄_FCM(e)
    (disc-centre vertex).

    Attributes
    ----------
    order : int
        The cell order e.
    gamma : float
        γ_FCM(e) = v̄_FCM(e)/v_RPC(e) (:attr:`quadrons.freecell.FreeCells.gamma`), dimensionless.
    v_mean : float
        v̄_FCM(e): the mean quadron volume over the parent mean grain area
        (:attr:`~quadrons.freecell.FreeCells.v_mean`).
    gamma_error : float
        The standard error of ``gamma`` (:func:`fcm_gamma_error`); nan if not known.
    """

    order: int
    gamma: float
    v_mean: float
    gamma_error: float = math.nan
