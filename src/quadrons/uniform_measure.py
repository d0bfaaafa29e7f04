"""The uniform-measure test (the paper's Section VI, made quantitative).

The paper argues in words: the collapses show the packings are self-organised, so configurations with the same
Boltzmann-like weight are not equally frequent, so the measure is not uniform. Here the argument becomes two
numbers per cell order e, with a geometric reference ensemble standing in for "all geometrically allowed cells".

**The proxy and its assumptions** (stated plainly; the chapter repeats them):

1. The free cell model (:mod:`quadrons.freecell`) is taken as the geometric ensemble of cells of order e: discs
   from the packing's size distribution, turning angles drawn by one stated rule (``angles``), no mechanics. It is
   one choice of "all geometrically allowed cells", not the only one; the test is conditional on it.
2. In the volume ensemble the Boltzmann-like weight of a configuration depends only on its volume. A cell's weight
   is then a function of its volume, so under the uniform measure the cells of one order *and one volume* would
   occur with their geometric frequencies: conditioned on volume, the DEM's distribution of cell shapes would be
   the FCM's.
3. Cells are treated as independent samples (their shapes are correlated in a packing; the bootstrap of the DEM
   side resamples cells, which ignores that correlation, so the intervals are if anything too narrow).

**The two tests** for one e:

* :func:`divergence`: the Jensen-Shannon divergence (bits, in [0, 1]) between the DEM's and the FCM's distribution
  of one variable (quadron volume v, or cell aspect ratio), on common bins, with a bootstrap interval (both sides
  resampled) and a null: the same divergence between two resamples of the DEM sample of its own size.
* :func:`equal_volume_test`: the null of assumption 2. FCM cells are reweighted so that their volume distribution
  is the DEM's (weights P_DEM(bin)/P_FCM(bin) on volume bins: quantiles of the DEM volumes); the statistic is the JS
  divergence between the DEM's shape distribution and the reweighted FCM's. Its null distribution is that of
  synthetic "DEM" samples drawn from the FCM *under the null* (in each volume bin, as many FCM cells as the DEM
  has there, with replacement), each against a resample of the FCM reference reweighted afresh, so that the null
  holds the reference's sampling noise too; the p-value is the fraction of null values at least as large as the
  observed one. A small p rejects "equal volume, geometric frequency" for this proxy.
  :func:`calibrate_equal_volume` measures its false-rejection rate on FCM-against-FCM trials.

Pure functions over arrays; deterministic given ``seed``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

__all__ = ["Divergence", "EqualVolumeTest", "Calibration", "js_divergence", "divergence", "equal_volume_test",
           "calibrate_equal_volume"]


def _clean(x: Any, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64).ravel()
    if a.size == 0:
        raise ValueError(f"{name} is empty")
    bad = ~np.isfinite(a)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name} must be finite; element {k} is {a[k]!r}")
    return a


def js_divergence(p: np.ndarray, q: np.ndarray) -> float:
    """Jensen-Shannon divergence in bits between two histograms (counts or probabilities, same bins); in [0, 1].

    :math:`JS = \\tfrac12 KL(p\\,\\|\\,m) + \\tfrac12 KL(q\\,\\|\\,m)`, :math:`m = (p + q)/2`, with logarithms to
    base 2; each histogram is normalised to sum 1 first, and empty bins add nothing.

    Parameters
    ----------
    p, q : ndarray
        The two histograms, the same shape, non-negative, each with a positive sum.

    Returns
    -------
    float
        The divergence in bits (0: identical distributions; 1: disjoint supports).

    Raises
    ------
    ValueError
        Shapes that differ, or a histogram without positive mass.
    """
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    if p.shape != q.shape:
        raise ValueError(f"histograms must have the same bins; got {p.shape} and {q.shape}")
    sp, sq = p.sum(), q.sum()
    if not (sp > 0 and sq > 0):
        raise ValueError("histograms must have positive mass")
    p = p / sp
    q = q / sq
    m = 0.5 * (p + q)

    def kl(a: np.ndarray) -> float:
        nz = a > 0
        return float(np.sum(a[nz] * np.log2(a[nz] / m[nz])))

    return max(0.0, 0.5 * kl(p) + 0.5 * kl(q))


def _edges(pooled: np.ndarray, bins: int | np.ndarray) -> np.ndarray:
    if np.ndim(bins) == 0:
        nb = int(bins)
        if nb < 2:
            raise ValueError(f"bins must be >= 2; got {bins!r}")
        lo, hi = np.quantile(pooled, [0.001, 0.999])
        if not hi > lo:
            lo, hi = pooled.min(), pooled.max() + 1e-12
        edges = np.linspace(lo, hi, nb + 1)
        edges[0], edges[-1] = -np.inf, np.inf  # the extreme tails go to the end bins
        return edges
    edges = np.asarray(bins, dtype=np.float64)
    if edges.ndim != 1 or edges.size < 3 or np.any(np.diff(edges) <= 0):
        raise ValueError("bin edges must be an increasing 1-d array of at least 3 values")
    return edges


def _hist(x: np.ndarray, edges: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, edges.size - 2)
    return np.bincount(idx, weights=weights, minlength=edges.size - 1).astype(np.float64)


@dataclass(frozen=True)
class Divergence:
    """JS divergence between the DEM and FCM distributions of one variable.

    Attributes
    ----------
    js : float
        Observed JS divergence (bits).
    ci_low, ci_high : float
        95% basic-bootstrap interval, :math:`[2 JS - q_{97.5}, 2 JS - q_{2.5}]` over resamples of both samples
        (clipped at 0). The plug-in JS is biased upward by finite samples, so the plain percentile interval can
        lie wholly above the estimate; the basic interval corrects for that bias to first order.
    null_q95 : float
        95th percentile of the JS divergence between two resamples of the DEM sample (sampling noise alone). Both
        sides of that comparison carry the DEM's noise, so the null is conservative (about twice the noise of a
        DEM-versus-a-large-FCM comparison).
    n_dem, n_fcm : int
    edges : ndarray
    dem_density, fcm_density : ndarray
        Normalised histograms (sum 1).
    """

    js: float
    ci_low: float
    ci_high: float
    null_q95: float
    n_dem: int
    n_fcm: int
    edges: np.ndarray
    dem_density: np.ndarray
    fcm_density: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        """The fields as a dict, the arrays as lists.

        Returns
        -------
        dict
        """
        d = asdict(self)
        for k in ("edges", "dem_density", "fcm_density"):
            d[k] = np.asarray(d[k]).tolist()
        return d


def divergence(dem: Any, fcm: Any, bins: int | np.ndarray = 30, n_boot: int = 200, seed: int = 0) -> Divergence:
    """JS divergence between two samples (DEM, FCM) on common bins, with a bootstrap interval and a noise null.

    Parameters
    ----------
    dem, fcm : array_like, shape (n,), (m,)
        The variable (e.g. v of the quadrons of cells of order e, or cell aspect ratios).
    bins : int or array of edges
        Number of bins (equal width between the 0.1 and 99.9 percentiles of the pooled sample; the tails go to
        the end bins) or explicit edges.
    n_boot : int
        Bootstrap resamples (>= 10).
    seed : int
    """
    a = _clean(dem, "dem")
    b = _clean(fcm, "fcm")
    if int(n_boot) < 10:
        raise ValueError(f"n_boot must be >= 10; got {n_boot!r}")
    rng = np.random.default_rng(seed)
    edges = _edges(np.concatenate([a, b]), bins)
    ha, hb = _hist(a, edges), _hist(b, edges)
    js = js_divergence(ha, hb)
    boots = np.empty(int(n_boot))
    null = np.empty(int(n_boot))
    for k in range(int(n_boot)):
        ra = a[rng.integers(0, a.size, a.size)]
        rb = b[rng.integers(0, b.size, b.size)]
        boots[k] = js_divergence(_hist(ra, edges), _hist(rb, edges))
        r1 = a[rng.integers(0, a.size, a.size)]
        r2 = a[rng.integers(0, a.size, a.size)]
        null[k] = js_divergence(_hist(r1, edges), _hist(r2, edges))
    return Divergence(
        js=js,
        ci_low=float(max(0.0, 2 * js - np.percentile(boots, 97.5))),
        ci_high=float(max(0.0, 2 * js - np.percentile(boots, 2.5))),
        null_q95=float(np.percentile(null, 95)),
        n_dem=int(a.size),
        n_fcm=int(b.size),
        edges=edges,
        dem_density=ha / ha.sum(),
        fcm_density=hb / hb.sum(),
    )


@dataclass(frozen=True)
class EqualVolumeTest:
    """The null "cells of one order and one volume occur with their geometric (FCM) frequencies".

    Attributes
    ----------
    js_raw : float
        JS divergence of the shape distributions, DEM vs FCM, no reweighting.
    js : float
        JS divergence, DEM vs FCM reweighted to the DEM's volume distribution: the test statistic.
    null : ndarray, shape (n_boot,)
        The statistic for synthetic DEM-sized samples drawn from the FCM under the null.
    p_value : float
        (1 + #{null >= js}) / (1 + n_boot).
    covered : float
        Fraction of DEM cells whose volume bin holds FCM cells (the rest cannot be compared and are left out).
    volume_edges, shape_edges : ndarray
    dem_shape_by_volume, fcm_shape_by_volume : ndarray, shape (n_volume_bins,)
        Mean shape variable in each volume bin (nan where a side is empty): how the shapes differ at equal volume.
    n_dem, n_fcm : int
    """

    js_raw: float
    js: float
    null: np.ndarray
    p_value: float
    covered: float
    volume_edges: np.ndarray
    shape_edges: np.ndarray
    dem_shape_by_volume: np.ndarray
    fcm_shape_by_volume: np.ndarray
    n_dem: int
    n_fcm: int

    @property
    def null_q95(self) -> float:
        return float(np.percentile(self.null, 95))

    def to_dict(self) -> dict[str, Any]:
        """The fields as a dict, the arrays as lists, and :attr:`null_q95` added.

        Returns
        -------
        dict
        """
        d = asdict(self)
        for k, v in d.items():
            if isinstance(v, np.ndarray):
                d[k] = v.tolist()
        d["null_q95"] = self.null_q95
        return d


def equal_volume_test(
    dem_volume: Any,
    dem_shape: Any,
    fcm_volume: Any,
    fcm_shape: Any,
    volume_bins: int = 8,
    shape_bins: int = 20,
    n_boot: int = 300,
    seed: int = 0,
) -> EqualVolumeTest:
    """Test whether, at equal volume, the DEM's cells have the FCM's shape distribution (module docstring).

    Parameters
    ----------
    dem_volume, dem_shape : array_like, shape (n,)
        Per DEM cell of one order: its volume (any consistent normalisation, e.g. cell area / V̄_g) and its shape
        variable (e.g. the aspect ratio).
    fcm_volume, fcm_shape : array_like, shape (m,)
        The same for the FCM cells of that order, with the same normalisation and the same polygon construction.
    volume_bins : int
        Volume bins: quantiles of the DEM volumes (each holds about n / volume_bins DEM cells).
    shape_bins : int
        Shape bins (pooled range).
    n_boot : int
        Null samples (>= 20).
    seed : int
    """
    dv, ds = _clean(dem_volume, "dem_volume"), _clean(dem_shape, "dem_shape")
    fv, fs = _clean(fcm_volume, "fcm_volume"), _clean(fcm_shape, "fcm_shape")
    if dv.size != ds.size:
        raise ValueError(f"dem_volume and dem_shape differ in length ({dv.size} vs {ds.size})")
    if fv.size != fs.size:
        raise ValueError(f"fcm_volume and fcm_shape differ in length ({fv.size} vs {fs.size})")
    if int(volume_bins) < 1:
        raise ValueError(f"volume_bins must be >= 1; got {volume_bins!r}")
    if int(n_boot) < 20:
        raise ValueError(f"n_boot must be >= 20; got {n_boot!r}")
    rng = np.random.default_rng(seed)
    qs = np.quantile(dv, np.linspace(0, 1, int(volume_bins) + 1))
    vedges = np.unique(qs)
    vedges[0], vedges[-1] = -np.inf, np.inf
    nvb = vedges.size - 1
    vb_d = np.clip(np.searchsorted(vedges, dv, side="right") - 1, 0, nvb - 1)
    vb_f = np.clip(np.searchsorted(vedges, fv, side="right") - 1, 0, nvb - 1)
    n_d = np.bincount(vb_d, minlength=nvb)
    n_f = np.bincount(vb_f, minlength=nvb)
    usable = (n_d > 0) & (n_f > 0)
    keep_d = usable[vb_d]
    covered = float(keep_d.mean())
    if not keep_d.any():
        raise ValueError("the FCM cells and the DEM cells have no volume range in common")
    sedges = _edges(np.concatenate([ds, fs]), shape_bins)
    h_dem = _hist(ds[keep_d], sedges)
    w = np.where(usable[vb_f], n_d[vb_f] / np.maximum(n_f[vb_f], 1), 0.0)
    h_fcm_w = _hist(fs, sedges, weights=w)
    js = js_divergence(h_dem, h_fcm_w)
    js_raw = js_divergence(_hist(ds, sedges), _hist(fs, sedges))

    members = [np.flatnonzero(vb_f == b) for b in range(nvb)]
    null = np.empty(int(n_boot))
    m_f = fs.size
    for k in range(int(n_boot)):
        # a synthetic DEM sample drawn from the FCM under the null (as many cells per volume bin as the DEM has) ...
        picks = [m[rng.integers(0, m.size, n_d[b])] for b, m in enumerate(members) if usable[b]]
        synth = fs[np.concatenate(picks)]
        # ... against a resample of the reference itself, reweighted afresh: the null carries the reference's own
        # sampling noise as well as the test sample's (without it, a large test sample against a finite reference
        # rejects a true null most of the time)
        ref = rng.integers(0, m_f, m_f)
        nb_ref = np.bincount(vb_f[ref], minlength=nvb)
        w_ref = np.where(usable[vb_f[ref]] & (nb_ref[vb_f[ref]] > 0),
                         n_d[vb_f[ref]] / np.maximum(nb_ref[vb_f[ref]], 1), 0.0)
        null[k] = js_divergence(_hist(synth, sedges), _hist(fs[ref], sedges, weights=w_ref))
    p = (1.0 + np.sum(null >= js)) / (1.0 + null.size)

    def by_bin(vb, s):
        tot = np.bincount(vb, weights=s, minlength=nvb)
        cnt = np.bincount(vb, minlength=nvb)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(cnt > 0, tot / cnt, np.nan)

    return EqualVolumeTest(
        js_raw=js_raw,
        js=js,
        null=null,
        p_value=float(p),
        covered=covered,
        volume_edges=vedges,
        shape_edges=sedges,
        dem_shape_by_volume=by_bin(vb_d, ds),
        fcm_shape_by_volume=by_bin(vb_f, fs),
        n_dem=int(dv.size),
        n_fcm=int(fv.size),
    )


@dataclass(frozen=True)
class Calibration:
    """False rejections of :func:`equal_volume_test` when the null holds (:func:`calibrate_equal_volume`).

    Attributes
    ----------
    trials : int
    rejections : int
        Trials with p < ``alpha``.
    alpha : float
        The nominal level.
    false_rejection_rate : float
        rejections / trials.
    p_values : ndarray, shape (trials,)
    n_test, n_reference : int
        The sizes of each trial's two samples.
    """

    trials: int
    rejections: int
    alpha: float
    false_rejection_rate: float
    p_values: np.ndarray
    n_test: int
    n_reference: int


def calibrate_equal_volume(fcm_volume: Any, fcm_shape: Any, n_test: int, trials: int = 200, alpha: float = 0.05,
                           volume_bins: int = 8, shape_bins: int = 20, n_boot: int = 100,
                           seed: int = 0) -> Calibration:
    """How often :func:`equal_volume_test` rejects a true null: free cells against free cells.

    Each trial splits the free cells at random into a "test" sample of ``n_test`` cells (standing in for the
    packing's cells of that order: the size used) and a disjoint reference of the rest, and tests one against the
    other; under the null, p < ``alpha`` should happen in a fraction ``alpha`` of the trials.

    Parameters
    ----------
    fcm_volume, fcm_shape : array_like, shape (m,)
        The free cells of one order (m > n_test).
    n_test : int
        Cells in each trial's test sample.
    trials : int
        Number of trials (>= 1; a rate needs hundreds: a caller may pool the trials of several calls, as chapter 06
        does over its pairs).
    alpha : float
        Nominal level.
    volume_bins, shape_bins : int
        As :func:`equal_volume_test`.
    n_boot : int
        Null rounds of each trial's test (>= 20; 100 resolves p to 0.01).
    seed : int
    """
    fv, fs = _clean(fcm_volume, "fcm_volume"), _clean(fcm_shape, "fcm_shape")
    if fv.size != fs.size:
        raise ValueError(f"fcm_volume and fcm_shape differ in length ({fv.size} vs {fs.size})")
    n_test = int(n_test)
    if not 2 <= n_test < fv.size - 1:
        raise ValueError(f"n_test must be in [2, {fv.size - 2}] (the free cells are split in two); got {n_test}")
    if int(trials) < 1:
        raise ValueError(f"trials must be >= 1; got {trials!r}")
    rng = np.random.default_rng(seed)
    ps = np.empty(int(trials))
    for k in range(int(trials)):
        perm = rng.permutation(fv.size)
        test, ref = perm[:n_test], perm[n_test:]
        ps[k] = equal_volume_test(fv[test], fs[test], fv[ref], fs[ref], volume_bins=volume_bins,
                                  shape_bins=shape_bins, n_boot=n_boot, seed=int(rng.integers(2**31))).p_value
    rejections = int(np.count_nonzero(ps < alpha))
    return Calibration(trials=int(trials), rejections=rejections, alpha=float(alpha),
                       false_rejection_rate=rejections / int(trials), p_values=ps, n_test=n_test,
                       n_reference=int(fv.size - n_test))
