"""The mean quadron volume by cell order: v(e) with the regular-polygon bound (the paper's Fig. 16,
:func:`fig_vmean_by_order`), gamma(e) (Fig. 17, :func:`fig_gamma`), and beyond the paper the mean cell aspect ratio
against gamma(e) (:func:`fig_shape_gamma`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib.ticker
import numpy as np
from matplotlib.figure import Figure

from quadrons.structure import record_array, record_value

from ._common import check_n_boot, curve_kwargs, state_legend, states_and_mus, tagged_systems
from .style import EXTRA_MARKERS, PALETTE, mu_colour, new_axes, style

__all__ = ["fig_vmean_by_order", "fig_gamma", "fig_shape_gamma"]

# ------------------------------------------------------------------------------------------ Figs. 16 and 17


def _by_order(tagged: list, n_boot: int, seed: Any, min_cells: int) -> list[tuple[int, str, float, Any]]:
    """Per record: conditional means of v by cell order, keeping orders with at least ``min_cells`` cells."""
    from quadrons import statistics

    out = []
    for k, s, state, mu in tagged:
        stored = s.get("conditional") if isinstance(s, Mapping) else getattr(s, "conditional", None)
        if stored is not None:  # a digest: the stored means, their bootstrap errors and the cells per order
            cells_by_order = s["cells_by_order"] if isinstance(s, Mapping) else s.cells_by_order
            cells = np.array([cells_by_order.get(int(order), 0) for order in stored.e])
            keep = (cells >= min_cells) & (stored.e >= 3)
            out.append((k, state, mu, statistics.ConditionalMeans(stored.e[keep], stored.mean[keep],
                                                                  stored.error[keep])))
            continue
        v = record_array(s, "v", k)
        e = record_array(s, "cell_order", k, integer=True)
        g = record_array(s, "cell", k, integer=True)
        if e.shape != v.shape or g.shape != v.shape:
            raise ValueError(f"system {k}: v, cell_order and cell must have one entry per quadron")
        if v.size == 0:
            raise ValueError(f"system {k} has no quadrons")
        means = statistics.conditional_means(v, e, groups=g, n_boot=n_boot, seed=seed)
        cells = np.array([np.unique(g[e == order]).size for order in means.e])
        keep = (cells >= min_cells) & (means.e >= 3)
        out.append((k, state, mu, statistics.ConditionalMeans(means.e[keep], means.mean[keep], means.error[keep])))
    return out


def _check_min_cells(min_cells: Any) -> int:
    if isinstance(min_cells, bool) or int(min_cells) != min_cells or min_cells < 1:
        raise ValueError(f"min_cells must be a positive integer; got {min_cells!r}")
    return int(min_cells)


def fig_vmean_by_order(systems: Any, states: Sequence[str] | None = None, n_boot: int = 0, seed: Any = 0,
                       min_cells: int = 5, ax: Any = None) -> Figure:
    """Mean conditional quadron volume :math:`\\bar v(e)` against cell order, with the regular-polygon value
    :math:`v^{RPC}(e) = \\cot(\\pi/e)/\\pi` (dashed), its upper bound (the paper's Fig. 16).

    Parameters
    ----------
    systems : sequence of system records
        Each with ``v``, ``cell_order``, ``cell`` (Q,), ``mu`` and the initial state.
    states : sequence of str or None
        Default None: all records.
    n_boot : int
        > 0: error bars of one bootstrap standard error (cells resampled).
    seed : int
    min_cells : int
        Orders with fewer cells in a record are not drawn for it.
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Gids ``"vbar:<state>:<mu>:<k>"`` (x = e, y = v̄(e)), ``"rpc"`` (dashed, at every integer e from 3 to the
        largest plotted order).
    """
    from quadrons import statistics

    n_boot = check_n_boot(n_boot)
    min_cells = _check_min_cells(min_cells)
    tagged = tagged_systems(systems, states)
    rows = _by_order(tagged, n_boot, seed, min_cells)
    with style():
        fig, ax = new_axes(ax)
        e_max = 3
        for k, state, mu, m in rows:
            if m.e.size == 0:
                continue
            e_max = max(e_max, int(m.e.max()))
            ax.plot(m.e, m.mean, gid=f"vbar:{state}:{mu:g}:{k}", **curve_kwargs(state, mu, markersize=5))
            if n_boot:
                ax.errorbar(m.e, m.mean, yerr=m.error, fmt="none", ecolor=mu_colour(mu), elinewidth=0.8, capsize=0,
                            gid=f"error:{state}:{mu:g}:{k}")
        e_grid = np.arange(3, e_max + 1)
        (rpc,) = ax.plot(e_grid, statistics.v_rpc(e_grid), color=PALETTE["black"], linestyle="--", linewidth=1.2,
                         marker="_", markersize=8, zorder=5, gid="rpc", label=r"$v^{RPC}(e) = \cot(\pi/e)/\pi$")
        ax.set_xlabel("cell order $e$")
        ax.set_ylabel(r"$\bar v(e)$")
        ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
        state_legend(ax, *states_and_mus(tagged), extra=[rpc], lines=True)
    return fig


def fig_gamma(systems: Any, extra_curves: Mapping[str, Any] | None = None, states: Sequence[str] | None = None,
              n_boot: int = 0, seed: Any = 0, min_cells: int = 5, ax: Any = None) -> Figure:
    """:math:`\\gamma(e) = \\bar v(e)/v^{RPC}(e)` of each record against cell order (the paper's Fig. 17).

    Parameters
    ----------
    systems : sequence of system records
        Each with ``v``, ``cell_order``, ``cell`` (Q,), ``mu`` and the initial state.
    extra_curves : mapping label -> (e, gamma), optional
        Other curves (e.g. the free cell model's), drawn in black/grey with their own markers and labels; ``e`` and
        ``gamma`` are 1-D arrays of one length.
    states : sequence of str or None
        Initial states to plot; default None: all records.
    n_boot : int
        > 0: error bars of one bootstrap standard error (cells resampled), propagated to gamma.
    seed : int
        Bootstrap seed.
    min_cells : int
        Orders with fewer cells in a record are not drawn for it.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into; default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        Gids ``"gamma:<state>:<mu>:<k>"``, ``"extra:<label>"``, ``"unity"`` (dotted, gamma = 1).
    """
    from quadrons import statistics

    n_boot = check_n_boot(n_boot)
    min_cells = _check_min_cells(min_cells)
    curves = []
    if extra_curves is not None:
        if not isinstance(extra_curves, Mapping):
            raise ValueError("extra_curves must be a mapping label -> (e, gamma)")
        for label, curve in extra_curves.items():
            try:
                e, gam = curve
            except (TypeError, ValueError):
                raise ValueError(f"extra curve {label!r} must be a pair (e, gamma)") from None
            e, gam = np.asarray(e, dtype=float), np.asarray(gam, dtype=float)
            if e.ndim != 1 or e.shape != gam.shape or e.size == 0:
                raise ValueError(f"extra curve {label!r}: e and gamma must be 1-D arrays of one length")
            curves.append((str(label), e, gam))
    tagged = tagged_systems(systems, states)
    rows = _by_order(tagged, n_boot, seed, min_cells)
    with style():
        fig, ax = new_axes(ax)
        for k, state, mu, m in rows:
            if m.e.size == 0:
                continue
            g = statistics.gamma_ratio(m.e, m.mean, m.error if n_boot else None)
            ax.plot(g.e, g.gamma, gid=f"gamma:{state}:{mu:g}:{k}", **curve_kwargs(state, mu, markersize=5))
            if n_boot:
                ax.errorbar(g.e, g.gamma, yerr=g.error, fmt="none", ecolor=mu_colour(mu), elinewidth=0.8,
                            capsize=0, gid=f"error:{state}:{mu:g}:{k}")
        extra = []
        greys = ("0.0", "0.4", "0.6")
        for i, (label, e, gam) in enumerate(curves):
            (line,) = ax.plot(e, gam, color=greys[i % len(greys)], marker=EXTRA_MARKERS[i % len(EXTRA_MARKERS)],
                              markersize=5, linewidth=1.6, zorder=5, gid=f"extra:{label}", label=label)
            extra.append(line)
        ax.axhline(1.0, color="0.6", linestyle=":", linewidth=0.9, zorder=1, gid="unity")
        ax.set_xlabel("cell order $e$")
        ax.set_ylabel(r"$\gamma(e) = \bar v(e)/v^{RPC}(e)$")
        ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
        state_legend(ax, *states_and_mus(tagged), extra=extra, lines=True)
    return fig


# ---------------------------------------------------------------------------------------- beyond the paper


def fig_shape_gamma(systems: Any, correlation: Any = None, states: Sequence[str] | None = None,
                    min_cells: int = 10, ax: Any = None) -> Figure:
    """Mean cell aspect ratio against :math:`\\gamma(e)`, one point per record and order (beyond the paper).

    For each record and each order e with at least ``min_cells`` cells, x is the mean aspect ratio of its cells of
    order e (cells with no aspect ratio left out) and y is :math:`\\gamma(e)`; a thin line joins a record's points in
    order of e, and each order is labelled at the mean of its points. The paper reports "a strong correlation between
    :math:`\\gamma(e)` and the mean aspect ratio ... for any given e" without data; ``correlation`` (a
    :class:`quadrons.statistics.ShapeGammaCorrelation`) is quoted in the corner.

    Parameters
    ----------
    systems : sequence of system records
        Each with ``v``, ``cell_order``, ``cell`` (Q,), ``order``, ``aspect_ratio`` (F,), ``mu`` and the initial state.
    correlation : ShapeGammaCorrelation, optional
    states : sequence of str or None
        Default None: all records.
    min_cells : int
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Gids ``"shape:<state>:<mu>:<k>"`` (x = mean aspect ratio, y = gamma, in order of e), ``"elabel:<e>"``,
        ``"correlation"``.
    """
    from quadrons import statistics

    min_cells = _check_min_cells(min_cells)
    if correlation is not None and not hasattr(correlation, "within_e"):
        raise ValueError("correlation must be a ShapeGammaCorrelation (statistics.shape_gamma_correlation)")
    tagged = tagged_systems(systems, states)
    rows = _by_order(tagged, 0, 0, min_cells)
    with style():
        fig, ax = new_axes(ax)
        at_e: dict[int, list] = {}
        for (k, state, mu, m), (_, s, _, _) in zip(rows, tagged):
            order = record_array(s, "order", k, integer=True)
            aspect = np.asarray(record_value(s, "aspect_ratio", k), dtype=float)
            if aspect.shape != order.shape:
                raise ValueError(f"system {k}: aspect_ratio must have one entry per cell (the shape of order)")
            known = np.isfinite(aspect)
            pts = []
            for e, vbar in zip(m.e, m.mean):
                a = aspect[known & (order == e)]
                if a.size >= min_cells:
                    pts.append((float(a.mean()), float(vbar / statistics.v_rpc(int(e))), int(e)))
            if not pts:
                continue
            xy = np.array(pts)
            ax.plot(xy[:, 0], xy[:, 1], gid=f"shape:{state}:{mu:g}:{k}",
                    **curve_kwargs(state, mu, markersize=5.5, linewidth=0.6))
            for x, y, e in pts:
                at_e.setdefault(e, []).append((x, y))
        for e, pts in sorted(at_e.items()):
            x, y = np.mean(pts, axis=0)
            ax.annotate(f"$e = {e}$", xy=(x, y), xytext=(0, 9), textcoords="offset points", ha="center",
                        fontsize=8.5, color="0.25", gid=f"elabel:{e}")
        if correlation is not None:
            lo, hi = np.asarray(correlation.within_e_interval, dtype=float)
            interval = f" [{lo:.2f}, {hi:.2f}]" if np.isfinite(lo) and np.isfinite(hi) else ""
            ax.text(0.02, 0.03, f"within-$e$ $r = {correlation.within_e:.2f}${interval}\n"
                                f"pooled $r = {correlation.pooled:.2f}$",
                    transform=ax.transAxes, ha="left", va="bottom", fontsize=8.5, gid="correlation")
        ax.set_xlabel("mean aspect ratio of the cells of order $e$")
        ax.set_ylabel(r"$\gamma(e)$")
        ax.margins(0.1)
        state_legend(ax, *states_and_mus(tagged), lines=True)
    return fig
