"""Grain-size distributions.

The paper (Section III) draws disc **diameters** from a log-normal distribution with median
:math:`D_0 = 1` (the unit of length) and :math:`\\sigma = 0.2`:

.. math:: P(D) = \\frac{1}{\\sqrt{2\\pi}\\,\\sigma D}\\exp\\left(-\\frac{(\\ln D - \\ln D_0)^2}{2\\sigma^2}\\right).

The printed formula lacks the minus sign and calls D a radius; the quoted mean
:math:`\\bar D = D_0 e^{\\sigma^2/2} = 1.020` and mode :math:`D_0 e^{-\\sigma^2} = 0.961` confirm that D is a
diameter (see ``shared/paper/NOTES.md``, item 1). This module imports nothing of the package.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "DEFAULT_SIGMA",
    "lognormal_diameters",
    "parent_mean_diameter",
    "parent_mode_diameter",
    "parent_mean_grain_area",
]

#: The paper's log-normal width.
DEFAULT_SIGMA = 0.2


def _check_sigma(sigma: float) -> float:
    sigma = float(sigma)
    if not math.isfinite(sigma) or sigma < 0:
        raise ValueError(f"size-distribution sigma must be finite and >= 0; got {sigma!r}")
    return sigma


def lognormal_diameters(
    n: int, sigma: float = DEFAULT_SIGMA, median: float = 1.0, rng: np.random.Generator | int | None = None
) -> np.ndarray:
    """Draw ``n`` disc diameters with :math:`\\ln D \\sim \\mathcal N(\\ln D_0, \\sigma^2)`.

    Parameters
    ----------
    n : int
        Number of discs (>= 1).
    sigma : float
        Standard deviation of :math:`\\ln D` (dimensionless, >= 0). 0 gives a monodisperse sample.
    median : float
        :math:`D_0`, the median diameter (length units; the paper's unit of length).
    rng : numpy.random.Generator or int or None
        A generator, or a seed for ``numpy.random.default_rng`` (PCG64), so a seed always gives the same sizes.

    Returns
    -------
    numpy.ndarray, shape (n,), float64
        Diameters in length units.
    """
    if int(n) != n or n < 1:
        raise ValueError(f"number of discs must be a positive integer; got {n!r}")
    sigma = _check_sigma(sigma)
    median = float(median)
    if not math.isfinite(median) or median <= 0:
        raise ValueError(f"median diameter must be positive and finite; got {median!r}")
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(rng)
    return median * np.exp(sigma * rng.standard_normal(int(n)))


def parent_mean_diameter(sigma: float = DEFAULT_SIGMA, median: float = 1.0) -> float:
    """:math:`\\bar D = D_0 e^{\\sigma^2/2}` (1.020 for the paper's sigma)."""
    return median * math.exp(_check_sigma(sigma) ** 2 / 2)


def parent_mode_diameter(sigma: float = DEFAULT_SIGMA, median: float = 1.0) -> float:
    """:math:`D_\\mathrm{mode} = D_0 e^{-\\sigma^2}` (0.961 for the paper's sigma)."""
    return median * math.exp(-(_check_sigma(sigma) ** 2))


def parent_mean_grain_area(sigma: float = DEFAULT_SIGMA, median: float = 1.0) -> float:
    """Mean disc area of the parent distribution, :math:`\\bar V_g = (\\pi/4) D_0^2 e^{2\\sigma^2}` (0.851 for sigma = 0.2)."""
    return math.pi / 4 * median**2 * math.exp(2 * _check_sigma(sigma) ** 2)
