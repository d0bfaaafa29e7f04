"""The uniform measure tested (beyond the paper: its Section VI made quantitative,
:mod:`quadrons.uniform_measure`): divergences of the DEM's distributions from the free cell model's
(:func:`fig_divergences`) and the mean cell shape at equal volume, DEM against FCM (:func:`fig_equal_volume`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import matplotlib.ticker
import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ._common import state_legend, table_rows
from .style import check_ncols, mu_colour, new_figure, panel_grid, style

__all__ = ["fig_divergences", "fig_equal_volume"]

# ------------------------------------------------------------------------------ beyond the paper: uniform measure


_VARIABLE_LABELS = {"v": r"quadron volume $v$", "aspect_ratio": "cell aspect ratio"}


def _div_row(row: Mapping[str, Any], k: int) -> tuple[int, float, str, float, float, float, float]:
    for key in ("e", "mu"):
        if row.get(key) is None:
            raise ValueError(f"table row {k} has no {key!r}")
    e, mu = row["e"], float(row["mu"])
    if isinstance(e, bool) or int(e) != e or int(e) < 3:
        raise ValueError(f"table row {k}: e must be a cell order (integer >= 3); got {e!r}")
    variable = str(row.get("variable", "v"))
    d = row.get("divergence")
    values = {}
    for key in ("js", "ci_low", "ci_high", "null_q95"):
        value = getattr(d, key, None) if d is not None else row.get(key)
        try:
            values[key] = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"table row {k} has no numeric {key!r} (give it, or a 'divergence')") from None
        if not (math.isfinite(values[key]) and values[key] >= 0):
            raise ValueError(f"table row {k}: {key} must be finite and >= 0; got {value!r}")
    return int(e), mu, variable, values["js"], values["ci_low"], values["ci_high"], values["null_q95"]


def fig_divergences(table: Any, size: float = 2.6) -> Figure:
    """Jensen-Shannon divergence of the DEM's distributions from the free cell model's, per order and friction
    (beyond the paper: its Section VI made quantitative, :mod:`quadrons.uniform_measure`).

    One panel per variable (quadron volume, cell aspect ratio, ...), in order of first appearance. At each order
    e the points of the friction coefficients sit side by side (colour: friction), with the bootstrap 95% interval
    as an error bar and, as a grey bar, the noise null: the 95th percentile of the divergence between two
    resamples of the DEM sample itself. A point well above its grey bar is a difference sampling cannot explain.
    Logarithmic y axis when every value is positive.

    Parameters
    ----------
    table : sequence of mappings or DataFrame
        One row per (variable, e, mu): ``e``, ``mu``, ``variable`` (default ``"v"``; ``"v"`` and
        ``"aspect_ratio"`` get readable titles), and either ``divergence`` (a
        :class:`quadrons.uniform_measure.Divergence`) or ``js``, ``ci_low``, ``ci_high``, ``null_q95`` (bits).
    size : float
        Width in inches of each panel.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per variable; gids ``"js:<variable>:<mu>"`` (x = e shifted by the friction's offset, y = js),
        ``"ci:<variable>:<mu>"`` (error bars), ``"null:<variable>:<mu>"`` (y = null_q95, same x).

    Raises
    ------
    ValueError
        An empty table, or a row without e, mu or the four numbers.
    """
    rows = table_rows(table)
    if not rows:
        raise ValueError("table is empty: no divergence to plot")
    parsed = [_div_row(row, k) for k, row in enumerate(rows)]
    variables = list(dict.fromkeys(p[2] for p in parsed))
    mus = sorted({p[1] for p in parsed})
    offset = {mu: (i - (len(mus) - 1) / 2) * (0.6 / max(len(mus), 1)) for i, mu in enumerate(mus)}
    positive = all(p[3] > 0 and p[6] > 0 for p in parsed)  # the estimates and nulls (an interval may reach 0)
    with style():
        fig = new_figure((size * len(variables) + 1.3, 3.6), layout="constrained")
        axes = fig.subplots(1, len(variables), squeeze=False)[0]
        for ax, var in zip(axes, variables):
            for mu in mus:
                sel = sorted((p for p in parsed if p[2] == var and p[1] == mu), key=lambda p: p[0])
                if not sel:
                    continue
                arr = np.array([[p[0], p[3], p[4], p[5], p[6]] for p in sel])
                x = arr[:, 0] + offset[mu]
                colour = mu_colour(mu)
                low = np.minimum(arr[:, 2], arr[:, 1])
                if positive:  # on a log axis an interval reaching 0 is drawn down to a tenth of the estimate
                    low = np.maximum(low, 0.1 * arr[:, 1])
                ax.errorbar(x, arr[:, 1], yerr=[arr[:, 1] - low,
                                                np.maximum(arr[:, 3], arr[:, 1]) - arr[:, 1]],
                            fmt="none", ecolor=colour, elinewidth=0.9, capsize=2, gid=f"ci:{var}:{mu:g}")
                ax.plot(x, arr[:, 4], linestyle="none", marker="_", markersize=9, markeredgewidth=2.0,
                        color="0.6", zorder=2, gid=f"null:{var}:{mu:g}")
                ax.plot(x, arr[:, 1], linestyle="none", marker="o", markersize=5, markerfacecolor=colour,
                        markeredgecolor="0.15", markeredgewidth=0.5, zorder=3, gid=f"js:{var}:{mu:g}")
            if positive:
                ax.set_yscale("log")
            ax.set_title(_VARIABLE_LABELS.get(var, var))
            ax.set_xlabel("cell order $e$")
            ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
        axes[0].set_ylabel("JS divergence, DEM vs FCM (bits)")
        null = Line2D([], [], linestyle="none", marker="_", markersize=9, markeredgewidth=2.0, color="0.6",
                      label="noise null (95%)")
        state_legend(axes[-1], [], mus, extra=[null])
    return fig


def fig_equal_volume(tests: Any, ncols: int = 3, size: float = 2.1) -> Figure:
    """At equal cell volume, the mean cell shape of the DEM against the free cell model's, per order (beyond the
    paper; :func:`quadrons.uniform_measure.equal_volume_test`).

    One panel per cell order. The cells of order e of the DEM at one friction are split into volume bins at the
    quantiles of their volumes; x is the bin's quantile midpoint (bin b of m at (b + 1/2)/m), y the mean aspect
    ratio of the DEM's cells in the bin (solid, filled markers) and of the FCM's cells in the same volume bin
    (dashed, open markers), one colour per friction. The legend gives each test's p-value of the null "at equal
    volume, cells occur with their geometric (FCM) frequencies".

    Parameters
    ----------
    tests : sequence of mappings or DataFrame
        One row per (e, mu): ``e``, ``mu`` and ``test``, an :class:`~quadrons.uniform_measure.EqualVolumeTest` (or
        a mapping with ``dem_shape_by_volume``, ``fcm_shape_by_volume`` (arrays of one length) and ``p_value``).
    ncols : int
        Panels per row.
    size : float
        Width in inches of each panel.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per order (row by row), titled ``"e = <e>"``; gids ``"dem:<e>:<mu>"``, ``"fcm:<e>:<mu>"`` (Line2D over the
        volume bins).

    Raises
    ------
    ValueError
        An empty table, or a row without e, mu or a usable test.
    """
    rows = table_rows(tests)
    if not rows:
        raise ValueError("tests is empty: no equal-volume test to plot")
    parsed = []
    for k, row in enumerate(rows):
        if row.get("e") is None or row.get("mu") is None or row.get("test") is None:
            raise ValueError(f"tests row {k} must have 'e', 'mu' and 'test'")
        e, test = row["e"], row["test"]
        if isinstance(e, bool) or int(e) != e or int(e) < 3:
            raise ValueError(f"tests row {k}: e must be a cell order (integer >= 3); got {e!r}")

        def get(name: str) -> Any:
            value = test.get(name) if isinstance(test, Mapping) else getattr(test, name, None)
            if value is None:
                raise ValueError(f"tests row {k}: the test has no {name!r} (an EqualVolumeTest)")
            return value

        dem = np.asarray(get("dem_shape_by_volume"), dtype=float)
        fcm = np.asarray(get("fcm_shape_by_volume"), dtype=float)
        if dem.ndim != 1 or dem.shape != fcm.shape or dem.size == 0:
            raise ValueError(f"tests row {k}: dem_shape_by_volume and fcm_shape_by_volume must be 1-D, one length")
        parsed.append((int(e), float(row["mu"]), dem, fcm, float(get("p_value"))))
    orders = sorted({p[0] for p in parsed})
    ncols = check_ncols(ncols, len(orders))
    with style():
        fig, axes = panel_grid(len(orders), ncols, size, size * 0.9 + 0.35)
        for ax, e in zip(axes, orders):
            handles = []
            for _, mu, dem, fcm, p in sorted((p for p in parsed if p[0] == e), key=lambda p: p[1]):
                x = (np.arange(dem.size) + 0.5) / dem.size
                colour = mu_colour(mu)
                (line,) = ax.plot(x, dem, color=colour, marker="o", markersize=4, linewidth=1.2,
                                  gid=f"dem:{e}:{mu:g}", label=f"$\\mu = {mu:g}$: $p = {p:.2g}$")
                ax.plot(x, fcm, color=colour, linestyle="--", marker="o", markersize=4, markerfacecolor="white",
                        linewidth=1.0, gid=f"fcm:{e}:{mu:g}")
                handles.append(line)
            ax.set_title(f"$e = {e}$")
            ax.set_xlabel("volume quantile (DEM)")
            ax.set_xlim(0, 1)
            ax.legend(handles=handles, loc="best", fontsize=8.5, handlelength=1.2)
        for ax in axes[::ncols]:
            ax.set_ylabel("mean aspect ratio")
        fig.legend(handles=[Line2D([], [], color="0.3", marker="o", markersize=4, label="DEM"),
                            Line2D([], [], color="0.3", linestyle="--", marker="o", markersize=4,
                                   markerfacecolor="white", label="FCM, same volume bin")],
                   loc="outside lower center", ncol=2, frameon=False)
    return fig
