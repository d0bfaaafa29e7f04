"""Helpers shared by the plots of :mod:`quadrons.figures`: reading their tables and system records, and
drawing one curve or point per record (marker by initial state, colour by friction) with its legend.

Draws no figure itself. The system records are read through :mod:`quadrons.structure`
(:func:`~quadrons.structure.system_list`, :func:`~quadrons.structure.record_scalar`, ...); the tables of rows (a
DataFrame or a list of dicts) through :func:`table_rows` and :func:`finite_field`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.lines import Line2D

from quadrons.assemblies import INITIAL_STATES
from quadrons.structure import record_mu, record_state, system_list

from .style import STATE_LINESTYLES, STATE_MARKERS, mu_colour, state_marker

__all__ = ["table_rows", "finite_field", "state_key", "tagged_systems", "curve_kwargs", "state_legend",
           "states_and_mus", "check_n_boot", "state_points", "check_orders"]

# ================================================================================ Sections II and IV: structure
#
# The structure figures read *system records*: one per assembly, a :class:`quadrons.structure.SystemStructure` or any
# mapping with the same names (see that module's table). Scalars (z_mean, phi, phi_prime, rattler_fraction, e_mean,
# v_mean, ...) are looked up on the record itself, then in its ``summary``; arrays are ``v``, ``u``, ``cell_order``,
# ``cell`` (per quadron) and ``order``, ``aspect_ratio`` (per cell). Every record is one curve or one point: pool the
# seeds of an assembly first (:func:`quadrons.structure.pool_seeds`) to get one curve per assembly.


def table_rows(table: Any) -> list[Mapping[str, Any]]:
    """The rows of a table (a DataFrame or a sequence of mappings) as a list of mappings; a single dict is refused."""
    if hasattr(table, "to_dict") and hasattr(table, "columns"):  # a pandas DataFrame
        return list(table.to_dict("records"))
    if isinstance(table, Mapping):
        raise ValueError("table must be a list of rows (dicts) or a DataFrame, not a single dict")
    return [dict(row) for row in table]


def finite_field(row: Mapping[str, Any], key: str, k: int) -> float:
    """``row[key]`` as a finite float; ValueError naming table row ``k`` if it is absent, None or not finite."""
    if key not in row or row[key] is None:
        raise ValueError(f"table row {k} has no {key!r}")
    value = float(row[key])
    if not math.isfinite(value):
        raise ValueError(f"table row {k} has non-finite {key} = {value!r}")
    return value


def state_key(state: str) -> tuple[int, str]:
    """Sort key of an initial state: LIS, IIS, DIS first (:data:`STATE_MARKERS` order), other labels after."""
    known = list(STATE_MARKERS)
    return (known.index(state) if state in known else 99, state)


def tagged_systems(systems: Any, states: Sequence[str] | None) -> list[tuple[int, Any, str, float]]:
    """(index, record, state, mu) of the records whose initial state is in ``states`` (None: all)."""
    rows = system_list(systems)
    out = [(k, s, record_state(s, k), record_mu(s, k)) for k, s in enumerate(rows)]
    if states is not None:
        if isinstance(states, str):
            raise ValueError(f"states must be a sequence of names, e.g. ('LIS', 'DIS'); got {states!r}")
        wanted = set(states)
        out = [t for t in out if t[2] in wanted]
        if not out:
            raise ValueError(f"no system has an initial state in {tuple(states)}")
    return out


def curve_kwargs(state: str, mu: float, **extra: Any) -> dict[str, Any]:
    """``Axes.plot`` keywords of a record's curve: colour by ``mu``, line style and marker by ``state``; ``extra``
    overrides."""
    kw = dict(color=mu_colour(mu), linestyle=STATE_LINESTYLES.get(state, "-."), marker=state_marker(state),
              markersize=4.0, markerfacecolor=mu_colour(mu), markeredgecolor="0.15", markeredgewidth=0.4,
              linewidth=1.1)
    kw.update(extra)
    return kw


def state_legend(ax: Any, states: Sequence[str], mus: Sequence[float], extra: Sequence[Any] = (),
                 lines: bool = False, loc: str = "outside") -> None:
    """Legend of initial states (marker, and line style if ``lines``), friction colours and ``extra`` handles."""
    handles = [Line2D([], [], linestyle=STATE_LINESTYLES.get(s, "-.") if lines else "none", color="0.35",
                      marker=state_marker(s), markersize=6 if not lines else 4.5, markerfacecolor="0.8",
                      markeredgecolor="0.15", markeredgewidth=0.6,
                      label=f"{s} ($\\phi_0 = {INITIAL_STATES[s]:.2f}$)" if s in INITIAL_STATES else s)
               for s in states]
    handles += [Line2D([], [], linestyle="-" if lines else "none", color=mu_colour(mu), marker="o" if not lines
                       else None, markersize=6, markerfacecolor=mu_colour(mu), markeredgecolor="0.15",
                       markeredgewidth=0.6, label=f"$\\mu = {mu:g}$") for mu in mus]
    handles += list(extra)
    if loc == "outside":
        ax.legend(handles=handles, loc="center left", bbox_to_anchor=(1.02, 0.5), borderaxespad=0.0,
                  handletextpad=0.4)
    else:
        ax.legend(handles=handles, loc=loc, handletextpad=0.4)


def states_and_mus(tagged: Sequence[tuple[int, Any, str, float]]) -> tuple[list[str], list[float]]:
    """The initial states (in :func:`state_key` order) and friction coefficients (ascending) of ``tagged``."""
    return sorted({t[2] for t in tagged}, key=state_key), sorted({t[3] for t in tagged})


def check_n_boot(n_boot: Any) -> int:
    """Bootstrap resamples: 0 (no error bars) or an integer >= 2; ValueError otherwise."""
    if isinstance(n_boot, bool) or int(n_boot) != n_boot or n_boot < 0 or n_boot == 1:
        raise ValueError(f"n_boot must be 0 (no error bars) or an integer >= 2; got {n_boot!r}")
    return int(n_boot)


def state_points(ax: Any, points: Sequence[tuple[str, float, float, float]], states: Sequence[str]) -> None:
    """Markers at (x, y) for (state, mu, x, y) points: marker by state, colour by mu, and a grey line per state
    through the means over seeds in order of mu. Artists ``"data:<state>:<mu>"`` and ``"trend:<state>"``."""
    for state in states:
        by_mu: dict[float, list] = {}
        for st, mu, x, y in points:
            if st == state:
                by_mu.setdefault(mu, []).append((x, y))
        if len(by_mu) > 1:
            trend = np.array([np.mean(by_mu[mu], axis=0) for mu in sorted(by_mu)])
            ax.plot(trend[:, 0], trend[:, 1], color="0.6", linewidth=0.8, zorder=2, gid=f"trend:{state}")
        for mu in sorted(by_mu):
            xy = np.array(by_mu[mu])
            ax.plot(xy[:, 0], xy[:, 1], linestyle="none", marker=state_marker(state), markersize=7,
                    markerfacecolor=mu_colour(mu), markeredgecolor="0.15", markeredgewidth=0.6, zorder=3,
                    gid=f"data:{state}:{mu:g}")


def check_orders(orders: Any) -> list[int]:
    """Cell orders of the panels: one integer or distinct integers >= 3, as a list; ValueError otherwise."""
    if isinstance(orders, (int, np.integer)):
        orders = [orders]
    try:
        out = [int(e) for e in orders]
    except (TypeError, ValueError):
        raise ValueError(f"orders must be cell orders (integers >= 3); got {orders!r}") from None
    if not out:
        raise ValueError("orders is empty: no panel to draw")
    if any(e < 3 or e != o for e, o in zip(out, orders)):
        raise ValueError(f"orders must be integers >= 3; got {list(orders)!r}")
    if len(set(out)) != len(out):
        raise ValueError(f"orders must not repeat; got {out}")
    return out
