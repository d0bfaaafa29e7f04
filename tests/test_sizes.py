"""Grain sizes: the paper's log-normal diameters, and an exponential that gives the same bits on every CPU."""

import math

import numpy as np
import pytest

from quadrons import sizes
from quadrons.sizes import lognormal_diameters, parent_mean_diameter, parent_mode_diameter, portable_exp


def _exp_scalar(x: float) -> float:
    """The algorithm of portable_exp in Python floats (each operation correctly rounded, as IEEE 754 requires)."""
    k = round(x * sizes._INV_LN2)  # half to even, as numpy.rint
    r = (x - k * sizes._LN2_HI) - k * sizes._LN2_LO
    acc = sizes._EXP_TAYLOR[-1]
    for c in sizes._EXP_TAYLOR[-2::-1]:
        acc = acc * r + c
    return math.ldexp(acc, k)


def test_portable_exp_is_within_its_stated_accuracy():
    """Within 4 ulp of libm's exp (itself within 1 ulp) from -700 to 700 and on the radii's range."""
    x = np.concatenate([np.linspace(-700.0, 700.0, 20001), np.random.default_rng(1).normal(0.0, 0.3, 20000)])
    got = portable_exp(x)
    want = np.array([math.exp(v) for v in x])
    assert np.all(np.abs(got - want) <= 4 * np.spacing(want))
    assert portable_exp(0.0) == 1.0 and portable_exp(np.zeros((2, 3))).shape == (2, 3)


def test_portable_exp_is_the_same_bits_as_its_scalar_definition():
    """numpy's elementwise + and x are correctly rounded whatever SIMD path it takes, so the array result equals the
    same steps done one float at a time in Python: bit for bit, on any machine (unlike numpy.exp)."""
    x = np.clip(np.random.default_rng(7).normal(0.0, 1.0, 5000) * np.repeat([0.2, 3.0, 60.0, 200.0], 1250), -700, 700)
    got = portable_exp(x)
    want = np.array([_exp_scalar(float(v)) for v in x])
    assert got.tobytes() == want.tobytes()


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), 701.0])
def test_portable_exp_refuses_what_it_does_not_cover(bad):
    with pytest.raises(ValueError, match=r"\|x\| <= 700"):
        portable_exp(np.array([0.0, bad]))


def test_lognormal_diameters_have_the_papers_moments():
    """Median D0 = 1, mean D0 exp(sigma^2/2) = 1.020, ln D of standard deviation sigma (200,000 draws: standard
    errors 4.5e-4 on the mean of ln D, 3.2e-4 on its spread)."""
    d = lognormal_diameters(200_000, sigma=0.2, rng=3)
    ln = np.log(d)
    assert abs(ln.mean()) < 5 * 0.2 / math.sqrt(d.size)
    assert abs(ln.std() - 0.2) < 5 * 0.2 / math.sqrt(2 * d.size)
    assert abs(d.mean() - parent_mean_diameter(0.2)) < 5 * d.std() / math.sqrt(d.size)
    assert parent_mode_diameter(0.2) == pytest.approx(0.961, abs=5e-4)
    assert lognormal_diameters(10, rng=3).tobytes() == lognormal_diameters(10, rng=3).tobytes()
