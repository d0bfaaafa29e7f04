"""The cell-order distribution :math:`Q(e)` and its collapse (Sec. IV B of the paper).

Holds :class:`OrderDistribution` and :class:`CollapsedOrder`; :func:`cell_order_distribution` (:math:`Q(e)` and
:math:`\\bar e` with bootstrap errors), :func:`euler_mean_order` (the torus Euler relation
:math:`\\bar e = 2\\bar z/(\\bar z - 2)`, eq. ``mean_e``), :func:`collapse_variable` and
:func:`collapsed_order_density` (:math:`\\bar e\\,e\\,Q(e)` vs :math:`e' = (e-\\bar e)/\\bar e^2`),
:func:`truncated_gaussian` (eq. ``gaussian``) and :func:`fit_sigma_r`, the fit of its width.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import numpy as np
from scipy import special

from ..assemblies import PAPER_E_CUT, PAPER_SIGMA_R
from ._validation import check_n_boot, float_1d, int_1d, make_rng, positive_scalar, same_length
from .fitting import FitResult, least_squares_fit
from .results import Result, tuple_to_dict

__all__ = [
    "OrderDistribution",
    "CollapsedOrder",
    "cell_order_distribution",
    "euler_mean_order",
    "collapse_variable",
    "collapsed_order_density",
    "truncated_gaussian",
    "fit_sigma_r",
]


# ----------------------------------------------------------------------------------------------------------------
# Result types
# ----------------------------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class OrderDistribution(Result):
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
    """The collapsed cell-order density (a tuple: ``e_prime, y, y_err``).

    Made by :func:`collapsed_order_density` (Sec. IV B; ``NOTES.md`` item 4).

    Attributes
    ----------
    e_prime : (m,) float array
        :math:`e' = (e - \\bar e)/\\bar e^2` of each order present (dimensionless).
    y : (m,) float array
        :math:`\\bar e\\,e\\,Q(e)`, a density in :math:`e'`.
    y_err : (m,) float array
        Standard error of ``y``: :math:`\\bar e\\,e` times the bootstrap error of :math:`Q(e)` (the error of
        :math:`\\bar e` neglected); nan when the distribution had no resamples.
    """

    e_prime: np.ndarray
    y: np.ndarray
    y_err: np.ndarray

    to_dict = tuple_to_dict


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
        Number of resamples, 0 or >= 2 (0: errors nan).
    seed : int or numpy.random.Generator or None
        Seed for ``numpy.random.default_rng`` (a Generator is used as it is); None: fresh entropy, not
        reproducible.

    Returns
    -------
    OrderDistribution
        Only the orders that occur are listed.
    """
    order = int_1d(order, "order", minimum=1)
    n_boot = check_n_boot(n_boot)
    e, counts = np.unique(order, return_counts=True)
    n = order.size
    q = counts / n
    e_mean = float(order.mean())
    q_err = np.full(e.size, np.nan)
    e_mean_err = math.nan
    if n_boot:
        rng = make_rng(seed)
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
    e_mean = positive_scalar(e_mean, "e_mean")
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
    sigma_r = positive_scalar(sigma_r, "sigma_r")
    e_cut = float(e_cut)
    if not math.isfinite(e_cut):
        raise ValueError(f"e_cut must be finite; got {e_cut!r}")
    x = np.asarray(e_prime, dtype=float)
    norm = math.sqrt(2.0 / math.pi) / (sigma_r * special.erfc(e_cut / (math.sqrt(2.0) * sigma_r)))
    out = norm * np.exp(-(x**2) / (2.0 * sigma_r**2))
    if truncate:
        out = np.where(x >= e_cut, out, 0.0)
    return out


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
    x = float_1d(e_prime, "e_prime")
    yv = float_1d(y, "y")
    same_length(x, yv, "e_prime", "y")
    err = None
    if y_err is not None:
        err = float_1d(y_err, "y_err", positive=True)
        same_length(x, err, "e_prime", "y_err")
    n_par = 2 if free_cut else 1
    if x.size < n_par:
        raise ValueError(f"need at least {n_par} points to fit; got {x.size}")
    e_cut = float(e_cut)
    if free_cut:
        model = lambda t, s, c: truncated_gaussian(t, s, c)  # noqa: E731
        bounds = ([1e-6, -np.inf], [np.inf, np.inf])
        return least_squares_fit(model, x, yv, err, [sigma0, e_cut], bounds, ["sigma_r", "e_cut"])
    model = lambda t, s: truncated_gaussian(t, s, e_cut)  # noqa: E731
    return least_squares_fit(model, x, yv, err, [sigma0], ([1e-6], [np.inf]), ["sigma_r"])
