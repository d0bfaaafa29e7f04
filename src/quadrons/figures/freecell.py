"""The free cell model (the paper's Section V): the construction of a cell (Fig. 18,
:func:`fig_fcm_construction`), examples of cells (Fig. 19, :func:`fig_fcm_examples`), P(v|e) of the FCM against the
DEM (Fig. 20, :func:`fig_fcm_vs_dem`) and the FCM's prediction of the mean quadron volume (Fig. 21,
:func:`fig_vbar_prediction`). Its gamma(e) joins Fig. 17 through ``fig_gamma(extra_curves=...)``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.collections import EllipseCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

from quadrons.structure import record_array, record_scalar

from ._common import check_orders, curve_kwargs, state_legend, states_and_mus, tagged_systems
from .style import (
    BIG_R_COLOUR,
    DISC_EDGE,
    DISC_FACE,
    FORCE_COLOUR,
    PALETTE,
    PICTURE_DPI,
    QUADRON_FACE,
    check_ncols,
    figure_legend,
    mu_colour,
    new_axes,
    new_figure,
    panel_grid,
    state_marker,
    style,
)

__all__ = ["fig_fcm_construction", "fig_fcm_examples", "fig_fcm_vs_dem", "fig_vbar_prediction"]

# ---------------------------------------------------------------------------- Figs. 18-21: the free cell model
#
# The free cell model (quadrons.freecell): rings of e touching discs closed by Newton's method, no mechanics. Its
# quadrons take the disc centre as the grain vertex (quadron j = c_j, p_j, C, p_{j-1}: the disc centre, the two
# contact points of disc j and the mean C of the e contact points). Lengths in D0 = 1.

_FCM_COLOUR = PALETTE["black"]
_ARC_COLOUR = PALETTE["vermillion"]


def _fcm_geometry(radii: Any, angles: Any) -> dict[str, Any]:
    """:func:`quadrons.freecell.cell_geometry` of one cell, which must be a valid free cell."""
    from quadrons.freecell import cell_geometry

    g = cell_geometry(radii, angles)
    if not g["valid"]:
        raise ValueError(
            f"radii and angles are not a valid free cell (closure residual {g['closure_residual']:.2g}, angle sum "
            f"{g['angle_sum']:.6g}, want 2*pi; or non-neighbour discs touch): close it with freecell.solve_cell"
        )
    return g


def _fcm_quadrons(g: dict[str, Any]) -> np.ndarray:
    """Quadrilaterals (c_j, p_j, C, p_{j-1}) of a cell's quadrons with the disc-centre vertex, shape (e, 4, 2)."""
    c, p, C = g["centres"], g["contact_points"], g["centroid"]
    return np.stack([c, p, np.broadcast_to(C, c.shape), np.roll(p, 1, axis=0)], axis=1)


def _draw_fcm_cell(ax: Any, radii: np.ndarray, g: dict[str, Any], suffix: str, quadron_alpha: float = 0.75,
                   edge: float = 0.6) -> None:
    """Discs, quadrons and the polygon of centres of one free cell into ``ax`` (gids end with ``suffix``)."""
    from matplotlib.collections import PolyCollection

    centres = g["centres"]
    d = 2.0 * np.asarray(radii, dtype=float)
    discs = EllipseCollection(d, d, np.zeros_like(d), units="xy", offsets=centres, offset_transform=ax.transData,
                              facecolors=DISC_FACE, edgecolors=DISC_EDGE, linewidths=edge, zorder=1,
                              gid=f"discs{suffix}")
    ax.add_collection(discs, autolim=False)
    quads = PolyCollection(_fcm_quadrons(g), closed=True, facecolors=QUADRON_FACE, edgecolors="0.45",
                           linewidths=0.5, alpha=quadron_alpha, zorder=2, gid=f"quadrons{suffix}")
    ax.add_collection(quads, autolim=False)
    ring = np.vstack([centres, centres[:1]])
    ax.plot(ring[:, 0], ring[:, 1], color=_FCM_COLOUR, linewidth=1.0, zorder=3, gid=f"centre_polygon{suffix}")


def _cell_window(ax: Any, centre: np.ndarray, half: float) -> None:
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xticks([])
    ax.set_yticks([])
    for spine in ax.spines.values():
        spine.set_visible(False)


def fig_fcm_construction(radii: Any, angles: Any, ax: Any = None, size: float = 4.2,
                         title: str | None = None) -> Figure:
    """The construction of one free cell (the paper's Fig. 18, drawn for a cell of order 6).

    Discs j = 1..e (radii :math:`r_j`) touch their neighbours; the polygon of their centres has sides
    :math:`l_j = r_j + r_{j+1}` whose directions turn by :math:`\\theta_j` at centre j
    (:math:`\\sum_j \\theta_j = 2\\pi`, paper eq. fcm01; the sides close, eq. fcm02). At each centre the dashed line
    continues the incoming side and an arc, labelled :math:`\\theta_j`, sweeps the turning angle to the outgoing
    side (a negative angle sweeps clockwise). Contact points :math:`p_j` (black dots) lie on the sides; their mean
    is the cell centroid C (cross). The shaded quadrilaterals are the quadrons with the disc centre as grain vertex,
    :math:`(c_j, p_j, C, p_{j-1})`.

    Parameters
    ----------
    radii : array_like, shape (e,)
        Disc radii (D0 = 1 units), disc j touching discs j - 1 and j + 1 (mod e).
    angles : array_like, shape (e,)
        Turning angles :math:`\\theta_j` (radians) of a closed cell, e.g. ``FreeCells.angles[k]`` or the output of
        :func:`quadrons.freecell.solve_cell`; side j has direction :math:`\\sum_{k \\le j}\\theta_k`.
    ax : matplotlib.axes.Axes, optional
        Draw into this axes; by default a new figure ``size`` inches wide.
    size : float
        Width in inches of a new figure.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        Gids: ``"discs"`` (EllipseCollection), ``"quadrons"`` (PolyCollection, quadron j = polygon j),
        ``"centre_polygon"`` (closed Line2D through the centres), ``"contact_points"``, ``"centroid"`` (Line2D),
        ``"extension:<j>"``, ``"arc:<j>"`` (Line2D, the arc of :math:`\\theta_j` about centre j) and
        ``"theta:<j>"`` (Text), j = 1..e.

    Raises
    ------
    ValueError
        Radii and angles of different lengths, e < 3, non-positive radii, or a cell that does not close or whose
        non-neighbour discs touch.
    """
    r = np.asarray(radii, dtype=float)
    t = np.asarray(angles, dtype=float)
    g = _fcm_geometry(r, t)
    if not (isinstance(size, (int, float)) and math.isfinite(size) and size > 0):
        raise ValueError(f"size must be a positive number of inches; got {size!r}")
    e = r.size
    centres, points, C = g["centres"], g["contact_points"], g["centroid"]
    w = np.cumsum(t)
    w_in = np.concatenate([[w[-1] - 2 * np.pi], w[:-1]])  # direction of the side arriving at centre j
    lo = (centres - r[:, None]).min(axis=0)
    hi = (centres + r[:, None]).max(axis=0)
    half = 0.54 * float((hi - lo).max())
    with style():
        if ax is None:
            below, above = 0.45, (0.3 if title else 0.05)
            fig = new_figure((size, size + below + above), dpi=PICTURE_DPI)
            ax = fig.add_axes((0.0, below / (size + below + above), 1.0, size / (size + below + above)))
        else:
            fig = ax.figure
        _cell_window(ax, 0.5 * (lo + hi), half)
        _draw_fcm_cell(ax, r, g, "", edge=0.8)
        ax.plot(points[:, 0], points[:, 1], linestyle="none", marker="o", markersize=4, color=FORCE_COLOUR,
                zorder=5, gid="contact_points")
        ax.plot([C[0]], [C[1]], linestyle="none", marker="x", markersize=7, markeredgewidth=1.4,
                color=BIG_R_COLOUR, zorder=5, gid="centroid")
        ax.annotate("$C$", xy=C, xytext=(5, 4), textcoords="offset points", color=BIG_R_COLOUR, fontsize=10)
        for j in range(e):
            rho = 0.5 * r[j]
            u_in = np.array([np.cos(w_in[j]), np.sin(w_in[j])])
            ext = np.vstack([centres[j], centres[j] + 1.5 * rho * u_in])
            ax.plot(ext[:, 0], ext[:, 1], color="0.35", linestyle="--", linewidth=0.8, zorder=4,
                    gid=f"extension:{j + 1}")
            sweep = np.linspace(w_in[j], w[j], 40)
            arc = centres[j] + rho * np.column_stack([np.cos(sweep), np.sin(sweep)])
            ax.plot(arc[:, 0], arc[:, 1], color=_ARC_COLOUR, linewidth=1.3, zorder=4, gid=f"arc:{j + 1}")
            mid = 0.5 * (w_in[j] + w[j])
            at = centres[j] + 1.55 * rho * np.array([np.cos(mid), np.sin(mid)])
            ax.text(at[0], at[1], f"$\\theta_{{{j + 1}}}$", ha="center", va="center", color=_ARC_COLOUR,
                    fontsize=10, zorder=6, gid=f"theta:{j + 1}")
        handles = [Line2D([], [], color=_FCM_COLOUR, label="centres"),
                   Line2D([], [], color=_ARC_COLOUR, label=r"turning angle $\theta_j$"),
                   Rectangle((0, 0), 1, 1, facecolor=QUADRON_FACE, edgecolor="0.45", label="quadron"),
                   Line2D([], [], linestyle="none", marker="o", markersize=3.5, color=FORCE_COLOUR,
                          label="contact point"),
                   Line2D([], [], linestyle="none", marker="x", markersize=5, markeredgewidth=1.2,
                          color=BIG_R_COLOUR, label="centroid $C$")]
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.005), ncol=3, frameon=False,
                  handlelength=1.4, columnspacing=1.0, fontsize=8.5)
        if title:
            ax.set_title(title)
    return fig


def _check_free_cells(free_cells: Any, name: str = "free_cells") -> Any:
    for attr in ("order", "radii", "angles", "n_cells", "mean_grain_area", "area_centre"):
        if not hasattr(free_cells, attr):
            raise ValueError(f"{name} must be a FreeCells (quadrons.freecell.free_cells); it has no {attr!r}")
    return free_cells


def fig_fcm_examples(free_cells: Any, n: int = 6, ncols: int = 3, size: float = 2.1) -> Figure:
    """Several accepted free cells of one order (the paper's Fig. 19, e = 6), one panel each, on one scale.

    Panel k shows cell k of the ensemble (the first ``n`` accepted, so a seed always shows the same ones): discs,
    quadrons (disc-centre vertex) and the polygon of centres, centred on the cell's contact-point centroid; every
    panel has the same length scale, so the cells' sizes and elongations compare directly. The title gives the
    cell's :math:`\\gamma = \\bar v_{cell}/v^{RPC}(e)` (its mean normalised quadron volume over the regular
    polygon's) and the aspect ratio of its polygon of centres (:meth:`FreeCells.cell_shapes`).

    Parameters
    ----------
    free_cells : FreeCells
        An ensemble of accepted cells of one order (:func:`quadrons.freecell.free_cells`).
    n : int
        Cells to draw, 1 <= n <= ``free_cells.n_cells``.
    ncols : int
        Panels per row.
    size : float
        Width and height in inches of each panel.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per cell; gids ``"discs:<k>"``, ``"quadrons:<k>"``, ``"centre_polygon:<k>"``.

    Raises
    ------
    ValueError
        Not a FreeCells, or ``n``, ``ncols``, ``size`` out of range.
    """
    from quadrons.freecell import polygon_shapes, v_rpc

    fc = _check_free_cells(free_cells)
    for name, value, maximum in (("n", n, fc.n_cells), ("ncols", ncols, None)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1 or (
                maximum is not None and value > maximum):
            bound = f"between 1 and {maximum} (the cells in the ensemble)" if maximum is not None else ">= 1"
            raise ValueError(f"{name} must be an integer {bound}; got {value!r}")
    if not (isinstance(size, (int, float)) and math.isfinite(size) and size > 0):
        raise ValueError(f"size must be a positive number of inches; got {size!r}")
    n, ncols = int(n), min(int(ncols), int(n))
    nrows = -(-n // ncols)
    geoms = [_fcm_geometry(fc.radii[k], fc.angles[k]) for k in range(n)]
    half = 0.0
    for k, g in enumerate(geoms):
        reach = np.abs(g["centres"] - g["centroid"]) + fc.radii[k][:, None]
        half = max(half, float(reach.max()))
    half *= 1.04
    ref = float(v_rpc(fc.order))
    with style():
        fig = new_figure((size * ncols, (size + 0.3) * nrows), layout="constrained")
        axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
        for k, ax in enumerate(axes):
            if k >= n:
                ax.set_axis_off()
                continue
            g = geoms[k]
            _cell_window(ax, g["centroid"], half)
            _draw_fcm_cell(ax, fc.radii[k], g, f":{k}", edge=0.5)
            gamma = float(np.mean(np.abs(g["area_centre"]))) / fc.mean_grain_area / ref
            _, aspect = polygon_shapes(g["centres"][None])
            ax.set_title(f"$\\gamma = {gamma:.2f}$, aspect {float(aspect[0]):.2f}", fontsize=8.5)
    return fig


def _fcm_values(fcm: Any, e: int, k: str) -> np.ndarray:
    """v of the FCM at order e: a FreeCells (its ``v``) or an array."""
    if hasattr(fcm, "area_centre") and hasattr(fcm, "order"):  # a FreeCells (its v is computed on access)
        if int(fcm.order) != e:
            raise ValueError(f"{k}[{e}] holds free cells of order {fcm.order}, not {e}")
        v = np.asarray(fcm.v, dtype=float)
    else:
        v = np.asarray(fcm, dtype=float)
    if v.ndim != 1 or v.size == 0 or not np.all(np.isfinite(v)):
        raise ValueError(f"{k}[{e}] must be a FreeCells or a non-empty 1-D array of finite v")
    return v


def fig_fcm_vs_dem(dem_systems: Any, fcm_by_order: Mapping[int, Any], orders: Any = (3, 4, 5, 6, 7, 8),
                   mu: float | None = 10.0, bins: int = 30, min_quadrons: int = 30, ncols: int = 3,
                   size: float = 2.1) -> Figure:
    """:math:`P(v\\mid e)` of the free cell model against the DEM's, one panel per order (the paper's Fig. 20,
    :math:`\\mu = 10`, e = 3..8).

    In the panel of order e each DEM record at friction ``mu`` with at least ``min_quadrons`` quadrons of order e
    is one curve (colour: friction; line style: initial state); the FCM is the thick black curve. Bins are common
    to a panel, equal, from the smallest pooled v to the larger of the DEM's largest v and the FCM's 99.9th
    percentile; each density is normalised by its sample's total count. Vertical dashed lines mark the means
    (black: FCM; vermillion: the drawn DEM records pooled), also printed in the panel.

    Parameters
    ----------
    dem_systems : sequence of system records
        Each with ``v``, ``cell_order`` (Q,), ``mu`` and the initial state (:mod:`quadrons.structure`).
    fcm_by_order : mapping int -> FreeCells or array
        The FCM's v at each order in ``orders`` (a FreeCells of that order, or its ``v``).
    orders : sequence of int
        One panel each.
    mu : float or None
        The DEM's friction coefficient to draw (the paper's 10); None: every record.
    bins : int
        Bins per panel.
    min_quadrons : int
        A DEM record with fewer quadrons of an order is left out of that panel.
    ncols : int
        Panels per row.
    size : float
        Width in inches of each panel.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per order (row by row), titled ``"e = <e>"``; gids ``"dem:<e>:<state>:<mu>:<k>"``, ``"fcm:<e>"``,
        ``"mean_fcm:<e>"``, ``"mean_dem:<e>"`` (absent if no DEM record is drawn) and ``"means:<e>"`` (Text).

    Raises
    ------
    ValueError
        No DEM record at ``mu``, an order without FCM values, bad ``orders``, ``bins`` or ``min_quadrons``.
    """
    from quadrons import statistics

    orders = check_orders(orders)
    if isinstance(bins, bool) or not isinstance(bins, (int, np.integer)) or bins < 1:
        raise ValueError(f"bins must be a positive integer; got {bins!r}")
    if isinstance(min_quadrons, bool) or int(min_quadrons) != min_quadrons or min_quadrons < 1:
        raise ValueError(f"min_quadrons must be a positive integer; got {min_quadrons!r}")
    ncols = check_ncols(ncols, len(orders))
    if not isinstance(fcm_by_order, Mapping):
        raise ValueError("fcm_by_order must be a mapping cell order -> FreeCells (or array of v)")
    fcm = {}
    for e in orders:
        if e not in fcm_by_order:
            raise ValueError(f"fcm_by_order has no free cells of order {e}")
        fcm[e] = _fcm_values(fcm_by_order[e], e, "fcm_by_order")
    tagged = tagged_systems(dem_systems, None)
    if mu is not None:
        tagged = [t for t in tagged if math.isclose(t[3], float(mu), rel_tol=1e-9, abs_tol=1e-12)]
        if not tagged:
            raise ValueError(f"no DEM system has mu = {mu:g}")
    data = []
    for k, s, state, m in tagged:
        v = record_array(s, "v", k)
        ce = record_array(s, "cell_order", k, integer=True)
        if ce.shape != v.shape:
            raise ValueError(f"system {k}: v and cell_order must have one entry per quadron")
        data.append((k, state, m, v, ce))
    with style():
        fig, axes = panel_grid(len(orders), ncols, size, size * 0.85 + 0.45, extra_height=0.9)
        for ax, e in zip(axes, orders):
            chosen = [(k, st, m, v[ce == e]) for k, st, m, v, ce in data if np.count_nonzero(ce == e) >= min_quadrons]
            f = fcm[e]
            dem_pool = np.concatenate([c[3] for c in chosen]) if chosen else np.zeros(0)
            lo = float(min(f.min(), dem_pool.min())) if dem_pool.size else float(f.min())
            hi = float(max(np.quantile(f, 0.999), dem_pool.max() if dem_pool.size else -np.inf))
            if not hi > lo:
                lo, hi = lo - 0.5, hi + 0.5
            edges = np.linspace(lo, hi, int(bins) + 1)
            for k, st, m, v in chosen:
                pdf = statistics.histogram_pdf(v, edges)
                ax.plot(pdf.centres, pdf.density, gid=f"dem:{e}:{st}:{m:g}:{k}",
                        **curve_kwargs(st, m, markevery=max(1, int(bins) // 8), markersize=3.5))
            pdf = statistics.histogram_pdf(f, edges)
            ax.plot(pdf.centres, pdf.density, color=_FCM_COLOUR, linewidth=2.0, zorder=5, gid=f"fcm:{e}")
            ax.axvline(float(f.mean()), color=_FCM_COLOUR, linestyle="--", linewidth=0.9, zorder=4,
                       gid=f"mean_fcm:{e}")
            text = f"$\\bar v$: FCM {f.mean():.3f}"
            if dem_pool.size:
                ax.axvline(float(dem_pool.mean()), color=PALETTE["vermillion"], linestyle="--", linewidth=0.9,
                           zorder=4, gid=f"mean_dem:{e}")
                text += f"\nDEM {dem_pool.mean():.3f}"
            else:
                text += f"\nno DEM system has\n{min_quadrons} quadrons"
            ax.text(0.97, 0.97, text, transform=ax.transAxes, ha="right", va="top", fontsize=8.5, gid=f"means:{e}")
            ax.set_title(f"$e = {e}$")
            ax.set_xlabel(r"$v$")
            ax.set_ylim(bottom=0)
        for ax in axes[::ncols]:
            ax.set_ylabel(r"$P(v \mid e)$")
        fcm_handle = Line2D([], [], color=_FCM_COLOUR, linewidth=2.0, label="free cell model")
        state_legend(axes[0], *states_and_mus(tagged), extra=[fcm_handle], lines=True)
        figure_legend(fig, axes[0], "bottom")
    return fig


def fig_vbar_prediction(systems: Any, fcm_vbar_by_order: Mapping[int, Any], extrapolate: bool = True,
                        ax: Any = None) -> Figure:
    """The DEM's mean quadron volume against :math:`\\bar z`, with the free cell model's prediction (the paper's
    Fig. 21).

    For each record, the filled marker is its :math:`\\bar v` (the mean of its ``v``) and the open marker of the
    same colour, joined to it by a thin line, is
    :math:`\\bar v_{pred} = \\sum_e (e\\,Q(e)/\\bar e)\\,\\bar v_{FCM}(e)` with the record's own :math:`Q(e)` (from
    its ``order``; :func:`quadrons.statistics.vbar_prediction`): the FCM, having no mechanical stability, admits
    more elongated, smaller-volume cells, so the paper reads it as a lower bound.

    Parameters
    ----------
    systems : sequence of system records
        Each with ``v`` (Q,), ``order`` (F,), ``z_mean``, ``mu`` and the initial state.
    fcm_vbar_by_order : mapping int -> float or FreeCells
        :math:`\\bar v_{FCM}(e)` by order (a FreeCells gives its ``v_mean``).
    extrapolate : bool
        Orders above the largest FCM order use the FCM's :math:`\\gamma` at that order (see
        :func:`quadrons.statistics.vbar_prediction`); False makes such orders an error.
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Gids ``"dem:<state>:<mu>:<k>"``, ``"pred:<state>:<mu>:<k>"`` (Line2D, one point each: x = z̄, y = v̄),
        ``"gap:<k>"`` (the joining line).

    Raises
    ------
    ValueError
        Bad records, or an order of a record without an FCM value (see ``extrapolate``).
    """
    from quadrons import statistics

    if not isinstance(fcm_vbar_by_order, Mapping):
        raise ValueError("fcm_vbar_by_order must be a mapping cell order -> mean v (or FreeCells)")
    ref = {}
    for e, value in fcm_vbar_by_order.items():
        ref[e] = float(value.v_mean) if hasattr(value, "v_mean") else value
    tagged = tagged_systems(systems, None)
    points = []
    for k, s, state, mu in tagged:
        z = record_scalar(s, "z_mean", k)
        v = record_array(s, "v", k)
        order = record_array(s, "order", k, integer=True)
        if v.size == 0 or order.size == 0:
            raise ValueError(f"system {k} has no quadrons or no cells")
        pred = statistics.vbar_prediction(order, ref, extrapolate=extrapolate)
        points.append((k, state, mu, z, float(v.mean()), pred.vbar))
    with style():
        fig, ax = new_axes(ax)
        for k, state, mu, z, vbar, vpred in points:
            colour = mu_colour(mu)
            ax.plot([z, z], [vpred, vbar], color=colour, linewidth=0.7, alpha=0.7, zorder=2, gid=f"gap:{k}")
            ax.plot([z], [vbar], linestyle="none", marker=state_marker(state), markersize=7, markerfacecolor=colour,
                    markeredgecolor="0.15", markeredgewidth=0.6, zorder=3, gid=f"dem:{state}:{mu:g}:{k}")
            ax.plot([z], [vpred], linestyle="none", marker=state_marker(state), markersize=7,
                    markerfacecolor="white", markeredgecolor=colour, markeredgewidth=1.3, zorder=3,
                    gid=f"pred:{state}:{mu:g}:{k}")
        extra = [Line2D([], [], linestyle="none", marker="o", markersize=6, markerfacecolor="0.5",
                        markeredgecolor="0.15", label="DEM"),
                 Line2D([], [], linestyle="none", marker="o", markersize=6, markerfacecolor="white",
                        markeredgecolor="0.3", markeredgewidth=1.3, label=r"FCM: $\sum_e (eQ(e)/\bar e)\,\bar v_{FCM}(e)$")]
        ax.set_xlabel(r"$\bar z$")
        ax.set_ylabel(r"$\bar v$")
        ax.margins(x=0.08, y=0.1)
        state_legend(ax, *states_and_mus(tagged), extra=extra)
    return fig
