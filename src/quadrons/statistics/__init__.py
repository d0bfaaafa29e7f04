r"""Statistics of quadron volumes and cell orders: PDFs, Q(e), the paper's collapses and their fits.

This implements Section IV of the paper (Matsushima & Blumenfeld, PRE 95, 032905) on plain numpy arrays, as
the tessellation provides them: per quadron the area :math:`|V_q|`, the id of its cell and that cell's order
:math:`e`; per cell its order and aspect ratio; and scalars such as :math:`\bar z` and the mean grain area
:math:`\bar V_g`. It knows nothing of the tessellation, the DEM or the ensemble.

What is here, with the paper's equations:

* the normalisations :math:`v = V_q/\bar V_g` and :math:`u = V_q/\bar V_q` (Sec. IV A), and
  :math:`\bar v = 1/(\phi'\bar z)` (eq. ``model03``/``mod_phi``);
* histogram PDFs and means with bootstrap errors, resampling individual values or whole clusters
  (the quadrons of one cell are correlated, so the cell is the natural bootstrap unit);
* the fit :math:`P(u) = f(u)e^{-\alpha u}` with a rational :math:`f` (eq. ``CollapsedPu``; the paper does not give
  :math:`f`: see :func:`fit_pu`);
* :math:`Q(e)`, the torus Euler relation :math:`\bar e = 2\bar z/(\bar z - 2)` (eq. ``mean_e``, exact here:
  ``NOTES.md`` item 8), the collapse :math:`\bar e\,e\,Q(e)` vs :math:`e' = (e-\bar e)/\bar e^2` (item 4) and the
  truncated Gaussian (eq. ``gaussian``; item 5);
* the decomposition :math:`P(v) = \bar e^{-1}\sum_e e\,Q(e)\,P(v\mid e)` (eq. ``decomposition``; item 3);
* conditional PDFs and means, :math:`v^{RPC}(e) = \cot(\pi/e)/\pi` (eq. ``regular_polygon``) and
  :math:`\gamma(e) = \bar v(e)/v^{RPC}(e)`;
* beyond the paper: a collapse metric (how far apart several systems' distributions are, compared with their
  own sampling noise) and the correlation between :math:`\gamma(e)` and the mean cell aspect ratio;
* the prediction of :math:`\bar v` from a system's :math:`Q(e)` and reference means per order, e.g. the free cell
  model's (the paper's Fig. 21): :func:`vbar_prediction`.

Conventions. Areas are in box units (length squared); every normalised quantity is dimensionless. A PDF's
density is normalised by the **total** number of values (or the total bootstrap weight), not by the number that
fall inside the histogram's range, so densities over a truncated range integrate to the fraction inside it and
the decomposition identity holds bin by bin. Randomness comes only from ``numpy.random.default_rng(seed)``:
a given seed always gives the same numbers. Bad input raises a one-line :class:`ValueError` naming the problem.

Modules: ``normalisation`` (v, u, :math:`\bar v`), ``pdfs`` (histogram PDFs, means, the digests' edges),
``cell_order`` (:math:`Q(e)`, its collapse and :math:`\sigma_r`), ``pu`` (the fit of P(u)), ``conditional``
(the decomposition, :math:`P(v\mid e)`, :math:`\bar v(e)`, :math:`\gamma(e)`), ``collapse`` (the collapse
metric), ``shape`` (:math:`\gamma(e)` vs the cell aspect ratio), ``fcm_prediction`` (:math:`\bar v` from
:math:`Q(e)`); beneath them ``results``, ``fitting``, ``bootstrap`` and the package-internal ``_validation``. Every
public name is re-exported here, so ``quadrons.statistics.fit_pu`` is the way to reach it.
"""

from ..assemblies import PAPER_E_CUT, PAPER_SIGMA_R  # the paper's sigma_r and cut (Eq. 14), re-exported
from .cell_order import (
    CollapsedOrder,
    OrderDistribution,
    cell_order_distribution,
    collapse_variable,
    collapsed_order_density,
    euler_mean_order,
    fit_sigma_r,
    truncated_gaussian,
)
from .collapse import KS_GRID as KS_GRID  # read by the docstrings (:data:`KS_GRID`); not in __all__, as before
from .collapse import CollapseMetric, collapse_metric, ks_distance
from .conditional import (
    ConditionalMeans,
    DecompositionCheck,
    GammaRatio,
    conditional_means,
    conditional_pdfs,
    decomposition_check,
    gamma_ratio,
    v_rpc,
)
from .fcm_prediction import VbarPrediction, vbar_prediction
from .fitting import FitResult
from .normalisation import normalised_volumes, u_values, vbar_from_packing_fraction
from .pdfs import U_EDGES, V_EDGES, MeanEstimate, Pdf, bootstrap_mean, conditional_edges, histogram_pdf
from .pu import PU_FORMS, PuFit, fit_pu
from .shape import ShapeGammaCorrelation, shape_gamma_correlation

__all__ = [
    # results
    "Pdf",
    "MeanEstimate",
    "OrderDistribution",
    "CollapsedOrder",
    "FitResult",
    "PuFit",
    "DecompositionCheck",
    "ConditionalMeans",
    "GammaRatio",
    "CollapseMetric",
    "ShapeGammaCorrelation",
    # constants
    "PAPER_SIGMA_R",
    "PAPER_E_CUT",
    "PU_FORMS",
    # normalisations
    "normalised_volumes",
    "u_values",
    "vbar_from_packing_fraction",
    # PDFs and means
    "histogram_pdf",
    "V_EDGES",
    "U_EDGES",
    "conditional_edges",
    "bootstrap_mean",
    # cell orders
    "cell_order_distribution",
    "euler_mean_order",
    "collapse_variable",
    "collapsed_order_density",
    "truncated_gaussian",
    "fit_sigma_r",
    # P(u)
    "fit_pu",
    # decomposition and conditional statistics
    "decomposition_check",
    "conditional_pdfs",
    "conditional_means",
    "v_rpc",
    "gamma_ratio",
    # beyond the paper
    "ks_distance",
    "collapse_metric",
    "shape_gamma_correlation",
    # the free cell model's prediction
    "VbarPrediction",
    "vbar_prediction",
]
