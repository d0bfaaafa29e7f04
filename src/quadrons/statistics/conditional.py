"""The decomposition of :math:`P(v)` by cell order and the conditional statistics (Sec. IV B, IV C of the paper).

Holds :class:`DecompositionCheck`, :class:`ConditionalMeans` and :class:`GammaRatio`; :func:`decomposition_check`
(:math:`P(v) = \\bar e^{-1}\\sum_e e\\,Q(e)\\,P(v\\mid e)`, eq. ``decomposition``), :func:`conditional_pdfs`
(:math:`P(v\\mid e)`), :func:`conditional_means` (:math:`\\bar v(e)`), :func:`v_rpc`
(:math:`v^{RPC}(e) = \\cot(\\pi/e)/\\pi`, eq. ``regular_polygon``) and :func:`gamma_ratio`
(:math:`\\gamma(e) = \\bar v(e)/v^{RPC}(e)`).
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import numpy as np

from ._validation import bin_edges, bin_index, check_n_boot, float_1d, int_1d, make_rng, same_length
from .pdfs import Pdf, bootstrap_mean, histogram_pdf
from .results import Result, tuple_to_dict

__all__ = [
    "DecompositionCheck",
    "ConditionalMeans",
    "GammaRatio",
    "decomposition_check",
    "conditional_pdfs",
    "conditional_means",
    "v_rpc",
    "gamma_ratio",
]


# ----------------------------------------------------------------------------------------------------------------
# Result types
# ----------------------------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class DecompositionCheck(Result):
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
    """Per-order means (a tuple: ``e, mean, error``).

    Made by :func:`conditional_means`: :math:`\\bar v(e)` (Sec. IV C) or the mean of any per-value quantity by order.

    Attributes
    ----------
    e : (m,) int array
        The cell orders present, increasing.
    mean : (m,) float array
        Mean of the values of order ``e``, in their units (for ``v``: the mean grain area).
    error : (m,) float array
        Bootstrap standard error of ``mean`` (nan when ``n_boot == 0``).
    """

    e: np.ndarray
    mean: np.ndarray
    error: np.ndarray

    to_dict = tuple_to_dict


class GammaRatio(NamedTuple):
    """:math:`\\gamma(e) = \\bar v(e)/v^{RPC}(e)` (a tuple: ``e, gamma, error``).

    Made by :func:`gamma_ratio` (Sec. IV C; :math:`v^{RPC}` from eq. ``regular_polygon``).

    Attributes
    ----------
    e : (m,) int array
        Cell orders (>= 3), in the order given.
    gamma : (m,) float array
        :math:`\\gamma(e)`, dimensionless.
    error : (m,) float array
        Standard error of ``gamma``: the given error of :math:`\\bar v(e)` over :math:`v^{RPC}(e)` (nan when none
        was given).
    """

    e: np.ndarray
    gamma: np.ndarray
    error: np.ndarray

    to_dict = tuple_to_dict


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
        Both sides of the identity on the common bins, their largest difference and the counts per order.
    """
    v = float_1d(v, "v")
    eq = int_1d(cell_order, "cell_order", minimum=1)
    same_length(v, eq, "v", "cell_order")
    ec = int_1d(cell_orders_per_cell, "cell_orders_per_cell", minimum=1)
    edges = bin_edges(v, bins, range)
    widths = np.diff(edges)
    idx = bin_index(v, edges)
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
    x = float_1d(values, values_name)
    e = int_1d(order, "cell_order", minimum=1)
    same_length(x, e, values_name, "cell_order")
    g = None
    if groups is not None:
        g = int_1d(groups, "groups")
        same_length(x, g, values_name, "groups")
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
        Number of bootstrap resamples per order, 0 or >= 2 (0: errors nan).
    seed : int or numpy.random.Generator or None
        An int: each order gets its own stream, ``default_rng([seed, e])``, so a PDF does not depend on which
        other orders are present. None: fresh entropy for each order (not reproducible). A Generator: used as it
        is, one stream shared by the orders in increasing e (then a PDF does depend on the orders before it).

    Returns
    -------
    dict[int, Pdf]
        Keyed by e, increasing; each normalised by the number of quadrons of that order.
    """
    x, e, g = _per_order(v, cell_order, groups, "v")
    n_boot = check_n_boot(n_boot)
    edges = bin_edges(x, bins, range)
    out: dict[int, Pdf] = {}
    for order in np.unique(e):
        sel = e == order
        rng = (make_rng(seed) if isinstance(seed, np.random.Generator)
               else np.random.default_rng(_seed_entropy(seed, order)))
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
        Number of bootstrap resamples per order, 0 or >= 2 (0: errors nan).
    seed : int or numpy.random.Generator or None
        An int: per-order streams ``default_rng([seed, e])``. None: fresh entropy (not reproducible). A Generator:
        one stream shared by the orders in increasing e, as in :func:`conditional_pdfs`.

    Returns
    -------
    ConditionalMeans
        ``(e, mean, error)``, arrays of shape (m,), e increasing.
    """
    x, e, g = _per_order(v, cell_order, groups, "v")
    n_boot = check_n_boot(n_boot)
    orders = np.unique(e)
    means = np.empty(orders.size)
    errs = np.empty(orders.size)
    for k, order in enumerate(orders):
        sel = e == order
        rng = (make_rng(seed) if isinstance(seed, np.random.Generator)
               else np.random.default_rng(_seed_entropy(seed, order)))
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
        :math:`v^{RPC}(e)` (dimensionless: units of the disc area); a float for a scalar ``e``, else an array of
        the shape of ``e``.
    """
    e_arr = np.asarray(e)
    flat = int_1d(e_arr.reshape(-1), "e", minimum=3)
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
    ee = int_1d(e, "e", minimum=3)
    vb = float_1d(vbar, "vbar")
    same_length(ee, vb, "e", "vbar")
    if err is None:
        er = np.full(ee.size, np.nan)
    else:
        er = float_1d(err, "err", nonnegative=True)
        same_length(ee, er, "e", "err")
    ref = v_rpc(ee)
    return GammaRatio(ee, vb / ref, er / ref)
