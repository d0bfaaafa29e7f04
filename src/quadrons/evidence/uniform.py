"""The numbers of chapter 06: is the measure of the packings' cells uniform, as the free cell model assumes."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..verdicts import THRESHOLDS
from .runs import UNIFORM_ORDERS, TessellatedRun

__all__ = ["UniformMeasureEvidence", "centre_cells", "uniform_measure_evidence", "CALIBRATION_NULL", "ROUND_ORDERS", "marginal_roundness"]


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
    :class:`UniformMeasureEvidence`; the initial states and seeds of one friction pooled, in run order).

    Parameters
    ----------
    runs : sequence of TessellatedRun
        Every run (:func:`tessellate_runs`); their ``cells`` (the disc-centre tessellation's non-wrapping cells)
        and ``mu`` are read.

    Returns
    -------
    dict
        mu (float, increasing) -> ``{name: array}``: the runs' ``cells`` arrays of that friction concatenated, per
        quadron ``v``, ``quadron_order`` and per cell ``volume``, ``own``, ``aspect``, ``order``.
    """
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

    The parameters are the chapter's of the same names.

    Parameters
    ----------
    runs : sequence of TessellatedRun
        Every run (:func:`tessellate_runs`); the disc-centre tessellations are used.
    free_cells : mapping int -> FreeCells
        The free cell model at (at least) each of ``orders``; the first half of each ensemble is the reference of
        the calibration check, the second half its synthetic packings.
    orders : sequence of int
        The cell orders compared (each must be a key of ``free_cells``).
    bins : int
        Bins of the Jensen-Shannon divergences of v and of the aspect ratio
        (:func:`quadrons.uniform_measure.divergence`).
    shape_bins : int
        Aspect-ratio bins of the equal-volume tests (:func:`quadrons.uniform_measure.equal_volume_test`).
    volume_bins : int
        Volume bins of the equal-volume tests (the check with finer bins uses twice as many).
    n_boot : int
        Bootstrap resamples of the divergences (>= 10), and the null rounds of the checks of the equal-volume test
        with finer volume bins and with free cells as packings (>= 20).
    n_null : int
        Null rounds of the equal-volume test and of its check in units of the cells' own discs (>= 20; p is
        resolved to 1/(n_null + 1)).
    min_cells : int
        Fewest packing cells of an order (with an aspect ratio) at a friction for the pair (e, mu) to be compared.
    fcm_factor : int
        The free cells' sample in a divergence: its first values, at most ``fcm_factor`` per packing value and at
        least 10,000.
    fcm_seed : int
        Seed of the check with free cells as packings and of the calibration trials.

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

    from .. import uniform_measure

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

    Parameters
    ----------
    dem : mapping float -> mapping str -> ndarray
        Per friction mu, the packings' cells (:func:`centre_cells`): ``aspect`` and ``order``, one per cell.
    fcm : mapping int -> mapping str -> ndarray
        Per order e, the free cells' ``aspect`` (one per cell); an order missing is not compared with the model.
    orders : sequence of int
        The cell orders compared (default :data:`ROUND_ORDERS`).
    min_cells : int
        Fewest cells of a sample (packings pooled, model, lowest or highest mu) for its comparison.
    n_errors : float
        Standard errors of the difference (the two errors in quadrature) a difference of means must exceed
        (default the ``round_cells`` rule's, :data:`quadrons.verdicts.THRESHOLDS`).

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
