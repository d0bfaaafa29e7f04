"""The prediction of the mean quadron volume from a system's :math:`Q(e)` and reference means per order.

Holds :class:`VbarPrediction` and :func:`vbar_prediction`: :math:`\\bar v = \\sum_e w_e\\,\\bar v_{ref}(e)` with
:math:`w_e = e\\,Q(e)/\\bar e`, from the decomposition (eq. ``decomposition``), e.g. with the free cell model's
means (the paper's Fig. 21).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from ._validation import int_1d
from .conditional import v_rpc
from .results import tuple_to_dict

__all__ = ["VbarPrediction", "vbar_prediction"]


class VbarPrediction(NamedTuple):
    r""":math:`\bar v_{pred} = \sum_e w_e \bar v_{ref}(e)` with :math:`w_e = e\,Q(e)/\bar e` (a tuple).

    Made by :func:`vbar_prediction` (eq. ``decomposition``; the paper's Fig. 21).

    Attributes
    ----------
    vbar : float
        The predicted mean quadron volume :math:`\bar v_{pred}` (dimensionless: units of the mean grain area).
    coverage : float
        Fraction of the system's quadrons in orders whose reference mean was given directly: the sum of ``weight``
        over them (1 minus the extrapolated share).
    e : (m,) int array
        The cell orders present in the system, increasing.
    weight : (m,) float array
        :math:`w_e = e\,Q(e)/\bar e`, the fraction of quadrons in cells of order ``e`` (sums to 1).
    vbar_by_order : (m,) float array
        The reference :math:`\bar v(e)` used for each order: the given value, or the extrapolated
        :math:`\gamma(e_{max})\,v^{RPC}(e)` above the largest given order.
    """

    vbar: float
    coverage: float
    e: np.ndarray
    weight: np.ndarray
    vbar_by_order: np.ndarray

    to_dict = tuple_to_dict


def vbar_prediction(order: Any, vbar_by_order: Any, extrapolate: bool = True) -> VbarPrediction:
    r"""Mean quadron volume predicted from a system's cell orders and reference means per order (Fig. 21).

    The decomposition :math:`P(v) = \bar e^{-1}\sum_e e\,Q(e)P(v\mid e)` (eq. ``decomposition``) gives
    :math:`\bar v = \sum_e w_e\,\bar v(e)` with :math:`w_e = e\,Q(e)/\bar e`, the fraction of the system's
    quadrons that lie in cells of order e. Replacing the system's own :math:`\bar v(e)` by a reference (the free
    cell model's, :math:`\bar v_{FCM}(e)`) while keeping its own :math:`Q(e)` is the paper's "simple prediction".

    Parameters
    ----------
    order : array_like of int, shape (F,)
        Order of each cell of the system (its :math:`Q(e)`), each >= 3.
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
    ee = int_1d(order, "order", minimum=3)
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
