"""The normalised quadron volumes of Sec. IV A of the paper.

:func:`normalised_volumes` gives :math:`v = |V_q|/\\bar V_g`, :func:`u_values` gives :math:`u = |V_q|/\\bar V_q`, and
:func:`vbar_from_packing_fraction` gives :math:`\\bar v = 1/(\\phi'\\bar z)` (eqs. ``model03`` and ``mod_phi``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._validation import float_1d, positive_scalar

__all__ = ["normalised_volumes", "u_values", "vbar_from_packing_fraction"]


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
    a = float_1d(area, "area")
    return np.abs(a) / positive_scalar(mean_grain_area, "mean_grain_area")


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
    a = np.abs(float_1d(area, "area"))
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
