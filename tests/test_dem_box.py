"""The stress servo of the periodic box (``quadrons.dem.box``): the per-axis form and the invariant form."""

import numpy as np
import pytest

from quadrons.dem.box import servo_strain_rate, servo_strain_rates

EPS = np.finfo(np.float64).eps
SIGMA_C = 1e-5
EDOT_MAX = 3e-4


def _rates(stress, gain=1.0, gain_dev=0.0):
    edot = np.zeros(2)
    servo_strain_rates(np.asarray(stress, dtype=np.float64), SIGMA_C, EDOT_MAX, gain, gain_dev, edot)
    return edot


def _stresses(count=200, seed=0):
    rng = np.random.default_rng(seed)
    s = np.zeros((count, 4))
    s[:, 0] = SIGMA_C * rng.uniform(0.0, 3.0, count)
    s[:, 3] = SIGMA_C * rng.uniform(0.0, 3.0, count)
    s[:, 1] = s[:, 2] = SIGMA_C * rng.normal(0.0, 0.1, count)
    return s


def test_without_a_deviatoric_gain_each_length_follows_its_own_stress_bit_for_bit():
    for s in _stresses():
        e = _rates(s, gain=2.0)
        assert e[0] == servo_strain_rate(s[0], SIGMA_C, EDOT_MAX, 2.0)
        assert e[1] == servo_strain_rate(s[3], SIGMA_C, EDOT_MAX, 2.0)


def test_the_invariant_form_never_exceeds_the_largest_rate():
    for gain_dev in (0.5, 1.0, 3.0, 30.0):
        e = np.array([_rates(s, gain_dev=gain_dev) for s in _stresses(seed=1)])
        assert np.all(np.abs(e) <= EDOT_MAX)


def test_the_deviatoric_gain_acts_on_the_anisotropy_alone():
    """Mean stress at the target: no volume change, the two lengths move oppositely at gain_dev q / sigma_c."""
    for q in (1e-8, -3e-8, 2e-7):
        s = [SIGMA_C + q, 0.0, 0.0, SIGMA_C - q]
        e = _rates(s, gain=1.0, gain_dev=4.0)
        expect = EDOT_MAX * float(np.clip(4.0 * q / SIGMA_C, -1, 1))
        assert e[0] == pytest.approx(expect, rel=8 * EPS, abs=8 * EPS * EDOT_MAX)
        assert e[1] == pytest.approx(-expect, rel=8 * EPS, abs=8 * EPS * EDOT_MAX)


def test_with_equal_gains_and_no_clipping_the_two_forms_agree_to_rounding():
    """g (s_xx - c)/c = g (p - c)/c + g q/c exactly in real arithmetic; in floating point a few roundings of terms of
    size (|p| + |q|)/c: the bound 8 eps g (|p| + |q| + c)/c edot_max."""
    rng = np.random.default_rng(2)
    for _ in range(200):
        sxx, syy = SIGMA_C * (1 + rng.uniform(-0.2, 0.2, 2))  # within 1/gain of the target for gain 2: no clipping
        s = [sxx, 0.0, 0.0, syy]
        a, b = _rates(s, gain=2.0), _rates(s, gain=2.0, gain_dev=2.0)
        p, q = (sxx + syy) / 2, abs(sxx - syy) / 2
        bound = 8 * EPS * 2.0 * (p + q + SIGMA_C) / SIGMA_C * EDOT_MAX
        assert np.all(np.abs(a - b) <= bound)
