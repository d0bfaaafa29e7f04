r"""Statistics of quadron volumes and cell orders: PDFs, Q(e), the paper's collapses and their fits.

This implements Section IV of the paper (Matsushima & Blumenfeld, PRE 95, 032905) on plain numpy arrays, as
the tessellation provides them: per quadron the area :math:`|V_q|`, the id of its cell and that cell's order
:math:`e`; per cell its order and aspect ratio; and scalars such as :math:`\bar z` and the mean grain area
:math:`\bar V_g`. It knows nothing of the tessellation, the DEM or the ensemble.

What is here, with the paper's equations:

* the normalisations :math:`v = V_q/\bar V_g` and :math:`u = V_q/\bar V_q` (Sec. IV A), and
  :math:`\bar v = 1/(\phi'\bar z)` (eq. ``model03``/``mod_phi``);
* histogram PDFs and means with bootstrap errors, resampling individual values or whole clusters
  (the quadrons of one cell are correlated, so the cell is the natural bootstrap unit);
* the fit :math:`P(u) = f(u)e^{-\alpha u}` with a rational :math:`f` (eq. ``CollapsedPu``; the paper does not give
  :math:`f`: see :func:`fit_pu`);
* :math:`Q(e)`, the torus Euler relation :math:`\bar e = 2\bar z/(\bar z - 2)` (eq. ``mean_e``, exact here:
  ``NOTES.md`` item 8), the collapse :math:`\bar e\,e\,Q(e)` vs :math:`e' = (e-\bar e)/\bar e^2` (item 4) and the
  truncated Gaussian (eq. ``gaussian``; item 5);
* the decomposition :math:`P(v) = \bar e^{-1}\sum_e e\,Q(e)\,P(v\mid e)` (eq. ``decomposition``; item 3);
* conditional PDFs and means, :math:`v^{RPC}(e) = \cot(\pi/e)/\pi` (eq. ``regular_polygon``) and
  :math:`\gamma(e) = \bar v(e)/v^{RPC}(e)`;
* beyond the paper: a collapse metric (how far apart several systems' distributions are, compared with their
  own sampling noise) and the correlation between :math:`\gamma(e)` and the mean cell aspect ratio;
* the prediction of :math:`\bar v` from a system's :math:`Q(e)` and reference means per order, e.g. the free cell
  model's (the paper's Fig. 21): :func:`vbar_prediction`.

Conventions. Areas are in box units (length squared); every normalised quantity is dimensionless. A PDF's
density is normalised by the **total** number of values (or the total bootstrap weight), not by the number that
fall inside the histogram's range, so densities over a truncated range integrate to the fraction inside it and
the decomposition identity holds bin by bin. Randomness comes only from ``numpy.random.default_rng(seed)``:
a given seed always gives the same numbers. Bad input raises a one-line :class:`ValueError` naming the problem.
"""

from __future__ import annotations

import builtins
import dataclasses
import math
import warnings
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from scipy import integrate, optimize, special

from .assemblies import PAPER_E_CUT, PAPER_SIGMA_R  # the paper's sigma_r and cut (Eq. 14), re-exported

__all__ = [
    # results
    "Pdf",
    "MeanEstimate",
    "OrderDistribution",
    "CollapsedOrder",
    "FitResult",
    "PuFit",
    "DecompositionCheck",
    "ConditionalMeans",
    "GammaRatio",
    "CollapseMetric",
    "ShapeGammaCorrelation",
    # constants
    "PAPER_SIGMA_R",
    "PAPER_E_CUT",
    "PU_FORMS",
    # normalisations
    "normalised_volumes",
    "u_values",
    "vbar_from_packing_fraction",
    # PDFs and means
    "histogram_pdf",
    "V_EDGES",
    "U_EDGES",
    "conditional_edges",
    "bootstrap_mean",
    # cell orders
    "cell_order_distribution",
    "euler_mean_order",
    "collapse_variable",
    "collapsed_order_density",
    "truncated_gaussian",
    "fit_sigma_r",
    # P(u)
    "fit_pu",
    # decomposition and conditional statistics
    "decomposition_check",
    "conditional_pdfs",
    "conditional_means",
    "v_rpc",
    "gamma_ratio",
    # beyond the paper
    "ks_distance",
    "collapse_metric",
    "shape_gamma_correlation",
    # the free cell model's prediction
    "VbarPrediction",
    "vbar_prediction",
]



# ----------------------------------------------------------------------------------------------------------------
# Result types
# ----------------------------------------------------------------------------------------------------------------


def _plain(value: Any, lists: bool) -> Any:
    """``value`` with numpy arrays and scalars turned into lists/Python numbers when ``lists`` (JSON-friendly)."""
    if isinstance(value, _Result):
        return value.to_dict(lists=lists)
    if isinstance(value, dict):
        return {k: _plain(v, lists) for k, v in value.items()}
    if isinstance(value, tuple) and not hasattr(value, "_fields"):
        return tuple(_plain(v, lists) for v in value)
    if isinstance(value, np.ndarray):
        return value.tolist() if lists else value
    if isinstance(value, np.generic):
        return value.item()
    return value


class _Result:
    """Mixin for the frozen result dataclasses: ``to_dict()`` and read-only arrays."""

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, field.name)
            if isinstance(value, np.ndarray):  # an own, read-only copy: never freeze a caller's array
                value = value.copy()
                value.setflags(write=False)
                object.__setattr__(self, field.name, value)

    def to_dict(self, lists: bool = False) -> dict[str, Any]:
        """The fields as a dict (nested results too); ``lists=True`` turns arrays into lists (JSON-ready)."""
        return {f.name: _plain(getattr(self, f.name), lists) for f in dataclasses.fields(self)}  # type: ignore


@dataclasses.dataclass(frozen=True, eq=False)
class Pdf(_Result):
    """A histogram estimate of a probability density with bootstrap standard errors.

    Attributes
    ----------
    edges : ndarray, shape (nbins + 1,)
        Bin edges, strictly increasing (units of the variable).
    centres : ndarray, shape (nbins,)
        Bin midpoints.
    density : ndarray, shape (nbins,)
        counts / (n * width): normalised by the **total** number of values ``n``, so it integrates to the
        fraction of values inside ``[edges[0], edges[-1]]`` (1 when the range covers the data).
    error : ndarray, shape (nbins,)
        Bootstrap standard error of ``density`` per bin (nan when ``n_boot == 0``).
    n : int
        Number of values.
    n_units : int
        Number of bootstrap units: the number of groups (clusters) when groups were given, else ``n``.
    n_boot : int
        Number of bootstrap resamples behind ``error``.
    """

    edges: np.ndarray
    centres: np.ndarray
    density: np.ndarray
    error: np.ndarray
    n: int
    n_units: int
    n_boot: int

    @property
    def widths(self) -> np.ndarray:
        """Bin widths, shape (nbins,)."""
        return np.diff(self.edges)

    @property
    def counts(self) -> np.ndarray:
        """Number of values per bin, shape (nbins,) (float; exact integers)."""
        return np.rint(self.density * self.widths * self.n)


class MeanEstimate(NamedTuple):
    """A mean and its bootstrap standard error (a tuple: ``mean, stderr = bootstrap_mean(x)``)."""

    mean: float
    stderr: float

    def to_dict(self, lists: bool = False) -> dict[str, Any]:
        return dict(self._asdict())


@dataclasses.dataclass(frozen=True, eq=False)
class OrderDistribution(_Result):
    """The cell-order distribution :math:`Q(e)` (Sec. IV B).

    Attributes
    ----------
    e : ndarray of int, shape (m,)
        The cell orders that occur, increasing.
    q : ndarray, shape (m,)
        :math:`Q(e)`: fraction of cells of order ``e`` (sums to 1).
    error : ndarray, shape (m,)
        Bootstrap standard error of ``q`` (cells resampled), nan when ``n_boot == 0``.
    e_mean : float
        :math:`\\bar e = \\sum_e e\\,Q(e)`.
    e_mean_error : float
        Bootstrap standard error of ``e_mean``.
    n_cells : int
        Number of cells.
    n_boot : int
        Number of bootstrap resamples.
    """

    e: np.ndarray
    q: np.ndarray
    error: np.ndarray
    e_mean: float
    e_mean_error: float
    n_cells: int
    n_boot: int

    @property
    def quadron_fraction(self) -> np.ndarray:
        """:math:`e\\,Q(e)/\\bar e`: the fraction of quadrons that belong to cells of order ``e`` (sums to 1)."""
        return self.e * self.q / self.e_mean


class CollapsedOrder(NamedTuple):
    """The collapsed cell-order density (a tuple: ``e_prime, y, y_err``)."""

    e_prime: np.ndarray
    y: np.ndarray
    y_err: np.ndarray

    def to_dict(self, lists: bool = False) -> dict[str, Any]:
        return {k: _plain(v, lists) for k, v in self._asdict().items()}


@dataclasses.dataclass(frozen=True, eq=False)
class FitResult(_Result):
    """A least-squares fit.

    Attributes
    ----------
    params : dict[str, float]
        Best-fit parameter values by name.
    errors : dict[str, float]
        Their standard errors (square roots of the covariance diagonal; inf where a parameter is not
        determined by the data).
    covariance : ndarray, shape (p, p)
        Parameter covariance. With ``weighted`` it is absolute (from the given errors); without, it is scaled by
        the residual variance.
    chi2 : float
        :math:`\\sum ((y - f)/\\sigma)^2` when weighted, else nan.
    dof : int
        Number of points minus number of free parameters.
    reduced_chi2 : float
        ``chi2 / dof`` (nan when not weighted or ``dof == 0``).
    rms_residual : float
        Root-mean-square of ``y - f`` (units of ``y``).
    n_points : int
        Number of points fitted.
    weighted : bool
        Whether errors on ``y`` were used.
    """

    params: dict
    errors: dict
    covariance: np.ndarray
    chi2: float
    dof: int
    reduced_chi2: float
    rms_residual: float
    n_points: int
    weighted: bool


@dataclasses.dataclass(frozen=True, eq=False)
class PuFit(_Result):
    """The fit :math:`P(u) = f(u)\\,e^{-\\alpha u}` (eq. ``CollapsedPu``); see :func:`fit_pu`.

    Attributes
    ----------
    form : str
        Which rational :math:`f` (a key of :data:`PU_FORMS`).
    params : dict[str, float]
        Best-fit parameters, ``alpha`` included.
    errors : dict[str, float]
        Their standard errors from the covariance of the weighted fit.
    alpha, alpha_error : float
        The tail rate :math:`\\alpha` (dimensionless, per unit u) and its standard error from the covariance.
    alpha_boot_error : float
        Standard deviation of :math:`\\alpha` over ``n_boot_fit`` refits to resampled histograms (nan if none).
    covariance : ndarray, shape (p, p)
        Parameter covariance, in the order of ``params``.
    chi2, dof, reduced_chi2 : float, int, float
        Goodness of fit over the bins used, with the bootstrap errors of the density.
    rms_residual : float
        RMS of density residuals over the bins used.
    ks : float
        Kolmogorov–Smirnov distance between the data and the fitted distribution (normalised on
        :math:`[0, \\infty)`). Parameters were fitted, so read it as a distance, not as a test.
    norm : float
        :math:`\\int_0^\\infty P(u)\\,du` of the fitted curve (close to 1 if the fit is good and the range covers the
        data; the fit does not impose it).
    pdf : Pdf
        The histogram that was fitted.
    used : ndarray of bool, shape (nbins,)
        Bins that entered the fit (at least ``min_count`` values and a positive error).
    at_bound : tuple[str, ...]
        Shape parameters that ended on their lower bound (e.g. ``("b",)``: the data prefer the gamma law). They are
        held there for the covariance (their error is nan); ``alpha_error`` is conditional on that, while
        ``alpha_boot_error`` refits the full model.
    """

    form: str
    params: dict
    errors: dict
    alpha: float
    alpha_error: float
    alpha_boot_error: float
    covariance: np.ndarray
    chi2: float
    dof: int
    reduced_chi2: float
    rms_residual: float
    ks: float
    norm: float
    pdf: Pdf
    used: np.ndarray
    at_bound: tuple

    def density(self, u: Any) -> np.ndarray:
        """The fitted :math:`P(u)` at ``u`` (array-like, dimensionless), as fitted (not renormalised)."""
        return PU_FORMS[self.form].model(np.asarray(u, dtype=float), *self.params.values())


@dataclasses.dataclass(frozen=True, eq=False)
class DecompositionCheck(_Result):
    """:math:`P(v)` computed directly and from :math:`\\bar e^{-1}\\sum_e e\\,Q(e)P(v\\mid e)` (eq. ``decomposition``).

    Attributes
    ----------
    edges, centres : ndarray, shapes (nbins + 1,), (nbins,)
        Common bins.
    direct : ndarray, shape (nbins,)
        :math:`P(v)` from all quadrons.
    reconstructed : ndarray, shape (nbins,)
        :math:`\\bar e^{-1}\\sum_e e\\,Q(e)\\,P(v\\mid e)`, with :math:`Q(e)` and :math:`\\bar e` from the cells.
    max_abs_diff : float
        ``max |direct - reconstructed|`` (round-off when every quadron of every cell is counted).
    e : ndarray of int
        Orders present (among quadrons or cells).
    quadrons_per_order : ndarray of int
        Number of quadrons whose cell has order ``e``.
    cells_per_order : ndarray of int
        Number of cells of order ``e``.
    count_mismatch : int
        :math:`\\max_e |n_q(e) - e\\,N_c(e)|`: zero when each cell of order e contributes exactly e quadrons, which
        is what makes the identity exact.
    """

    edges: np.ndarray
    centres: np.ndarray
    direct: np.ndarray
    reconstructed: np.ndarray
    max_abs_diff: float
    e: np.ndarray
    quadrons_per_order: np.ndarray
    cells_per_order: np.ndarray
    count_mismatch: int


class ConditionalMeans(NamedTuple):
    """Per-order means (a tuple: ``e, mean, error``)."""

    e: np.ndarray
    mean: np.ndarray
    error: np.ndarray

    def to_dict(self, lists: bool = False) -> dict[str, Any]:
        return {k: _plain(v, lists) for k, v in self._asdict().items()}


class GammaRatio(NamedTuple):
    """:math:`\\gamma(e) = \\bar v(e)/v^{RPC}(e)` (a tuple: ``e, gamma, error``)."""

    e: np.ndarray
    gamma: np.ndarray
    error: np.ndarray

    def to_dict(self, lists: bool = False) -> dict[str, Any]:
        return {k: _plain(v, lists) for k, v in self._asdict().items()}


@dataclasses.dataclass(frozen=True, eq=False)
class CollapseMetric(_Result):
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


@dataclasses.dataclass(frozen=True, eq=False)
class ShapeGammaCorrelation(_Result):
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
# Validation
# ----------------------------------------------------------------------------------------------------------------


def _float_1d(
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


def _int_1d(x: Any, name: str, *, minimum: int | None = None) -> np.ndarray:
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


def _positive_scalar(x: Any, name: str) -> float:
    try:
        value = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number; got {x!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be > 0 and finite; got {value!r}")
    return value


def _same_length(a: np.ndarray, b: np.ndarray, name_a: str, name_b: str) -> None:
    if a.shape[0] != b.shape[0]:
        raise ValueError(f"{name_a} and {name_b} must have the same length; got {a.shape[0]} and {b.shape[0]}")


def _check_n_boot(n_boot: Any) -> int:
    if isinstance(n_boot, bool) or int(n_boot) != n_boot or n_boot < 0 or n_boot == 1:
        raise ValueError(f"n_boot must be 0 or an integer >= 2; got {n_boot!r}")
    return int(n_boot)


def _rng(seed: Any) -> np.random.Generator:
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


def _group_codes(groups: Any, n: int) -> tuple[np.ndarray | None, int]:
    """Dense codes 0..G-1 for ``groups`` (or None and n when no groups)."""
    if groups is None:
        return None, n
    g = _int_1d(groups, "groups")
    if g.shape[0] != n:
        raise ValueError(f"groups must have one entry per value; got {g.shape[0]} for {n} values")
    _, codes = np.unique(g, return_inverse=True)
    codes = codes.reshape(-1).astype(np.intp)
    return codes, int(codes.max()) + 1


def _edges(x: np.ndarray, bins: Any, range_: Any) -> np.ndarray:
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
    edges = _float_1d(bins, "bins (edges)")
    if edges.size < 2:
        raise ValueError(f"bins (edges) needs at least 2 edges; got {edges.size}")
    if (np.diff(edges) <= 0).any():
        k = int(np.argmax(np.diff(edges) <= 0))
        raise ValueError(
            f"bins (edges) must increase strictly; edges {k} and {k + 1} are {edges[k]} and {edges[k + 1]}"
        )
    return edges


def _bin_index(x: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Bin of each value as numpy.histogram assigns it (last bin closed); -1 outside."""
    nb = edges.size - 1
    idx = np.searchsorted(edges, x, side="right") - 1
    idx[x == edges[-1]] = nb - 1
    idx[(idx < 0) | (idx >= nb)] = -1
    return idx


# ----------------------------------------------------------------------------------------------------------------
# Bootstrap machinery
# ----------------------------------------------------------------------------------------------------------------


class _Resampler:
    """Bootstrap multiplicities of the values: each resample draws as many units (values or groups) as there are,
    with replacement; a value's weight is how many times its unit was drawn."""

    def __init__(self, n: int, codes: np.ndarray | None, n_units: int, rng: np.random.Generator):
        self.n, self.codes, self.n_units, self.rng = n, codes, n_units, rng

    def weights(self) -> np.ndarray:
        """Multiplicity of every value in one resample, shape (n,), float64."""
        draw = self.rng.integers(0, self.n_units, size=self.n_units)
        w = np.bincount(draw, minlength=self.n_units).astype(float)
        return w if self.codes is None else w[self.codes]


def _resampled_densities(idx: np.ndarray, widths: np.ndarray, res: _Resampler, n_boot: int) -> np.ndarray:
    """Histogram densities of ``n_boot`` resamples, shape (n_boot, nbins); ``idx`` from :func:`_bin_index`."""
    nb = widths.size
    inside = idx >= 0
    idx_in = idx[inside]
    out = np.empty((n_boot, nb))
    for b in range(n_boot):
        w = res.weights()
        counts = np.bincount(idx_in, weights=w[inside], minlength=nb)
        out[b] = counts / (w.sum() * widths)
    return out


def _std(replicates: np.ndarray, n_boot: int) -> np.ndarray:
    if n_boot == 0:
        return np.full(replicates.shape[1:], np.nan)
    return replicates.std(axis=0, ddof=1)


# ----------------------------------------------------------------------------------------------------------------
# Normalisations (Sec. IV A)
# ----------------------------------------------------------------------------------------------------------------


def normalised_volumes(area: Any, mean_grain_area: float) -> np.ndarray:
    """:math:`v = |V_q|/\\bar V_g`, the quadron volume in units of the mean grain volume (Sec. IV A).

    Parameters
    ----------
    area : array_like, shape (Q,)
        Quadron areas :math:`V_q` (box units, length squared). Signed areas are accepted: only :math:`|V_q|` enters
        the statistics (``NOTES.md`` item 7).
    mean_grain_area : float
        :math:`\\bar V_g` (same units, > 0). Which mean (all grains or non-rattlers) is the caller's choice
        (``NOTES.md`` item 10).

    Returns
    -------
    ndarray, shape (Q,)
        ``v``, dimensionless, >= 0.
    """
    a = _float_1d(area, "area")
    return np.abs(a) / _positive_scalar(mean_grain_area, "mean_grain_area")


def u_values(area: Any) -> np.ndarray:
    """:math:`u = |V_q|/\\bar V_q = v/\\bar v`, the quadron volume in units of the mean quadron volume (Sec. IV A).

    Parameters
    ----------
    area : array_like, shape (Q,)
        Quadron areas (any units; signed accepted, absolute value used).

    Returns
    -------
    ndarray, shape (Q,)
        ``u``, dimensionless, mean exactly 1.
    """
    a = np.abs(_float_1d(area, "area"))
    mean = a.mean()
    if mean <= 0:
        raise ValueError("area must not be all zero (the mean quadron volume is 0)")
    return a / mean


def vbar_from_packing_fraction(phi_prime: Any, z_mean: Any) -> np.ndarray | float:
    """:math:`\\bar v = 1/(\\phi'\\bar z)` (eqs. ``model03`` and ``mod_phi``).

    Exact when :math:`\\phi'` is the true non-rattler area fraction and :math:`\\bar V_g` in :math:`v` is the
    non-rattler mean grain area (``NOTES.md`` item 10).

    Parameters
    ----------
    phi_prime : float or array_like
        Rattler-free packing fraction, in (0, 1].
    z_mean : float or array_like
        Mean coordination number of the non-rattlers (> 0).

    Returns
    -------
    float or ndarray
        :math:`\\bar v`, dimensionless.
    """
    phi = np.asarray(phi_prime, dtype=float)
    z = np.asarray(z_mean, dtype=float)
    if not np.isfinite(phi).all() or (phi <= 0).any() or (phi > 1).any():
        raise ValueError(f"phi_prime must be in (0, 1]; got {phi_prime!r}")
    if not np.isfinite(z).all() or (z <= 0).any():
        raise ValueError(f"z_mean must be > 0 and finite; got {z_mean!r}")
    out = 1.0 / (phi * z)
    return float(out) if out.ndim == 0 else out


# ----------------------------------------------------------------------------------------------------------------
# PDFs and means
# ----------------------------------------------------------------------------------------------------------------


#: Fixed edges of the histograms of v = V_q / (mean grain area) in digests (:mod:`quadrons.digest`) and evidence:
#: 160 bins on [0, 4] (beyond: counted in ``overflow``).
V_EDGES = np.linspace(0.0, 4.0, 161)
#: Edges of the histograms of u = V_q / (mean quadron area): 120 bins on [0, 6].
U_EDGES = np.linspace(0.0, 6.0, 121)


def conditional_edges(e: int) -> np.ndarray:
    """Edges of the histogram of v in cells of order ``e``: 50 bins on [0, 0.15 e] (the mean is about 0.05 e to
    0.08 e at every friction, so this spans the distribution with bins of 0.003 e)."""
    return np.linspace(0.0, 0.15 * int(e), 51)


def histogram_pdf(
    x: Any,
    bins: Any = 50,
    range: Any = None,  # noqa: A002 - the numpy name
    groups: Any = None,
    n_boot: int = 200,
    seed: Any = 0,
) -> Pdf:
    """Histogram estimate of the PDF of ``x`` with bootstrap standard errors per bin.

    Parameters
    ----------
    x : array_like, shape (n,)
        Values (finite).
    bins : int or str or array_like
        Number of equal bins, a numpy rule name (``"auto"``, ...), or the edges (strictly increasing).
    range : (float, float), optional
        Lower and upper edge when ``bins`` is not edges; default the data's range.
    groups : array_like of int, shape (n,), optional
        Cluster label of each value (e.g. the cell id of each quadron). Given, the bootstrap resamples whole
        groups (quadrons of one cell are correlated); else it resamples values.
    n_boot : int
        Number of bootstrap resamples (0: no errors, ``error`` is nan).
    seed : int or numpy.random.Generator or None
        Seed for ``numpy.random.default_rng``.

    Returns
    -------
    Pdf
        ``density = counts/(n * width)``, normalised by the total number of values (so the densities of a
        truncated range integrate to the fraction inside it). In a resample the normaliser is its total weight.

    Notes
    -----
    Cost: one ``bincount`` over the values per resample (about 1 ms per 10^5 values).
    """
    x = _float_1d(x, "x")
    n_boot = _check_n_boot(n_boot)
    codes, n_units = _group_codes(groups, x.size)
    edges = _edges(x, bins, range)
    widths = np.diff(edges)
    idx = _bin_index(x, edges)
    counts = np.bincount(idx[idx >= 0], minlength=widths.size).astype(float)
    density = counts / (x.size * widths)
    res = _Resampler(x.size, codes, n_units, _rng(seed))
    reps = _resampled_densities(idx, widths, res, n_boot)
    return Pdf(
        edges=edges,
        centres=0.5 * (edges[1:] + edges[:-1]),
        density=density,
        error=_std(reps, n_boot),
        n=int(x.size),
        n_units=n_units,
        n_boot=n_boot,
    )


def bootstrap_mean(x: Any, groups: Any = None, n_boot: int = 200, seed: Any = 0) -> MeanEstimate:
    """Mean of ``x`` with its bootstrap standard error.

    Parameters
    ----------
    x : array_like, shape (n,)
        Values (finite).
    groups : array_like of int, shape (n,), optional
        Cluster labels; given, whole groups are resampled (the resample mean is weighted by group size).
    n_boot : int
        Number of resamples (0: ``stderr`` is nan).
    seed : int or numpy.random.Generator or None

    Returns
    -------
    MeanEstimate
        ``(mean, stderr)``, in the units of ``x``.
    """
    x = _float_1d(x, "x")
    n_boot = _check_n_boot(n_boot)
    codes, n_units = _group_codes(groups, x.size)
    mean = float(x.mean())
    if n_boot == 0:
        return MeanEstimate(mean, math.nan)
    rng = _rng(seed)
    reps = np.empty(n_boot)
    if codes is None:
        for b in range(n_boot):
            reps[b] = x[rng.integers(0, x.size, size=x.size)].mean()
    else:  # group sums and sizes; a resample's mean is sum(w * sums) / sum(w * sizes)
        sums = np.bincount(codes, weights=x, minlength=n_units)
        sizes = np.bincount(codes, minlength=n_units).astype(float)
        for b in range(n_boot):
            w = np.bincount(rng.integers(0, n_units, size=n_units), minlength=n_units).astype(float)
            reps[b] = np.einsum("i,i", w, sums) / np.einsum("i,i", w, sizes)  # einsum: no BLAS threads in the loop
    return MeanEstimate(mean, float(reps.std(ddof=1)))


# ----------------------------------------------------------------------------------------------------------------
# Cell orders (Sec. IV B)
# ----------------------------------------------------------------------------------------------------------------


def cell_order_distribution(order: Any, n_boot: int = 200, seed: Any = 0) -> OrderDistribution:
    """The cell-order distribution :math:`Q(e)` and :math:`\\bar e`, with bootstrap errors (cells resampled).

    The bootstrap depends on the counts of each order only (cells are resampled in order of e), so any permutation
    of ``order`` gives the same bits.

    Parameters
    ----------
    order : array_like of int, shape (n_cells,)
        Order e of each cell (number of grain visits around it; >= 1 accepted, >= 3 expected for discs).
    n_boot : int
        Number of resamples (0: errors nan).
    seed : int or numpy.random.Generator or None

    Returns
    -------
    OrderDistribution
        Only the orders that occur are listed.
    """
    order = _int_1d(order, "order", minimum=1)
    n_boot = _check_n_boot(n_boot)
    e, counts = np.unique(order, return_counts=True)
    n = order.size
    q = counts / n
    e_mean = float(order.mean())
    q_err = np.full(e.size, np.nan)
    e_mean_err = math.nan
    if n_boot:
        rng = _rng(seed)
        reps = np.empty((n_boot, e.size))
        # resample the cells sorted by order: the errors then depend on the counts alone, not on the order in
        # which the cells happen to be listed (a digest, which keeps only the counts, gives the same bits)
        ranked = np.repeat(np.arange(e.size), counts)
        for b in range(n_boot):
            reps[b] = np.bincount(ranked[rng.integers(0, n, size=n)], minlength=e.size) / n
        q_err = reps.std(axis=0, ddof=1)
        e_mean_err = float(np.einsum("bi,i->b", reps, e.astype(float)).std(ddof=1))
    return OrderDistribution(e=e, q=q, error=q_err, e_mean=e_mean, e_mean_error=e_mean_err, n_cells=n, n_boot=n_boot)


def euler_mean_order(z: Any) -> np.ndarray | float:
    """:math:`\\bar e = 2\\bar z/(\\bar z - 2)`, the mean cell order from the mean coordination number (eq. ``mean_e``).

    On the torus (a doubly periodic packing) :math:`N_V - N_E + N_C = 0` exactly when the non-rattler contact network
    is connected and spans both directions, so this holds with no :math:`O(1/\\sqrt N)` correction (``NOTES.md``
    item 8). The relation is an involution: it also gives :math:`\\bar z` from :math:`\\bar e`.

    Parameters
    ----------
    z : float or array_like
        Mean coordination number(s), > 2.

    Returns
    -------
    float or ndarray
        :math:`\\bar e`.
    """
    z_arr = np.asarray(z, dtype=float)
    if not np.isfinite(z_arr).all() or (z_arr <= 2).any():
        raise ValueError(f"z must be finite and > 2; got {z!r}")
    out = 2.0 * z_arr / (z_arr - 2.0)
    return float(out) if out.ndim == 0 else out


def collapse_variable(e: Any, e_mean: float) -> np.ndarray:
    """:math:`e' = (e - \\bar e)/\\bar e^2`, the collapse variable of :math:`Q(e)` (``NOTES.md`` item 4).

    With it, :math:`\\bar e\\,e\\,Q(e)` is a density in :math:`e'`: consecutive orders are :math:`1/\\bar e^2`
    apart and :math:`\\sum_e \\bar e\\,e\\,Q(e)/\\bar e^2 = 1`.

    Parameters
    ----------
    e : array_like
        Cell orders.
    e_mean : float
        :math:`\\bar e` (> 0).

    Returns
    -------
    ndarray
        :math:`e'`, dimensionless.
    """
    e_mean = _positive_scalar(e_mean, "e_mean")
    return (np.asarray(e, dtype=float) - e_mean) / e_mean**2


def collapsed_order_density(dist: OrderDistribution) -> CollapsedOrder:
    """The collapsed cell-order density :math:`y = \\bar e\\,e\\,Q(e)` at :math:`e' = (e-\\bar e)/\\bar e^2`
    (Sec. IV B).

    Parameters
    ----------
    dist : OrderDistribution
        From :func:`cell_order_distribution`.

    Returns
    -------
    CollapsedOrder
        ``(e_prime, y, y_err)``, arrays of shape (m,). ``y_err = e_mean * e * error(Q)``: the uncertainty of
        :math:`\\bar e` (relative size about :math:`10^{-3}` at paper scale) is neglected.
    """
    if not isinstance(dist, OrderDistribution):
        raise ValueError(f"dist must be an OrderDistribution; got {type(dist).__name__}")
    e = dist.e.astype(float)
    return CollapsedOrder(
        e_prime=collapse_variable(e, dist.e_mean),
        y=dist.e_mean * e * dist.q,
        y_err=dist.e_mean * e * dist.error,
    )


def truncated_gaussian(
    e_prime: Any, sigma_r: float = PAPER_SIGMA_R, e_cut: float = PAPER_E_CUT, truncate: bool = False
) -> np.ndarray:
    """The truncated-Gaussian master curve of :math:`\\bar e\\,e\\,Q(e)` (eq. ``gaussian``).

    .. math:: g(e') = \\frac{\\sqrt{2/\\pi}}{\\sigma_r\\,\\mathrm{erfc}(e'_c/\\sqrt2\\sigma_r)}
              \\exp\\left(-\\frac{e'^2}{2\\sigma_r^2}\\right),

    normalised to 1 on :math:`e' > e'_c`. For :math:`e'_c = -0.076` this is the paper's printed form, with
    :math:`1 + \\mathrm{erf}(0.076/\\sqrt2\\sigma_r) = \\mathrm{erfc}(-0.076/\\sqrt2\\sigma_r)`: the printed
    normalisation is consistent only with a cut at **-0.076** (``NOTES.md`` item 5; a cut at +0.076 needs 1 - erf).

    Parameters
    ----------
    e_prime : array_like
        :math:`e'` (dimensionless).
    sigma_r : float
        Width (> 0); the paper's 0.082.
    e_cut : float
        The cut :math:`e'_c`; the paper's -0.076.
    truncate : bool
        False (default): evaluate the Gaussian form at every point, also below the cut: the data are not cut, and at
        low :math:`\\bar z` the e = 3 point lies just beyond -0.076 (item 5). True: a proper density, 0 below the cut.

    Returns
    -------
    ndarray
        Same shape as ``e_prime``.
    """
    sigma_r = _positive_scalar(sigma_r, "sigma_r")
    e_cut = float(e_cut)
    if not math.isfinite(e_cut):
        raise ValueError(f"e_cut must be finite; got {e_cut!r}")
    x = np.asarray(e_prime, dtype=float)
    norm = math.sqrt(2.0 / math.pi) / (sigma_r * special.erfc(e_cut / (math.sqrt(2.0) * sigma_r)))
    out = norm * np.exp(-(x**2) / (2.0 * sigma_r**2))
    if truncate:
        out = np.where(x >= e_cut, out, 0.0)
    return out


def _fit_result(model, xdata, ydata, yerr, p0, bounds, names) -> FitResult:
    """Least squares (scipy ``curve_fit``, trust region) and its summary."""
    weighted = yerr is not None
    popt, pcov = optimize.curve_fit(
        model, xdata, ydata, p0=p0, sigma=yerr, absolute_sigma=weighted, bounds=bounds, method="trf", maxfev=20000
    )
    resid = ydata - model(xdata, *popt)
    dof = int(ydata.size - len(popt))
    chi2 = float(np.sum((resid / yerr) ** 2)) if weighted else math.nan
    red = chi2 / dof if (weighted and dof > 0) else math.nan
    errs = np.sqrt(np.clip(np.diag(pcov), 0, None))
    return FitResult(
        params={k: float(v) for k, v in zip(names, popt)},
        errors={k: float(v) for k, v in zip(names, errs)},
        covariance=np.asarray(pcov),
        chi2=chi2,
        dof=dof,
        reduced_chi2=red,
        rms_residual=float(np.sqrt(np.mean(resid**2))),
        n_points=int(ydata.size),
        weighted=weighted,
    )


def fit_sigma_r(
    e_prime: Any,
    y: Any,
    y_err: Any = None,
    free_cut: bool = False,
    e_cut: float = PAPER_E_CUT,
    sigma0: float = PAPER_SIGMA_R,
) -> FitResult:
    """Least-squares fit of the width :math:`\\sigma_r` of the truncated Gaussian to collapsed Q(e) data
    (eq. ``gaussian``).

    The curve is evaluated (not truncated) at every data point, and no point is dropped (``NOTES.md`` item 5).
    Points from several systems may be concatenated: the collapse says they share one curve.

    Parameters
    ----------
    e_prime, y : array_like, shape (m,)
        :math:`e'` and :math:`\\bar e\\,e\\,Q(e)`, e.g. from :func:`collapsed_order_density`.
    y_err : array_like, shape (m,), optional
        Standard errors of ``y`` (> 0). Given, the fit is weighted and ``chi2``/``reduced_chi2`` are reported;
        otherwise unweighted, with the covariance scaled by the residual variance.
    free_cut : bool
        False: the cut is fixed at ``e_cut``; True: the cut is a second free parameter ``e_cut`` (it only sets the
        amplitude through the normalisation).
    e_cut : float
        The fixed cut, or the starting value when free (default -0.076).
    sigma0 : float
        Starting value of :math:`\\sigma_r`.

    Returns
    -------
    FitResult
        ``params["sigma_r"]`` (and ``params["e_cut"]`` when free) with errors and goodness of fit.
    """
    x = _float_1d(e_prime, "e_prime")
    yv = _float_1d(y, "y")
    _same_length(x, yv, "e_prime", "y")
    err = None
    if y_err is not None:
        err = _float_1d(y_err, "y_err", positive=True)
        _same_length(x, err, "e_prime", "y_err")
    n_par = 2 if free_cut else 1
    if x.size < n_par:
        raise ValueError(f"need at least {n_par} points to fit; got {x.size}")
    e_cut = float(e_cut)
    if free_cut:
        model = lambda t, s, c: truncated_gaussian(t, s, c)  # noqa: E731
        bounds = ([1e-6, -np.inf], [np.inf, np.inf])
        return _fit_result(model, x, yv, err, [sigma0, e_cut], bounds, ["sigma_r", "e_cut"])
    model = lambda t, s: truncated_gaussian(t, s, e_cut)  # noqa: E731
    return _fit_result(model, x, yv, err, [sigma0], ([1e-6], [np.inf]), ["sigma_r"])


# ----------------------------------------------------------------------------------------------------------------
# P(u) = f(u) exp(-alpha u)
# ----------------------------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _PuForm:
    names: tuple[str, ...]
    lower: tuple[float, ...]
    formula: str

    def model(self, u: np.ndarray, *p: float) -> np.ndarray:
        raise NotImplementedError


class _FormU(_PuForm):
    def model(self, u, A, b, alpha):
        return A * u / (1.0 + b * u) * np.exp(-alpha * u)


class _FormUC(_PuForm):
    def model(self, u, A, b, c, alpha):
        return A * (u + c) / (1.0 + b * u) * np.exp(-alpha * u)


class _FormUU(_PuForm):
    def model(self, u, A, a, b, alpha):
        return A * u * (u + a) / (1.0 + b * u) * np.exp(-alpha * u)


class _FormShifted(_PuForm):
    def model(self, u, A, a, b, c, alpha):
        s = np.maximum(u - c, 0.0)
        return A * s * (s + a) / (1.0 + b * s) * np.exp(-alpha * u)


#: The rational prefactors :math:`f(u)` that :func:`fit_pu` knows. Parameters are all >= 0 (alpha > 0).
PU_FORMS: dict[str, _PuForm] = {
    "u/(1+bu)": _FormU(("A", "b", "alpha"), (0.0, 0.0, 1e-9), "A u / (1 + b u)"),
    "(u+c)/(1+bu)": _FormUC(("A", "b", "c", "alpha"), (0.0, 0.0, 0.0, 1e-9), "A (u + c) / (1 + b u)"),
    "u(u+a)/(1+bu)": _FormUU(("A", "a", "b", "alpha"), (0.0, 0.0, 0.0, 1e-9), "A u (u + a) / (1 + b u)"),
    # the quadron volumes of a jammed packing have a positive minimum (no quadron is smaller than u ~ 0.2): the
    # same rational in s = max(u - c, 0), zero below the cut c
    "s(s+a)/(1+bs)": _FormShifted(("A", "a", "b", "c", "alpha"), (0.0, 0.0, 0.0, 0.0, 1e-9),
                                  "A s (s + a) / (1 + b s), s = max(u - c, 0)"),
}

# 5-point Gauss-Legendre nodes and weights on [0, 1]: the model is averaged over each bin, not read at its centre.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(5)
_GL_X, _GL_W = 0.5 * (_GL_X + 1.0), 0.5 * _GL_W


def _bin_averaged(form: _PuForm, edges: np.ndarray):
    lo, w = edges[:-1], np.diff(edges)
    nodes = lo[:, None] + w[:, None] * _GL_X[None, :]

    def f(_, *p):
        return form.model(nodes, *p) @ _GL_W

    return f


def _pu_start(u: np.ndarray, form: _PuForm) -> list[float]:
    """Starting values from the moments, as for a gamma distribution: rate = mean/var."""
    m, var = float(u.mean()), float(u.var())
    alpha = m / var if var > 0 else 1.0
    start = {"b": 0.1, "c": 0.05, "a": 1.0, "alpha": alpha}
    if "c" in form.names and "a" in form.names:  # the shifted form: start the cut below the smallest values
        start["c"] = max(0.0, float(np.quantile(u, 0.001)) * 0.9)
    p = [start.get(k, 1.0) for k in form.names]
    # amplitude so that the start is normalised
    total = integrate.quad(lambda t: form.model(np.asarray(t), *p), 0.0, np.inf, limit=200)[0]
    p[0] = 1.0 / total if total > 0 else 1.0
    return p


def fit_pu(
    u: Any,
    bins: Any = 60,
    range: Any = None,  # noqa: A002
    groups: Any = None,
    n_boot: int = 200,
    seed: Any = 0,
    form: str = "u/(1+bu)",
    min_count: int = 5,
    n_boot_fit: int = 0,
) -> PuFit:
    """Fit :math:`P(u) = f(u)\\,e^{-\\alpha u}` with a rational :math:`f` to the histogram of ``u``
    (eq. ``CollapsedPu``).

    The paper says only that :math:`f` is rational (``NOTES.md`` item 14). The default here is

    .. math:: f(u) = \\frac{A\\,u}{1 + b\\,u}, \\qquad A, b \\ge 0,\\ \\alpha > 0.

    Why: it is the smallest rational family (two shape parameters) that (i) vanishes linearly at u = 0 like the
    gamma (k = 2) laws found for cell and quadron volumes, and contains the gamma law :math:`u e^{-\\alpha u}`
    exactly (b = 0); (ii) for b > 0 tends to a constant, so the tail is a pure exponential and :math:`\\alpha` is its
    decay rate, the "Boltzmann-like factor" the paper reads from the tail; (iii) has no pole-zero cancellation, so
    its parameters are identifiable (``"u(u+a)/(1+bu)"`` reduces to a gamma law on the whole line ab = 1 and
    ``"(u+c)/(1+bu)"`` to an exponential on bc = 1, which makes their covariance singular near those laws).
    The alternatives ``"(u+c)/(1+bu)"`` (allows :math:`P(0) > 0`) and ``"u(u+a)/(1+bu)"`` are in :data:`PU_FORMS`.

    The fit is weighted least squares of the model averaged over each bin (5-point Gauss-Legendre) against the
    histogram density, with the bootstrap errors as weights, over the bins with at least ``min_count`` values.
    The amplitude is free; ``norm`` reports how close to 1 the fitted curve integrates. Near b = 0 the factor
    :math:`1/(1+bu) \approx e^{-bu}` trades off against :math:`\alpha`; when the data put b on its bound (a gamma law),
    b is held at 0 for the covariance and listed in ``at_bound``; ``n_boot_fit`` refits let it move.

    Parameters
    ----------
    u : array_like, shape (Q,)
        :math:`u = V_q/\\bar V_q` (>= 0), e.g. from :func:`u_values`; several systems may be concatenated.
    bins, range : see :func:`histogram_pdf`
        Default 60 equal bins over the data's range.
    groups : array_like of int, shape (Q,), optional
        Cell id of each quadron, for the cluster bootstrap (recommended).
    n_boot : int
        Resamples for the density errors (>= 2: the errors weight the fit).
    seed : int or numpy.random.Generator or None
    form : str
        A key of :data:`PU_FORMS`.
    min_count : int
        Bins with fewer values are left out (the Gaussian error model fails there).
    n_boot_fit : int
        If > 0, refit this many resampled histograms (same bins and weights) and report the standard deviation of
        :math:`\\alpha` as ``alpha_boot_error``; it checks the covariance error (costs about 10 ms per refit).

    Returns
    -------
    PuFit
    """
    if form not in PU_FORMS:
        raise ValueError(f"form must be one of {sorted(PU_FORMS)}; got {form!r}")
    spec = PU_FORMS[form]
    u = _float_1d(u, "u", nonnegative=True)
    n_boot = _check_n_boot(n_boot)
    if n_boot == 0:
        raise ValueError("n_boot must be >= 2 for fit_pu: the bootstrap errors weight the fit")
    n_boot_fit = _check_n_boot(n_boot_fit)
    if isinstance(min_count, bool) or int(min_count) != min_count or min_count < 1:
        raise ValueError(f"min_count must be a positive integer; got {min_count!r}")
    rng = _rng(seed)
    pdf = histogram_pdf(u, bins, range, groups, n_boot, rng)
    used = (pdf.counts >= min_count) & (pdf.error > 0)
    n_par = len(spec.names)
    if used.sum() <= n_par:
        raise ValueError(
            f"only {int(used.sum())} bins have >= {min_count} values; need more than {n_par} to fit {form!r}"
        )
    model = _bin_averaged(spec, pdf.edges)
    x_used = np.flatnonzero(used)  # curve_fit passes xdata through; the model ignores it and we index its output

    def fitted(idx, *p):
        return model(None, *p)[idx.astype(int)]

    bounds = (list(spec.lower), [np.inf] * n_par)
    xd, yd, ed = x_used.astype(float), pdf.density[used], pdf.error[used]
    fit = _fit_result(fitted, xd, yd, ed, _pu_start(u, spec), bounds, spec.names)
    p = list(fit.params.values())
    # A shape parameter on its lower bound (b = 0 is the gamma law) leaves the linearised covariance singular:
    # at b = 0, dP/db = dP/dalpha = -A u^2 exp(-alpha u). Fix it there and refit the others for the covariance.
    # "On the bound": within 1e-4 of it (u is of order 1, so b u or c/u change by < 1e-4); held exactly at it.
    at_bound = tuple(
        name for name, value, low in zip(spec.names[1:-1], p[1:-1], spec.lower[1:-1]) if value - low <= 1e-4
    )
    if at_bound:
        free = [i for i, name in enumerate(spec.names) if name not in at_bound]
        full = np.array(p)
        for i, name in enumerate(spec.names):
            if name in at_bound:
                full[i] = spec.lower[i]

        def reduced(idx, *q):
            full_q = full.copy()
            full_q[free] = q
            return fitted(idx, *full_q)

        sub = _fit_result(
            reduced, xd, yd, ed, [p[i] for i in free],
            ([spec.lower[i] for i in free], [np.inf] * len(free)), [spec.names[i] for i in free],
        )
        cov = np.full((n_par, n_par), np.nan)
        cov[np.ix_(free, free)] = sub.covariance
        params = {name: sub.params.get(name, float(full[i])) for i, name in enumerate(spec.names)}
        errors = {name: sub.errors.get(name, math.nan) for name in spec.names}
        fit = dataclasses.replace(sub, params=params, errors=errors, covariance=cov)
        p = list(params.values())

    alpha_boot = math.nan
    if n_boot_fit:
        codes, n_units = _group_codes(groups, u.size)
        res = _Resampler(u.size, codes, n_units, rng)
        reps = _resampled_densities(_bin_index(u, pdf.edges), pdf.widths, res, n_boot_fit)
        alphas = np.empty(n_boot_fit)
        for b in builtins.range(n_boot_fit):
            try:
                pb, _ = optimize.curve_fit(  # the full model: parameters at a bound may leave it
                    fitted, xd, reps[b, used], p0=p, sigma=ed, absolute_sigma=True, bounds=bounds, method="trf",
                    maxfev=20000,
                )
                alphas[b] = pb[-1]
            except RuntimeError:  # pragma: no cover - a resample the optimiser cannot fit
                alphas[b] = np.nan
        alpha_boot = float(np.nanstd(alphas, ddof=1))

    norm = float(integrate.quad(lambda t: spec.model(np.asarray(t), *p), 0.0, np.inf, limit=200)[0])
    # KS distance to the fitted law, normalised on [0, inf): CDF on a fine grid over the data.
    grid = np.linspace(0.0, float(u.max()), 4001)
    dens = spec.model(grid, *p)
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(grid))]) / norm
    us = np.sort(u)
    model_cdf = np.interp(us, grid, cdf)
    k = np.arange(1, us.size + 1) / us.size
    ks = float(max(np.max(np.abs(k - model_cdf)), np.max(np.abs(k - 1.0 / us.size - model_cdf))))
    return PuFit(
        form=form,
        params=fit.params,
        errors=fit.errors,
        alpha=fit.params["alpha"],
        alpha_error=fit.errors["alpha"],
        alpha_boot_error=alpha_boot,
        covariance=fit.covariance,
        chi2=fit.chi2,
        dof=fit.dof,
        reduced_chi2=fit.reduced_chi2,
        rms_residual=fit.rms_residual,
        ks=ks,
        norm=norm,
        pdf=pdf,
        used=used,
        at_bound=at_bound,
    )


# ----------------------------------------------------------------------------------------------------------------
# Decomposition and conditional statistics (Sec. IV B, IV C)
# ----------------------------------------------------------------------------------------------------------------


def decomposition_check(
    v: Any, cell_order: Any, cell_orders_per_cell: Any, bins: Any = 50, range: Any = None  # noqa: A002
) -> DecompositionCheck:
    """Check :math:`P(v) = \\bar e^{-1}\\sum_e e\\,Q(e)\\,P(v\\mid e)` (eq. ``decomposition``, with the
    :math:`1/\\bar e` the printed form lacks: ``NOTES.md`` item 3).

    :math:`P(v)` comes from all quadrons; :math:`P(v\\mid e)` from the quadrons of cells of order e, each normalised by
    its own total; :math:`Q(e)` and :math:`\\bar e` from the cells. A cell of order e has exactly e quadrons, so
    :math:`n_q(e) = e\\,N_c(e)` and the identity holds bin by bin to round-off; ``count_mismatch`` says whether the
    inputs satisfy that.

    Parameters
    ----------
    v : array_like, shape (Q,)
        Normalised quadron volumes (any variable works).
    cell_order : array_like of int, shape (Q,)
        Order of each quadron's cell.
    cell_orders_per_cell : array_like of int, shape (n_cells,)
        Order of each cell.
    bins, range : see :func:`histogram_pdf`
        Common bins for all the PDFs.

    Returns
    -------
    DecompositionCheck
    """
    v = _float_1d(v, "v")
    eq = _int_1d(cell_order, "cell_order", minimum=1)
    _same_length(v, eq, "v", "cell_order")
    ec = _int_1d(cell_orders_per_cell, "cell_orders_per_cell", minimum=1)
    edges = _edges(v, bins, range)
    widths = np.diff(edges)
    idx = _bin_index(v, edges)
    inside = idx >= 0
    direct = np.bincount(idx[inside], minlength=widths.size) / (v.size * widths)
    e_all = np.union1d(np.unique(eq), np.unique(ec))
    nq = np.array([np.count_nonzero(eq == e) for e in e_all])
    nc = np.array([np.count_nonzero(ec == e) for e in e_all])
    e_mean = ec.mean()
    recon = np.zeros(widths.size)
    for e, n_e, c_e in zip(e_all, nq, nc):
        if n_e == 0 or c_e == 0:
            continue
        sel = inside & (eq == e)
        p_cond = np.bincount(idx[sel], minlength=widths.size) / (n_e * widths)
        recon += e * (c_e / ec.size) * p_cond
    recon /= e_mean
    return DecompositionCheck(
        edges=edges,
        centres=0.5 * (edges[1:] + edges[:-1]),
        direct=direct,
        reconstructed=recon,
        max_abs_diff=float(np.max(np.abs(direct - recon))),
        e=e_all,
        quadrons_per_order=nq,
        cells_per_order=nc,
        count_mismatch=int(np.max(np.abs(nq - e_all * nc))),
    )


def _per_order(values: Any, order: Any, groups: Any, values_name: str):
    x = _float_1d(values, values_name)
    e = _int_1d(order, "cell_order", minimum=1)
    _same_length(x, e, values_name, "cell_order")
    g = None
    if groups is not None:
        g = _int_1d(groups, "groups")
        _same_length(x, g, values_name, "groups")
    return x, e, g


def conditional_pdfs(
    v: Any,
    cell_order: Any,
    bins: Any = 50,
    range: Any = None,  # noqa: A002
    groups: Any = None,
    n_boot: int = 200,
    seed: Any = 0,
) -> dict[int, Pdf]:
    """The conditional PDFs :math:`P(v\\mid e)` (Sec. IV C), on common bins, with bootstrap errors.

    Parameters
    ----------
    v : array_like, shape (Q,)
        Normalised quadron volumes.
    cell_order : array_like of int, shape (Q,)
        Order of each quadron's cell.
    bins, range : see :func:`histogram_pdf`
        An int or rule gives bins over all of ``v`` (one set of edges for every e).
    groups : array_like of int, shape (Q,), optional
        Cell id of each quadron: resample cells (recommended).
    n_boot : int
    seed : int or None
        Each order gets its own stream, ``default_rng([seed, e])``, so a PDF does not depend on which other orders
        are present.

    Returns
    -------
    dict[int, Pdf]
        Keyed by e, increasing; each normalised by the number of quadrons of that order.
    """
    x, e, g = _per_order(v, cell_order, groups, "v")
    n_boot = _check_n_boot(n_boot)
    edges = _edges(x, bins, range)
    out: dict[int, Pdf] = {}
    for order in np.unique(e):
        sel = e == order
        rng = _rng(seed) if isinstance(seed, np.random.Generator) else np.random.default_rng(_seed_entropy(seed, order))
        out[int(order)] = histogram_pdf(x[sel], edges, None, None if g is None else g[sel], n_boot, rng)
    return out


def _seed_entropy(seed: Any, order: int) -> Any:
    return None if seed is None else [int(seed), int(order)]


def conditional_means(
    v: Any, cell_order: Any, groups: Any = None, n_boot: int = 200, seed: Any = 0
) -> ConditionalMeans:
    """The conditional means :math:`\\bar v(e) = \\sum_{q \\in e} v\\,P(v\\mid e)` (Sec. IV C), with bootstrap errors.

    Also serves for any per-cell quantity by order, e.g. the mean aspect ratio:
    ``conditional_means(aspect_ratio, order)`` (cells are then the units, no groups needed).

    Parameters
    ----------
    v : array_like, shape (Q,)
        Values (normalised quadron volumes).
    cell_order : array_like of int, shape (Q,)
        Order of each value's cell.
    groups : array_like of int, shape (Q,), optional
        Cell id of each quadron: resample cells.
    n_boot : int
        0: errors nan.
    seed : int or None
        Per-order streams ``default_rng([seed, e])``.

    Returns
    -------
    ConditionalMeans
        ``(e, mean, error)``, arrays of shape (m,), e increasing.
    """
    x, e, g = _per_order(v, cell_order, groups, "v")
    n_boot = _check_n_boot(n_boot)
    orders = np.unique(e)
    means = np.empty(orders.size)
    errs = np.empty(orders.size)
    for k, order in enumerate(orders):
        sel = e == order
        rng = _rng(seed) if isinstance(seed, np.random.Generator) else np.random.default_rng(_seed_entropy(seed, order))
        means[k], errs[k] = bootstrap_mean(x[sel], None if g is None else g[sel], n_boot, rng)
    return ConditionalMeans(orders, means, errs)


def v_rpc(e: Any) -> np.ndarray | float:
    """:math:`v^{RPC}(e) = \\cot(\\pi/e)/\\pi`, the normalised quadron volume of a regular polygonal cell (eq.
    ``regular_polygon``).

    e equal discs of diameter D touching around a regular e-gon of side D (grain vertices at the disc centres,
    ``NOTES.md`` item 12): the polygon's area :math:`e D^2\\cot(\\pi/e)/4` splits into e quadrons, each divided by the
    disc area :math:`\\pi D^2/4`. Values 0.1838, 0.3183, 0.4381, ... for e = 3, 4, 5, ...

    Parameters
    ----------
    e : int or array_like of int
        Cell order(s), >= 3.

    Returns
    -------
    float or ndarray
    """
    e_arr = np.asarray(e)
    flat = _int_1d(e_arr.reshape(-1), "e", minimum=3)
    out = 1.0 / (np.pi * np.tan(np.pi / flat.astype(float)))
    return float(out[0]) if e_arr.ndim == 0 else out.reshape(e_arr.shape)


def gamma_ratio(e: Any, vbar: Any, err: Any = None) -> GammaRatio:
    """:math:`\\gamma(e) = \\bar v(e)/v^{RPC}(e)` with its standard error (Sec. IV C).

    Parameters
    ----------
    e : array_like of int, shape (m,)
        Cell orders (>= 3).
    vbar : array_like, shape (m,)
        Conditional mean normalised quadron volumes :math:`\\bar v(e)`.
    err : array_like, shape (m,), optional
        Their standard errors (>= 0); default nan.

    Returns
    -------
    GammaRatio
        ``(e, gamma, error)``; ``error = err / v_rpc(e)``.
    """
    ee = _int_1d(e, "e", minimum=3)
    vb = _float_1d(vbar, "vbar")
    _same_length(ee, vb, "e", "vbar")
    if err is None:
        er = np.full(ee.size, np.nan)
    else:
        er = _float_1d(err, "err", nonnegative=True)
        _same_length(ee, er, "e", "err")
    ref = v_rpc(ee)
    return GammaRatio(ee, vb / ref, er / ref)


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
    a = np.sort(_float_1d(a, "a"))
    b = np.sort(_float_1d(b, "b"))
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
        codes, self.n_units = _group_codes(groups, x.size)
        self.codes = codes
        self.codes_sorted = None if codes is None else codes[order]
        self.run_end = np.flatnonzero(np.append(self.sorted[1:] != self.sorted[:-1], True))
        if edges is not None:
            self.idx = _bin_index(x, edges)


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
    xs = [_float_1d(s, f"samples[{i}]") for i, s in enumerate(samples)]
    if groups is None:
        groups = [None] * k
    groups = list(groups)
    if len(groups) != k:
        raise ValueError(f"groups must have one entry per sample; got {len(groups)} for {k} samples")
    n_boot = _check_n_boot(n_boot)
    if n_boot == 0:
        raise ValueError("n_boot must be >= 2 for collapse_metric: the null distribution needs resamples")
    rng = _rng(seed)
    pooled_x = np.concatenate(xs)
    edges = widths = None
    if metric == "l1":
        edges = _edges(pooled_x, 50 if bins is None else bins, range)
        widths = np.diff(edges)
    systems = []
    for i, (x, g) in enumerate(zip(xs, groups)):
        if g is not None:
            g = _int_1d(g, f"groups[{i}]")
            _same_length(x, g, f"samples[{i}]", f"groups[{i}]")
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
            res = _Resampler(s.x.size, codes, s.n_units, rng)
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
    res = [_Resampler(s.x.size, s.codes_sorted if metric == "ks" else s.codes, s.n_units, rng) for s in systems]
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
        idx = _bin_index(x, edges)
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
    ev = _int_1d(e_values, "e_values", minimum=1)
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
    n_boot = _check_n_boot(n_boot)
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
        order = _int_1d(order_by_system[i], f"order_by_system[{i}]", minimum=1)
        aspect = np.asarray(aspect_by_system[i], dtype=float)
        if aspect.ndim != 1:
            raise ValueError(f"aspect_by_system[{i}] must be 1-D; got shape {aspect.shape}")
        _same_length(order, aspect, f"order_by_system[{i}]", f"aspect_by_system[{i}]")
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
        rng = _rng(seed)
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


# ----------------------------------------------------------------------------------------------------------------
# The free cell model's prediction of the mean quadron volume (the paper's Fig. 21)
# ----------------------------------------------------------------------------------------------------------------


class VbarPrediction(NamedTuple):
    r""":math:`\bar v_{pred} = \sum_e w_e \bar v_{ref}(e)` with :math:`w_e = e\,Q(e)/\bar e` (a tuple)."""

    vbar: float
    coverage: float
    e: np.ndarray
    weight: np.ndarray
    vbar_by_order: np.ndarray

    def to_dict(self, lists: bool = False) -> dict[str, Any]:
        return {k: _plain(v, lists) for k, v in self._asdict().items()}


def vbar_prediction(order: Any, vbar_by_order: Any, extrapolate: bool = True) -> VbarPrediction:
    r"""Mean quadron volume predicted from a system's cell orders and reference means per order (Fig. 21).

    The decomposition :math:`P(v) = \bar e^{-1}\sum_e e\,Q(e)P(v\mid e)` (eq. ``decomposition``) gives
    :math:`\bar v = \sum_e w_e\,\bar v(e)` with :math:`w_e = e\,Q(e)/\bar e`, the fraction of the system's
    quadrons that lie in cells of order e. Replacing the system's own :math:`\bar v(e)` by a reference (the free
    cell model's, :math:`\bar v_{FCM}(e)`) while keeping its own :math:`Q(e)` is the paper's "simple prediction".

    Parameters
    ----------
    order : array_like of int, shape (F,)
        Order of each cell of the system (its :math:`Q(e)`).
    vbar_by_order : mapping int -> float
        Reference :math:`\bar v(e)` (dimensionless, > 0) by order.
    extrapolate : bool
        Orders above the largest given one get :math:`\gamma(e_{max})\,v^{RPC}(e)`, the reference's
        :math:`\gamma = \bar v/v^{RPC}` held at its value at the largest given order (default). False: such orders
        are an error. A missing order below the largest given one is always an error.

    Returns
    -------
    VbarPrediction
        ``vbar`` the prediction; ``coverage`` the fraction of quadrons in orders given directly (1 - the
        extrapolated share); ``e``, ``weight`` (:math:`w_e`, summing to 1) and ``vbar_by_order`` (the values used),
        shapes (m,), over the orders present.
    """
    ee = _int_1d(order, "order", minimum=3)
    if ee.size == 0:
        raise ValueError("order is empty: no cells")
    if not hasattr(vbar_by_order, "items"):
        raise ValueError("vbar_by_order must be a mapping cell order -> mean v")
    ref: dict[int, float] = {}
    for key, value in vbar_by_order.items():
        if isinstance(key, bool) or int(key) != key or int(key) < 3:
            raise ValueError(f"vbar_by_order keys must be cell orders (integers >= 3); got {key!r}")
        x = float(value)
        if not (math.isfinite(x) and x > 0):
            raise ValueError(f"vbar_by_order[{key}] must be positive and finite; got {value!r}")
        ref[int(key)] = x
    if not ref:
        raise ValueError("vbar_by_order is empty")
    orders, counts = np.unique(ee, return_counts=True)
    weight = orders * counts / float(np.sum(orders * counts))  # e Q(e) / e_mean
    top = max(ref)
    gamma_top = ref[top] / v_rpc(top)
    values = np.empty(orders.size)
    direct = np.zeros(orders.size, dtype=bool)
    for k, e in enumerate(orders):
        e = int(e)
        if e in ref:
            values[k], direct[k] = ref[e], True
        elif e > top and extrapolate:
            values[k] = gamma_top * v_rpc(e)
        elif e > top:
            raise ValueError(f"no reference mean for order {e} (largest given: {top}); pass extrapolate=True")
        else:
            raise ValueError(f"no reference mean for order {e}, below the largest given order {top}")
    return VbarPrediction(float(np.sum(weight * values)), float(np.sum(weight[direct])), orders, weight, values)
