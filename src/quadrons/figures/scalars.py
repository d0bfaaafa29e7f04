"""The scalar figures, one point per assembly: z against phi (the paper's Fig. 2, :func:`fig_z_vs_phi`),
the mean quadron volume against z (Fig. 7, :func:`fig_vmean_vs_z`), z against the rattler-free packing fraction
(Fig. 8, :func:`fig_z_vs_phi_prime`), the rattler fraction against z (Fig. 9, :func:`fig_rattlers_vs_z`) and
Euler's relation (Fig. 12, :func:`fig_euler`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from quadrons.assemblies import INITIAL_STATES, PAPER_MU001  # the paper's states and printed values
from quadrons.assemblies import state_name as initial_state_name
from quadrons.structure import record_mu, record_scalar, record_state, system_list

from ._common import finite_field, state_key, state_legend, state_points, table_rows
from .style import PALETTE, STATE_MARKERS, mu_colour, new_axes, new_figure, state_marker, style

__all__ = ["fig_z_vs_phi", "fig_vmean_vs_z", "fig_z_vs_phi_prime", "fig_rattlers_vs_z", "fig_euler"]

# ------------------------------------------------------------------------------------------------ Fig. 2: z vs phi


def fig_z_vs_phi(table: Any, ax: Any = None, show_paper: bool = True) -> Figure:
    """Mean coordination number against packing fraction of the assemblies (the paper's Fig. 2).

    One point per assembly (row): marker by initial state, colour by friction coefficient. A thin grey line joins the
    assemblies of one initial state in order of mu (mean over seeds), which shows the paper's observation that the
    branches of the three initial states converge as mu -> 0. Dashed horizontal lines mark the isostatic bounds
    z = 4 (frictionless discs, mu = 0) and z = 3 (infinitely rough discs, mu -> infinity). With ``show_paper`` the
    paper's three printed mu = 0.01 points (:data:`PAPER_MU001`) are drawn as open markers, labelled
    "paper, mu = 0.01".

    Parameters
    ----------
    table : pandas.DataFrame or sequence of mappings
        One row per assembly with ``phi`` (packing fraction, all discs), ``z_mean`` (mean coordination number over
        non-rattlers, DESIGN.md), ``mu``, and ``initial_state`` (``"LIS"``, ``"IIS"``, ``"DIS"`` or any label) or,
        failing that, ``initial_phi`` (mapped to a name by :func:`initial_state_name`).
    ax : matplotlib.axes.Axes, optional
        Draw into this axes (its figure is returned); by default a new figure is made.
    show_paper : bool
        Draw the paper's mu = 0.01 reference points.

    Returns
    -------
    matplotlib.figure.Figure
        Artists carry ``gid`` tags: ``"data:<state>:<mu>"`` (one Line2D per initial state and mu, one marker per row),
        ``"trend:<state>"``, ``"bound:3"``, ``"bound:4"``, ``"paper:<state>"``.

    Raises
    ------
    ValueError
        An empty table, a row without phi / z_mean / mu / initial state, or a non-finite value.
    """
    rows = table_rows(table)
    if not rows:
        raise ValueError("table is empty: no assemblies to plot")
    points: list[tuple[str, float, float, float]] = []  # (state, mu, phi, z)
    for k, row in enumerate(rows):
        if row.get("initial_state") is not None and not (
            isinstance(row["initial_state"], float) and math.isnan(row["initial_state"])
        ):
            state = str(row["initial_state"])
        elif row.get("initial_phi") is not None:
            state = initial_state_name(finite_field(row, "initial_phi", k))
        else:
            raise ValueError(f"table row {k} has neither 'initial_state' nor 'initial_phi'")
        mu = finite_field(row, "mu", k)
        if mu < 0:
            raise ValueError(f"table row {k} has negative mu = {mu!r}")
        points.append((state, mu, finite_field(row, "phi", k), finite_field(row, "z_mean", k)))

    known_order = list(STATE_MARKERS)
    states = sorted({p[0] for p in points}, key=lambda s: (known_order.index(s) if s in known_order else 99, s))
    mus = sorted({p[1] for p in points})

    with style():
        if ax is None:
            fig = new_figure((5.6, 3.9), layout="constrained")
            ax = fig.add_subplot()
        else:
            fig = ax.figure

        for z_bound, text, gid in ((4.0, r"$\bar z = 4$: isostatic, $\mu = 0$", "bound:4"),
                                   (3.0, r"$\bar z = 3$: isostatic, $\mu \to \infty$", "bound:3")):
            ax.axhline(z_bound, color="0.45", linestyle="--", linewidth=0.9, zorder=1, gid=gid)
            # below the line at the left: loose, high-friction packs sit at the left, well above z = 3 and below 4
            ax.annotate(text, xy=(0.01, z_bound), xycoords=("axes fraction", "data"), xytext=(0, -3),
                        textcoords="offset points", va="top", ha="left", fontsize=8.5, color="0.35")

        state_points(ax, [(st, mu, phi, z) for st, mu, phi, z in points], states)

        paper_handle = None
        if show_paper:
            for state, (z, phi) in PAPER_MU001.items():
                (handle,) = ax.plot([phi], [z], linestyle="none", marker=state_marker(state), markersize=11,
                                            markerfacecolor="none", markeredgecolor=PALETTE["black"],
                                            markeredgewidth=1.0, zorder=4, gid=f"paper:{state}")
                paper_handle = handle

        ax.set_xlabel(r"packing fraction $\phi$")
        ax.set_ylabel(r"mean coordination number $\bar z$")
        lo, hi = ax.get_ylim()
        ax.set_ylim(min(lo, 2.85), max(hi, 4.12))
        ax.margins(x=0.08)

        handles = [Line2D([], [], linestyle="none", marker=state_marker(s), markersize=7, markerfacecolor="0.8",
                          markeredgecolor="0.15", markeredgewidth=0.6,
                          label=f"{s} ($\\phi_0 = {INITIAL_STATES[s]:.2f}$)" if s in INITIAL_STATES else s)
                   for s in states]
        handles += [Line2D([], [], linestyle="none", marker="o", markersize=7, markerfacecolor=mu_colour(mu),
                           markeredgecolor="0.15", markeredgewidth=0.6, label=f"$\\mu = {mu:g}$") for mu in mus]
        if paper_handle is not None:
            handles.append(Line2D([], [], linestyle="none", marker="o", markersize=9, markerfacecolor="none",
                                  markeredgecolor=PALETTE["black"], markeredgewidth=1.0,
                                  label=r"paper, $\mu = 0.01$"))
        ax.legend(handles=handles, loc="center left", bbox_to_anchor=(1.02, 0.5), borderaxespad=0.0,
                  handletextpad=0.4)
    return fig


# ---------------------------------------------------------------------------------------- Figs. 7, 8, 9, 12


def _scalar_figure(systems: Any, xkey: str, ykey: str, xlabel: str, ylabel: str, ax: Any = None,
                   x_of: Any = None, y_of: Any = None) -> tuple[Figure, Any, list, list[str], list[float]]:
    """One marker per record at (x, y), marker by state, colour by mu; a grey line per state through the means over
    seeds in order of mu. Artists: ``"data:<state>:<mu>"`` (one Line2D per state and mu), ``"trend:<state>"``."""
    rows = system_list(systems)
    points = []
    for k, s in enumerate(rows):
        x = x_of(s, k) if x_of is not None else record_scalar(s, xkey, k)
        y = y_of(s, k) if y_of is not None else record_scalar(s, ykey, k)
        points.append((record_state(s, k), record_mu(s, k), x, y, s, k))
    states = sorted({p[0] for p in points}, key=state_key)
    mus = sorted({p[1] for p in points})
    fig, ax = new_axes(ax)
    state_points(ax, [p[:4] for p in points], states)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.margins(x=0.08, y=0.1)
    return fig, ax, points, states, mus


def fig_vmean_vs_z(systems: Any, v_key: str = "v_mean", show_identity: bool = True, ax: Any = None) -> Figure:
    """Mean quadron volume against mean coordination number, one point per record (the paper's Fig. 7).

    Filled markers: the measured :math:`\\bar v` (``v_key``; default ``v_mean``, :math:`\\bar V_g` over all grains;
    ``"v_mean_nonrattler"`` normalises by the non-rattler grains). Open markers (``show_identity``): the identity
    :math:`\\bar v = 1/(\\phi'\\bar z)` with the exact rattler-free packing fraction :math:`\\phi'` of each record,
    which the non-rattler normalisation satisfies exactly and the all-grain one up to the ratio of the two mean grain
    areas.

    Parameters
    ----------
    systems : sequence of system records
        Each with ``z_mean``, ``v_key``, ``phi_prime`` (if ``show_identity``), ``mu`` and the initial state.
    v_key : str
        Record key of :math:`\\bar v`.
    show_identity : bool
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Gids ``"data:<state>:<mu>"``, ``"trend:<state>"``, ``"identity:<state>:<mu>"``.
    """
    with style():
        fig, ax, points, states, mus = _scalar_figure(systems, "z_mean", v_key,
                                                      r"mean coordination number $\bar z$",
                                                      r"mean quadron volume $\bar v$", ax)
        extra = []
        if show_identity:
            by: dict[tuple[str, float], list] = {}
            for state, mu, z, _, s, k in points:
                phi_p = record_scalar(s, "phi_prime", k)
                if not 0 < phi_p <= 1:
                    raise ValueError(f"system {k} has phi_prime = {phi_p!r} outside (0, 1]")
                by.setdefault((state, mu), []).append((z, 1.0 / (phi_p * z)))
            for (state, mu), xy in by.items():
                xy = np.array(xy)
                ax.plot(xy[:, 0], xy[:, 1], linestyle="none", marker=state_marker(state), markersize=11,
                        markerfacecolor="none", markeredgecolor=mu_colour(mu), markeredgewidth=1.0, zorder=4,
                        gid=f"identity:{state}:{mu:g}")
            extra.append(Line2D([], [], linestyle="none", marker="o", markersize=9, markerfacecolor="none",
                                markeredgecolor="0.3", markeredgewidth=1.0, label=r"$1/(\phi'\,\bar z)$"))
        state_legend(ax, states, mus, extra=extra)
    return fig


def fig_z_vs_phi_prime(systems: Any, show_phi: bool = False, ax: Any = None) -> Figure:
    """Mean coordination number against the rattler-free packing fraction :math:`\\phi'` (the paper's Fig. 8).

    One point per record; grey lines join the records of one initial state in order of mu; dashed lines mark the
    isostatic bounds z = 4 and z = 3. With ``show_phi`` each record's (phi, z_mean) is added as a small grey open
    marker, to compare with Fig. 2.

    Parameters
    ----------
    systems : sequence of system records
        Each with ``phi_prime``, ``z_mean`` (and ``phi`` if ``show_phi``), ``mu`` and the initial state.
    show_phi : bool
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Gids ``"data:<state>:<mu>"``, ``"trend:<state>"``, ``"bound:3"``, ``"bound:4"``, ``"phi:<state>"``.
    """
    with style():
        fig, ax, points, states, mus = _scalar_figure(systems, "phi_prime", "z_mean",
                                                      r"rattler-free packing fraction $\phi'$",
                                                      r"mean coordination number $\bar z$", ax)
        for z_bound, gid in ((4.0, "bound:4"), (3.0, "bound:3")):
            ax.axhline(z_bound, color="0.45", linestyle="--", linewidth=0.9, zorder=1, gid=gid)
        extra = []
        if show_phi:
            for state in states:
                xy = np.array([(record_scalar(s, "phi", k), z) for st, _, _, z, s, k in points if st == state])
                ax.plot(xy[:, 0], xy[:, 1], linestyle="none", marker=state_marker(state), markersize=5,
                        markerfacecolor="none", markeredgecolor="0.55", markeredgewidth=0.7, zorder=2,
                        gid=f"phi:{state}")
            extra.append(Line2D([], [], linestyle="none", marker="o", markersize=5, markerfacecolor="none",
                                markeredgecolor="0.55", label=r"at $\phi$ (all discs)"))
        lo, hi = ax.get_ylim()
        ax.set_ylim(min(lo, 2.9), max(hi, 4.1))
        state_legend(ax, states, mus, extra=extra)
    return fig


def fig_rattlers_vs_z(systems: Any, ax: Any = None) -> Figure:
    """Rattler fraction :math:`\\eta_r` against mean coordination number (the paper's Fig. 9).

    Parameters
    ----------
    systems : sequence of system records
        Each with ``z_mean``, ``rattler_fraction`` (in [0, 1]), ``mu`` and the initial state.
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Gids ``"data:<state>:<mu>"``, ``"trend:<state>"``.
    """
    def eta(s: Any, k: int) -> float:
        value = record_scalar(s, "rattler_fraction", k)
        if not 0 <= value <= 1:
            raise ValueError(f"system {k} has rattler_fraction = {value!r} outside [0, 1]")
        return value

    with style():
        fig, ax, _, states, mus = _scalar_figure(systems, "z_mean", "rattler_fraction",
                                                 r"mean coordination number $\bar z$",
                                                 r"rattler fraction $\eta_r$", ax, y_of=eta)
        lo, hi = ax.get_ylim()
        ax.set_ylim(max(lo, 0.0) if lo > 0 else 0.0, hi)
        state_legend(ax, states, mus)
    return fig


def fig_euler(systems: Any, z_key: str = "z_mean", ax: Any = None) -> Figure:
    """Mean cell order against mean coordination number with Euler's :math:`\\bar e = 2\\bar z/(\\bar z - 2)`
    (the paper's Fig. 12).

    On the torus the relation is exact (V - E + F = 0) for a connected network that spans the box; the line is drawn
    over the plotted range of z (black, ``"euler"``).

    Parameters
    ----------
    systems : sequence of system records
        Each with ``e_mean``, ``z_key`` (> 2), ``mu`` and the initial state.
    z_key : str
        Which coordination number: ``"z_mean"`` (non-rattlers) or ``"z_mean_network"`` (the tessellated network;
        they differ only when there are islands).
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Gids ``"data:<state>:<mu>"``, ``"trend:<state>"``, ``"euler"``.
    """
    def z_of(s: Any, k: int) -> float:
        z = record_scalar(s, z_key, k)
        if z <= 2:
            raise ValueError(f"system {k} has {z_key} = {z!r}: Euler's relation needs z > 2")
        return z

    with style():
        fig, ax, points, states, mus = _scalar_figure(systems, z_key, "e_mean",
                                                      r"mean coordination number $\bar z$",
                                                      r"mean cell order $\bar e$", ax, x_of=z_of)
        zs = np.array([p[2] for p in points])
        span = max(zs.max() - zs.min(), 0.2)
        grid = np.linspace(max(zs.min() - 0.1 * span, 2.05), zs.max() + 0.1 * span, 200)
        (line,) = ax.plot(grid, 2 * grid / (grid - 2), color=PALETTE["black"], linewidth=1.0, zorder=1, gid="euler",
                          label=r"$2\bar z/(\bar z - 2)$")
        state_legend(ax, states, mus, extra=[line])
    return fig
