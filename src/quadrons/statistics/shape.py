"""The correlation between :math:`\\gamma(e)` and the mean cell aspect ratio, across systems.

Beyond the paper: it tests the statement of Sec. IV C (made there without data) that :math:`\\gamma(e)` correlates
strongly with the mean aspect ratio at any given e. Holds :class:`ShapeGammaCorrelation` and
:func:`shape_gamma_correlation`.
"""

from __future__ import annotations

import builtins
import dataclasses
import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from ._validation import check_n_boot, int_1d, make_rng, same_length
from .conditional import GammaRatio
from .results import Result

__all__ = ["ShapeGammaCorrelation", "shape_gamma_correlation"]


# ----------------------------------------------------------------------------------------------------------------
# Result type
# ----------------------------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class ShapeGammaCorrelation(Result):
    """Correlation between :math:`\\gamma(e)` and the mean cell aspect ratio (see :func:`shape_gamma_correlation`).

    Attributes
    ----------
    e : ndarray of int, shape (m,)
        Cell orders.
    gamma : ndarray, shape (k, m)
        :math:`\\gamma_k(e)` per system (nan where missing).
    mean_aspect : ndarray, shape (k, m)
        Mean aspect ratio of the cells of order e in system k (nan where there are fewer than ``min_cells``).
    mean_aspect_error : ndarray, shape (k, m)
        Its standard error (standard deviation over the square root of the number of cells).
    r : ndarray, shape (m,)
        Pearson correlation across systems at each e (nan with fewer than 3 systems or no variance).
    n_systems : ndarray of int, shape (m,)
        Number of systems entering ``r`` at each e.
    r_interval : ndarray, shape (m, 2)
        2.5 and 97.5 percentiles of ``r`` under measurement noise (nan if ``n_boot == 0``).
    pooled : float
        Pearson correlation over all (system, e) points.
    pooled_interval : ndarray, shape (2,)
    within_e : float
        Pearson correlation over all points after subtracting, at each e, the mean over systems of both
        quantities (the correlation at fixed e, pooled; it removes the common dependence of both on e).
    within_e_interval : ndarray, shape (2,)
    n_boot : int
    """

    e: np.ndarray
    gamma: np.ndarray
    mean_aspect: np.ndarray
    mean_aspect_error: np.ndarray
    r: np.ndarray
    n_systems: np.ndarray
    r_interval: np.ndarray
    pooled: float
    pooled_interval: np.ndarray
    within_e: float
    within_e_interval: np.ndarray
    n_boot: int


# ----------------------------------------------------------------------------------------------------------------
# Cell shape vs gamma (beyond the paper)
# ----------------------------------------------------------------------------------------------------------------


def _pearson(x: np.ndarray, y: np.ndarray) -> float:
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3:
        return math.nan
    xd, yd = x[ok] - x[ok].mean(), y[ok] - y[ok].mean()
    den = math.sqrt(float(xd @ xd) * float(yd @ yd))
    return float(xd @ yd / den) if den > 0 else math.nan


def _all_correlations(gam: np.ndarray, asp: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Per-e r across systems, pooled r, within-e r, for (k, m) arrays with nan for missing."""
    r = np.array([_pearson(gam[:, j], asp[:, j]) for j in builtins.range(gam.shape[1])])
    pooled = _pearson(gam.ravel(), asp.ravel())
    ok = np.isfinite(gam) & np.isfinite(asp)
    g = np.where(ok, gam, np.nan)
    a = np.where(ok, asp, np.nan)
    with warnings.catch_warnings():  # all-nan columns: nanmean warns and gives nan, which is what we want
        warnings.simplefilter("ignore", RuntimeWarning)
        g_c = g - np.nanmean(g, axis=0, keepdims=True)
        a_c = a - np.nanmean(a, axis=0, keepdims=True)
    # columns with a single system carry no within-e information: their centred values are 0 and drop out of r's
    # numerator and denominator alike
    within = _pearson(g_c.ravel(), a_c.ravel())
    return r, pooled, within


def shape_gamma_correlation(
    e_values: Any,
    gamma_by_system: Sequence[Any],
    order_by_system: Sequence[Any],
    aspect_by_system: Sequence[Any],
    gamma_err_by_system: Sequence[Any] | None = None,
    min_cells: int = 10,
    n_boot: int = 1000,
    seed: Any = 0,
) -> ShapeGammaCorrelation:
    """Correlation between :math:`\\gamma(e)` and the mean cell aspect ratio at each e, across systems
    (beyond the paper).

    The paper reports (Sec. IV C, without data) "a strong correlation between :math:`\\gamma(e)` and the mean aspect
    ratio of the ellipses for any given e". Here, for each system k (e.g. each μ), the mean aspect ratio
    :math:`A_k(e)` of its cells of order e is computed from per-cell data, and the Pearson correlation between
    :math:`\\gamma_k(e)` and :math:`A_k(e)` is taken across systems at each e (``r``), over all (k, e) points
    (``pooled``), and over all points after removing each e's mean over systems (``within_e``: the "at any given e"
    statement, pooled; ``pooled`` also contains the common trend of both with e). A negative r means more elongated
    cells have smaller quadrons relative to the regular polygon.

    Intervals are percentile intervals (2.5, 97.5) under measurement noise: each round perturbs every
    :math:`\\gamma_k(e)` and :math:`A_k(e)` by a normal draw with its standard error and recomputes the
    correlations. The systems themselves are not resampled (they are design points, e.g. the μ values), so with
    few systems read ``r`` with care.

    Parameters
    ----------
    e_values : array_like of int, shape (m,)
        The cell orders to use.
    gamma_by_system : sequence of (array_like of shape (m,) or GammaRatio), length k
        :math:`\\gamma_k(e)` aligned with ``e_values`` (nan for a missing order), or a :class:`GammaRatio` (aligned by
        its ``e``; its errors are used unless ``gamma_err_by_system`` is given).
    order_by_system, aspect_by_system : sequence of array_like, length k
        Per system, the order and the aspect ratio (>= 1) of each cell; cells with a nan aspect ratio (cells that
        wrap around the torus have none) are left out.
    gamma_err_by_system : sequence of array_like of shape (m,), optional
        Standard errors of ``gamma``; default those of GammaRatio inputs, else 0.
    min_cells : int
        Orders with fewer cells in a system get a nan mean aspect ratio there.
    n_boot : int
        Rounds for the intervals (0: intervals nan).
    seed : int or numpy.random.Generator or None

    Returns
    -------
    ShapeGammaCorrelation
    """
    ev = int_1d(e_values, "e_values", minimum=1)
    if np.unique(ev).size != ev.size:
        raise ValueError("e_values must not repeat")
    k = len(gamma_by_system)
    if k < 2:
        raise ValueError(f"need at least 2 systems; got {k}")
    if len(order_by_system) != k or len(aspect_by_system) != k:
        raise ValueError(
            f"gamma_by_system, order_by_system and aspect_by_system must have the same length; "
            f"got {k}, {len(order_by_system)} and {len(aspect_by_system)}"
        )
    n_boot = check_n_boot(n_boot)
    m = ev.size
    gam = np.full((k, m), np.nan)
    gerr = np.zeros((k, m))
    for i, gsys in enumerate(gamma_by_system):
        if isinstance(gsys, GammaRatio):
            pos = {int(e): j for j, e in enumerate(ev)}
            for e, gval, gv_err in zip(gsys.e, gsys.gamma, gsys.error):
                if int(e) in pos:
                    gam[i, pos[int(e)]] = gval
                    gerr[i, pos[int(e)]] = 0.0 if not np.isfinite(gv_err) else gv_err
        else:
            arr = np.asarray(gsys, dtype=float)
            if arr.shape != (m,):
                raise ValueError(f"gamma_by_system[{i}] must have shape ({m},) to match e_values; got {arr.shape}")
            if np.isinf(arr).any():
                j = int(np.argmax(np.isinf(arr)))
                raise ValueError(f"gamma_by_system[{i}] must be finite or nan; element {j} is inf")
            gam[i] = arr
    if gamma_err_by_system is not None:
        if len(gamma_err_by_system) != k:
            raise ValueError(f"gamma_err_by_system must have {k} entries; got {len(gamma_err_by_system)}")
        for i, ge in enumerate(gamma_err_by_system):
            arr = np.asarray(ge, dtype=float)
            if arr.shape != (m,):
                raise ValueError(f"gamma_err_by_system[{i}] must have shape ({m},); got {arr.shape}")
            bad = np.isinf(arr) | (arr < 0)
            if bad.any():
                j = int(np.argmax(bad))
                raise ValueError(f"gamma_err_by_system[{i}] must be >= 0 and finite (or nan); element {j} is {arr[j]}")
            gerr[i] = np.nan_to_num(arr)  # nan error: no noise for that point

    asp = np.full((k, m), np.nan)
    asp_err = np.full((k, m), np.nan)
    for i in builtins.range(k):
        order = int_1d(order_by_system[i], f"order_by_system[{i}]", minimum=1)
        aspect = np.asarray(aspect_by_system[i], dtype=float)
        if aspect.ndim != 1:
            raise ValueError(f"aspect_by_system[{i}] must be 1-D; got shape {aspect.shape}")
        same_length(order, aspect, f"order_by_system[{i}]", f"aspect_by_system[{i}]")
        bad = np.isinf(aspect) | (aspect < 1 - 1e-12)
        if bad.any():
            j = int(np.argmax(bad))
            raise ValueError(f"aspect_by_system[{i}] must be >= 1 and finite (or nan); element {j} is {aspect[j]}")
        known = np.isfinite(aspect)  # nan: no aspect ratio (the tessellation gives nan for cells that wrap)
        order, aspect = order[known], aspect[known]
        for j, e in enumerate(ev):
            a = aspect[order == e]
            if a.size >= max(min_cells, 2):
                asp[i, j] = a.mean()
                asp_err[i, j] = a.std(ddof=1) / math.sqrt(a.size)

    r, pooled, within = _all_correlations(gam, asp)
    n_sys = np.sum(np.isfinite(gam) & np.isfinite(asp), axis=0)
    r_int = np.full((m, 2), np.nan)
    p_int = np.full(2, np.nan)
    w_int = np.full(2, np.nan)
    if n_boot:
        rng = make_rng(seed)
        r_b = np.empty((n_boot, m))
        p_b = np.empty(n_boot)
        w_b = np.empty(n_boot)
        for b in builtins.range(n_boot):
            gb = gam + gerr * rng.standard_normal(gam.shape)
            ab = asp + np.nan_to_num(asp_err) * rng.standard_normal(asp.shape)
            r_b[b], p_b[b], w_b[b] = _all_correlations(gb, ab)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            r_int = np.nanpercentile(r_b, [2.5, 97.5], axis=0).T
            p_int = np.nanpercentile(p_b, [2.5, 97.5])
            w_int = np.nanpercentile(w_b, [2.5, 97.5])
    return ShapeGammaCorrelation(
        e=ev,
        gamma=gam,
        mean_aspect=asp,
        mean_aspect_error=asp_err,
        r=r,
        n_systems=n_sys,
        r_interval=np.asarray(r_int, dtype=float),
        pooled=pooled,
        pooled_interval=np.asarray(p_int, dtype=float),
        within_e=within,
        within_e_interval=np.asarray(w_int, dtype=float),
        n_boot=n_boot,
    )
