"""Pictures of packings: the assemblies with their force-carrying contacts and rattlers (the paper's Figs.
3-5, :func:`fig_assembly`, :func:`fig_assemblies`) and a window of a packing with its quadrons (Fig. 1,
:func:`fig_quadrons`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon, Rectangle

from quadrons.box import Box
from quadrons.packing import Packing

from .style import (
    BIG_R_COLOUR,
    DISC_EDGE,
    DISC_FACE,
    FORCE_COLOUR,
    PICTURE_DPI,
    QUADRON_FACE,
    R_COLOUR,
    RATTLER_EDGE,
    RATTLER_FACE,
    new_figure,
    style,
)

__all__ = ["fig_assembly", "fig_assemblies", "fig_quadrons"]

# ------------------------------------------------------------------------------------------- Figs. 3-5: pictures


def _as_array(value: Any, name: str, dtype: Any, shape_tail: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(value)
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != shape_tail:
        want = "(M, " + ", ".join(map(str, shape_tail)) + ")" if shape_tail else "(N,)"
        raise ValueError(f"{name} must have shape {want}; got {arr.shape}")
    return arr.astype(dtype, copy=False)


def _periodic_discs(positions: np.ndarray, radii: np.ndarray, pbox: Box) -> tuple[np.ndarray, np.ndarray]:
    """Centres and grain indices of the discs and of every periodic image that overlaps the box ``pbox``.

    A disc at x with radius r has an image at x + s L (s in {-1, 0, 1}^2, s != 0) whenever that image reaches into
    [0, Lx] x [0, Ly]; the originals come first, in grain order. In a tilted box the images are x + m a + n b
    (a = (Lx, 0), b = (tilt, Ly)) that reach into the parallelogram (tested in its fractional coordinates). A bounded
    axis has no images.
    """
    if pbox.tilt != 0.0:
        return pbox.images(positions, radii)
    box, periodic = pbox.lengths, pbox.periodic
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


def _contact_segments(positions: np.ndarray, pbox: Box, contacts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Line pieces, inside the box ``pbox``, of the centre-to-centre segments of ``contacts`` (minimum image).

    Returns ``segments`` (K, 2, 2) and ``owner`` (K,), the contact each piece belongs to, sorted by contact.
    A contact inside the box gives one piece; one across an edge gives two (three if it also cuts a corner image),
    whose lengths add up to the centre distance. In a tilted box the pieces are not cut: each contact gives its
    whole segment and each lattice image of it that may reach into the parallelogram (the drawing clips them).
    """
    if len(contacts) == 0:
        return np.zeros((0, 2, 2)), np.zeros(0, dtype=np.int64)
    box, tilt, periodic = pbox.lengths, pbox.tilt, pbox.periodic
    a = positions[contacts[:, 0]]
    d = pbox.minimum_image(positions[contacts[:, 1]] - a)
    b = a + d
    if tilt != 0.0:
        lattice = pbox.lattice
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
    pbox = Box.of(packing)
    tilt = pbox.tilt
    segments, owner = _contact_segments(positions, pbox, contacts[drawn])
    x_lo, x_hi = min(0.0, tilt), box[0] + max(0.0, tilt)  # the box's extent (a parallelogram when tilted)
    width = x_hi - x_lo

    with style():
        if ax is None:
            aspect = box[1] / width
            fig = new_figure((size, size * aspect + (0.35 if title else 0.1)), dpi=PICTURE_DPI)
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

        centres, index = _periodic_discs(positions, radii, pbox)
        is_rattler = rattlers[index]
        for mask, face, edge, gid, z in ((~is_rattler, DISC_FACE, DISC_EDGE, "grains", 2),
                                         (is_rattler, RATTLER_FACE, RATTLER_EDGE, "rattlers", 3)):
            d = 2.0 * radii[index[mask]]
            discs = EllipseCollection(d, d, np.zeros_like(d), units="xy", offsets=centres[mask],
                                      offset_transform=ax.transData, facecolors=face, edgecolors=edge,
                                      linewidths=edge_width, zorder=z, gid=gid)
            discs.set_clip_path(frame)
            ax.add_collection(discs, autolim=False)

        widths = relative[owner] * force_width * mean_diameter * pts_per_unit
        lines = LineCollection(segments, linewidths=widths, colors=FORCE_COLOUR, capstyle="round", zorder=4,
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
        fig = new_figure((size * len(panels), size * aspect + 0.45))
        axes = fig.subplots(1, len(panels), squeeze=False)[0]
        fig.subplots_adjust(left=0.01, right=0.99, bottom=0.01, top=1.0 - 0.45 / (size * aspect + 0.45),
                            wspace=0.04)
        for ax, panel in zip(axes, panels):
            fig_assembly(ax=ax, **panel)
    return fig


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

    pbox = Box.of(packing)

    def near(p: np.ndarray) -> np.ndarray:  # periodic image nearest the window centre
        return c + pbox.minimum_image(p - c)

    # discs: the image nearest the centre, kept if it reaches into the window
    disc_c = near(positions)
    shown = np.all(np.abs(disc_c - c) < half + radii[:, None], axis=1)
    in_net = np.asarray(tessellation.in_network, dtype=bool)

    # quadrons
    valid = np.asarray(tessellation.valid) if hasattr(tessellation, "valid") else np.ones(len(tessellation.grain), bool)
    G = np.asarray(tessellation.grain_centroids)[tessellation.grain]
    pa = np.asarray(tessellation.contact_points)[tessellation.contact_a]
    pa = G + pbox.minimum_image(pa - G)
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
            fig = new_figure((size, height), dpi=PICTURE_DPI)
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

        for mask, face, edge, gid, z in ((shown & in_net, DISC_FACE, DISC_EDGE, "grains", 1),
                                         (shown & ~in_net, RATTLER_FACE, RATTLER_EDGE, "rattlers", 1)):
            dd = 2.0 * radii[mask]
            discs = EllipseCollection(dd, dd, np.zeros_like(dd), units="xy", offsets=disc_c[mask],
                                      offset_transform=ax.transData, facecolors=face, edgecolors=edge,
                                      linewidths=0.6, zorder=z, gid=gid)
            discs.set_clip_path(frame)
            ax.add_collection(discs, autolim=False)
        quads = PolyCollection(polys, closed=True, facecolors=QUADRON_FACE, edgecolors="0.45", linewidths=0.4,
                               alpha=0.6, zorder=2, gid="quadrons")
        quads.quadron_index = index
        quads.set_clip_path(frame)
        ax.add_collection(quads, autolim=False)
        arrow = dict(angles="xy", scale_units="xy", scale=1.0, units="xy", width=0.014 * mean_d,
                     headwidth=5.0, headlength=7.0, headaxislength=6.0, zorder=4)
        r_vec = polys[:, 1] - polys[:, 3]
        big_r = polys[:, 2] - polys[:, 0]
        qr = ax.quiver(polys[:, 3, 0], polys[:, 3, 1], r_vec[:, 0], r_vec[:, 1], color=R_COLOUR, gid="r", **arrow)
        qR = ax.quiver(polys[:, 0, 0], polys[:, 0, 1], big_r[:, 0], big_r[:, 1], color=BIG_R_COLOUR, gid="R",
                       **arrow)
        for q in (qr, qR):
            q.set_clip_path(frame)
        ax.plot(cp[:, 0], cp[:, 1], linestyle="none", marker="o", markersize=max(1.5, 0.06 * mean_d * pts_per_unit),
                color=FORCE_COLOUR, zorder=5, gid="contact_points", clip_path=frame)
        handles = [Line2D([], [], color=R_COLOUR, label=r"$\vec r^{\,q}$"),
                   Line2D([], [], color=BIG_R_COLOUR, label=r"$\vec R^{\,q}$"),
                   Rectangle((0, 0), 1, 1, facecolor=QUADRON_FACE, edgecolor="0.45", label="quadron"),
                   Line2D([], [], linestyle="none", marker="o", markersize=3, color=FORCE_COLOUR,
                          label="contact point")]
        if np.any(shown & ~in_net):
            handles.append(Rectangle((0, 0), 1, 1, facecolor=RATTLER_FACE, edgecolor=RATTLER_EDGE, label="rattler"))
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.005), ncol=len(handles),
                  frameon=False, handlelength=1.4, columnspacing=1.0, fontsize=8.5)
        if title:
            ax.set_title(title)
    return fig
