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

The package's modules, one concept each: :mod:`~quadrons.figures.style` (the style, colours, markers, print sizes and
figure creation), :mod:`~quadrons.figures.pictures` (Figs. 1, 3-5), :mod:`~quadrons.figures.scalars` (Figs. 2, 7, 8,
9, 12), :mod:`~quadrons.figures.distributions` (Figs. 6, 10, 14, 15 and the collapse metrics),
:mod:`~quadrons.figures.cell_order` (Figs. 11, 13 and sigma_r against z), :mod:`~quadrons.figures.volume_by_order`
(Figs. 16, 17 and cell shape against gamma), :mod:`~quadrons.figures.freecell` (Figs. 18-21) and
:mod:`~quadrons.figures.uniform_measure` (the divergences and the equal-volume test). System records are read
through :mod:`quadrons.structure` (:func:`~quadrons.structure.record_scalar`, :func:`~quadrons.structure.record_array`,
...).
"""

from __future__ import annotations

from quadrons.assemblies import PAPER_MU001, PAPER_STATES  # the paper's states and printed values
from quadrons.assemblies import state_name as initial_state_name

from .cell_order import fig_qe, fig_qe_collapse, fig_sigma_r_z
from .distributions import fig_collapse_metrics, fig_conditional_pdfs, fig_pu, fig_pv
from .freecell import fig_fcm_construction, fig_fcm_examples, fig_fcm_vs_dem, fig_vbar_prediction
from .pictures import fig_assemblies, fig_assembly, fig_quadrons
from .scalars import fig_euler, fig_rattlers_vs_z, fig_vmean_vs_z, fig_z_vs_phi, fig_z_vs_phi_prime
from .style import (
    MU_COLOURS,
    PALETTE,
    PRINT_SCALE,
    PRINT_WIDTH,
    STATE_LINESTYLES,
    STATE_MARKERS,
    STYLE,
    mu_colour,
    state_marker,
    style,
)
from .style import PICTURE_DPI as PICTURE_DPI  # read as figures.<name>, not in __all__
from .style import fig_message as fig_message
from .uniform_measure import fig_divergences, fig_equal_volume
from .volume_by_order import fig_gamma, fig_shape_gamma, fig_vmean_by_order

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
