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
  and the three side by side: :func:`fig_assemblies`.

Lengths are in the packing's units (median diameter D0 = 1); forces in units of kn = 1 (only their ratio to the mean
force enters a picture).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

from quadrons.dem.protocol import INITIAL_STATES
from quadrons.packing import Packing

__all__ = [
    "STYLE",
    "PALETTE",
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

#: The paper's only printed (z_mean, phi) values: the three mu = 0.01 assemblies (Section III).
PAPER_MU001 = {"LIS": (3.941, 0.840), "IIS": (3.944, 0.842), "DIS": (3.943, 0.843)}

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


def initial_state_name(initial_phi: float) -> str:
    """Name of the initial state at packing fraction ``initial_phi``: ``"LIS"`` (0.76), ``"IIS"`` (0.82),
    ``"DIS"`` (0.84) (:data:`quadrons.dem.protocol.INITIAL_STATES`); any other value is named ``"phi0=0.800"``."""
    initial_phi = float(initial_phi)
    for name, phi0 in INITIAL_STATES.items():
        if math.isclose(initial_phi, phi0, abs_tol=1e-9):
            return name
    return f"phi0={initial_phi:.3f}"


def _new_figure(figsize: tuple[float, float], layout: str | None = None) -> Figure:
    fig = Figure(figsize=figsize, layout=layout)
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

        for state in states:
            by_mu = {}
            for s, mu, phi, z in points:
                if s == state:
                    by_mu.setdefault(mu, []).append((phi, z))
            if len(by_mu) > 1:
                trend = np.array([np.mean(by_mu[mu], axis=0) for mu in sorted(by_mu)])
                ax.plot(trend[:, 0], trend[:, 1], color="0.6", linewidth=0.8, zorder=2, gid=f"trend:{state}")
            for mu in sorted(by_mu):
                xy = np.array(by_mu[mu])
                ax.plot(xy[:, 0], xy[:, 1], linestyle="none", marker=state_marker(state), markersize=7,
                        markerfacecolor=mu_colour(mu), markeredgecolor="0.15", markeredgewidth=0.6, zorder=3,
                        gid=f"data:{state}:{mu:g}")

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


def _periodic_discs(positions: np.ndarray, radii: np.ndarray, box: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centres and grain indices of the discs and of every periodic image that overlaps the box.

    A disc at x with radius r has an image at x + s L (s in {-1, 0, 1}^2, s != 0) whenever that image reaches into
    [0, Lx] x [0, Ly]; the originals come first, in grain order.
    """
    centres = [positions]
    index = [np.arange(len(radii))]
    for sx in (-1, 0, 1):
        for sy in (-1, 0, 1):
            if sx == 0 and sy == 0:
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


def _contact_segments(positions: np.ndarray, box: np.ndarray, contacts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Line pieces, inside the box, of the centre-to-centre segments of ``contacts`` (minimum image).

    Returns ``segments`` (K, 2, 2) and ``owner`` (K,), the contact each piece belongs to, sorted by contact.
    A contact inside the box gives one piece; one across an edge gives two (three if it also cuts a corner image),
    whose lengths add up to the centre distance.
    """
    if len(contacts) == 0:
        return np.zeros((0, 2, 2)), np.zeros(0, dtype=np.int64)
    a = positions[contacts[:, 0]]
    d = positions[contacts[:, 1]] - a
    d -= box * np.round(d / box)
    b = a + d
    pieces, owners = [], []
    m = np.arange(len(contacts))
    for sx in (0, -1, 1):
        for sy in (0, -1, 1):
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
                 title: str | None = None, force_width: float = 0.1, size: float = 6.0) -> Figure:
    """Picture of one assembly: discs to scale, force-carrying contacts, rattlers (the paper's Figs. 3-5).

    Discs are drawn in the periodic box, with the periodic images of the discs that cross an edge, everything clipped
    to the box. Each force-carrying contact between two non-rattlers is a segment between the two centres (minimum
    image; a contact across an edge is drawn as its two pieces, one at each side of the box) whose width is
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
    segments, owner = _contact_segments(positions, box, contacts[drawn])

    with style():
        if ax is None:
            aspect = box[1] / box[0]
            fig = _new_figure((size, size * aspect + (0.35 if title else 0.1)))
            top = 1.0 - (0.35 if title else 0.05) / (size * aspect + (0.35 if title else 0.1))
            ax = fig.add_axes((0.01, 0.01, 0.98, top - 0.01))
        else:
            fig = ax.figure
        ax.set_xlim(0.0, box[0])
        ax.set_ylim(0.0, box[1])
        ax.set_aspect("equal", adjustable="box")
        ax.set_xticks([])
        ax.set_yticks([])
        for spine in ax.spines.values():
            spine.set_visible(False)
        frame = Rectangle((0.0, 0.0), box[0], box[1], transform=ax.transData, fill=False, edgecolor="0.2",
                          linewidth=0.8, zorder=5, gid="box")
        ax.add_patch(frame)

        # points per length unit, for the box as it will sit in the axes (equal aspect)
        pos = ax.get_position()
        fig_w, fig_h = fig.get_size_inches()
        pts_per_unit = 72.0 * min(pos.width * fig_w / box[0], pos.height * fig_h / box[1])
        mean_diameter = 2.0 * radii.mean() if n else 1.0
        edge_width = float(np.clip(0.06 * mean_diameter * pts_per_unit, 0.05, 0.6))

        centres, index = _periodic_discs(positions, radii, box)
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
    aspect = max(float(p["packing"].box[1] / p["packing"].box[0]) for p in panels)
    with style():
        fig = _new_figure((size * len(panels), size * aspect + 0.45))
        axes = fig.subplots(1, len(panels), squeeze=False)[0]
        fig.subplots_adjust(left=0.01, right=0.99, bottom=0.01, top=1.0 - 0.45 / (size * aspect + 0.45),
                            wspace=0.04)
        for ax, panel in zip(axes, panels):
            fig_assembly(ax=ax, **panel)
    return fig
