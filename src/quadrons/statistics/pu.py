"""The fit :math:`P(u) = f(u)\\,e^{-\\alpha u}` with a rational :math:`f` (eq. ``CollapsedPu`` of the paper).

Holds :class:`PuFit`, the rational forms :data:`PU_FORMS` that can be fitted, and :func:`fit_pu`: weighted least
squares of the bin-averaged model against the histogram of u, with bootstrap errors as weights.
"""

from __future__ import annotations

import builtins
import dataclasses
import math
from typing import Any

import numpy as np
from scipy import integrate, optimize

from ._validation import bin_index, check_n_boot, float_1d, group_codes, make_rng
from .bootstrap import Resampler, resampled_densities
from .fitting import least_squares_fit
from .pdfs import Pdf, histogram_pdf
from .results import Result

__all__ = ["PuFit", "PU_FORMS", "fit_pu"]


# ----------------------------------------------------------------------------------------------------------------
# Result type
# ----------------------------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class PuFit(Result):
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
        """The fitted :math:`P(u)` at ``u`` (array-like, dimensionless), as fitted (not renormalised).

        Parameters
        ----------
        u : array_like
            Points :math:`u = V_q/\\bar V_q` (dimensionless), any shape.

        Returns
        -------
        ndarray
            :math:`f(u)\\,e^{-\\alpha u}` with the best-fit ``params`` of ``form``, of the shape of ``u``; it
            integrates to ``norm``, not necessarily to 1.
        """
        return PU_FORMS[self.form].model(np.asarray(u, dtype=float), *self.params.values())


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
        Seed for ``numpy.random.default_rng`` (a Generator is used as it is); one stream serves the histogram's
        bootstrap and then the ``n_boot_fit`` resamples. None: fresh entropy, not reproducible.
    form : str
        A key of :data:`PU_FORMS`.
    min_count : int
        Bins with fewer values are left out (the Gaussian error model fails there).
    n_boot_fit : int
        0 (default) or >= 2. If > 0, refit this many resampled histograms (same bins and weights) and report the
        standard deviation of :math:`\\alpha` as ``alpha_boot_error``; it checks the covariance error (costs about
        10 ms per refit).

    Returns
    -------
    PuFit
        The best-fit parameters with their errors, goodness of fit, ``ks``, ``norm``, the fitted histogram and the
        bins used.

    Raises
    ------
    ValueError
        For an unknown ``form``, ``n_boot`` below 2, a bad ``min_count`` or ``n_boot_fit``, ``u`` not finite and
        >= 0, or when no more bins than there are parameters qualify (``min_count`` values and a positive error).
    """
    if form not in PU_FORMS:
        raise ValueError(f"form must be one of {sorted(PU_FORMS)}; got {form!r}")
    spec = PU_FORMS[form]
    u = float_1d(u, "u", nonnegative=True)
    n_boot = check_n_boot(n_boot)
    if n_boot == 0:
        raise ValueError("n_boot must be >= 2 for fit_pu: the bootstrap errors weight the fit")
    n_boot_fit = check_n_boot(n_boot_fit)
    if isinstance(min_count, bool) or int(min_count) != min_count or min_count < 1:
        raise ValueError(f"min_count must be a positive integer; got {min_count!r}")
    rng = make_rng(seed)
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
    fit = least_squares_fit(fitted, xd, yd, ed, _pu_start(u, spec), bounds, spec.names)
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

        sub = least_squares_fit(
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
        codes, n_units = group_codes(groups, u.size)
        res = Resampler(u.size, codes, n_units, rng)
        reps = resampled_densities(bin_index(u, pdf.edges), pdf.widths, res, n_boot_fit)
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
