"""The distribution of cell orders: Q(e) (the paper's Fig. 11, :func:`fig_qe`), its collapse with the
truncated Gaussian (Fig. 13, :func:`fig_qe_collapse`), and beyond the paper the width sigma_r of each assembly's own
collapse against z (:func:`fig_sigma_r_z`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import matplotlib.ticker
import numpy as np
from matplotlib.figure import Figure

from quadrons.assemblies import PAPER_STATES
from quadrons.structure import record_array

from ._common import (
    check_n_boot,
    curve_kwargs,
    state_key,
    state_legend,
    state_points,
    states_and_mus,
    table_rows,
    tagged_systems,
)
from .style import PALETTE, mu_colour, new_axes, style

__all__ = ["fig_qe", "fig_qe_collapse", "fig_sigma_r_z"]

# ------------------------------------------------------------------------------------------ Figs. 11 and 13


def fig_qe(systems: Any, states: Sequence[str] | None = PAPER_STATES, n_boot: int = 0, seed: Any = 0,
           log: bool = False, ax: Any = None) -> Figure:
    """Cell-order distribution :math:`Q(e)` of each record (the paper's Fig. 11).

    Parameters
    ----------
    systems : sequence of system records
        Each with ``order`` (F,) int (the order of each cell), ``mu`` and the initial state.
    states : sequence of str or None
        Default the paper's LIS and DIS; None: all.
    n_boot : int
        > 0: error bars of one bootstrap standard error (cells resampled).
    seed : int
    log : bool
        Logarithmic y axis.
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Gids ``"qe:<state>:<mu>:<k>"`` (Line2D through the orders present, x = e, y = Q(e)).
    """
    from quadrons import statistics

    n_boot = check_n_boot(n_boot)
    tagged = tagged_systems(systems, states)
    with style():
        fig, ax = new_axes(ax)
        for k, s, state, mu in tagged:
            order = record_array(s, "order", k, integer=True)
            if order.size == 0:
                raise ValueError(f"system {k} has no cells")
            dist = statistics.cell_order_distribution(order, n_boot=n_boot, seed=seed)
            ax.plot(dist.e, dist.q, gid=f"qe:{state}:{mu:g}:{k}", **curve_kwargs(state, mu, markersize=5))
            if n_boot:
                ax.errorbar(dist.e, dist.q, yerr=dist.error, fmt="none", ecolor=mu_colour(mu), elinewidth=0.8,
                            capsize=0, gid=f"error:{state}:{mu:g}:{k}")
        if log:
            ax.set_yscale("log")
        ax.set_xlabel("cell order $e$")
        ax.set_ylabel("$Q(e)$")
        ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
        state_legend(ax, *states_and_mus(tagged), lines=True)
    return fig


def fig_qe_collapse(systems: Any, sigma_fit: Any = None, states: Sequence[str] | None = None, n_boot: int = 0,
                    seed: Any = 0, show_paper: bool = True, log: bool = False, ax: Any = None) -> Figure:
    """The collapse :math:`\\bar e\\,e\\,Q(e)` against :math:`e' = (e - \\bar e)/\\bar e^2` (the paper's Fig. 13).

    Each record's :math:`Q(e)` and :math:`\\bar e` come from its cells (``order``). Dashed (``show_paper``): the
    paper's truncated Gaussian, :math:`\\sigma_r = 0.082`, cut :math:`e'_c = -0.076`
    (:func:`quadrons.statistics.truncated_gaussian`, evaluated also below the cut); solid: the same form with
    ``sigma_fit``'s width (and cut, when it was fitted). A dotted vertical line marks the paper's cut.

    Parameters
    ----------
    systems : sequence of system records
        Each with ``order`` (F,) int, ``mu`` and the initial state.
    sigma_fit : FitResult or float, optional
        :func:`quadrons.statistics.fit_sigma_r` (``params["sigma_r"]``, optional ``params["e_cut"]``) or a width.
    states : sequence of str or None
        Default None: all records.
    n_boot : int
        > 0: error bars (cells resampled).
    seed : int
    show_paper : bool
    log : bool
        Logarithmic y axis.
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Gids ``"collapse:<state>:<mu>:<k>"`` (points), ``"paper"``, ``"fit"``, ``"cut"``.
    """
    from quadrons import statistics

    n_boot = check_n_boot(n_boot)
    sigma, cut = None, statistics.PAPER_E_CUT
    if sigma_fit is not None:
        if hasattr(sigma_fit, "params"):
            if "sigma_r" not in sigma_fit.params:
                raise ValueError("sigma_fit has no 'sigma_r' parameter (use statistics.fit_sigma_r)")
            sigma = float(sigma_fit.params["sigma_r"])
            cut = float(sigma_fit.params.get("e_cut", cut))
        else:
            try:
                sigma = float(sigma_fit)
            except (TypeError, ValueError):
                raise ValueError(f"sigma_fit must be a FitResult or a number; got {type(sigma_fit).__name__}") from None
        if not (math.isfinite(sigma) and sigma > 0):
            raise ValueError(f"sigma_r must be positive; got {sigma!r}")
    tagged = tagged_systems(systems, states)
    with style():
        fig, ax = new_axes(ax)
        xs = []
        for k, s, state, mu in tagged:
            order = record_array(s, "order", k, integer=True)
            if order.size == 0:
                raise ValueError(f"system {k} has no cells")
            col = statistics.collapsed_order_density(
                statistics.cell_order_distribution(order, n_boot=n_boot, seed=seed))
            xs.append(col.e_prime)
            ax.plot(col.e_prime, col.y, gid=f"collapse:{state}:{mu:g}:{k}",
                    **curve_kwargs(state, mu, markersize=5, linewidth=0.6))
            if n_boot:
                ax.errorbar(col.e_prime, col.y, yerr=col.y_err, fmt="none", ecolor=mu_colour(mu), elinewidth=0.8,
                            capsize=0, gid=f"error:{state}:{mu:g}:{k}")
        allx = np.concatenate(xs)
        span = allx.max() - allx.min()
        grid = np.linspace(allx.min() - 0.05 * span, allx.max() + 0.05 * span, 400)
        extra = []
        if show_paper:
            (line,) = ax.plot(grid, statistics.truncated_gaussian(grid), color=PALETTE["black"], linestyle="--",
                              linewidth=1.2, zorder=5, gid="paper",
                              label=f"paper: $\\sigma_r = {statistics.PAPER_SIGMA_R:g}$")
            extra.append(line)
            ax.axvline(statistics.PAPER_E_CUT, color="0.6", linestyle=":", linewidth=0.9, zorder=1, gid="cut")
        if sigma is not None:
            (line,) = ax.plot(grid, statistics.truncated_gaussian(grid, sigma, cut), color=PALETTE["black"],
                              linewidth=1.4, zorder=5, gid="fit", label=f"fit: $\\sigma_r = {sigma:.3f}$")
            extra.append(line)
        if log:
            ax.set_yscale("log")
        ax.set_xlabel(r"$e' = (e - \bar e)/\bar e^2$")
        ax.set_ylabel(r"$\bar e\, e\, Q(e)$")
        state_legend(ax, *states_and_mus(tagged), extra=extra, lines=True)
    return fig


def fig_sigma_r_z(points: Any, pooled: Any = None, show_paper: bool = True, ax: Any = None) -> Figure:
    """σ_r of each assembly's own collapsed Q(e) against its mean coordination number (beyond the paper, whose
    Fig. 13 fits one σ_r to all): does the width of the collapse depend on the packing?

    Parameters
    ----------
    points : DataFrame or sequence of mappings
        One row per assembly with ``state``, ``mu``, ``z_mean``, ``sigma_r`` and optional ``sigma_r_err``
        (:func:`quadrons.evidence.sigma_r_points`); rows with a non-finite ``z_mean`` or ``sigma_r`` are not drawn.
    pooled : tuple of (float, float), optional
        The pooled fit's (σ_r, error), drawn as a band.
    show_paper : bool
        A dashed line at the paper's σ_r = 0.082.
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Gids ``"data:<state>:<mu>"``, ``"error:<state>:<mu>"``, ``"paper"``, ``"pooled"``.
    """
    from quadrons import statistics

    rows = table_rows(points)
    drawn = []
    for k, r in enumerate(rows):
        z, sig = float(r["z_mean"]), float(r["sigma_r"])
        err = float(r.get("sigma_r_err", math.nan))
        if math.isfinite(z) and math.isfinite(sig):
            drawn.append((str(r["state"]), float(r["mu"]), z, sig, err))
    if not drawn:
        raise ValueError("no assembly with a finite sigma_r and z_mean to draw")
    states = sorted({d[0] for d in drawn}, key=state_key)
    mus = sorted({d[1] for d in drawn})
    with style():
        fig, ax = new_axes(ax)
        state_points(ax, [d[:4] for d in drawn], states)
        for state, mu, z, sig, err in drawn:
            if math.isfinite(err):
                ax.errorbar([z], [sig], yerr=[err], fmt="none", ecolor=mu_colour(mu), elinewidth=0.9, capsize=0,
                            zorder=2.5, gid=f"error:{state}:{mu:g}")
        extra = []
        if pooled is not None:
            value, error = (float(x) for x in pooled)
            if math.isfinite(value):
                band = ax.axhspan(value - (error if math.isfinite(error) else 0.0),
                                  value + (error if math.isfinite(error) else 0.0), color="0.85", zorder=0,
                                  gid="pooled", label=f"all pooled: {value:.4f}")
                ax.axhline(value, color="0.55", linewidth=0.8, zorder=0.5)
                extra.append(band)
        if show_paper:
            extra.append(ax.axhline(statistics.PAPER_SIGMA_R, color=PALETTE["black"], linestyle="--",
                                    linewidth=1.1, zorder=1, gid="paper",
                                    label=f"paper: {statistics.PAPER_SIGMA_R:g}"))
        ax.set_xlabel(r"mean coordination number $\bar z$")
        ax.set_ylabel(r"$\sigma_r$ of the assembly's own $Q(e)$")
        ax.margins(x=0.08, y=0.15)
        state_legend(ax, states, mus, extra=extra)
    return fig
