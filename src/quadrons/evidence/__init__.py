"""The numbers the paper's claims are judged by, computed from the assemblies' records (one function per chapter).

Chapters 01-04 of the book compute, besides their figures, the few numbers that decide each of the paper's
statistical claims (the rules are in :mod:`quadrons.verdicts`). They are computed here, once, so that the same code
gives them at any scale: the chapters call these functions on the records they tessellate, and
:func:`quadrons.digest.digest_ensemble` calls them on the paper-scale records and stores the result
(``evidence.json`` of a digest), from which the verdicts chapter judges the claims at the paper's own size.

Each function takes :class:`~quadrons.structure.SystemStructure` records (or, for :func:`packing_numbers`, rows
with ``initial_state``, ``mu``, ``z_mean``, ``phi``) and returns a dataclass whose ``numbers`` dict holds the values
under the names the chapters glue; the other fields are the objects the chapters draw (fits, metrics). A number a
record set cannot give (no assembly at mu = 0.01, an order too rare) is ``nan``.

The keys, by chapter:

- ``01_packing`` (:func:`packing_numbers`): ``z_<S>_mu001``, ``phi_<S>_mu001``, ``z_<S>_mu10``, ``phi_<S>_mu10``
  for S = LIS, IIS, DIS (means over seeds); :func:`digest_evidence` adds the runs' convergence from a digest's
  summary (:func:`convergence_numbers`: ``n_converged``, ``max_position_fluctuation``, ..., ``steps_max``);
- ``02_phi_prime`` (:func:`z_phi_scatter`, :func:`pu_evidence`, :func:`vmean_numbers`,
  :func:`phi_prime_numbers`): ``zfit_rms_phi``, ``zfit_rms_phi_prime``,
  ``zfit_ratio``; ``pu_form``, ``alpha``, ``alpha_err``, ``pu_chi2``, ``pu_ks``, ``ratio_u``, ``ratio_v``,
  ``ks_u``, ``ks_v`` and their cluster-bootstrap errors ``ks_u_err``, ``ks_v_err`` (over the paper's states LIS
  and DIS where present); ``dev_all``, ``dev_nonrattler``, ``gap_abs_mean``, ``gap_max``, ``rattler_size``,
  ``phi_relation``, ``vmean_min``, ``vmean_max``; ``phi_gap_mean``, ``phi_prime_min``, ``phi_prime_max``,
  ``eta_min``, ``eta_max``;
- ``03_cell_order`` (:func:`cell_order_evidence`, :func:`euler_numbers`, :func:`decomposition_numbers`):
  ``mu_low``, ``mu_high``, ``large_low``, ``large_high``,
  ``sigma_r``, ``sigma_r_err``, ``sigma_chi2``, ``sigma_r_free``, ``e_cut_free``, ``n_below_cut``,
  ``ratio_collapsed``, ``ratio_raw``, ``ks_collapsed``, ``ks_raw`` (+ ``_err``); ``qe_ks_<mu>``, ``qe_ks_err_<mu>``
  (:func:`qe_initial_state_ks`);
  ``euler_max_dev``, ``n_nonzero_chi``, ``n_islands``, ``n_wrapping``, ``e_mean_min``, ``e_mean_max``;
  ``decomposition_max``, ``decomposition_mismatch`` (not in a digest made before them: it keeps no quadron);
- ``04_conditional_pdfs`` (:func:`conditional_evidence`): ``n_points``, ``n_above_rpc``, ``mu_low``, ``mu_high``,
  ``gamma_low_e<e>``/``gamma_high_e<e>`` (e = 4, 5, 6), ``argmin_low``, ``argmin_high``, ``ratio_e<e>``
  and ``ks_e<e>`` (+ ``_err``) (e = 3 ... 10), ``ratio_u``, ``ratio_eq``, ``r_within``, ``r_within_lo``,
  ``r_within_hi``, ``r_pooled``.

Chapters 05 and 06 compare the packings with the free cell model (:data:`FCM_CHAPTERS`). Their numbers need what
the records do not keep: each packing tessellated with both grain vertices (:func:`tessellate_runs`) and the free
cells themselves. :func:`free_cell_evidence` and :func:`uniform_measure_evidence` compute them from those, and
:func:`fcm_evidence` draws the free cells (through the cache) and computes both, as the digest does:

- ``05_free_cell_model`` (:func:`free_cell_evidence`): the FCM's ``gamma_fcm_e<e>``, its minimum; the grain
  vertex in the packings (``dem_vertex_e3``, ...), against the model-packing gap (``fcm_dem_gap_e3``, ...); the
  disc sizes around the cells (``size_lo``, ``size_hi``); the mean P(v|e) differences at mu = 10
  (``d20_centroid_e<e>``, ``d20_centre_e<e>``); the minima of γ(e) (``argmin_centroid_low``, ...); the bound on v̄
  (``n_below``, ``n_assemblies``, ...);
- ``06_uniform_measure`` (:func:`uniform_measure_evidence`): the divergences from the model against their noise
  nulls (``n_above_v``, ...) and the equal-volume tests (``n_tests``, ``n_bonf``, ``n_bonf_own``,
  ``n_p05_calib``, ``n_rounder``, ``d_aspect_median``, ...).


The chapters' other numbers, those their text quotes beside the figures without a verdict reading them (the
runs' convergence and initial states, Euler's relation, the free cell model's sampling schemes and vertices, ...),
are in :mod:`~quadrons.evidence.chapters`; those a record gives are part of :func:`evidence` too.

The package: :mod:`~quadrons.evidence.packing` (chapters 01, 02), :mod:`~quadrons.evidence.cell_order` (03),
:mod:`~quadrons.evidence.conditional` (04), :mod:`~quadrons.evidence.runs`, :mod:`~quadrons.evidence.free_cells` (05),
:mod:`~quadrons.evidence.uniform` (06) and :mod:`~quadrons.evidence.chapters` (the text's numbers, 01-05); this
module gathers them (:func:`evidence`, :func:`fcm_evidence`, :func:`digest_evidence`) and re-exports their names.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .. import statistics
from ..assemblies import PAPER_MU001, PAPER_STATES
from ._rows import paper_subset

# Every name of __all__ is re-exported: the chapters and the digest read them from quadrons.evidence.
from .cell_order import (
    QE_MUS,
    CellOrderEvidence,
    cell_order_evidence,
    cut_and_sigma_numbers,
    fit_order_collapse,
    free_cut_bootstrap,
    mu_tag,
    order_collapse_metrics,
    qe_initial_state_ks,
    sigma_r_per_assembly,
    sigma_r_points,
)
from .chapters import (
    INITIAL_STATE_COLUMNS,
    convergence_numbers,
    decomposition_numbers,
    euler_numbers,
    fcm_vertex_numbers,
    initial_state_numbers,
    initial_state_table,
    jamming_text,
    phi_prime_numbers,
    scheme_differences,
    vmean_numbers,
)
from .conditional import (
    GAMMA_MIN_CELLS,
    ConditionalEvidence,
    cluster_mean_error,
    conditional_evidence,
    gamma_minimum_sets,
    rpc_bound_gammas,
    rpc_bound_numbers,
    rpc_violations,
)
from .free_cells import FreeCellEvidence, FreeCellMeans, fcm_gamma_error, fcm_rises, free_cell_evidence
from .packing import PuEvidence, packing_numbers, pu_evidence, pu_tail_numbers, z_phi_scatter
from .runs import FCM_CHAPTERS, FCM_ORDERS, UNIFORM_ORDERS, TessellatedRun, tessellate_runs
from .uniform import ROUND_ORDERS, UniformMeasureEvidence, centre_cells, marginal_roundness, uniform_measure_evidence

__all__ = ["PAPER_MU001", "PAPER_STATES", "CHAPTERS", "packing_numbers", "z_phi_scatter", "PuEvidence",
           "pu_evidence", "CellOrderEvidence", "fit_order_collapse", "cell_order_evidence", "qe_initial_state_ks",
           "digest_evidence", "free_cut_bootstrap", "sigma_r_per_assembly", "sigma_r_points", "pu_tail_numbers",
           "cluster_mean_error", "fcm_gamma_error", "fcm_rises", "marginal_roundness", "ROUND_ORDERS",
           "gamma_minimum_sets", "GAMMA_MIN_CELLS", "rpc_violations", "rpc_bound_gammas", "rpc_bound_numbers",
           "mu_tag", "QE_MUS", "ConditionalEvidence", "conditional_evidence", "evidence", "FCM_CHAPTERS",
           "FCM_ORDERS", "UNIFORM_ORDERS", "TessellatedRun", "tessellate_runs", "FreeCellEvidence",
           "free_cell_evidence", "UniformMeasureEvidence", "centre_cells", "uniform_measure_evidence",
           "fcm_evidence", "FreeCellMeans", "convergence_numbers", "initial_state_table", "initial_state_numbers", "jamming_text",
           "INITIAL_STATE_COLUMNS", "vmean_numbers", "phi_prime_numbers", "euler_numbers", "decomposition_numbers",
           "scheme_differences", "fcm_vertex_numbers"]


#: The chapters whose numbers :func:`evidence` computes, in order.
CHAPTERS = ("01_packing", "02_phi_prime", "03_cell_order", "04_conditional_pdfs")


def digest_evidence(d: Any, n_boot: int = 200) -> dict:
    """A digest's evidence (``d.evidence``, computed on the full records when it was made), completed with the
    numbers that its own tables decide and that it predates: those read from the cell orders alone, from each
    assembly's order counts, which the digest keeps whole (chapter 03's σ_r and cut fits as
    :func:`fit_order_collapse` now makes them, with :func:`free_cut_bootstrap`, and :func:`qe_initial_state_ks`).
    The same for the numbers the chapters' text quotes that its summary table decides (the runs' convergence,
    chapter 02's mean volumes and rattlers, chapter 03's Euler relation: :func:`convergence_numbers`,
    :func:`vmean_numbers`, :func:`phi_prime_numbers`, :func:`euler_numbers`).
    A digest that already has them is left as it is.

    Parameters
    ----------
    d : EnsembleDigest
        The digest (:class:`quadrons.digest.EnsembleDigest`): its ``evidence`` (``{chapter: {name: value}}``, or
        None) and its assemblies (iterating over it), with their ``summary``, ``order`` (each cell's order),
        ``conditional`` means, ``initial_state`` and P(u) (``pdf("u")``). Not modified.
    n_boot : int
        Bootstrap resamples of the numbers added (the cut's error, the collapse metrics of Q(e), the KS distances
        of Q(e) between initial states).

    Returns
    -------
    dict
        ``{chapter: {name: value}}``: a copy of ``d.evidence`` with the missing numbers added to the chapters it
        has (a chapter it lacks is not added).
    """
    ev = {k: dict(v) for k, v in (d.evidence or {}).items()}
    runs = list(d)
    if "01_packing" in ev and "n_converged" not in ev["01_packing"] and all("steps" in a.summary for a in runs):
        ev["01_packing"].update(convergence_numbers([a.summary for a in runs]))
    if "02_phi_prime" in ev and "dev_all" not in ev["02_phi_prime"]:
        ev["02_phi_prime"].update({**vmean_numbers(runs), **phi_prime_numbers(runs)})
    if "03_cell_order" in ev and "euler_max_dev" not in ev["03_cell_order"]:
        ev["03_cell_order"].update(euler_numbers(runs))
    if "03_cell_order" in ev and "e_cut_free_err" not in ev["03_cell_order"]:
        # the order-only numbers of chapter 03, by the rules in force (unweighted fits, the cut's bootstrap error)
        ev["03_cell_order"].update(cut_and_sigma_numbers(list(d), n_boot)[0])
    if "02_phi_prime" in ev and "pu_tail_curvature" not in ev["02_phi_prime"]:
        ev["02_phi_prime"].update(pu_tail_numbers([a.pdf("u") for a in paper_subset(list(d))]))
    if "03_cell_order" in ev and "ks_collapsed" not in ev["03_cell_order"]:
        # the collapse of Q(e): a digest keeps every cell's order, and a cell of order e has e quadrons, so the
        # per-quadron orders and their cells are rebuilt exactly
        class _Cells:
            def __init__(self, a):
                self.order = a.order
                self.cell_order = np.repeat(self.order, self.order)
                self.cell = np.repeat(np.arange(self.order.size), self.order)

        mc, mr = order_collapse_metrics([_Cells(a) for a in d], n_boot)
        if mc is not None:
            ev["03_cell_order"].update(ks_collapsed=mc.spread, ks_collapsed_err=mc.spread_error, ks_raw=mr.spread,
                                       ks_raw_err=mr.spread_error)
    if "03_cell_order" in ev and not any(k.startswith("qe_ks_") for k in ev["03_cell_order"]):
        ev["03_cell_order"].update(qe_initial_state_ks(list(d), n_boot=n_boot))
    if "04_conditional_pdfs" in ev and "gamma_hit_LIS" not in ev["04_conditional_pdfs"]:
        # γ(e) from the digest's conditional means (with their bootstrap errors, cells resampled)
        gammas = [statistics.gamma_ratio(a.conditional.e[a.conditional.e >= 3], a.conditional.mean[a.conditional.e >= 3],
                                         a.conditional.error[a.conditional.e >= 3]) for a in d]
        ev["04_conditional_pdfs"].update(gamma_minimum_sets([a.initial_state for a in d], gammas,
                                                            [a.order for a in d]))
    if "04_conditional_pdfs" in ev and "n_above_rpc_sig" not in ev["04_conditional_pdfs"]:
        # the digest's conditional means at the orders the chapter uses (at least 5 cells)
        kept = []
        for a in d:
            counts = np.bincount(a.order)
            keep = np.array([e >= 3 and e < counts.size and counts[e] >= 5 for e in a.conditional.e], dtype=bool)
            kept.append(statistics.gamma_ratio(a.conditional.e[keep], a.conditional.mean[keep],
                                               a.conditional.error[keep]))
        ev["04_conditional_pdfs"]["n_above_rpc_sig"] = rpc_violations(kept)
    return ev


def evidence(systems: Sequence[Any], n_boot: int = 200, pu_bins: Any = 50, pu_form: str | None = None,
             min_cells: int = 5, min_quadrons: int = 30, decomposition_bins: Any = 50) -> dict[str, dict[str, Any]]:
    """Every number of :data:`CHAPTERS`, as the chapters compute them with their default parameters.

    The parameters are the chapters' of the same names (``pu_bins`` is chapter 02's ``bins``,
    ``decomposition_bins`` chapter 03's).

    Parameters
    ----------
    systems : sequence of SystemStructure
        One per run (seeds are pooled here, as the chapters pool them).
    n_boot : int
        Bootstrap resamples (cells resampled) of every chapter's errors and collapse metrics.
    pu_bins : int or array_like
        Chapter 02's ``bins``: the histogram bins of the fit of P(u), a number of equal bins or their edges
        (:func:`pu_evidence`).
    pu_form : str, optional
        Chapter 02's ``pu_form``: a key of :data:`~quadrons.statistics.PU_FORMS`; None tries them all and keeps the
        best.
    min_cells : int
        Chapter 04's ``min_cells``: fewest cells of an order for a point of γ(e) (:func:`conditional_evidence`).
    min_quadrons : int
        Chapter 04's ``min_quadrons``: fewest quadrons of an order in an assembly for it to enter the collapse
        metric of P(v|e).
    decomposition_bins : int or array_like
        Chapter 03's ``bins``: the histograms' bins of the decomposition check (:func:`decomposition_numbers`).

    Returns
    -------
    dict
        ``{chapter: {name: value}}`` for the chapters of :data:`CHAPTERS`.
    """
    from ..structure import pool_seeds

    systems = list(systems)
    if not systems:
        raise ValueError("systems is empty: no evidence to compute")
    assemblies = pool_seeds(systems)
    return {
        "01_packing": packing_numbers(systems),
        "02_phi_prime": {**z_phi_scatter(systems), **pu_evidence(assemblies, bins=pu_bins, n_boot=n_boot,
                                                                  pu_form=pu_form).numbers,
                         **vmean_numbers(systems), **phi_prime_numbers(systems)},
        "03_cell_order": {**cell_order_evidence(assemblies, n_boot=n_boot).numbers, **euler_numbers(systems),
                          **decomposition_numbers(systems, bins=decomposition_bins)},
        "04_conditional_pdfs": conditional_evidence(assemblies, n_boot=n_boot, min_cells=min_cells,
                                                    min_quadrons=min_quadrons).numbers,
    }


def fcm_evidence(runs: Sequence[TessellatedRun], fcm_cells: int, fcm_seed: int = 0, cache_dir: Any = None,
                 n_boot: int = 200, progress: bool = False) -> dict[str, dict[str, Any]]:
    """Every number of :data:`FCM_CHAPTERS`, as chapters 05 and 06 compute them with their default parameters.

    Parameters
    ----------
    runs : sequence of TessellatedRun
        Every run (:func:`tessellate_runs`).
    fcm_cells : int
        Accepted free cells per order (the chapters' ``fcm_cells``), drawn for the orders of :data:`FCM_ORDERS`
        with the chapters' sampling rule (simplex free angles, consecutive solved angles), through the cache
        (:func:`quadrons.cache.cached_free_cells`; the chapters reuse them).
    fcm_seed : int
        Seed of the free cells.
    cache_dir : path, optional
        The cache of the free cells.
    n_boot : int
        Bootstrap resamples of chapter 06's divergences and of the checks of its equal-volume test.
    progress : bool
        A tqdm bar over the orders of the free cell model.

    Returns
    -------
    dict
        ``{chapter: {name: value}}`` for the chapters of :data:`FCM_CHAPTERS`.
    """
    from ..cache import cached_free_cells
    from ..progress import progress_bar

    free: dict[int, Any] = {}
    for e in progress_bar(iterable=FCM_ORDERS, disable=not progress, desc="free cells", unit="order"):
        fc = cached_free_cells(e, int(fcm_cells), seed=fcm_seed, cache_dir=cache_dir, angles="simplex",
                               solved="consecutive")
        # chapter 06 needs the cells of its orders; chapter 05 only the means of the others (e = 12 alone holds
        # some 400 MB at 1,000,000 cells)
        free[e] = fc if e in UNIFORM_ORDERS else FreeCellMeans(order=e, gamma=fc.gamma, v_mean=fc.v_mean,
                                                               gamma_error=fcm_gamma_error(fc))
        del fc
    runs = list(runs)
    return {"05_free_cell_model": free_cell_evidence(runs, free).numbers,
            "06_uniform_measure": uniform_measure_evidence(runs, {e: free[e] for e in UNIFORM_ORDERS}, n_boot=n_boot,
                                                           fcm_seed=fcm_seed).numbers}
