"""Grain-size distributions.

The paper (Section III) draws disc **diameters** from a log-normal distribution with median
:math:`D_0 = 1` (the unit of length) and :math:`\\sigma = 0.2`:

.. math:: P(D) = \\frac{1}{\\sqrt{2\\pi}\\,\\sigma D}\\exp\\left(-\\frac{(\\ln D - \\ln D_0)^2}{2\\sigma^2}\\right).

The printed formula lacks the minus sign and calls D a radius; the quoted mean
:math:`\\bar D = D_0 e^{\\sigma^2/2} = 1.020` and mode :math:`D_0 e^{-\\sigma^2} = 0.961` confirm that D is a
diameter (see ``shared/paper/NOTES.md``, item 1). This module imports nothing of the package.

**Same bits on any CPU.** The exponential is :func:`portable_exp`, made of correctly rounded operations only (+, x,
rint, ldexp), not ``numpy.exp``, whose SIMD paths differ by an ulp between CPUs (measured: 1,041 of 22,000 radii
differ between this machine's AVX-512 path and its AVX2 path). The initial states are grown by a chaotic
dynamics (:mod:`quadrons.dem.hard_discs`), which turns an ulp of one radius into another packing; with these
radii a seed gives the same initial state on every machine.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "DEFAULT_SIGMA",
    "lognormal_diameters",
    "portable_exp",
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


_LN2_HI = 0.693147180369123816490  # ln 2 to 32 bits (k * _LN2_HI is exact for |k| < 2**20)
_LN2_LO = 1.90821492927058770002e-10  # ln 2 - _LN2_HI
_INV_LN2 = 1.44269504088896338700
#: Taylor coefficients 1/k! of exp on |r| <= ln2/2, k = 0..17 (truncation error < 1e-19 relative there).
_EXP_TAYLOR = tuple(1.0 / math.factorial(k) for k in range(18))


def portable_exp(x) -> np.ndarray:
    """exp(x) from correctly rounded operations only: the same bits on every IEEE-754 machine.

    Cody-Waite reduction x = k ln 2 + r (k = rint(x / ln 2), ln 2 split in two parts so that k ln2_hi is exact),
    |r| <= ln 2 / 2 + tiny; exp(r) by its Taylor series to order 17 in Horner form; then ldexp(exp(r), k). Every
    step is one IEEE operation on float64 arrays (no fused multiply-add, no SIMD transcendental), so the result does
    not depend on the CPU or numpy's build. Accuracy: within 4 ulp of exp over |x| <= 700 (tested against
    ``math.exp``).

    Parameters
    ----------
    x : array_like
        Arguments, |x| <= 700.

    Returns
    -------
    numpy.ndarray (float64), the shape of ``x``
    """
    x = np.asarray(x, dtype=np.float64)
    if not np.all(np.abs(x) <= 700.0):
        raise ValueError("portable_exp takes finite |x| <= 700")
    k = np.rint(x * _INV_LN2)
    r = (x - k * _LN2_HI) - k * _LN2_LO
    acc = np.full_like(r, _EXP_TAYLOR[-1])
    for c in _EXP_TAYLOR[-2::-1]:
        acc = acc * r + c
    return np.ldexp(acc, k.astype(np.int64))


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
        Diameters in length units; the same bits for a seed on any machine (:func:`portable_exp`).
    """
    if int(n) != n or n < 1:
        raise ValueError(f"number of discs must be a positive integer; got {n!r}")
    sigma = _check_sigma(sigma)
    median = float(median)
    if not math.isfinite(median) or median <= 0:
        raise ValueError(f"median diameter must be positive and finite; got {median!r}")
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(rng)
    return median * portable_exp(sigma * rng.standard_normal(int(n)))


def parent_mean_diameter(sigma: float = DEFAULT_SIGMA, median: float = 1.0) -> float:
    """:math:`\\bar D = D_0 e^{\\sigma^2/2}` (1.020 for the paper's sigma).

    Parameters
    ----------
    sigma : float
        Standard deviation of :math:`\\ln D` (>= 0).
    median : float
        :math:`D_0`, the median diameter (length units).

    Returns
    -------
    float
        The mean diameter of the parent log-normal distribution (length units).
    """
    return median * math.exp(_check_sigma(sigma) ** 2 / 2)


def parent_mode_diameter(sigma: float = DEFAULT_SIGMA, median: float = 1.0) -> float:
    """:math:`D_\\mathrm{mode} = D_0 e^{-\\sigma^2}` (0.961 for the paper's sigma).

    Parameters
    ----------
    sigma : float
        Standard deviation of :math:`\\ln D` (>= 0).
    median : float
        :math:`D_0`, the median diameter (length units).

    Returns
    -------
    float
        The most probable diameter of the parent log-normal distribution (length units).
    """
    return median * math.exp(-(_check_sigma(sigma) ** 2))


def parent_mean_grain_area(sigma: float = DEFAULT_SIGMA, median: float = 1.0) -> float:
    """Mean disc area of the parent distribution, :math:`\\bar V_g = (\\pi/4) D_0^2 e^{2\\sigma^2}` (0.851 for
    sigma = 0.2).

    Parameters
    ----------
    sigma : float
        Standard deviation of :math:`\\ln D` (>= 0).
    median : float
        :math:`D_0`, the median diameter (length units).

    Returns
    -------
    float
        :math:`\\bar V_g` (area units, :math:`D_0^2`).
    """
    return math.pi / 4 * median**2 * math.exp(2 * _check_sigma(sigma) ** 2)
