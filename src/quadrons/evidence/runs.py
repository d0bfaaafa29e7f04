"""Each packing tessellated with both grain vertices: what chapters 05 and 06 need beyond the records."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["FCM_CHAPTERS", "FCM_ORDERS", "UNIFORM_ORDERS", "TessellatedRun", "tessellate_runs"]


# ------------------------------------------------------------------------ 05 free cell model, 06 uniform measure
#: The chapters whose numbers need the free cell model and both grain vertices (:func:`free_cell_evidence`,
#: :func:`uniform_measure_evidence`): computed from the packings themselves, not from their records.
FCM_CHAPTERS = ("05_free_cell_model", "06_uniform_measure")

#: Cell orders of the free cell model in chapter 05 (and the digest), and those compared in chapter 06.
FCM_ORDERS = (3, 4, 5, 6, 7, 8, 9, 10, 11, 12)

UNIFORM_ORDERS = (3, 4, 5, 6, 7, 8)


@dataclass(frozen=True, eq=False)
class TessellatedRun:
    """What chapters 05 and 06 need of one packing tessellated with both grain vertices (:func:`tessellate_runs`).

    The tessellations themselves are not kept (some 45 MB at 20,000 discs); these fields are about a tenth of it,
    so that the digest of a large ensemble holds every run at once.

    Attributes
    ----------
    mu, initial_phi : float
    seed : int
    record : SystemStructure
        :func:`~quadrons.structure.structure_of` with ``tessellate(packing)``: the grain vertex at the centroid of
        the grain's contact points (the paper's analysis, chapters 01-04).
    record_centre : SystemStructure
        The same with ``tessellate(packing, grain_vertex="centre")``: the disc centre, as in v_RPC and the free
        cell model.
    n_negative : int
        Quadrons of negative signed area in the two tessellations together.
    disc_area_visits : dict
        e -> (grain visits around the cells of order e, the sum of their disc areas over the mean disc area), all
        cells of the centroid-vertex tessellation.
    cells : dict
        The disc-centre tessellation's non-wrapping cells: per quadron ``v`` (V_q over the mean disc area) and
        ``quadron_order``; per cell ``volume`` (area over the mean disc area), ``own`` (area over the mean area
        of its own discs), ``aspect`` (aspect ratio) and ``order``.
    """

    mu: float
    initial_phi: float
    seed: int
    record: Any = field(repr=False)
    record_centre: Any = field(repr=False)
    n_negative: int = 0
    disc_area_visits: dict = field(default_factory=dict, repr=False)
    cells: dict = field(default_factory=dict, repr=False)


def _disc_area_visits(t: Any) -> dict[int, tuple[int, float]]:
    area = np.pi * t.radii[t.grain] ** 2 / t.mean_grain_area
    out = {}
    for e in np.unique(t.cell_order):
        sel = t.cell_order == e
        out[int(e)] = (int(sel.sum()), float(area[sel].sum()))
    return out


def _centre_cell_arrays(t: Any) -> dict[str, np.ndarray]:
    keep = ~np.asarray(t.wraps)
    q = keep[t.cell]
    own = np.bincount(t.cell, weights=np.pi * t.radii[t.grain] ** 2, minlength=t.n_cells) / t.order  # its discs' area
    return {"v": t.area[q] / t.mean_grain_area, "quadron_order": t.cell_order[q],
            "volume": t.cell_area[keep] / t.mean_grain_area, "own": t.cell_area[keep] / own[keep],
            "aspect": t.aspect_ratio[keep], "order": t.order[keep]}


def tessellate_runs(packings: Sequence[Any], specs: Sequence[Any] | None = None) -> list[TessellatedRun]:
    """Tessellate each packing with both grain vertices and keep what chapters 05 and 06 need.

    Parameters
    ----------
    packings : sequence of Packing
    specs : sequence of ProtocolParams, optional
        Their parameters (mu, initial_phi, seed); default each packing's ``metadata["params"]``.

    Returns
    -------
    list of TessellatedRun
    """
    from ..structure import assembly_params, structure_of
    from ..tessellation import tessellate

    packings = list(packings)
    specs = [None] * len(packings) if specs is None else list(specs)
    if len(specs) != len(packings):
        raise ValueError(f"{len(packings)} packings but {len(specs)} specs")
    out = []
    for p, s in zip(packings, specs):
        mu, phi0, seed = assembly_params(p, s)
        t_centroid, t_centre = tessellate(p), tessellate(p, grain_vertex="centre")
        out.append(TessellatedRun(
            mu=mu, initial_phi=phi0, seed=seed, record=structure_of(p, s, tessellation=t_centroid),
            record_centre=structure_of(p, s, tessellation=t_centre),
            n_negative=int(np.count_nonzero(t_centre.signed_area < 0) + np.count_nonzero(t_centroid.signed_area < 0)),
            disc_area_visits=_disc_area_visits(t_centroid), cells=_centre_cell_arrays(t_centre)))
    return out
