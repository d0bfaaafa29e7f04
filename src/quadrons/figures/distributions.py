"""The distributions of quadron volumes: P(v) (the paper's Fig. 6, :func:`fig_pv`), the collapsed P(u)
with its fit (Fig. 10, :func:`fig_pu`), the conditional P(v|e) (Figs. 14 and 15, :func:`fig_conditional_pdfs`), and
beyond the paper how well each collapse holds against its sampling noise (:func:`fig_collapse_metrics`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from quadrons.assemblies import PAPER_STATES
from quadrons.structure import record_array

from ._common import (
    check_n_boot,
    check_orders,
    curve_kwargs,
    finite_field,
    state_legend,
    states_and_mus,
    table_rows,
    tagged_systems,
)
from .style import PALETTE, figure_legend, mu_colour, new_axes, new_figure, style

__all__ = ["fig_pv", "fig_pu", "fig_conditional_pdfs", "fig_collapse_metrics"]

# ------------------------------------------------------------------------------------------- Figs. 6 and 10


def _check_bins(bins: Any) -> Any:
    if isinstance(bins, (int, np.integer)) and not isinstance(bins, bool):
        if bins < 1:
            raise ValueError(f"bins must be a positive integer or edges; got {bins!r}")
        return int(bins)
    if isinstance(bins, str):
        return bins
    edges = np.asarray(bins, dtype=float)
    if edges.ndim != 1 or edges.size < 2 or not np.all(np.diff(edges) > 0):
        raise ValueError("bins must be a positive integer or strictly increasing edges")
    return edges


def _edges_for(x: np.ndarray, bins: Any, range_: Any) -> np.ndarray:
    """Bin edges: the given edges, or ``bins`` equal bins (or a numpy rule) over ``range_``."""
    if isinstance(bins, np.ndarray):
        return bins
    if range_ is not None:
        lo, hi = (float(r) for r in range_)
        if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
            raise ValueError(f"range must be two finite numbers, low < high; got {range_!r}")
    else:
        lo, hi = float(x.min()), float(x.max())
        if hi <= lo:
            lo, hi = lo - 0.5, hi + 0.5
    if isinstance(bins, str):
        return np.histogram_bin_edges(x, bins=bins, range=(lo, hi))
    return np.linspace(lo, hi, bins + 1)


def _error_band(ax: Any, pdf: Any, log: bool, mu: float, gid: str, alpha: float) -> None:
    """+- one standard error around a histogram density; on a log axis only where the density is positive, and the
    lower edge never below a tenth of the density (an error as large as the value has no lower edge in log)."""
    d, e = pdf.density, np.nan_to_num(pdf.error)
    lo = np.maximum(d - e, 0.1 * d) if log else d - e
    ax.fill_between(pdf.centres, lo, d + e, where=(d > 0) if log else None, color=mu_colour(mu), alpha=alpha,
                    linewidth=0, gid=gid)


def _pdf_curve(ax: Any, x: np.ndarray, groups: Any, edges: np.ndarray, n_boot: int, seed: Any, log: bool, state: str,
               mu: float, tag: str, alpha: float, **style_kw: Any) -> None:
    """One histogram density curve ``"pdf:<tag>"`` with its bootstrap band ``"error:<tag>"`` (if n_boot)."""
    from quadrons import statistics

    pdf = statistics.histogram_pdf(x, edges, groups=groups, n_boot=n_boot, seed=seed)
    y = np.where(pdf.density > 0, pdf.density, np.nan) if log else pdf.density
    ax.plot(pdf.centres, y, gid=f"pdf:{tag}", **curve_kwargs(state, mu, **style_kw))
    if n_boot:
        _error_band(ax, pdf, log, mu, f"error:{tag}", alpha)


def _stored_pdf(system: Any, name: str) -> Any:
    """The histogram ``name`` a digest record carries (:class:`quadrons.digest.AssemblyDigest`), else None."""
    pdfs = system.get("pdfs") if isinstance(system, Mapping) else getattr(system, "pdfs", None)
    if isinstance(pdfs, Mapping):
        return pdfs.get(name)
    return None


def _stored_curve(ax: Any, pdf: Any, log: bool, state: str, mu: float, tag: str, alpha: float,
                  **style_kw: Any) -> None:
    """A histogram stored in a digest, drawn as :func:`_pdf_curve` draws one (its error band if it has errors)."""
    y = np.where(pdf.density > 0, pdf.density, np.nan) if log else pdf.density
    ax.plot(pdf.centres, y, gid=f"pdf:{tag}", **curve_kwargs(state, mu, **style_kw))
    if pdf.n_boot:
        _error_band(ax, pdf, log, mu, f"error:{tag}", alpha)


def _pdf_figure(tagged: list, key: str, bins: Any, range_: Any, n_boot: int, seed: Any, log: bool, ax: Any,
                xlabel: str, ylabel: str) -> tuple[Figure, Any, np.ndarray]:
    stored = [_stored_pdf(s, key) for _, s, _, _ in tagged]
    if all(p is not None for p in stored):  # digests: their own bins and bootstrap errors
        fig, ax = new_axes(ax)
        for pdf, (k, s, state, mu) in zip(stored, tagged):
            _stored_curve(ax, pdf, log, state, mu, f"{state}:{mu:g}:{k}", 0.18,
                          markevery=max(1, (len(pdf.edges) - 1) // 12))
        used = np.concatenate([p.edges[np.r_[p.density > 0, False] | np.r_[False, p.density > 0]] for p in stored])
        if log:
            ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        edges = stored[0].edges
        ax.set_xlim(edges[0], float(used.max()) if used.size else edges[-1])
        return fig, ax, edges
    if any(p is not None for p in stored):
        raise ValueError("systems mix digests (binned) and full records: draw them in separate figures")
    data = [(record_array(s, key, k), record_array(s, "cell", k, integer=True) if n_boot else None)
            for k, s, _, _ in tagged]
    for (x, g), (k, *_rest) in zip(data, tagged):
        if x.size == 0:
            raise ValueError(f"system {k} has no {key} values")
        if g is not None and g.shape != x.shape:
            raise ValueError(f"system {k}: cell must have the shape of {key}")
    bins = _check_bins(bins)
    pooled = np.concatenate([x for x, _ in data])
    if range_ is None and not isinstance(bins, np.ndarray):
        range_ = (0.0, float(pooled.max()))
    edges = _edges_for(pooled, bins, range_)
    fig, ax = new_axes(ax)
    for (x, g), (k, s, state, mu) in zip(data, tagged):
        _pdf_curve(ax, x, g, edges, n_boot, seed, log, state, mu, f"{state}:{mu:g}:{k}", 0.18,
                   markevery=max(1, (len(edges) - 1) // 12))
    if log:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_xlim(edges[0], edges[-1])
    return fig, ax, edges


def fig_pv(systems: Any, bins: Any = 50, range: Any = None, states: Sequence[str] | None = PAPER_STATES,  # noqa: A002
           n_boot: int = 0, seed: Any = 0, log: bool = True, ax: Any = None) -> Figure:
    """PDF of the normalised quadron volume :math:`v = V_q/\\bar V_g` (the paper's Fig. 6), log-y.

    One curve per record (colour: mu; line style and marker: initial state), all on common bins.

    Parameters
    ----------
    systems : sequence of system records
        Each with ``v`` (Q,) (and ``cell`` (Q,) when ``n_boot > 0``), ``mu`` and the initial state.
    bins : int or array_like
        Number of equal bins over ``range`` or the edges; default 50.
    range : (float, float), optional
        Default ``(0, max v)`` over the plotted records.
    states : sequence of str or None
        Initial states to plot (default the paper's LIS and DIS); None: all.
    n_boot : int
        > 0: a band of +- one bootstrap standard error (cells resampled) around each curve.
    seed : int
        Bootstrap seed.
    log : bool
        Logarithmic y axis (empty bins are not drawn).
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Curves carry gids ``"pdf:<state>:<mu>:<k>"`` (k: the record's index in ``systems``), bands
        ``"error:<state>:<mu>:<k>"``.
    """
    n_boot = check_n_boot(n_boot)
    tagged = tagged_systems(systems, states)
    with style():
        fig, ax, _ = _pdf_figure(tagged, "v", bins, range, n_boot, seed, log, ax,
                                 r"$v = V_q/\bar V_g$", r"$P(v)$")
        state_legend(ax, *states_and_mus(tagged), lines=True)
    return fig


def fig_pu(systems: Any, fit: Any = None, bins: Any = 60, range: Any = None,  # noqa: A002
           states: Sequence[str] | None = PAPER_STATES, n_boot: int = 0, seed: Any = 0, log: bool = True,
           ax: Any = None) -> Figure:
    """PDF of :math:`u = V_q/\\bar V_q` of every record, collapsed, with the fit :math:`P(u) = f(u)e^{-\\alpha u}`
    (the paper's Fig. 10), log-y.

    Parameters
    ----------
    systems : sequence of system records
        Each with ``u`` (Q,) (and ``cell`` when ``n_boot > 0``), ``mu`` and the initial state.
    fit : PuFit, optional
        :func:`quadrons.statistics.fit_pu` of the pooled u; drawn as a black line over ``[0, max u]`` and named in the
        legend with its form and :math:`\\alpha` (with its error).
    bins : int or array_like
        Number of equal bins over ``range`` or the edges; default 60.
    range : (float, float), optional
        Default ``(0, max u)`` over the plotted records.
    states : sequence of str or None
        Initial states to plot (default the paper's LIS and DIS); None: all.
    n_boot : int
        > 0: a band of +- one bootstrap standard error (cells resampled) around each curve.
    seed : int
        Bootstrap seed.
    log : bool
        Logarithmic y axis (empty bins, and the fit where it is not positive, are not drawn).
    ax : matplotlib.axes.Axes, optional
        Axes to draw into; default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        Gids ``"pdf:<state>:<mu>:<k>"``, ``"error:..."``, ``"fit"``.
    """
    if fit is not None and not (hasattr(fit, "alpha") and callable(getattr(fit, "density", None))):
        raise ValueError(f"fit must be a PuFit (statistics.fit_pu) or None; got {type(fit).__name__}")
    n_boot = check_n_boot(n_boot)
    tagged = tagged_systems(systems, states)
    with style():
        fig, ax, edges = _pdf_figure(tagged, "u", bins, range, n_boot, seed, log, ax,
                                     r"$u = V_q/\bar V_q$", r"$P(u)$")
        extra = []
        if fit is not None:
            grid = np.linspace(max(edges[0], 0.0), edges[-1], 400)
            err = getattr(fit, "alpha_error", math.nan)
            alpha_text = f"{fit.alpha:.3f}" + (f" \\pm {err:.3f}" if err is not None and math.isfinite(err) else "")
            label = f"fit $f(u)\\,e^{{-\\alpha u}}$, $\\alpha = {alpha_text}$"
            y = np.asarray(fit.density(grid), dtype=float)
            if log:
                y = np.where(y > 0, y, np.nan)
            (line,) = ax.plot(grid, y, color=PALETTE["black"], linewidth=1.6, zorder=5, gid="fit", label=label)
            extra.append(line)
        state_legend(ax, *states_and_mus(tagged), extra=extra, lines=True)
    return fig


# ------------------------------------------------------------------------------------------ Figs. 14 and 15


def _empty_panel(ax: Any, order: int, min_quadrons: int) -> None:
    ax.text(0.5, 0.5, f"no system has {min_quadrons}\nquadrons of order {order}", ha="center", va="center",
            transform=ax.transAxes, color="0.4", gid=f"empty:{order}")


def fig_conditional_pdfs(systems: Any, orders: Any = (3, 4, 5), bins: int = 30, states: Sequence[str] | None = None,
                         n_boot: int = 0, seed: Any = 0, min_quadrons: int = 30, log: bool = False,
                         size: float = 2.1) -> Figure:
    """Conditional PDFs :math:`P(v\\mid e)`, one panel per cell order (the paper's Figs. 14, e = 3, 4, 5, and 15,
    e = 6, 8).

    In the panel of order e, each record with at least ``min_quadrons`` quadrons in cells of order e gets one curve
    (normalised by its own number of such quadrons), on bins common to the panel, spanning the pooled v of order e.

    Parameters
    ----------
    systems : sequence of system records
        Each with ``v``, ``cell_order`` (and ``cell`` when ``n_boot > 0``), all (Q,), ``mu`` and the initial state.
    orders : sequence of int
        Cell orders (>= 3), one panel each.
    bins : int
        Bins per panel.
    states : sequence of str or None
        Default None: all records ("all the mu and initial conditions").
    n_boot : int
        > 0: a band of +- one bootstrap standard error (cells resampled) around each curve.
    seed : int
        Bootstrap seed.
    min_quadrons : int
        Fewer quadrons of an order: the record is left out of that panel.
    log : bool
        Logarithmic y axes.
    size : float
        Width in inches of each panel (the default fits three panels in the printed page, :data:`PRINT_WIDTH`;
        the legend goes below them).

    Returns
    -------
    matplotlib.figure.Figure
        One axes per order, titled ``"e = <e>"``; gids ``"pdf:<e>:<state>:<mu>:<k>"``; an empty panel says so
        (``"empty:<e>"``).
    """
    orders = check_orders(orders)
    n_boot = check_n_boot(n_boot)
    if isinstance(bins, bool) or not isinstance(bins, (int, np.integer)) or bins < 1:
        raise ValueError(f"bins must be a positive integer; got {bins!r}")
    if isinstance(min_quadrons, bool) or int(min_quadrons) != min_quadrons or min_quadrons < 1:
        raise ValueError(f"min_quadrons must be a positive integer; got {min_quadrons!r}")
    tagged = tagged_systems(systems, states)
    binned = [_stored_pdf(s, "v") is not None for _, s, _, _ in tagged]
    if any(binned) and not all(binned):
        raise ValueError("systems mix digests (binned) and full records: draw them in separate figures")
    data = []
    for k, s, state, mu in tagged:
        if binned[0]:
            data.append((k, state, mu, s, None, None))
            continue
        v = record_array(s, "v", k)
        e = record_array(s, "cell_order", k, integer=True)
        g = record_array(s, "cell", k, integer=True) if n_boot else None
        if e.shape != v.shape or (g is not None and g.shape != v.shape):
            raise ValueError(f"system {k}: v, cell_order and cell must have one entry per quadron")
        data.append((k, state, mu, v, e, g))
    with style():
        fig = new_figure((size * len(orders) + 0.3, size * 0.85 + 1.3), layout="constrained")
        axes = fig.subplots(1, len(orders), squeeze=False)[0]
        for ax, order in zip(axes, orders):
            if binned[0]:  # digests: the stored P(v|e) on their own bins
                ax.set_title(f"$e = {order}$")
                ax.set_xlabel(r"$v$")
                chosen = [(k, st, mu, _stored_pdf(s, f"v|{order}")) for k, st, mu, s, _, _ in data]
                chosen = [c for c in chosen if c[3] is not None and c[3].n >= min_quadrons]
                if not chosen:
                    _empty_panel(ax, order, min_quadrons)
                    continue
                top = 0.0
                for k, st, mu, pdf in chosen:
                    _stored_curve(ax, pdf, log, st, mu, f"{order}:{st}:{mu:g}:{k}", 0.15,
                                  markevery=max(1, (len(pdf.edges) - 1) // 8), markersize=3.5)
                    nz = np.flatnonzero(pdf.density > 0)
                    top = max(top, float(pdf.edges[nz[-1] + 1]) if nz.size else 0.0)
                ax.set_xlim(0.0, top or None)
                if log:
                    ax.set_yscale("log")
                continue
            chosen = [(k, st, mu, v[e == order], None if g is None else g[e == order])
                      for k, st, mu, v, e, g in data if np.count_nonzero(e == order) >= min_quadrons]
            ax.set_title(f"$e = {order}$")
            ax.set_xlabel(r"$v$")
            if not chosen:
                _empty_panel(ax, order, min_quadrons)
                continue
            pooled = np.concatenate([c[3] for c in chosen])
            edges = np.linspace(float(pooled.min()), float(pooled.max()), int(bins) + 1)
            if not edges[-1] > edges[0]:
                edges = np.array([edges[0] - 0.5, edges[0] + 0.5])
            for k, st, mu, v, g in chosen:
                _pdf_curve(ax, v, g, edges, n_boot, seed, log, st, mu, f"{order}:{st}:{mu:g}:{k}", 0.15,
                           markevery=max(1, int(bins) // 8), markersize=3.5)
            if log:
                ax.set_yscale("log")
        axes[0].set_ylabel(r"$P(v \mid e)$")
        state_legend(axes[-1], *states_and_mus(tagged), lines=True)
        figure_legend(fig, axes[-1], "bottom")
    return fig


# ---------------------------------------------------------------------------------------- beyond the paper


def fig_collapse_metrics(table: Any, ax: Any = None) -> Figure:
    """How well each collapse holds: its spread over the systems divided by the spread expected from sampling noise
    (:func:`quadrons.statistics.collapse_metric`), one point per collapse (beyond the paper).

    A ratio at or below about 1 means the systems collapse to within their own noise. Points at or below 1 are green,
    above 1 vermillion; a dashed line marks 1.

    Parameters
    ----------
    table : sequence of mappings or DataFrame
        One row per collapse: ``collapse`` (a label) and ``ratio`` (> 0), or ``metric`` (a CollapseMetric) instead
        of ``ratio``.
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Gids ``"ratio:<label>"`` (one Line2D each; the first row at the top), ``"unity"``.
    """
    rows = table_rows(table)
    if not rows:
        raise ValueError("table is empty: no collapse to plot")
    labels, ratios = [], []
    for k, row in enumerate(rows):
        if row.get("collapse") is None:
            raise ValueError(f"table row {k} has no 'collapse' label")
        if row.get("ratio") is None and row.get("metric") is not None:
            value = getattr(row["metric"], "ratio", None)
            if value is None:
                raise ValueError(f"table row {k}: metric has no ratio (use statistics.collapse_metric)")
            row = {**row, "ratio": value}
        ratio = finite_field(row, "ratio", k)
        if ratio <= 0:
            raise ValueError(f"table row {k} has non-positive ratio = {ratio!r}")
        labels.append(str(row["collapse"]))
        ratios.append(ratio)
    with style():
        fig, ax = new_axes(ax, (5.6, 0.6 + 0.32 * len(rows)))
        y = np.arange(len(rows))[::-1]
        for label, ratio, yy in zip(labels, ratios, y):
            colour = PALETTE["green"] if ratio <= 1 else PALETTE["vermillion"]
            ax.plot([0, ratio], [yy, yy], color=colour, linewidth=0.8, alpha=0.5)
            ax.plot([ratio], [yy], linestyle="none", marker="o", markersize=7, markerfacecolor=colour,
                    markeredgecolor="0.15", markeredgewidth=0.6, gid=f"ratio:{label}")
        ax.axvline(1.0, color="0.3", linestyle="--", linewidth=0.9, gid="unity")
        ax.set_yticks(y, labels)
        ax.tick_params(axis="y", right=False, length=0)
        ax.set_ylim(-0.6, len(rows) - 0.4)
        ax.set_xlim(0, max(1.5, 1.1 * max(ratios)))
        ax.set_xlabel("spread / 95% of the sampling-noise spread")
    return fig
