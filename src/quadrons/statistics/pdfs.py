"""Histogram PDFs and means with bootstrap errors, and the fixed edges of the digests' histograms.

Holds the result types :class:`Pdf` and :class:`MeanEstimate`, the edges :data:`V_EDGES`, :data:`U_EDGES` and
:func:`conditional_edges`, :func:`histogram_pdf` (density normalised by the **total** number of values, so a
truncated range integrates to the fraction inside it) and :func:`bootstrap_mean`; both resample values or whole
clusters. These are the :math:`P(v)`, :math:`P(u)` and :math:`\\bar v` of Sec. IV A of the paper.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import numpy as np

from ._validation import bin_edges, bin_index, check_n_boot, float_1d, group_codes, make_rng
from .bootstrap import Resampler, replicate_std, resampled_densities
from .results import Result

__all__ = ["Pdf", "MeanEstimate", "V_EDGES", "U_EDGES", "conditional_edges", "histogram_pdf", "bootstrap_mean"]


# ----------------------------------------------------------------------------------------------------------------
# Result types
# ----------------------------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class Pdf(Result):
    """A histogram estimate of a probability density with bootstrap standard errors.

    Attributes
    ----------
    edges : ndarray, shape (nbins + 1,)
        Bin edges, strictly increasing (units of the variable).
    centres : ndarray, shape (nbins,)
        Bin midpoints.
    density : ndarray, shape (nbins,)
        counts / (n * width): normalised by the **total** number of values ``n``, so it integrates to the
        fraction of values inside ``[edges[0], edges[-1]]`` (1 when the range covers the data).
    error : ndarray, shape (nbins,)
        Bootstrap standard error of ``density`` per bin (nan when ``n_boot == 0``).
    n : int
        Number of values.
    n_units : int
        Number of bootstrap units: the number of groups (clusters) when groups were given, else ``n``.
    n_boot : int
        Number of bootstrap resamples behind ``error``.
    """

    edges: np.ndarray
    centres: np.ndarray
    density: np.ndarray
    error: np.ndarray
    n: int
    n_units: int
    n_boot: int

    @property
    def widths(self) -> np.ndarray:
        """Bin widths, shape (nbins,)."""
        return np.diff(self.edges)

    @property
    def counts(self) -> np.ndarray:
        """Number of values per bin, shape (nbins,) (float; exact integers)."""
        return np.rint(self.density * self.widths * self.n)


class MeanEstimate(NamedTuple):
    """A mean and its bootstrap standard error (a tuple: ``mean, stderr = bootstrap_mean(x)``).

    Attributes
    ----------
    mean : float
        The sample mean, in the units of the values (e.g. :math:`\\bar v`, in units of the mean grain area).
    stderr : float
        Its bootstrap standard error, same units (nan when ``n_boot == 0``).
    """

    mean: float
    stderr: float

    def to_dict(self, lists: bool = False) -> dict[str, Any]:
        """The fields as a dict, ``{"mean": ..., "stderr": ...}``.

        Parameters
        ----------
        lists : bool
            Accepted for the interface the other results share; both fields are scalars, so it changes nothing
            (the values are returned as stored, not passed through :func:`plain`).

        Returns
        -------
        dict[str, Any]
            Field name to value.
        """
        return dict(self._asdict())


# ----------------------------------------------------------------------------------------------------------------
# PDFs and means
# ----------------------------------------------------------------------------------------------------------------


#: Fixed edges of the histograms of v = V_q / (mean grain area) in digests (:mod:`quadrons.digest`) and evidence:
#: 160 bins on [0, 4] (beyond: counted in ``overflow``).
V_EDGES = np.linspace(0.0, 4.0, 161)
#: Edges of the histograms of u = V_q / (mean quadron area): 120 bins on [0, 6].
U_EDGES = np.linspace(0.0, 6.0, 121)


def conditional_edges(e: int) -> np.ndarray:
    """Edges of the histogram of v in cells of order ``e``: 50 bins on [0, 0.15 e] (the mean is about 0.05 e to
    0.08 e at every friction, so this spans the distribution with bins of 0.003 e).

    Parameters
    ----------
    e : int
        Cell order (>= 3 for discs; not checked, and converted with ``int``).

    Returns
    -------
    ndarray, shape (51,)
        Equally spaced edges from 0 to :math:`0.15\\,e`, in units of the mean grain area (as v).
    """
    return np.linspace(0.0, 0.15 * int(e), 51)


def histogram_pdf(
    x: Any,
    bins: Any = 50,
    range: Any = None,  # noqa: A002 - the numpy name
    groups: Any = None,
    n_boot: int = 200,
    seed: Any = 0,
) -> Pdf:
    """Histogram estimate of the PDF of ``x`` with bootstrap standard errors per bin.

    Parameters
    ----------
    x : array_like, shape (n,)
        Values (finite).
    bins : int or str or array_like
        Number of equal bins, a numpy rule name (``"auto"``, ...), or the edges (strictly increasing).
    range : (float, float), optional
        Lower and upper edge when ``bins`` is not edges; default the data's range.
    groups : array_like of int, shape (n,), optional
        Cluster label of each value (e.g. the cell id of each quadron). Given, the bootstrap resamples whole
        groups (quadrons of one cell are correlated); else it resamples values.
    n_boot : int
        Number of bootstrap resamples (0: no errors, ``error`` is nan).
    seed : int or numpy.random.Generator or None
        Seed for ``numpy.random.default_rng``.

    Returns
    -------
    Pdf
        ``density = counts/(n * width)``, normalised by the total number of values (so the densities of a
        truncated range integrate to the fraction inside it). In a resample the normaliser is its total weight.

    Notes
    -----
    Cost: one ``bincount`` over the values per resample (about 1 ms per 10^5 values).

    Examples
    --------
    One value in the middle of each of 100 equal bins of [0, 1]: a flat density that integrates to 1.

    >>> import numpy as np
    >>> p = histogram_pdf(np.linspace(0.005, 0.995, 100), bins=10, range=(0.0, 1.0), n_boot=0)
    >>> bool(np.allclose(p.density, 1.0)), round(float(np.sum(p.density * p.widths)), 12), p.n
    (True, 1.0, 100)
    """
    x = float_1d(x, "x")
    n_boot = check_n_boot(n_boot)
    codes, n_units = group_codes(groups, x.size)
    edges = bin_edges(x, bins, range)
    widths = np.diff(edges)
    idx = bin_index(x, edges)
    counts = np.bincount(idx[idx >= 0], minlength=widths.size).astype(float)
    density = counts / (x.size * widths)
    res = Resampler(x.size, codes, n_units, make_rng(seed))
    reps = resampled_densities(idx, widths, res, n_boot)
    return Pdf(
        edges=edges,
        centres=0.5 * (edges[1:] + edges[:-1]),
        density=density,
        error=replicate_std(reps, n_boot),
        n=int(x.size),
        n_units=n_units,
        n_boot=n_boot,
    )


def bootstrap_mean(x: Any, groups: Any = None, n_boot: int = 200, seed: Any = 0) -> MeanEstimate:
    """Mean of ``x`` with its bootstrap standard error.

    Parameters
    ----------
    x : array_like, shape (n,)
        Values (finite).
    groups : array_like of int, shape (n,), optional
        Cluster labels; given, whole groups are resampled (the resample mean is weighted by group size).
    n_boot : int
        Number of resamples, 0 or >= 2 (0: ``stderr`` is nan).
    seed : int or numpy.random.Generator or None
        Seed for ``numpy.random.default_rng`` (a Generator is used as it is); None: fresh entropy, not
        reproducible.

    Returns
    -------
    MeanEstimate
        ``(mean, stderr)``, in the units of ``x``.
    """
    x = float_1d(x, "x")
    n_boot = check_n_boot(n_boot)
    codes, n_units = group_codes(groups, x.size)
    mean = float(x.mean())
    if n_boot == 0:
        return MeanEstimate(mean, math.nan)
    rng = make_rng(seed)
    reps = np.empty(n_boot)
    if codes is None:
        for b in range(n_boot):
            reps[b] = x[rng.integers(0, x.size, size=x.size)].mean()
    else:  # group sums and sizes; a resample's mean is sum(w * sums) / sum(w * sizes)
        sums = np.bincount(codes, weights=x, minlength=n_units)
        sizes = np.bincount(codes, minlength=n_units).astype(float)
        for b in range(n_boot):
            w = np.bincount(rng.integers(0, n_units, size=n_units), minlength=n_units).astype(float)
            reps[b] = np.einsum("i,i", w, sums) / np.einsum("i,i", w, sizes)  # einsum: no BLAS threads in the loop
    return MeanEstimate(mean, float(reps.std(ddof=1)))
