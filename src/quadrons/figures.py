"""The article's figures: one function per figure, one shared style.

Every function builds a :class:`matplotlib.figure.Figure` directly (Agg canvas, no ``pyplot`` state machine, so nothing
leaks between calls or into a caller's open figures) and returns it. The caller shows it (in Jupyter a returned Figure
displays itself once the inline backend is active), saves it (``fig.savefig(...)``) or glues it into the book.

Style (:data:`STYLE`, :func:`style`): serif text, sizes readable at column width, the Okabe-Ito colour-blind-safe
palette. Across all figures the initial state has a fixed marker (LIS circle, IIS square, DIS triangle:
:data:`STATE_MARKERS`) and each friction coefficient a fixed colour (:data:`MU_COLOURS`, :func:`mu_colour`).

Paper figures reproduced here (Matsushima & Blumenfeld, PRE 95, 032905, Section III "Numerical experiments"):

- Fig. 2, mean coordination number against packing fraction: :func:`fig_z_vs_phi`;
- Figs. 3-5, pictures of assemblies (discs, force-carrying contacts, rattlers): :func:`fig_assembly`,
  and the three side by side: :func:`fig_assemblies`;
- Fig. 1, quadrons in a window of a real packing: :func:`fig_quadrons`;
- Section IV A: P(v) (Fig. 6) :func:`fig_pv`; mean quadron volume against z (Fig. 7) :func:`fig_vmean_vs_z`;
  z against the rattler-free packing fraction (Fig. 8) :func:`fig_z_vs_phi_prime`; rattler fraction against z
  (Fig. 9) :func:`fig_rattlers_vs_z`; the collapsed P(u) with its fit (Fig. 10) :func:`fig_pu`;
- Section IV B: Q(e) (Fig. 11) :func:`fig_qe`; Euler's relation (Fig. 12) :func:`fig_euler`; the collapse of
  e_mean e Q(e) with the truncated Gaussian (Fig. 13) :func:`fig_qe_collapse`, and beyond the paper the
  width sigma_r of each assembly's own collapse against z :func:`fig_sigma_r_z`;
- Section IV C: P(v|e) (Figs. 14, 15) :func:`fig_conditional_pdfs`; mean v by order with the regular-polygon bound
  (Fig. 16) :func:`fig_vmean_by_order`; gamma(e) (Fig. 17) :func:`fig_gamma`;
- beyond the paper: each collapse's spread against its sampling noise :func:`fig_collapse_metrics`; mean cell aspect
  ratio against gamma(e) :func:`fig_shape_gamma`;
- Section V, the free cell model: the construction of a cell (Fig. 18) :func:`fig_fcm_construction`; examples of
  cells (Fig. 19) :func:`fig_fcm_examples`; P(v|e) of the FCM against the DEM (Fig. 20) :func:`fig_fcm_vs_dem`; the
  FCM's prediction of the mean quadron volume against z (Fig. 21) :func:`fig_vbar_prediction` (its gamma(e) joins
  Fig. 17 through ``fig_gamma(extra_curves=...)``);
- Section VI made quantitative: divergences of the DEM's distributions from the FCM's :func:`fig_divergences`;
  mean cell shape at equal volume, DEM against FCM :func:`fig_equal_volume`.

The structure figures (Sections II and IV) read *system records*: :class:`quadrons.structure.SystemStructure`
objects or mappings with the same names (scalars such as ``z_mean`` on the record or in its ``summary``; arrays
``v``, ``u``, ``cell_order``, ``cell``, ``order``, ``aspect_ratio``), one point or one curve per record. Pool the seeds
of an assembly first (:func:`quadrons.structure.pool_seeds`) for one curve per assembly. Figures only plot and
compute the histograms they draw; fits and collapse metrics are passed in.

Lengths are in the packing's units (median diameter D0 = 1); forces in units of kn = 1 (only their ratio to the mean
force enters a picture).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import matplotlib
import matplotlib.ticker
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon, Rectangle

from quadrons.assemblies import INITIAL_STATES, PAPER_MU001, PAPER_STATES  # the paper's states and printed values
from quadrons.assemblies import state_name as initial_state_name
from quadrons.packing import Packing, lattice_images, minimum_image_vectors

__all__ = [
    "STYLE",
    "PALETTE",
    "PRINT_WIDTH",
    "PRINT_SCALE",
    "MU_COLOURS",
    "STATE_MARKERS",
    "PAPER_MU001",
    "style",
    "mu_colour",
    "state_marker",
    "initial_state_name",
    "fig_z_vs_phi",
    "fig_assembly",
    "fig_assemblies",
    "STATE_LINESTYLES",
    "PAPER_STATES",
    "fig_quadrons",
    "fig_pv",
    "fig_vmean_vs_z",
    "fig_z_vs_phi_prime",
    "fig_rattlers_vs_z",
    "fig_pu",
    "fig_qe",
    "fig_euler",
    "fig_qe_collapse",
    "fig_sigma_r_z",
    "fig_conditional_pdfs",
    "fig_vmean_by_order",
    "fig_gamma",
    "fig_collapse_metrics",
    "fig_shape_gamma",
    "fig_fcm_construction",
    "fig_fcm_examples",
    "fig_fcm_vs_dem",
    "fig_vbar_prediction",
    "fig_divergences",
    "fig_equal_volume",
]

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
_EXTRA_MARKERS = ("D", "v", "P", "X", "<", ">")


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

_DISC_FACE = "#d9d9d9"
_DISC_EDGE = "#7f7f7f"
_RATTLER_FACE = PALETTE["orange"]
_RATTLER_EDGE = "#8a5a00"
_FORCE_COLOUR = "#111111"


@contextlib.contextmanager
def style() -> Iterator[None]:
    """Context in which :data:`STYLE` is in force (``matplotlib.rc_context``); every figure function uses it.

    Fonts and sizes are read when artists are created, so create a figure inside the context to get the style.
    """
    with matplotlib.rc_context(STYLE):
        yield


def mu_colour(mu: float) -> str:
    """Colour of friction coefficient ``mu``: the paper's five values have fixed colours (:data:`MU_COLOURS`);
    any other value gets a shade of the cividis map on a log scale between 1e-3 and 1e2."""
    mu = float(mu)
    for known, colour in MU_COLOURS.items():
        if math.isclose(mu, known, rel_tol=1e-9, abs_tol=1e-12):
            return colour
    t = (math.log10(max(mu, 1e-3)) + 3.0) / 5.0
    return matplotlib.colors.to_hex(matplotlib.colormaps["cividis"](min(max(t, 0.0), 1.0)))


def state_marker(state: str) -> str:
    """Marker of initial state ``state`` (:data:`STATE_MARKERS`); other labels get a stable extra marker."""
    if state in STATE_MARKERS:
        return STATE_MARKERS[state]
    return _EXTRA_MARKERS[sum(map(ord, str(state))) % len(_EXTRA_MARKERS)]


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


def _new_figure(figsize: tuple[float, float], layout: str | None = None, dpi: float | None = None) -> Figure:
    fig = Figure(figsize=figsize, layout=layout, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


# ------------------------------------------------------------------------------------------------ Fig. 2: z vs phi


def _records(table: Any) -> list[Mapping[str, Any]]:
    if hasattr(table, "to_dict") and hasattr(table, "columns"):  # a pandas DataFrame
        return list(table.to_dict("records"))
    if isinstance(table, Mapping):
        raise ValueError("table must be a list of rows (dicts) or a DataFrame, not a single dict")
    return [dict(row) for row in table]


def _finite(row: Mapping[str, Any], key: str, k: int) -> float:
    if key not in row or row[key] is None:
        raise ValueError(f"table row {k} has no {key!r}")
    value = float(row[key])
    if not math.isfinite(value):
        raise ValueError(f"table row {k} has non-finite {key} = {value!r}")
    return value


def fig_message(text: str, size: tuple[float, float] = (5.6, 1.6)) -> Figure:
    """A figure that only says ``text`` (gid ``"message"``): what a chapter shows where its data are not there yet,
    so that the book's figure references still resolve."""
    with style():
        fig = _new_figure(size)
        ax = fig.add_axes([0, 0, 1, 1])
        ax.set_axis_off()
        ax.text(0.5, 0.5, str(text), ha="center", va="center", wrap=True, color="0.3", gid="message")
    return fig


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
    rows = _records(table)
    if not rows:
        raise ValueError("table is empty: no assemblies to plot")
    points: list[tuple[str, float, float, float]] = []  # (state, mu, phi, z)
    for k, row in enumerate(rows):
        if row.get("initial_state") is not None and not (
            isinstance(row["initial_state"], float) and math.isnan(row["initial_state"])
        ):
            state = str(row["initial_state"])
        elif row.get("initial_phi") is not None:
            state = initial_state_name(_finite(row, "initial_phi", k))
        else:
            raise ValueError(f"table row {k} has neither 'initial_state' nor 'initial_phi'")
        mu = _finite(row, "mu", k)
        if mu < 0:
            raise ValueError(f"table row {k} has negative mu = {mu!r}")
        points.append((state, mu, _finite(row, "phi", k), _finite(row, "z_mean", k)))

    known_order = list(STATE_MARKERS)
    states = sorted({p[0] for p in points}, key=lambda s: (known_order.index(s) if s in known_order else 99, s))
    mus = sorted({p[1] for p in points})

    with style():
        if ax is None:
            fig = _new_figure((5.6, 3.9), layout="constrained")
            ax = fig.add_subplot()
        else:
            fig = ax.figure

        for z_bound, text, gid in ((4.0, r"$\bar z = 4$: isostatic, $\mu = 0$", "bound:4"),
                                   (3.0, r"$\bar z = 3$: isostatic, $\mu \to \infty$", "bound:3")):
            ax.axhline(z_bound, color="0.45", linestyle="--", linewidth=0.9, zorder=1, gid=gid)
            # below the line at the left: loose, high-friction packs sit at the left, well above z = 3 and below 4
            ax.annotate(text, xy=(0.01, z_bound), xycoords=("axes fraction", "data"), xytext=(0, -3),
                        textcoords="offset points", va="top", ha="left", fontsize=8.5, color="0.35")

        _state_points(ax, [(st, mu, phi, z) for st, mu, phi, z in points], states)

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


# ------------------------------------------------------------------------------------------- Figs. 3-5: pictures


def _as_array(value: Any, name: str, dtype: Any, shape_tail: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(value)
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != shape_tail:
        want = "(M, " + ", ".join(map(str, shape_tail)) + ")" if shape_tail else "(N,)"
        raise ValueError(f"{name} must have shape {want}; got {arr.shape}")
    return arr.astype(dtype, copy=False)


def _periodic_discs(positions: np.ndarray, radii: np.ndarray, box: np.ndarray, tilt: float = 0.0,
                    periodic: tuple[bool, bool] = (True, True)) -> tuple[np.ndarray, np.ndarray]:
    """Centres and grain indices of the discs and of every periodic image that overlaps the box.

    A disc at x with radius r has an image at x + s L (s in {-1, 0, 1}^2, s != 0) whenever that image reaches into
    [0, Lx] x [0, Ly]; the originals come first, in grain order. In a tilted box the images are x + m a + n b
    (a = (Lx, 0), b = (tilt, Ly)) that reach into the parallelogram (tested in its fractional coordinates). A bounded
    axis has no images.
    """
    if tilt != 0.0:
        return lattice_images(positions, box, tilt, radii)
    centres = [positions]
    index = [np.arange(len(radii))]
    for sx in (-1, 0, 1):
        for sy in (-1, 0, 1):
            if (sx == 0 and sy == 0) or (sx and not periodic[0]) or (sy and not periodic[1]):
                continue
            shifted = positions + np.array([sx * box[0], sy * box[1]])
            inside = ((shifted[:, 0] + radii > 0) & (shifted[:, 0] - radii < box[0])
                      & (shifted[:, 1] + radii > 0) & (shifted[:, 1] - radii < box[1]))
            centres.append(shifted[inside])
            index.append(np.flatnonzero(inside))
    return np.concatenate(centres), np.concatenate(index)


def _clip_segments(p0: np.ndarray, p1: np.ndarray, box: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Liang-Barsky clipping of segments p0 -> p1 to [0, Lx] x [0, Ly]: clipped ends and a keep mask."""
    d = p1 - p0
    t0 = np.zeros(len(p0))
    t1 = np.ones(len(p0))
    keep = np.ones(len(p0), dtype=bool)
    for axis in (0, 1):
        for p, q in ((-d[:, axis], p0[:, axis]), (d[:, axis], box[axis] - p0[:, axis])):
            parallel = p == 0
            keep &= ~(parallel & (q < 0))
            with np.errstate(divide="ignore", invalid="ignore"):
                r = np.where(parallel, 0.0, q / np.where(parallel, 1.0, p))
            entering = ~parallel & (p < 0)
            leaving = ~parallel & (p > 0)
            t0 = np.where(entering, np.maximum(t0, r), t0)
            t1 = np.where(leaving, np.minimum(t1, r), t1)
    keep &= t1 - t0 > 1e-12
    return p0 + t0[:, None] * d, p0 + t1[:, None] * d, keep


def _contact_segments(positions: np.ndarray, box: np.ndarray, contacts: np.ndarray, tilt: float = 0.0,
                      periodic: tuple[bool, bool] = (True, True)) -> tuple[np.ndarray, np.ndarray]:
    """Line pieces, inside the box, of the centre-to-centre segments of ``contacts`` (minimum image).

    Returns ``segments`` (K, 2, 2) and ``owner`` (K,), the contact each piece belongs to, sorted by contact.
    A contact inside the box gives one piece; one across an edge gives two (three if it also cuts a corner image),
    whose lengths add up to the centre distance. In a tilted box the pieces are not cut: each contact gives its
    whole segment and each lattice image of it that may reach into the parallelogram (the drawing clips them).
    """
    if len(contacts) == 0:
        return np.zeros((0, 2, 2)), np.zeros(0, dtype=np.int64)
    a = positions[contacts[:, 0]]
    d = minimum_image_vectors(positions[contacts[:, 1]] - a, box, tilt, periodic)
    b = a + d
    if tilt != 0.0:
        lattice = np.array([[box[0], 0.0], [tilt, box[1]]])
        x_lo, x_hi = min(0.0, tilt), box[0] + max(0.0, tilt)
        pieces, owners = [], []
        m_all = np.arange(len(contacts))
        for m in (0, -1, 1):
            for k in (0, -1, 1):
                shift = m * lattice[0] + k * lattice[1]
                lo = np.minimum(a, b) + shift
                hi = np.maximum(a, b) + shift
                near = (hi[:, 0] > x_lo) & (lo[:, 0] < x_hi) & (hi[:, 1] > 0) & (lo[:, 1] < box[1])
                pieces.append(np.stack([a[near] + shift, b[near] + shift], axis=1))
                owners.append(m_all[near])
        segments = np.concatenate(pieces)
        owner = np.concatenate(owners)
        order = np.argsort(owner, kind="stable")
        return segments[order], owner[order]
    pieces, owners = [], []
    m = np.arange(len(contacts))
    for sx in (0, -1, 1):
        for sy in (0, -1, 1):
            if (sx and not periodic[0]) or (sy and not periodic[1]):
                continue
            shift = np.array([sx * box[0], sy * box[1]])
            lo = np.minimum(a, b) + shift
            hi = np.maximum(a, b) + shift
            candidate = np.all(hi > 0, axis=1) & np.all(lo < box, axis=1)
            if not candidate.any():
                continue
            c0, c1, keep = _clip_segments(a[candidate] + shift, b[candidate] + shift, box)
            pieces.append(np.stack([c0[keep], c1[keep]], axis=1))
            owners.append(m[candidate][keep])
    segments = np.concatenate(pieces)
    owner = np.concatenate(owners)
    order = np.argsort(owner, kind="stable")
    return segments[order], owner[order]


def fig_assembly(packing: Packing, rattlers: Any = None, contacts: Any = None, forces: Any = None, ax: Any = None,
                 title: str | None = None, force_width: float = 0.1, size: float = 4.6) -> Figure:
    """Picture of one assembly: discs to scale, force-carrying contacts, rattlers (the paper's Figs. 3-5).

    Discs are drawn in the periodic box, with the periodic images of the discs that cross an edge, everything clipped
    to the box (a parallelogram when the packing's box is tilted). Each force-carrying contact between two
    non-rattlers is a segment between the two centres (minimum image; a contact across an edge is drawn as its two
    pieces, one at each side of the box; in a tilted box as the whole segment and its images, clipped) whose width is
    proportional to the magnitude of its force: a contact carrying the mean force (mean over the drawn contacts) is
    ``force_width`` mean disc diameters wide. Rattlers (grains with at most one force-carrying contact, removed
    iteratively; :mod:`quadrons.network`) are filled orange and their contacts are not drawn.

    Parameters
    ----------
    packing : Packing
        Positions (N, 2), radii (N,) and box (2,) in length units.
    rattlers : array_like of bool, shape (N,), optional
        True for a rattler; by default no grain is a rattler.
    contacts : array_like of int, shape (M, 2), optional
        Force-carrying contacts (i, j); default ``packing.contacts`` (none if that is None).
    forces : array_like of float, shape (M, 2), optional
        Contact forces aligned with ``contacts`` (any units); default ``packing.forces`` when ``contacts`` is not
        given. Without forces every contact is drawn ``force_width`` wide.
    ax : matplotlib.axes.Axes, optional
        Draw into this axes (its figure is returned); by default a new figure ``size`` inches wide.
    title : str, optional
        Axes title.
    force_width : float
        Width of a mean-force contact line, in mean disc diameters (converted to points at creation).
    size : float
        Width in inches of a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        Artists carry ``gid`` tags: ``"grains"`` and ``"rattlers"`` (EllipseCollections, one ellipse per disc or
        image), ``"contacts"`` (LineCollection, one segment per drawn piece, sorted by contact), ``"box"``.
        The work is vectorised: 20,000 discs take well under a second to build.

    Raises
    ------
    ValueError
        Arrays of the wrong shape, indices out of range, non-finite forces or a non-positive ``force_width``.
    """
    positions = np.asarray(packing.positions, dtype=float)
    radii = np.asarray(packing.radii, dtype=float)
    box = np.asarray(packing.box, dtype=float)
    n = len(radii)
    if positions.shape != (n, 2):
        raise ValueError(f"packing positions must have shape ({n}, 2); got {positions.shape}")
    if box.shape != (2,) or not np.all(np.isfinite(box)) or np.any(box <= 0):
        raise ValueError(f"packing box must be two positive lengths; got {box!r}")
    if not (math.isfinite(force_width) and force_width > 0):
        raise ValueError(f"force_width must be positive; got {force_width!r}")
    if rattlers is None:
        rattlers = np.zeros(n, dtype=bool)
    rattlers = np.asarray(rattlers)
    if rattlers.shape != (n,) or rattlers.dtype != bool:
        raise ValueError(f"rattlers must be a boolean mask of shape ({n},); got {rattlers.dtype} {rattlers.shape}")
    if contacts is None:
        contacts = packing.contacts
        if forces is None:
            forces = packing.forces
    contacts = np.zeros((0, 2), dtype=np.int64) if contacts is None else _as_array(contacts, "contacts", np.int64, (2,))
    if len(contacts) and (contacts.min() < 0 or contacts.max() >= n):
        bad = int(np.flatnonzero((contacts < 0).any(axis=1) | (contacts >= n).any(axis=1))[0])
        raise ValueError(f"contact {bad} = {contacts[bad].tolist()} refers to a grain outside 0..{n - 1}")
    if forces is not None:
        forces = _as_array(forces, "forces", float, (2,))
        if len(forces) != len(contacts):
            raise ValueError(f"forces has {len(forces)} rows but contacts has {len(contacts)}")
        if not np.all(np.isfinite(forces)):
            raise ValueError(f"force of contact {int(np.flatnonzero(~np.isfinite(forces).all(axis=1))[0])} "
                             "is not finite")

    drawn = ~(rattlers[contacts[:, 0]] | rattlers[contacts[:, 1]]) if len(contacts) else np.zeros(0, dtype=bool)
    magnitude = np.ones(int(drawn.sum())) if forces is None else np.hypot(*forces[drawn].T)
    mean_force = magnitude.mean() if magnitude.size else 0.0
    relative = magnitude / mean_force if mean_force > 0 else np.ones_like(magnitude)
    tilt = float(getattr(packing, "tilt", 0.0))
    periodic = tuple(getattr(packing, "periodic", (True, True)))
    segments, owner = _contact_segments(positions, box, contacts[drawn], tilt, periodic)
    x_lo, x_hi = min(0.0, tilt), box[0] + max(0.0, tilt)  # the box's extent (a parallelogram when tilted)
    width = x_hi - x_lo

    with style():
        if ax is None:
            aspect = box[1] / width
            fig = _new_figure((size, size * aspect + (0.35 if title else 0.1)), dpi=PICTURE_DPI)
            top = 1.0 - (0.35 if title else 0.05) / (size * aspect + (0.35 if title else 0.1))
            ax = fig.add_axes((0.01, 0.01, 0.98, top - 0.01))
        else:
            fig = ax.figure
        ax.set_xlim(x_lo, x_hi)
        ax.set_ylim(0.0, box[1])
        ax.set_aspect("equal", adjustable="box")
        ax.set_xticks([])
        ax.set_yticks([])
        for spine in ax.spines.values():
            spine.set_visible(False)
        if tilt == 0.0:
            frame = Rectangle((0.0, 0.0), box[0], box[1], transform=ax.transData, fill=False, edgecolor="0.2",
                              linewidth=0.8, zorder=5, gid="box")
        else:
            frame = Polygon([(0.0, 0.0), (box[0], 0.0), (box[0] + tilt, box[1]), (tilt, box[1])], closed=True,
                            transform=ax.transData, fill=False, edgecolor="0.2", linewidth=0.8, zorder=5, gid="box")
        ax.add_patch(frame)

        # points per length unit, for the box as it will sit in the axes (equal aspect)
        pos = ax.get_position()
        fig_w, fig_h = fig.get_size_inches()
        pts_per_unit = 72.0 * min(pos.width * fig_w / width, pos.height * fig_h / box[1])
        mean_diameter = 2.0 * radii.mean() if n else 1.0
        edge_width = float(np.clip(0.06 * mean_diameter * pts_per_unit, 0.05, 0.6))

        centres, index = _periodic_discs(positions, radii, box, tilt, periodic)
        is_rattler = rattlers[index]
        for mask, face, edge, gid, z in ((~is_rattler, _DISC_FACE, _DISC_EDGE, "grains", 2),
                                         (is_rattler, _RATTLER_FACE, _RATTLER_EDGE, "rattlers", 3)):
            d = 2.0 * radii[index[mask]]
            discs = EllipseCollection(d, d, np.zeros_like(d), units="xy", offsets=centres[mask],
                                      offset_transform=ax.transData, facecolors=face, edgecolors=edge,
                                      linewidths=edge_width, zorder=z, gid=gid)
            discs.set_clip_path(frame)
            ax.add_collection(discs, autolim=False)

        widths = relative[owner] * force_width * mean_diameter * pts_per_unit
        lines = LineCollection(segments, linewidths=widths, colors=_FORCE_COLOUR, capstyle="round", zorder=4,
                               gid="contacts")
        lines.set_clip_path(frame)
        ax.add_collection(lines, autolim=False)
        if title:
            ax.set_title(title)
    return fig


def fig_assemblies(panels: Sequence[Mapping[str, Any]], size: float = 4.6) -> Figure:
    """Several assembly pictures side by side (the paper's Figs. 3, 4 and 5 as one 1 x 3 figure).

    Parameters
    ----------
    panels : sequence of mappings
        One per panel, each with the keyword arguments of :func:`fig_assembly`: ``packing`` (required),
        ``rattlers``, ``contacts``, ``forces``, ``title``, ``force_width``.
    size : float
        Width in inches of each panel.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per panel, in order.
    """
    panels = list(panels)
    if not panels:
        raise ValueError("panels is empty: nothing to draw")
    allowed = {"packing", "rattlers", "contacts", "forces", "title", "force_width"}
    for k, panel in enumerate(panels):
        if "packing" not in panel:
            raise ValueError(f"panel {k} has no 'packing'")
        unknown = set(panel) - allowed
        if unknown:
            raise ValueError(f"panel {k} has unknown keys {sorted(unknown)}; allowed: {sorted(allowed)}")
    aspect = max(float(p["packing"].box[1] / (p["packing"].box[0] + abs(getattr(p["packing"], "tilt", 0.0))))
                 for p in panels)
    with style():
        fig = _new_figure((size * len(panels), size * aspect + 0.45))
        axes = fig.subplots(1, len(panels), squeeze=False)[0]
        fig.subplots_adjust(left=0.01, right=0.99, bottom=0.01, top=1.0 - 0.45 / (size * aspect + 0.45),
                            wspace=0.04)
        for ax, panel in zip(axes, panels):
            fig_assembly(ax=ax, **panel)
    return fig


# ================================================================================ Sections II and IV: structure
#
# The structure figures read *system records*: one per assembly, a :class:`quadrons.structure.SystemStructure` or any
# mapping with the same names (see that module's table). Scalars (z_mean, phi, phi_prime, rattler_fraction, e_mean,
# v_mean, ...) are looked up on the record itself, then in its ``summary``; arrays are ``v``, ``u``, ``cell_order``,
# ``cell`` (per quadron) and ``order``, ``aspect_ratio`` (per cell). Every record is one curve or one point: pool the
# seeds of an assembly first (:func:`quadrons.structure.pool_seeds`) to get one curve per assembly.

#: Line style of each initial state in the distribution figures (with its marker).
STATE_LINESTYLES = {"LIS": "-", "IIS": ":", "DIS": "--"}

_QUADRON_FACE = "#cfe0ee"
_R_COLOUR = PALETTE["vermillion"]
_BIG_R_COLOUR = PALETTE["blue"]


def _system_list(systems: Any) -> list[Any]:
    if hasattr(systems, "to_dict") and hasattr(systems, "columns"):  # a DataFrame of scalar rows
        return list(systems.to_dict("records"))
    if isinstance(systems, Mapping) or hasattr(systems, "summary") or isinstance(systems, (str, bytes)):
        raise ValueError("systems must be a list of system records, not a single record")
    try:
        out = list(systems)
    except TypeError:
        raise ValueError(f"systems must be a list of system records; got {type(systems).__name__}") from None
    if not out:
        raise ValueError("systems is empty: nothing to plot")
    return out


def _lookup(system: Any, key: str, k: int) -> Any:
    """``system.key`` or ``system[key]``, else ``system.summary[key]``; ValueError if absent."""
    if isinstance(system, Mapping):
        if key in system and system[key] is not None:
            return system[key]
        summary = system.get("summary")
    else:
        if key in getattr(type(system), "__dataclass_fields__", {}) or (
            not key.startswith("_") and key in dir(system) and key != "summary"
        ):
            value = getattr(system, key, None)
            if value is not None:
                return value
        summary = getattr(system, "summary", None)
    if isinstance(summary, Mapping) and summary.get(key) is not None:
        return summary[key]
    raise ValueError(f"system {k} has no {key!r}")


def _scalar(system: Any, key: str, k: int) -> float:
    value = _lookup(system, key, k)
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"system {k} has a non-numeric {key} = {value!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"system {k} has non-finite {key} = {value!r}")
    return value


def _array(system: Any, key: str, k: int, integer: bool = False) -> np.ndarray:
    arr = np.asarray(_lookup(system, key, k))
    if arr.ndim != 1:
        raise ValueError(f"system {k}: {key} must be 1-D; got shape {arr.shape}")
    if integer:
        if arr.size and not np.issubdtype(arr.dtype, np.integer):
            raise ValueError(f"system {k}: {key} must be integers; got {arr.dtype}")
        return arr.astype(np.int64, copy=False)
    arr = arr.astype(float, copy=False)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"system {k}: {key} has non-finite values")
    return arr


def _state_of(system: Any, k: int) -> str:
    try:
        state = _lookup(system, "initial_state", k)
        if not (isinstance(state, float) and math.isnan(state)):
            return str(state)
    except ValueError:
        pass
    try:
        return initial_state_name(_scalar(system, "initial_phi", k))
    except ValueError:
        raise ValueError(f"system {k} has neither 'initial_state' nor 'initial_phi'") from None


def _mu_of(system: Any, k: int) -> float:
    mu = _scalar(system, "mu", k)
    if mu < 0:
        raise ValueError(f"system {k} has negative mu = {mu!r}")
    return mu


def _state_key(state: str) -> tuple[int, str]:
    known = list(STATE_MARKERS)
    return (known.index(state) if state in known else 99, state)


def _tagged(systems: Any, states: Sequence[str] | None) -> list[tuple[int, Any, str, float]]:
    """(index, record, state, mu) of the records whose initial state is in ``states`` (None: all)."""
    rows = _system_list(systems)
    out = [(k, s, _state_of(s, k), _mu_of(s, k)) for k, s in enumerate(rows)]
    if states is not None:
        if isinstance(states, str):
            raise ValueError(f"states must be a sequence of names, e.g. ('LIS', 'DIS'); got {states!r}")
        wanted = set(states)
        out = [t for t in out if t[2] in wanted]
        if not out:
            raise ValueError(f"no system has an initial state in {tuple(states)}")
    return out


def _curve_kwargs(state: str, mu: float, **extra: Any) -> dict[str, Any]:
    kw = dict(color=mu_colour(mu), linestyle=STATE_LINESTYLES.get(state, "-."), marker=state_marker(state),
              markersize=4.0, markerfacecolor=mu_colour(mu), markeredgecolor="0.15", markeredgewidth=0.4,
              linewidth=1.1)
    kw.update(extra)
    return kw


def _legend(ax: Any, states: Sequence[str], mus: Sequence[float], extra: Sequence[Any] = (), lines: bool = False,
            loc: str = "outside") -> None:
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


def _states_mus(tagged: Sequence[tuple[int, Any, str, float]]) -> tuple[list[str], list[float]]:
    return sorted({t[2] for t in tagged}, key=_state_key), sorted({t[3] for t in tagged})


def _new_axes(ax: Any, figsize: tuple[float, float] = (5.6, 3.9)) -> tuple[Figure, Any]:
    if ax is None:
        fig = _new_figure(figsize, layout="constrained")
        return fig, fig.add_subplot()
    return ax.figure, ax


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


def _check_n_boot(n_boot: Any) -> int:
    if isinstance(n_boot, bool) or int(n_boot) != n_boot or n_boot < 0 or n_boot == 1:
        raise ValueError(f"n_boot must be 0 (no error bars) or an integer >= 2; got {n_boot!r}")
    return int(n_boot)


def _state_points(ax: Any, points: Sequence[tuple[str, float, float, float]], states: Sequence[str]) -> None:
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


def _scalar_figure(systems: Any, xkey: str, ykey: str, xlabel: str, ylabel: str, ax: Any = None,
                   x_of: Any = None, y_of: Any = None) -> tuple[Figure, Any, list, list[str], list[float]]:
    """One marker per record at (x, y), marker by state, colour by mu; a grey line per state through the means over
    seeds in order of mu. Artists: ``"data:<state>:<mu>"`` (one Line2D per state and mu), ``"trend:<state>"``."""
    rows = _system_list(systems)
    points = []
    for k, s in enumerate(rows):
        x = x_of(s, k) if x_of is not None else _scalar(s, xkey, k)
        y = y_of(s, k) if y_of is not None else _scalar(s, ykey, k)
        points.append((_state_of(s, k), _mu_of(s, k), x, y, s, k))
    states = sorted({p[0] for p in points}, key=_state_key)
    mus = sorted({p[1] for p in points})
    fig, ax = _new_axes(ax)
    _state_points(ax, [p[:4] for p in points], states)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.margins(x=0.08, y=0.1)
    return fig, ax, points, states, mus


# ------------------------------------------------------------------------------------------ Fig. 1: quadrons


def fig_quadrons(tessellation: Any, packing: Packing, centre: Any = None, width: float = 8.0, ax: Any = None,
                 size: float = 4.2, title: str | None = None) -> Figure:
    """A window of a real packing with its quadrons (the paper's Fig. 1).

    Each quadron q of grain g (the tessellation's conventions) is the quadrilateral :math:`(G, p_a, C, p_b)`:
    :math:`G` the grain centroid, :math:`p_a` the contact point of ``contact_a`` (its periodic image nearest G),
    :math:`p_b = p_a - \\vec r^q` (the contact point of ``contact_b``) and :math:`C = G + \\vec R^q` the centroid of
    its cell. Its diagonals are drawn as arrows: :math:`\\vec r^q` in red, from :math:`p_b` to :math:`p_a`
    (anticlockwise around the grain), and :math:`\\vec R^q` in blue, from G to C. Discs are grey, grains outside the
    tessellated network (rattlers, islands) orange, contact points black dots; quadrons are shaded. Everything is
    drawn at the periodic image nearest the window's centre and clipped to the window.

    Parameters
    ----------
    tessellation : Tessellation
        :func:`quadrons.tessellation.tessellate` of ``packing``.
    packing : Packing
        Positions (N, 2), radii (N,), box (2,), in length units.
    centre : (float, float), optional
        Centre of the square window (length units); default the box centre.
    width : float
        Side of the window (length units, > 0, at most the shorter box side).
    ax : matplotlib.axes.Axes, optional
        Draw into this axes; by default a new ``size`` x ``size`` inch figure.
    size : float
        Side in inches of a new figure.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        Artists carry gids: ``"grains"``, ``"rattlers"`` (EllipseCollections), ``"quadrons"`` (PolyCollection, one
        (4, 2) polygon per drawn quadron, in the order of ``gid_index``), ``"r"`` and ``"R"`` (Quivers, one arrow per
        drawn quadron), ``"contact_points"`` (Line2D), ``"window"`` (the frame). The drawn quadron indices are stored
        on the PolyCollection as the attribute ``quadron_index`` (ndarray of int).

    Raises
    ------
    ValueError
        A tessellation of another packing, a bad centre or a width outside (0, min(box)].
    """
    from matplotlib.collections import PolyCollection

    box = np.asarray(packing.box, dtype=float)
    positions = np.asarray(packing.positions, dtype=float)
    radii = np.asarray(packing.radii, dtype=float)
    for name in ("grain", "contact_a", "r", "R", "grain_centroids", "contact_points", "in_network"):
        if not hasattr(tessellation, name):
            raise ValueError(f"tessellation must be a Tessellation (it has no {name!r})")
    if np.asarray(tessellation.in_network).shape != (len(radii),) or not np.allclose(tessellation.box, box):
        raise ValueError("tessellation is not a tessellation of this packing (grain count or box differ)")
    width = float(width)
    if not (math.isfinite(width) and 0 < width <= box.min() + 1e-12):
        raise ValueError(f"width must be in (0, {box.min():.4g}] (the shorter box side); got {width!r}")
    c = box / 2 if centre is None else np.asarray(centre, dtype=float)
    if c.shape != (2,) or not np.all(np.isfinite(c)):
        raise ValueError(f"centre must be two finite numbers; got {centre!r}")
    half = width / 2.0

    tilt = float(getattr(packing, "tilt", 0.0))
    periodic = tuple(getattr(packing, "periodic", (True, True)))

    def near(p: np.ndarray) -> np.ndarray:  # periodic image nearest the window centre
        return c + minimum_image_vectors(p - c, box, tilt, periodic)

    # discs: the image nearest the centre, kept if it reaches into the window
    disc_c = near(positions)
    shown = np.all(np.abs(disc_c - c) < half + radii[:, None], axis=1)
    in_net = np.asarray(tessellation.in_network, dtype=bool)

    # quadrons
    valid = np.asarray(tessellation.valid) if hasattr(tessellation, "valid") else np.ones(len(tessellation.grain), bool)
    G = np.asarray(tessellation.grain_centroids)[tessellation.grain]
    pa = np.asarray(tessellation.contact_points)[tessellation.contact_a]
    pa = G + minimum_image_vectors(pa - G, box, tilt, periodic)
    pb = pa - np.asarray(tessellation.r)
    C = G + np.asarray(tessellation.R)
    shift = near(G) - G
    polys = np.stack([G, pa, C, pb], axis=1) + shift[:, None, :]
    lo, hi = polys.min(axis=1), polys.max(axis=1)
    drawn = valid & np.all(hi > c - half, axis=1) & np.all(lo < c + half, axis=1)
    index = np.flatnonzero(drawn)
    polys = polys[index]

    cp = near(np.asarray(tessellation.contact_points))
    cp = cp[np.all(np.abs(cp - c) < half, axis=1)]

    with style():
        if ax is None:  # a square window, a strip below it for the legend, room above for a title
            below, above = 0.4, (0.3 if title else 0.05)
            height = size + below + above
            fig = _new_figure((size, height), dpi=PICTURE_DPI)
            ax = fig.add_axes((0.0, below / height, 1.0, size / height))
        else:
            fig = ax.figure
        ax.set_xlim(c[0] - half, c[0] + half)
        ax.set_ylim(c[1] - half, c[1] + half)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xticks([])
        ax.set_yticks([])
        for spine in ax.spines.values():
            spine.set_visible(False)
        frame = Rectangle((c[0] - half, c[1] - half), width, width, transform=ax.transData, fill=False,
                          edgecolor="0.2", linewidth=0.8, zorder=6, gid="window")
        ax.add_patch(frame)
        pos = ax.get_position()
        fig_w, fig_h = fig.get_size_inches()
        pts_per_unit = 72.0 * min(pos.width * fig_w, pos.height * fig_h) / width
        mean_d = 2.0 * radii.mean() if radii.size else 1.0

        for mask, face, edge, gid, z in ((shown & in_net, _DISC_FACE, _DISC_EDGE, "grains", 1),
                                         (shown & ~in_net, _RATTLER_FACE, _RATTLER_EDGE, "rattlers", 1)):
            dd = 2.0 * radii[mask]
            discs = EllipseCollection(dd, dd, np.zeros_like(dd), units="xy", offsets=disc_c[mask],
                                      offset_transform=ax.transData, facecolors=face, edgecolors=edge,
                                      linewidths=0.6, zorder=z, gid=gid)
            discs.set_clip_path(frame)
            ax.add_collection(discs, autolim=False)
        quads = PolyCollection(polys, closed=True, facecolors=_QUADRON_FACE, edgecolors="0.45", linewidths=0.4,
                               alpha=0.6, zorder=2, gid="quadrons")
        quads.quadron_index = index
        quads.set_clip_path(frame)
        ax.add_collection(quads, autolim=False)
        arrow = dict(angles="xy", scale_units="xy", scale=1.0, units="xy", width=0.014 * mean_d,
                     headwidth=5.0, headlength=7.0, headaxislength=6.0, zorder=4)
        r_vec = polys[:, 1] - polys[:, 3]
        big_r = polys[:, 2] - polys[:, 0]
        qr = ax.quiver(polys[:, 3, 0], polys[:, 3, 1], r_vec[:, 0], r_vec[:, 1], color=_R_COLOUR, gid="r", **arrow)
        qR = ax.quiver(polys[:, 0, 0], polys[:, 0, 1], big_r[:, 0], big_r[:, 1], color=_BIG_R_COLOUR, gid="R",
                       **arrow)
        for q in (qr, qR):
            q.set_clip_path(frame)
        ax.plot(cp[:, 0], cp[:, 1], linestyle="none", marker="o", markersize=max(1.5, 0.06 * mean_d * pts_per_unit),
                color=_FORCE_COLOUR, zorder=5, gid="contact_points", clip_path=frame)
        handles = [Line2D([], [], color=_R_COLOUR, label=r"$\vec r^{\,q}$"),
                   Line2D([], [], color=_BIG_R_COLOUR, label=r"$\vec R^{\,q}$"),
                   Rectangle((0, 0), 1, 1, facecolor=_QUADRON_FACE, edgecolor="0.45", label="quadron"),
                   Line2D([], [], linestyle="none", marker="o", markersize=3, color=_FORCE_COLOUR,
                          label="contact point")]
        if np.any(shown & ~in_net):
            handles.append(Rectangle((0, 0), 1, 1, facecolor=_RATTLER_FACE, edgecolor=_RATTLER_EDGE, label="rattler"))
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.005), ncol=len(handles),
                  frameon=False, handlelength=1.4, columnspacing=1.0, fontsize=8.5)
        if title:
            ax.set_title(title)
    return fig


# ------------------------------------------------------------------------------------------- Figs. 6 and 10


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
    ax.plot(pdf.centres, y, gid=f"pdf:{tag}", **_curve_kwargs(state, mu, **style_kw))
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
    ax.plot(pdf.centres, y, gid=f"pdf:{tag}", **_curve_kwargs(state, mu, **style_kw))
    if pdf.n_boot:
        _error_band(ax, pdf, log, mu, f"error:{tag}", alpha)


def _pdf_figure(tagged: list, key: str, bins: Any, range_: Any, n_boot: int, seed: Any, log: bool, ax: Any,
                xlabel: str, ylabel: str) -> tuple[Figure, Any, np.ndarray]:
    stored = [_stored_pdf(s, key) for _, s, _, _ in tagged]
    if all(p is not None for p in stored):  # digests: their own bins and bootstrap errors
        fig, ax = _new_axes(ax)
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
    data = [(_array(s, key, k), _array(s, "cell", k, integer=True) if n_boot else None) for k, s, _, _ in tagged]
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
    fig, ax = _new_axes(ax)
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
    n_boot = _check_n_boot(n_boot)
    tagged = _tagged(systems, states)
    with style():
        fig, ax, _ = _pdf_figure(tagged, "v", bins, range, n_boot, seed, log, ax,
                                 r"$v = V_q/\bar V_g$", r"$P(v)$")
        _legend(ax, *_states_mus(tagged), lines=True)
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
    bins, range, states, n_boot, seed, log, ax
        As in :func:`fig_pv`; default 60 bins over ``(0, max u)``.

    Returns
    -------
    matplotlib.figure.Figure
        Gids ``"pdf:<state>:<mu>:<k>"``, ``"error:..."``, ``"fit"``.
    """
    if fit is not None and not (hasattr(fit, "alpha") and callable(getattr(fit, "density", None))):
        raise ValueError(f"fit must be a PuFit (statistics.fit_pu) or None; got {type(fit).__name__}")
    n_boot = _check_n_boot(n_boot)
    tagged = _tagged(systems, states)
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
        _legend(ax, *_states_mus(tagged), extra=extra, lines=True)
    return fig


# ---------------------------------------------------------------------------------------- Figs. 7, 8, 9, 12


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
                phi_p = _scalar(s, "phi_prime", k)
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
        _legend(ax, states, mus, extra=extra)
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
                xy = np.array([(_scalar(s, "phi", k), z) for st, _, _, z, s, k in points if st == state])
                ax.plot(xy[:, 0], xy[:, 1], linestyle="none", marker=state_marker(state), markersize=5,
                        markerfacecolor="none", markeredgecolor="0.55", markeredgewidth=0.7, zorder=2,
                        gid=f"phi:{state}")
            extra.append(Line2D([], [], linestyle="none", marker="o", markersize=5, markerfacecolor="none",
                                markeredgecolor="0.55", label=r"at $\phi$ (all discs)"))
        lo, hi = ax.get_ylim()
        ax.set_ylim(min(lo, 2.9), max(hi, 4.1))
        _legend(ax, states, mus, extra=extra)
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
        value = _scalar(s, "rattler_fraction", k)
        if not 0 <= value <= 1:
            raise ValueError(f"system {k} has rattler_fraction = {value!r} outside [0, 1]")
        return value

    with style():
        fig, ax, _, states, mus = _scalar_figure(systems, "z_mean", "rattler_fraction",
                                                 r"mean coordination number $\bar z$",
                                                 r"rattler fraction $\eta_r$", ax, y_of=eta)
        lo, hi = ax.get_ylim()
        ax.set_ylim(max(lo, 0.0) if lo > 0 else 0.0, hi)
        _legend(ax, states, mus)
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
        z = _scalar(s, z_key, k)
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
        _legend(ax, states, mus, extra=[line])
    return fig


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

    n_boot = _check_n_boot(n_boot)
    tagged = _tagged(systems, states)
    with style():
        fig, ax = _new_axes(ax)
        for k, s, state, mu in tagged:
            order = _array(s, "order", k, integer=True)
            if order.size == 0:
                raise ValueError(f"system {k} has no cells")
            dist = statistics.cell_order_distribution(order, n_boot=n_boot, seed=seed)
            ax.plot(dist.e, dist.q, gid=f"qe:{state}:{mu:g}:{k}", **_curve_kwargs(state, mu, markersize=5))
            if n_boot:
                ax.errorbar(dist.e, dist.q, yerr=dist.error, fmt="none", ecolor=mu_colour(mu), elinewidth=0.8,
                            capsize=0, gid=f"error:{state}:{mu:g}:{k}")
        if log:
            ax.set_yscale("log")
        ax.set_xlabel("cell order $e$")
        ax.set_ylabel("$Q(e)$")
        ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
        _legend(ax, *_states_mus(tagged), lines=True)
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

    n_boot = _check_n_boot(n_boot)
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
    tagged = _tagged(systems, states)
    with style():
        fig, ax = _new_axes(ax)
        xs = []
        for k, s, state, mu in tagged:
            order = _array(s, "order", k, integer=True)
            if order.size == 0:
                raise ValueError(f"system {k} has no cells")
            col = statistics.collapsed_order_density(
                statistics.cell_order_distribution(order, n_boot=n_boot, seed=seed))
            xs.append(col.e_prime)
            ax.plot(col.e_prime, col.y, gid=f"collapse:{state}:{mu:g}:{k}",
                    **_curve_kwargs(state, mu, markersize=5, linewidth=0.6))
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
        _legend(ax, *_states_mus(tagged), extra=extra, lines=True)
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

    rows = _records(points)
    drawn = []
    for k, r in enumerate(rows):
        z, sig = float(r["z_mean"]), float(r["sigma_r"])
        err = float(r.get("sigma_r_err", math.nan))
        if math.isfinite(z) and math.isfinite(sig):
            drawn.append((str(r["state"]), float(r["mu"]), z, sig, err))
    if not drawn:
        raise ValueError("no assembly with a finite sigma_r and z_mean to draw")
    states = sorted({d[0] for d in drawn}, key=_state_key)
    mus = sorted({d[1] for d in drawn})
    with style():
        fig, ax = _new_axes(ax)
        _state_points(ax, [d[:4] for d in drawn], states)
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
        _legend(ax, states, mus, extra=extra)
    return fig


# ------------------------------------------------------------------------------------------ Figs. 14 and 15


def _check_orders(orders: Any) -> list[int]:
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
    n_boot, seed
        As in :func:`fig_pv`.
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
    orders = _check_orders(orders)
    n_boot = _check_n_boot(n_boot)
    if isinstance(bins, bool) or not isinstance(bins, (int, np.integer)) or bins < 1:
        raise ValueError(f"bins must be a positive integer; got {bins!r}")
    if isinstance(min_quadrons, bool) or int(min_quadrons) != min_quadrons or min_quadrons < 1:
        raise ValueError(f"min_quadrons must be a positive integer; got {min_quadrons!r}")
    tagged = _tagged(systems, states)
    binned = [_stored_pdf(s, "v") is not None for _, s, _, _ in tagged]
    if any(binned) and not all(binned):
        raise ValueError("systems mix digests (binned) and full records: draw them in separate figures")
    data = []
    for k, s, state, mu in tagged:
        if binned[0]:
            data.append((k, state, mu, s, None, None))
            continue
        v = _array(s, "v", k)
        e = _array(s, "cell_order", k, integer=True)
        g = _array(s, "cell", k, integer=True) if n_boot else None
        if e.shape != v.shape or (g is not None and g.shape != v.shape):
            raise ValueError(f"system {k}: v, cell_order and cell must have one entry per quadron")
        data.append((k, state, mu, v, e, g))
    with style():
        fig = _new_figure((size * len(orders) + 0.3, size * 0.85 + 1.3), layout="constrained")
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
        _legend(axes[-1], *_states_mus(tagged), lines=True)
        _figure_legend(fig, axes[-1], "bottom")
    return fig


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
        v = _array(s, "v", k)
        e = _array(s, "cell_order", k, integer=True)
        g = _array(s, "cell", k, integer=True)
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

    n_boot = _check_n_boot(n_boot)
    min_cells = _check_min_cells(min_cells)
    tagged = _tagged(systems, states)
    rows = _by_order(tagged, n_boot, seed, min_cells)
    with style():
        fig, ax = _new_axes(ax)
        e_max = 3
        for k, state, mu, m in rows:
            if m.e.size == 0:
                continue
            e_max = max(e_max, int(m.e.max()))
            ax.plot(m.e, m.mean, gid=f"vbar:{state}:{mu:g}:{k}", **_curve_kwargs(state, mu, markersize=5))
            if n_boot:
                ax.errorbar(m.e, m.mean, yerr=m.error, fmt="none", ecolor=mu_colour(mu), elinewidth=0.8, capsize=0,
                            gid=f"error:{state}:{mu:g}:{k}")
        e_grid = np.arange(3, e_max + 1)
        (rpc,) = ax.plot(e_grid, statistics.v_rpc(e_grid), color=PALETTE["black"], linestyle="--", linewidth=1.2,
                         marker="_", markersize=8, zorder=5, gid="rpc", label=r"$v^{RPC}(e) = \cot(\pi/e)/\pi$")
        ax.set_xlabel("cell order $e$")
        ax.set_ylabel(r"$\bar v(e)$")
        ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
        _legend(ax, *_states_mus(tagged), extra=[rpc], lines=True)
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
    states, n_boot, seed, min_cells, ax
        As in :func:`fig_vmean_by_order`.

    Returns
    -------
    matplotlib.figure.Figure
        Gids ``"gamma:<state>:<mu>:<k>"``, ``"extra:<label>"``, ``"unity"`` (dotted, gamma = 1).
    """
    from quadrons import statistics

    n_boot = _check_n_boot(n_boot)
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
    tagged = _tagged(systems, states)
    rows = _by_order(tagged, n_boot, seed, min_cells)
    with style():
        fig, ax = _new_axes(ax)
        for k, state, mu, m in rows:
            if m.e.size == 0:
                continue
            g = statistics.gamma_ratio(m.e, m.mean, m.error if n_boot else None)
            ax.plot(g.e, g.gamma, gid=f"gamma:{state}:{mu:g}:{k}", **_curve_kwargs(state, mu, markersize=5))
            if n_boot:
                ax.errorbar(g.e, g.gamma, yerr=g.error, fmt="none", ecolor=mu_colour(mu), elinewidth=0.8,
                            capsize=0, gid=f"error:{state}:{mu:g}:{k}")
        extra = []
        greys = ("0.0", "0.4", "0.6")
        for i, (label, e, gam) in enumerate(curves):
            (line,) = ax.plot(e, gam, color=greys[i % len(greys)], marker=_EXTRA_MARKERS[i % len(_EXTRA_MARKERS)],
                              markersize=5, linewidth=1.6, zorder=5, gid=f"extra:{label}", label=label)
            extra.append(line)
        ax.axhline(1.0, color="0.6", linestyle=":", linewidth=0.9, zorder=1, gid="unity")
        ax.set_xlabel("cell order $e$")
        ax.set_ylabel(r"$\gamma(e) = \bar v(e)/v^{RPC}(e)$")
        ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
        _legend(ax, *_states_mus(tagged), extra=extra, lines=True)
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
    rows = _records(table)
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
        ratio = _finite(row, "ratio", k)
        if ratio <= 0:
            raise ValueError(f"table row {k} has non-positive ratio = {ratio!r}")
        labels.append(str(row["collapse"]))
        ratios.append(ratio)
    with style():
        fig, ax = _new_axes(ax, (5.6, 0.6 + 0.32 * len(rows)))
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
    tagged = _tagged(systems, states)
    rows = _by_order(tagged, 0, 0, min_cells)
    with style():
        fig, ax = _new_axes(ax)
        at_e: dict[int, list] = {}
        for (k, state, mu, m), (_, s, _, _) in zip(rows, tagged):
            order = _array(s, "order", k, integer=True)
            aspect = np.asarray(_lookup(s, "aspect_ratio", k), dtype=float)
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
                    **_curve_kwargs(state, mu, markersize=5.5, linewidth=0.6))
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
        _legend(ax, *_states_mus(tagged), lines=True)
    return fig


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
                              facecolors=_DISC_FACE, edgecolors=_DISC_EDGE, linewidths=edge, zorder=1,
                              gid=f"discs{suffix}")
    ax.add_collection(discs, autolim=False)
    quads = PolyCollection(_fcm_quadrons(g), closed=True, facecolors=_QUADRON_FACE, edgecolors="0.45",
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


def _check_ncols(ncols: Any, n_panels: int) -> int:
    if isinstance(ncols, bool) or not isinstance(ncols, (int, np.integer)) or ncols < 1:
        raise ValueError(f"ncols must be a positive integer; got {ncols!r}")
    return min(int(ncols), n_panels)


def _panel_grid(n: int, ncols: int, width: float, height: float, extra_width: float = 0.0,
                extra_height: float = 0.0) -> tuple[Figure, list]:
    """A constrained-layout figure with ``n`` panels, ``ncols`` per row (unused cells of the grid switched off)."""
    nrows = -(-n // ncols)
    fig = _new_figure((width * ncols + extra_width, height * nrows + extra_height), layout="constrained")
    grid = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax in grid[n:]:
        ax.set_axis_off()
    return fig, list(grid[:n])


def _figure_legend(fig: Figure, ax: Any, where: str = "right") -> None:
    """Move ``ax``'s legend to the right of the whole figure (``where="right"``) or below it (``"bottom"``, in up
    to four columns: a row of panels then fits the printed page, :data:`PRINT_WIDTH`)."""
    legend = ax.get_legend()
    handles = list(legend.legend_handles)
    labels = [t.get_text() for t in legend.get_texts()]
    legend.remove()
    if where == "bottom":
        fig.legend(handles=handles, labels=labels, loc="outside lower center", frameon=False, handletextpad=0.4,
                   ncols=min(4, max(1, len(handles))))
    else:
        fig.legend(handles=handles, labels=labels, loc="outside right center", frameon=False, handletextpad=0.4)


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
            fig = _new_figure((size, size + below + above), dpi=PICTURE_DPI)
            ax = fig.add_axes((0.0, below / (size + below + above), 1.0, size / (size + below + above)))
        else:
            fig = ax.figure
        _cell_window(ax, 0.5 * (lo + hi), half)
        _draw_fcm_cell(ax, r, g, "", edge=0.8)
        ax.plot(points[:, 0], points[:, 1], linestyle="none", marker="o", markersize=4, color=_FORCE_COLOUR,
                zorder=5, gid="contact_points")
        ax.plot([C[0]], [C[1]], linestyle="none", marker="x", markersize=7, markeredgewidth=1.4,
                color=_BIG_R_COLOUR, zorder=5, gid="centroid")
        ax.annotate("$C$", xy=C, xytext=(5, 4), textcoords="offset points", color=_BIG_R_COLOUR, fontsize=10)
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
                   Rectangle((0, 0), 1, 1, facecolor=_QUADRON_FACE, edgecolor="0.45", label="quadron"),
                   Line2D([], [], linestyle="none", marker="o", markersize=3.5, color=_FORCE_COLOUR,
                          label="contact point"),
                   Line2D([], [], linestyle="none", marker="x", markersize=5, markeredgewidth=1.2,
                          color=_BIG_R_COLOUR, label="centroid $C$")]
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
        fig = _new_figure((size * ncols, (size + 0.3) * nrows), layout="constrained")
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

    orders = _check_orders(orders)
    if isinstance(bins, bool) or not isinstance(bins, (int, np.integer)) or bins < 1:
        raise ValueError(f"bins must be a positive integer; got {bins!r}")
    if isinstance(min_quadrons, bool) or int(min_quadrons) != min_quadrons or min_quadrons < 1:
        raise ValueError(f"min_quadrons must be a positive integer; got {min_quadrons!r}")
    ncols = _check_ncols(ncols, len(orders))
    if not isinstance(fcm_by_order, Mapping):
        raise ValueError("fcm_by_order must be a mapping cell order -> FreeCells (or array of v)")
    fcm = {}
    for e in orders:
        if e not in fcm_by_order:
            raise ValueError(f"fcm_by_order has no free cells of order {e}")
        fcm[e] = _fcm_values(fcm_by_order[e], e, "fcm_by_order")
    tagged = _tagged(dem_systems, None)
    if mu is not None:
        tagged = [t for t in tagged if math.isclose(t[3], float(mu), rel_tol=1e-9, abs_tol=1e-12)]
        if not tagged:
            raise ValueError(f"no DEM system has mu = {mu:g}")
    data = []
    for k, s, state, m in tagged:
        v = _array(s, "v", k)
        ce = _array(s, "cell_order", k, integer=True)
        if ce.shape != v.shape:
            raise ValueError(f"system {k}: v and cell_order must have one entry per quadron")
        data.append((k, state, m, v, ce))
    with style():
        fig, axes = _panel_grid(len(orders), ncols, size, size * 0.85 + 0.45, extra_height=0.9)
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
                        **_curve_kwargs(st, m, markevery=max(1, int(bins) // 8), markersize=3.5))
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
        _legend(axes[0], *_states_mus(tagged), extra=[fcm_handle], lines=True)
        _figure_legend(fig, axes[0], "bottom")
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
    tagged = _tagged(systems, None)
    points = []
    for k, s, state, mu in tagged:
        z = _scalar(s, "z_mean", k)
        v = _array(s, "v", k)
        order = _array(s, "order", k, integer=True)
        if v.size == 0 or order.size == 0:
            raise ValueError(f"system {k} has no quadrons or no cells")
        pred = statistics.vbar_prediction(order, ref, extrapolate=extrapolate)
        points.append((k, state, mu, z, float(v.mean()), pred.vbar))
    with style():
        fig, ax = _new_axes(ax)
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
        _legend(ax, *_states_mus(tagged), extra=extra)
    return fig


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
    rows = _records(table)
    if not rows:
        raise ValueError("table is empty: no divergence to plot")
    parsed = [_div_row(row, k) for k, row in enumerate(rows)]
    variables = list(dict.fromkeys(p[2] for p in parsed))
    mus = sorted({p[1] for p in parsed})
    offset = {mu: (i - (len(mus) - 1) / 2) * (0.6 / max(len(mus), 1)) for i, mu in enumerate(mus)}
    positive = all(p[3] > 0 and p[6] > 0 for p in parsed)  # the estimates and nulls (an interval may reach 0)
    with style():
        fig = _new_figure((size * len(variables) + 1.3, 3.6), layout="constrained")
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
        _legend(axes[-1], [], mus, extra=[null])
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
    rows = _records(tests)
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
    ncols = _check_ncols(ncols, len(orders))
    with style():
        fig, axes = _panel_grid(len(orders), ncols, size, size * 0.9 + 0.35)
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
