"""Bootstrap machinery shared by the PDFs, the P(u) fit and the collapse metric.

:class:`Resampler` draws the multiplicities of one resample, by values or by whole clusters (the quadrons of one
cell are correlated, so the cell is the natural unit); :func:`resampled_densities` histograms many resamples at
once, each normalised by its total weight; :func:`replicate_std` is the standard error over the replicates (nan
without resamples). No equation of the paper.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Resampler", "resampled_densities", "replicate_std"]


class Resampler:
    """Bootstrap multiplicities of the values: each resample draws as many units (values or groups) as there are,
    with replacement; a value's weight is how many times its unit was drawn.

    Parameters
    ----------
    n : int
        Number of values. Stored only: the draws use ``n_units`` and ``codes``.
    codes : (n,) int array or None
        Dense unit code (0 to ``n_units - 1``) of each value, e.g. from ``group_codes``: the values of one group
        share its weight. None: every value is its own unit, and then ``n_units`` must equal ``n`` (as
        ``group_codes`` gives), since the weights are then the units' multiplicities themselves.
    n_units : int
        Number of bootstrap units: groups when ``codes`` is given, else values.
    rng : numpy.random.Generator
        The random stream the draws come from (advanced by every call of :meth:`weights`).
    """

    def __init__(self, n: int, codes: np.ndarray | None, n_units: int, rng: np.random.Generator):
        self.n, self.codes, self.n_units, self.rng = n, codes, n_units, rng

    def weights(self) -> np.ndarray:
        """Multiplicity of every value in one resample, shape (n,), float64."""
        draw = self.rng.integers(0, self.n_units, size=self.n_units)
        w = np.bincount(draw, minlength=self.n_units).astype(float)
        return w if self.codes is None else w[self.codes]


def resampled_densities(idx: np.ndarray, widths: np.ndarray, res: Resampler, n_boot: int) -> np.ndarray:
    """Histogram densities of ``n_boot`` resamples, shape (n_boot, nbins); ``idx`` from :func:`bin_index`.

    Each resample's density is its weighted counts per bin over ``total weight * width``, the total weight
    including the values outside the bins: the resampled counterpart of the density normalised by the **total**
    number of values (:func:`histogram_pdf`).

    Parameters
    ----------
    idx : (n,) int array
        Bin of each value, -1 outside the bins (as :func:`bin_index` gives).
    widths : (nbins,) float array
        Bin widths, in the units of the variable.
    res : Resampler
        Draws each resample's multiplicities (one call of :meth:`Resampler.weights` per resample).
    n_boot : int
        Number of resamples (0: an empty (0, nbins) array).

    Returns
    -------
    ndarray, shape (n_boot, nbins)
        The densities, in inverse units of the variable.
    """
    nb = widths.size
    inside = idx >= 0
    idx_in = idx[inside]
    out = np.empty((n_boot, nb))
    for b in range(n_boot):
        w = res.weights()
        counts = np.bincount(idx_in, weights=w[inside], minlength=nb)
        out[b] = counts / (w.sum() * widths)
    return out


def replicate_std(replicates: np.ndarray, n_boot: int) -> np.ndarray:
    """Bootstrap standard error: the standard deviation over the replicates (``ddof=1``), nan without resamples.

    Parameters
    ----------
    replicates : (n_boot, ...) float array
        One row per resample, e.g. from :func:`resampled_densities`.
    n_boot : int
        Number of resamples; only whether it is 0 is read (then the result is all nan), the standard deviation
        runs over the first axis of ``replicates`` whatever its length.

    Returns
    -------
    ndarray, shape ``replicates.shape[1:]``
        Standard error of each entry, in the units of the replicates.
    """
    if n_boot == 0:
        return np.full(replicates.shape[1:], np.nan)
    return replicates.std(axis=0, ddof=1)
