"""The one style of the article's figures, and how a figure is made.

The rcParams (:data:`STYLE`, applied by :func:`style`), the Okabe-Ito palette (:data:`PALETTE`), the fixed colour of
each friction coefficient (:data:`MU_COLOURS`, :func:`mu_colour`), marker and line style of each initial state
(:data:`STATE_MARKERS`, :data:`STATE_LINESTYLES`, :func:`state_marker`), the colours of the pictures (discs, rattlers,
forces, quadrons and their diagonals), the printed size (:data:`PRINT_WIDTH`, :data:`PRINT_SCALE`,
:data:`PICTURE_DPI`), and the helpers that create a figure on an Agg canvas (:func:`new_figure`, :func:`new_axes`,
:func:`panel_grid`, :func:`figure_legend`). It draws no figure of the paper: only :func:`fig_message`, the stand-in
of a figure whose data are not there yet.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from typing import Any

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["STYLE", "PALETTE", "PRINT_WIDTH", "PRINT_SCALE", "PICTURE_DPI", "MU_COLOURS", "STATE_MARKERS",
           "EXTRA_MARKERS", "STATE_LINESTYLES", "DISC_FACE", "DISC_EDGE", "RATTLER_FACE", "RATTLER_EDGE",
           "FORCE_COLOUR", "QUADRON_FACE", "R_COLOUR", "BIG_R_COLOUR", "style", "mu_colour", "state_marker",
           "new_figure", "new_axes", "panel_grid", "check_ncols", "figure_legend", "fig_message"]

# ----------------------------------------------------------------------------------------------------------- style

#: Okabe & Ito (2008) colour-blind-safe palette (yellow left out: too pale on white).
PALETTE = {
    "blue": "#0072B2",
    "sky": "#56B4E9",
    "green": "#009E73",
    "orange": "#E69F00",
    "vermillion": "#D55E00",
    "purple": "#CC79A7",
    "black": "#000000",
}

#: One colour per friction coefficient of the paper, from low friction (blue) to high (vermillion).
MU_COLOURS = {
    0.01: PALETTE["blue"],
    0.1: PALETTE["sky"],
    0.2: PALETTE["green"],
    0.5: PALETTE["orange"],
    10.0: PALETTE["vermillion"],
}

#: One marker per initial state (loose, intermediate, dense).
STATE_MARKERS = {"LIS": "o", "IIS": "s", "DIS": "^"}
EXTRA_MARKERS = ("D", "v", "P", "X", "<", ">")


#: rcParams of every figure of the article (applied by :func:`style`).
STYLE: dict[str, Any] = {
    "font.family": "serif",
    "font.serif": ["DejaVu Serif", "Bitstream Vera Serif", "Computer Modern Roman", "Times New Roman", "serif"],
    "mathtext.fontset": "dejavuserif",
    "font.size": 10.0,
    "axes.labelsize": 11.0,
    "axes.titlesize": 11.0,
    "xtick.labelsize": 9.0,
    "ytick.labelsize": 9.0,
    "legend.fontsize": 9.0,
    "legend.frameon": False,
    "axes.linewidth": 0.8,
    "lines.linewidth": 1.2,
    "lines.markersize": 6.0,
    "xtick.direction": "in",
    "ytick.direction": "in",
    "xtick.top": True,
    "ytick.right": True,
    "axes.prop_cycle": matplotlib.cycler(color=list(PALETTE.values())),
    "figure.dpi": 100.0,
    "savefig.dpi": 200.0,
    "savefig.bbox": "tight",
}

DISC_FACE = "#d9d9d9"
DISC_EDGE = "#7f7f7f"
RATTLER_FACE = PALETTE["orange"]
RATTLER_EDGE = "#8a5a00"
FORCE_COLOUR = "#111111"


@contextlib.contextmanager
def style() -> Iterator[None]:
    """Context in which :data:`STYLE` is in force (``matplotlib.rc_context``); every figure function uses it.

    Fonts and sizes are read when artists are created, so create a figure inside the context to get the style.
    """
    with matplotlib.rc_context(STYLE):
        yield


def mu_colour(mu: float) -> str:
    """Colour of friction coefficient ``mu``: the paper's five values have fixed colours (:data:`MU_COLOURS`);
    any other value gets a shade of the cividis map on a log scale between 1e-3 and 1e2.

    Parameters
    ----------
    mu : float
        Friction coefficient; a value outside [1e-3, 1e2] gets the colour of the nearer end.

    Returns
    -------
    str
        A hex colour, ``"#rrggbb"``.
    """
    mu = float(mu)
    for known, colour in MU_COLOURS.items():
        if math.isclose(mu, known, rel_tol=1e-9, abs_tol=1e-12):
            return colour
    t = (math.log10(max(mu, 1e-3)) + 3.0) / 5.0
    return matplotlib.colors.to_hex(matplotlib.colormaps["cividis"](min(max(t, 0.0), 1.0)))


def state_marker(state: str) -> str:
    """Marker of initial state ``state`` (:data:`STATE_MARKERS`); other labels get a stable extra marker.

    Parameters
    ----------
    state : str
        ``"LIS"``, ``"IIS"``, ``"DIS"`` or any other label (then one of :data:`EXTRA_MARKERS`, chosen by the sum
        of its characters' code points).

    Returns
    -------
    str
        A matplotlib marker.
    """
    if state in STATE_MARKERS:
        return STATE_MARKERS[state]
    return EXTRA_MARKERS[sum(map(ord, str(state))) % len(EXTRA_MARKERS)]


#: Width a printed figure may take (inches): the PDF's text column is 6.8 in (US letter, the 0.85 in margins of
#: :func:`quadrons.book.pdf_config`); 6.5 in leaves room. A figure wider than the column is scaled down to it, and
#: its fonts with it: the multi-panel figures are sized to fit, so that no text of a figure prints below 7 pt
#: (tested on the book's figures).
PRINT_WIDTH = 6.5
#: The PDF prints every figure at this fraction of its size (quadrons.book.pdf_config hands the scale to Sphinx's
#: ``\\sphinxincludegraphics``), which must keep it inside :data:`PRINT_WIDTH`. With the style's smallest font, 9 pt,
#: and no text set below 8.5 pt in a figure, nothing prints below 7 pt.
PRINT_SCALE = 0.85


#: Pixels per inch of the pictures (packings, quadron windows, free-cell constructions): drawn smaller than the
#: plots, so that the PDF prints two to a page, with more pixels per inch, so that the HTML, which shows a
#: figure at its pixel size, shows them as large as before (about 600 pixels across).
PICTURE_DPI = 130.0


def new_figure(figsize: tuple[float, float], layout: str | None = None, dpi: float | None = None) -> Figure:
    """A new Figure on its own Agg canvas (no ``pyplot`` state): ``figsize`` in inches, optional layout and dpi.

    Parameters
    ----------
    figsize : (float, float)
        Width and height, inches.
    layout : str, optional
        matplotlib's layout engine (``"constrained"``, ...); default none.
    dpi : float, optional
        Default the rcParams' ``figure.dpi``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=figsize, layout=layout, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


#: Line style of each initial state in the distribution figures (with its marker).
STATE_LINESTYLES = {"LIS": "-", "IIS": ":", "DIS": "--"}

QUADRON_FACE = "#cfe0ee"
R_COLOUR = PALETTE["vermillion"]
BIG_R_COLOUR = PALETTE["blue"]


def new_axes(ax: Any, figsize: tuple[float, float] = (5.6, 3.9)) -> tuple[Figure, Any]:
    """``ax`` and its figure, or a new constrained-layout figure of ``figsize`` inches with one axes.

    Parameters
    ----------
    ax : matplotlib.axes.Axes or None
        Axes to draw into; None: a new figure.
    figsize : (float, float)
        Width and height of a new figure, inches (ignored with ``ax``).

    Returns
    -------
    fig : matplotlib.figure.Figure
    ax : matplotlib.axes.Axes
    """
    if ax is None:
        fig = new_figure(figsize, layout="constrained")
        return fig, fig.add_subplot()
    return ax.figure, ax


def check_ncols(ncols: Any, n_panels: int) -> int:
    """Panels per row: a positive integer, at most ``n_panels``; ValueError otherwise.

    Parameters
    ----------
    ncols : int
        Panels per row asked for (an int or numpy integer >= 1; a bool is refused).
    n_panels : int
        Panels of the figure.

    Returns
    -------
    int
        ``min(ncols, n_panels)``.
    """
    if isinstance(ncols, bool) or not isinstance(ncols, (int, np.integer)) or ncols < 1:
        raise ValueError(f"ncols must be a positive integer; got {ncols!r}")
    return min(int(ncols), n_panels)


def panel_grid(n: int, ncols: int, width: float, height: float, extra_width: float = 0.0,
               extra_height: float = 0.0) -> tuple[Figure, list]:
    """A constrained-layout figure with ``n`` panels, ``ncols`` per row (unused cells of the grid switched off).

    Parameters
    ----------
    n : int
        Panels (>= 1).
    ncols : int
        Panels per row (>= 1; :func:`check_ncols`).
    width, height : float
        Size of one panel, inches.
    extra_width, extra_height : float
        Inches added to the figure's width and height (a legend, a title).

    Returns
    -------
    fig : matplotlib.figure.Figure
        Of ``width ncols + extra_width`` by ``height nrows + extra_height`` inches, ``nrows = ceil(n / ncols)``.
    axes : list of matplotlib.axes.Axes
        The ``n`` panels, row by row.
    """
    nrows = -(-n // ncols)
    fig = new_figure((width * ncols + extra_width, height * nrows + extra_height), layout="constrained")
    grid = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax in grid[n:]:
        ax.set_axis_off()
    return fig, list(grid[:n])


def figure_legend(fig: Figure, ax: Any, where: str = "right") -> None:
    """Move ``ax``'s legend to the right of the whole figure (``where="right"``) or below it (``"bottom"``, in up
    to four columns: a row of panels then fits the printed page, :data:`PRINT_WIDTH`).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure that gets the legend.
    ax : matplotlib.axes.Axes
        Axes that has a legend (it is removed from them).
    where : {"right", "bottom"}
        Where the legend goes; any value but ``"bottom"`` puts it on the right.
    """
    legend = ax.get_legend()
    handles = list(legend.legend_handles)
    labels = [t.get_text() for t in legend.get_texts()]
    legend.remove()
    if where == "bottom":
        fig.legend(handles=handles, labels=labels, loc="outside lower center", frameon=False, handletextpad=0.4,
                   ncols=min(4, max(1, len(handles))))
    else:
        fig.legend(handles=handles, labels=labels, loc="outside right center", frameon=False, handletextpad=0.4)


def fig_message(text: str, size: tuple[float, float] = (5.6, 1.6)) -> Figure:
    """A figure that only says ``text`` (gid ``"message"``): what a chapter shows where its data are not there yet,
    so that the book's figure references still resolve.

    Parameters
    ----------
    text : str
        The message, centred, wrapped.
    size : (float, float)
        Width and height, inches.

    Returns
    -------
    matplotlib.figure.Figure
    """
    with style():
        fig = new_figure(size)
        ax = fig.add_axes([0, 0, 1, 1])
        ax.set_axis_off()
        ax.text(0.5, 0.5, str(text), ha="center", va="center", wrap=True, color="0.3", gid="message")
    return fig
