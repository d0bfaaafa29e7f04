"""Weighted or unweighted least squares and their summary, for the fits of :math:`\\sigma_r` and of P(u).

Holds :class:`FitResult` (parameters, errors, covariance, goodness of fit) and :func:`least_squares_fit`, a
wrapper of ``scipy.optimize.curve_fit`` (trust region) that makes one. No equation of the paper: the models are
in :mod:`quadrons.statistics.cell_order` (eq. ``gaussian``) and :mod:`quadrons.statistics.pu` (eq. ``CollapsedPu``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import optimize

from .results import Result

__all__ = ["FitResult", "least_squares_fit"]


@dataclasses.dataclass(frozen=True, eq=False)
class FitResult(Result):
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


def least_squares_fit(model, xdata, ydata, yerr, p0, bounds, names) -> FitResult:
    """Least squares (scipy ``curve_fit``, trust region) and its summary.

    Calls ``scipy.optimize.curve_fit`` with ``method="trf"`` and ``maxfev=20000``; with ``yerr`` the errors are
    taken as absolute (``absolute_sigma=True``), without them the covariance is scaled by the residual variance.
    No input is validated here: the callers do it.

    Parameters
    ----------
    model : callable
        ``model(xdata, *params)``, returning the model at the points, an array of the shape of ``ydata``.
    xdata : array_like
        The independent variable, passed to ``model`` as it is.
    ydata : (m,) float array
        The data (an ndarray: its ``size`` is read).
    yerr : (m,) float array or None
        Standard errors of ``ydata`` (> 0), in its units. Given, the fit is weighted and ``chi2`` is reported;
        None: unweighted, ``chi2`` and ``reduced_chi2`` are nan.
    p0 : sequence of float, length p
        Starting values of the parameters, in the order of ``names``.
    bounds : (sequence of float, sequence of float)
        Lower and upper bounds of the parameters, each of length p (``curve_fit``'s ``bounds``).
    names : sequence of str, length p
        The parameters' names: the keys of ``params`` and ``errors``.

    Returns
    -------
    FitResult
        Best-fit values, their standard errors, the covariance and the goodness of fit (``rms_residual`` is
        unweighted, in the units of ``ydata``).

    Raises
    ------
    RuntimeError
        When ``curve_fit`` does not converge within ``maxfev`` evaluations.
    """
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
