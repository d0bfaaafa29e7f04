"""The uniform-measure test: JS divergence and the equal-volume null on synthetic ensembles with known answers."""

import math

import numpy as np
import pytest

from quadrons import uniform_measure as um
from quadrons.uniform_measure import divergence, equal_volume_test, js_divergence


def test_js_divergence_known_values():
    assert js_divergence(np.array([1.0, 2.0, 3.0]), np.array([2.0, 4.0, 6.0])) == pytest.approx(0.0, abs=1e-15)
    assert js_divergence(np.array([1.0, 0.0]), np.array([0.0, 1.0])) == pytest.approx(1.0)
    # p = (1, 0), q = (1/2, 1/2): m = (3/4, 1/4)
    expected = 0.5 * math.log2(4 / 3) + 0.5 * (0.5 * math.log2(2 / 3) + 0.5 * math.log2(2))
    assert js_divergence(np.array([1.0, 0.0]), np.array([0.5, 0.5])) == pytest.approx(expected, rel=1e-12)
    a, b = np.array([3.0, 1.0, 2.0]), np.array([1.0, 1.0, 5.0])
    assert js_divergence(a, b) == pytest.approx(js_divergence(b, a))
    with pytest.raises(ValueError, match="same bins"):
        js_divergence(np.ones(3), np.ones(4))


def test_divergence_separates_same_from_different():
    rng = np.random.default_rng(0)
    same = divergence(rng.gamma(3, 1, 4000), rng.gamma(3, 1, 20000), n_boot=100)
    diff = divergence(rng.gamma(3, 1, 4000), rng.gamma(3, 1.3, 20000), n_boot=100)
    assert same.js < 2 * same.null_q95
    assert diff.js > 5 * diff.null_q95
    assert diff.ci_low <= diff.js <= diff.ci_high * 1.5
    assert same.dem_density.sum() == pytest.approx(1.0)


def _geometric(n, rng):
    """A 'geometric ensemble': volume and shape correlated (elongated cells are smaller)."""
    shape = 1 + rng.gamma(2, 0.25, n)
    volume = rng.gamma(6, 1, n) / shape
    return volume, shape


def test_equal_volume_null_holds_for_a_volume_only_selection():
    """DEM cells picked from the geometric ensemble with a weight depending on volume only: the null holds."""
    rng = np.random.default_rng(1)
    fv, fs = _geometric(200_000, rng)
    keep = rng.random(fv.size) < np.exp(-fv / 3)  # Boltzmann-like weight of the volume
    dv, ds = fv[keep][:8000], fs[keep][:8000]
    fv2, fs2 = _geometric(100_000, np.random.default_rng(2))
    t = equal_volume_test(dv, ds, fv2, fs2, n_boot=200, seed=3)
    assert t.js_raw > t.js  # reweighting by volume removes most of the raw difference
    assert t.p_value > 0.01
    assert t.covered == pytest.approx(1.0)


def test_equal_volume_null_rejected_for_a_shape_selection():
    """Cells picked preferring round shapes (a mechanical-stability-like bias): rejected at equal volume."""
    rng = np.random.default_rng(4)
    fv, fs = _geometric(200_000, rng)
    keep = rng.random(fv.size) < np.exp(-fv / 3) * np.exp(-2.0 * (fs - 1))
    dv, ds = fv[keep][:8000], fs[keep][:8000]
    fv2, fs2 = _geometric(100_000, np.random.default_rng(5))
    t = equal_volume_test(dv, ds, fv2, fs2, n_boot=200, seed=6)
    assert t.p_value < 0.01
    assert t.js > 3 * t.null_q95
    # at equal volume the selected cells are rounder than the geometric ones
    ok = np.isfinite(t.dem_shape_by_volume) & np.isfinite(t.fcm_shape_by_volume)
    assert np.all(t.dem_shape_by_volume[ok] < t.fcm_shape_by_volume[ok])


def test_bad_input():
    with pytest.raises(ValueError, match="dem_volume must be finite; element 1"):
        equal_volume_test([1.0, np.nan], [1.0, 1.0], [1.0], [1.0])
    with pytest.raises(ValueError, match="differ in length"):
        equal_volume_test([1.0, 2.0], [1.0], [1.0], [1.0])
    with pytest.raises(ValueError, match="is empty"):
        divergence([], [1.0])


def test_equal_volume_test_is_calibrated_when_the_null_holds():
    """Free cells against free cells (a shape that depends on the volume, as real cells' does): a 4,000-cell test
    sample against a 10,000-cell reference rejects at nominal 5% in about 5% of 100 trials (binomial sd 2.2%: within
    [0, 12%]); the earlier null, which held the reference fixed, rejected about half the time at such sizes."""
    rng = np.random.default_rng(1)
    m = 14_000
    vol = rng.gamma(4.0, 0.25, m)
    shape = 1 + rng.exponential(0.2 + 0.1 * vol, m)
    cal = um.calibrate_equal_volume(vol, shape, n_test=4000, trials=100, n_boot=50, seed=2)
    assert cal.trials == 100 and cal.n_test == 4000 and cal.n_reference == 10_000
    assert 0.0 <= cal.false_rejection_rate <= 0.12
    assert np.all((cal.p_values > 0) & (cal.p_values <= 1))
    with pytest.raises(ValueError, match="n_test must be in"):
        um.calibrate_equal_volume(vol[:100], shape[:100], n_test=100)
