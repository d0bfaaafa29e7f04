"""quadrons.statistics: analytic values, known distributions, exact identities, one-line errors on bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import integrate, special

from quadrons import statistics as st

# The paper's regular-polygon values (NOTES.md), e = 3 ... 10.
PAPER_V_RPC = [0.1838, 0.3183, 0.4381, 0.5513, 0.6610, 0.7685, 0.8745, 0.9797]


def synthetic_cells(n_cells=3000, seed=0, p=(0.3, 0.3, 0.2, 0.1, 0.06, 0.04)):
    """Cells of order 3..8, each with exactly e quadrons; v depends on e (mean 0.2 e)."""
    rng = np.random.default_rng(seed)
    order = rng.choice(np.arange(3, 3 + len(p)), size=n_cells, p=p)
    cell = np.repeat(np.arange(n_cells), order)
    cell_order = np.repeat(order, order)
    v = rng.gamma(2.0, 0.1 * cell_order)
    return order, cell, cell_order, v


def sample_u_form(n, b, alpha, rng):
    """Draw from P(u) proportional to u / (1 + b u) exp(-alpha u) by inverting its CDF on a fine grid."""
    grid = np.linspace(0.0, 40.0 / alpha, 200_001)
    dens = grid / (1 + b * grid) * np.exp(-alpha * grid)
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(grid))])
    return np.interp(rng.random(n), cdf / cdf[-1], grid)


# ------------------------------------------------------------------------------------------------ normalisations


def test_normalised_volumes_and_u():
    area = np.array([1.0, -2.0, 3.0, 2.0])  # a signed area: only |V_q| enters
    np.testing.assert_allclose(st.normalised_volumes(area, 0.5), [2.0, 4.0, 6.0, 4.0])
    u = st.u_values(area)
    np.testing.assert_allclose(u, [0.5, 1.0, 1.5, 1.0])
    assert u.mean() == pytest.approx(1.0)


def test_vbar_from_packing_fraction_is_the_exact_identity():
    # phi' = sum V_g / sum V_q and z = N_q / N_g', so vbar = mean V_q / mean V_g = 1 / (phi' z)
    rng = np.random.default_rng(3)
    vg = rng.uniform(0.5, 1.0, 100)
    vq = rng.uniform(0.1, 0.5, 400)
    phi_prime, z = vg.sum() / vq.sum(), vq.size / vg.size
    assert st.vbar_from_packing_fraction(phi_prime, z) == pytest.approx(vq.mean() / vg.mean(), rel=1e-12)


def test_euler_mean_order():
    assert st.euler_mean_order(4.0) == 4.0  # square lattice: z = e = 4
    assert st.euler_mean_order(3.0) == 6.0  # honeycomb: z = 3, hexagons
    assert st.euler_mean_order(6.0) == 3.0  # triangular: z = 6, triangles
    z = np.array([3.2, 3.5, 3.94])
    np.testing.assert_allclose(st.euler_mean_order(st.euler_mean_order(z)), z)  # an involution
    assert st.euler_mean_order(3.941) == pytest.approx(4.0608, abs=1e-4)


def test_v_rpc_matches_the_paper():
    np.testing.assert_allclose(st.v_rpc(np.arange(3, 11)), PAPER_V_RPC, atol=5e-5)
    assert st.v_rpc(4) == pytest.approx(1 / np.pi)
    assert isinstance(st.v_rpc(6), float)


def test_v_rpc_is_the_regular_polygon_quadron_area():
    # e touching discs of diameter 1 on a regular e-gon of side 1: the polygon area over e, over the disc area
    for e in range(3, 11):
        polygon = e / (4 * math.tan(math.pi / e))
        assert st.v_rpc(e) == pytest.approx(polygon / e / (math.pi / 4), rel=1e-12)


def test_gamma_ratio():
    e = np.array([3, 4, 6])
    vbar = 0.9 * st.v_rpc(e)
    g = st.gamma_ratio(e, vbar, 0.01 * np.ones(3))
    np.testing.assert_allclose(g.gamma, 0.9)
    np.testing.assert_allclose(g.error, 0.01 / st.v_rpc(e))
    e_out, gamma, err = g  # a tuple
    assert np.isnan(st.gamma_ratio(e, vbar).error).all()


# ------------------------------------------------------------------------------------------------ PDFs and means


def test_histogram_pdf_matches_numpy_and_normalises_by_the_total():
    rng = np.random.default_rng(1)
    x = rng.normal(size=5000)
    pdf = st.histogram_pdf(x, bins=30, range=(-2, 2), n_boot=0)
    counts, edges = np.histogram(x, bins=30, range=(-2, 2))
    np.testing.assert_array_equal(pdf.edges, edges)
    np.testing.assert_allclose(pdf.density, counts / (x.size * np.diff(edges)))
    # normalised by all values: integrates to the fraction inside the range, not to 1
    inside = np.mean(np.abs(x) <= 2)
    assert np.sum(pdf.density * pdf.widths) == pytest.approx(inside)
    assert inside < 0.99
    np.testing.assert_array_equal(pdf.counts, counts)
    assert np.isnan(pdf.error).all()


def test_histogram_pdf_edges_value_on_the_last_edge_counts():
    pdf = st.histogram_pdf([0.0, 0.5, 1.0], bins=[0.0, 0.5, 1.0], n_boot=0)
    np.testing.assert_array_equal(pdf.counts, [1, 2])


def test_bootstrap_error_matches_the_binomial_error():
    rng = np.random.default_rng(2)
    x = rng.random(20_000)
    pdf = st.histogram_pdf(x, bins=10, range=(0, 1), n_boot=400, seed=5)
    p = pdf.counts / x.size
    expected = np.sqrt(p * (1 - p) / x.size) / pdf.widths
    np.testing.assert_allclose(pdf.error, expected, rtol=0.15)


def test_cluster_bootstrap_sees_correlated_values():
    # each group holds m identical copies: resampling groups is resampling the distinct values, so the error is
    # that of the distinct values, sqrt(m) times the naive (value-resampled) error
    rng = np.random.default_rng(4)
    m, n_groups = 6, 4000
    base = rng.random(n_groups)
    x = np.repeat(base, m)
    groups = np.repeat(np.arange(n_groups), m)
    naive = st.histogram_pdf(x, 10, (0, 1), n_boot=300, seed=1)
    cluster = st.histogram_pdf(x, 10, (0, 1), groups=groups, n_boot=300, seed=1)
    distinct = st.histogram_pdf(base, 10, (0, 1), n_boot=300, seed=1)
    np.testing.assert_allclose(cluster.density, naive.density)
    ratio = np.mean(cluster.error / naive.error)
    assert ratio == pytest.approx(math.sqrt(m), rel=0.15)
    np.testing.assert_allclose(cluster.error, distinct.error, rtol=0.25)
    assert cluster.n_units == n_groups and naive.n_units == m * n_groups


def test_bootstrap_is_deterministic_given_a_seed():
    x = np.random.default_rng(0).random(3000)
    a = st.histogram_pdf(x, 20, n_boot=50, seed=7)
    b = st.histogram_pdf(x, 20, n_boot=50, seed=7)
    c = st.histogram_pdf(x, 20, n_boot=50, seed=8)
    np.testing.assert_array_equal(a.error, b.error)
    assert not np.array_equal(a.error, c.error)
    assert st.bootstrap_mean(x, seed=3) == st.bootstrap_mean(x, seed=3)


def test_bootstrap_mean():
    rng = np.random.default_rng(6)
    x = rng.normal(2.0, 3.0, size=10_000)
    mean, stderr = st.bootstrap_mean(x, n_boot=400, seed=1)
    assert mean == pytest.approx(x.mean())
    assert stderr == pytest.approx(x.std() / math.sqrt(x.size), rel=0.15)
    # groups of m identical values: the error of the distinct values
    base = x[:2000]
    gm, gerr = st.bootstrap_mean(np.repeat(base, 5), groups=np.repeat(np.arange(2000), 5), n_boot=400, seed=1)
    assert gm == pytest.approx(base.mean())
    assert gerr == pytest.approx(base.std() / math.sqrt(base.size), rel=0.15)
    assert math.isnan(st.bootstrap_mean(x, n_boot=0).stderr)


def test_results_are_frozen_and_serialisable():
    x = np.random.default_rng(0).random(500)
    edges = np.linspace(0, 1, 11)
    pdf = st.histogram_pdf(x, edges, n_boot=10)
    with pytest.raises(Exception):
        pdf.n = 3
    with pytest.raises(ValueError):
        pdf.density[0] = 1.0  # read-only
    edges[0] = -1.0  # the caller's array is neither frozen nor shared
    assert pdf.edges[0] == 0.0
    d = pdf.to_dict(lists=True)
    assert json.loads(json.dumps(d))["n"] == 500
    assert set(d) == {"edges", "centres", "density", "error", "n", "n_units", "n_boot"}
    dist = st.cell_order_distribution([3, 4, 4, 5], n_boot=10)
    assert json.dumps(dist.to_dict(lists=True))
    assert st.collapsed_order_density(dist).to_dict()["y"].shape == (3,)


# ------------------------------------------------------------------------------------------------ cell orders


def test_cell_order_distribution():
    order, *_ = synthetic_cells(n_cells=5000, seed=1)
    dist = st.cell_order_distribution(order, n_boot=300, seed=2)
    np.testing.assert_array_equal(dist.e, np.arange(3, 9))
    assert dist.q.sum() == pytest.approx(1.0)
    assert dist.e_mean == pytest.approx(order.mean())
    assert dist.quadron_fraction.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(dist.error, np.sqrt(dist.q * (1 - dist.q) / order.size), rtol=0.2)
    assert dist.e_mean_error == pytest.approx(order.std() / math.sqrt(order.size), rel=0.2)
    # the errors depend on the counts alone: the cells listed in another order (a digest lists them sorted) give
    # the same bits
    shuffled = st.cell_order_distribution(np.random.default_rng(5).permutation(order), n_boot=300, seed=2)
    assert np.array_equal(shuffled.error, dist.error) and shuffled.e_mean_error == dist.e_mean_error
    assert np.array_equal(st.cell_order_distribution(np.sort(order), n_boot=300, seed=2).error, dist.error)


def test_collapsed_order_density_is_a_density_in_e_prime():
    # e' steps by 1/e_mean^2, and sum_e e_mean e Q(e) / e_mean^2 = 1 (NOTES.md item 4)
    order, *_ = synthetic_cells(seed=2)
    dist = st.cell_order_distribution(order, n_boot=20)
    e_prime, y, y_err = st.collapsed_order_density(dist)
    np.testing.assert_allclose(np.diff(e_prime), 1 / dist.e_mean**2)
    assert np.sum(y) / dist.e_mean**2 == pytest.approx(1.0, rel=1e-12)
    assert st.collapse_variable(dist.e_mean, dist.e_mean) == pytest.approx(0.0)
    np.testing.assert_allclose(y_err, dist.e_mean * dist.e * dist.error)


def test_truncated_gaussian_normalisation_needs_the_cut_at_minus_0076():
    """NOTES.md item 5: the printed normalisation 1 + erf(0.076/(sqrt2 sigma)) integrates to 1 only over e' > -0.076."""
    sigma = 0.082

    def printed(x):  # the paper's eq. (gaussian) exactly as printed
        return math.sqrt(2 / math.pi) / (sigma * (1 + special.erf(0.076 / (math.sqrt(2) * sigma)))) * np.exp(
            -(x**2) / (2 * sigma**2)
        )

    over_minus = integrate.quad(printed, -0.076, np.inf)[0]
    over_plus = integrate.quad(printed, 0.076, np.inf)[0]
    assert over_minus == pytest.approx(1.0, abs=1e-10)
    x_cut = 0.076 / (math.sqrt(2) * sigma)
    assert over_plus == pytest.approx((1 - special.erf(x_cut)) / (1 + special.erf(x_cut)), rel=1e-8)
    assert over_plus < 0.22  # with a cut at +0.076 the printed curve would hold a fifth of the mass
    # ours equals the printed curve with the defaults, and stays normalised for any cut
    x = np.linspace(-0.3, 0.4, 71)
    np.testing.assert_allclose(st.truncated_gaussian(x), printed(x), rtol=1e-12)
    for cut in (-0.1, 0.0, 0.076):
        total = integrate.quad(lambda t: st.truncated_gaussian(t, sigma, cut), cut, np.inf)[0]
        assert total == pytest.approx(1.0, abs=1e-10)


def test_truncated_gaussian_is_evaluated_below_the_cut_unless_asked():
    # do not cut data: the e = 3 point at low z lies just beyond -0.076 and must be compared with the curve
    below = np.array([-0.09])
    assert st.truncated_gaussian(below)[0] > 1.0
    assert st.truncated_gaussian(below, truncate=True)[0] == 0.0
    z = 3.3
    e_mean = st.euler_mean_order(z)
    assert st.collapse_variable(3, e_mean) < st.PAPER_E_CUT


def test_fit_sigma_r_recovers_the_width():
    rng = np.random.default_rng(11)
    x = np.tile(st.collapse_variable(np.arange(3, 12), 4.3), 5)  # five "systems" on one curve
    truth = st.truncated_gaussian(x, 0.09)
    err = 0.02 * truth + 0.01
    y = truth + err * rng.standard_normal(x.size)
    fit = st.fit_sigma_r(x, y, err)
    assert abs(fit.params["sigma_r"] - 0.09) < 3 * fit.errors["sigma_r"]
    assert fit.errors["sigma_r"] < 0.003
    assert 0.5 < fit.reduced_chi2 < 1.6 and fit.dof == x.size - 1
    free = st.fit_sigma_r(x, y, err, free_cut=True)
    assert abs(free.params["e_cut"] - st.PAPER_E_CUT) < 3 * free.errors["e_cut"]
    unweighted = st.fit_sigma_r(x, y)
    assert math.isnan(unweighted.chi2) and unweighted.rms_residual > 0
    assert abs(unweighted.params["sigma_r"] - 0.09) < 0.005


def test_fit_sigma_r_on_the_paper_curve_is_exact():
    x = st.collapse_variable(np.arange(3, 10), 4.06)
    fit = st.fit_sigma_r(x, st.truncated_gaussian(x), sigma0=0.05)
    assert fit.params["sigma_r"] == pytest.approx(st.PAPER_SIGMA_R, rel=1e-6)


# ------------------------------------------------------------------------------------------------ P(u)


def test_fit_pu_recovers_alpha_of_a_gamma_law():
    # gamma k = 2, rate 2 (mean 1, as u has): f(u) = A u, i.e. b = 0, alpha = 2, A = 4
    u = np.random.default_rng(21).gamma(2.0, 0.5, size=50_000)
    fit = st.fit_pu(u, n_boot=100, seed=1)
    assert fit.alpha == pytest.approx(2.0, abs=0.03)
    assert abs(fit.alpha - 2.0) < 4 * fit.alpha_error
    assert fit.at_bound == ("b",) and fit.params["b"] == 0.0 and math.isnan(fit.errors["b"])
    assert fit.params["A"] == pytest.approx(4.0, rel=0.03)
    assert 0.6 < fit.reduced_chi2 < 1.5
    assert fit.norm == pytest.approx(1.0, abs=0.01)
    assert fit.ks < 0.01
    np.testing.assert_allclose(fit.density([0.5]), 4 * 0.5 * np.exp(-1.0), rtol=0.03)


def test_fit_pu_recovers_a_rational_prefactor():
    u = sample_u_form(50_000, b=1.5, alpha=2.5, rng=np.random.default_rng(22))
    fit = st.fit_pu(u, n_boot=100, seed=2, n_boot_fit=10)
    assert fit.at_bound == ()
    assert abs(fit.alpha - 2.5) < 4 * fit.alpha_error and fit.alpha_error < 0.05
    assert abs(fit.params["b"] - 1.5) < 4 * fit.errors["b"]
    assert 0.5 * fit.alpha_error < fit.alpha_boot_error < 2 * fit.alpha_error
    assert fit.reduced_chi2 < 1.6


def test_fit_pu_form_matters():
    # gamma k = 3 vanishes as u^2: the default u/(1+bu) cannot follow it, u(u+a)/(1+bu) can
    u = np.random.default_rng(23).gamma(3.0, 1 / 3, size=30_000)
    default = st.fit_pu(u, n_boot=50, seed=3)
    richer = st.fit_pu(u, n_boot=50, seed=3, form="u(u+a)/(1+bu)")
    assert default.reduced_chi2 > 10
    assert richer.reduced_chi2 < 2
    assert abs(richer.alpha - 3.0) < 3 * richer.alpha_error  # b and alpha trade off: a wide error, honestly
    assert default.alpha_error < richer.alpha_error


# ------------------------------------------------------------------------------------------------ decomposition


def test_decomposition_holds_to_round_off():
    order, cell, cell_order, v = synthetic_cells(seed=3)
    check = st.decomposition_check(v, cell_order, order, bins=40, range=(0, 3))  # some v beyond the range
    assert check.count_mismatch == 0
    np.testing.assert_array_equal(check.quadrons_per_order, check.e * check.cells_per_order)
    assert check.max_abs_diff < 1e-12
    assert check.direct.max() > 0.1
    # the form printed in the paper (no 1/e_mean) is off by a factor e_mean
    assert np.max(np.abs(check.reconstructed * order.mean() - check.direct)) > 0.1


def test_decomposition_breaks_when_a_quadron_is_missing():
    order, cell, cell_order, v = synthetic_cells(seed=3)
    keep = np.ones(v.size, bool)
    keep[np.flatnonzero(cell_order == 3)[:30]] = False
    check = st.decomposition_check(v[keep], cell_order[keep], order, bins=40)
    assert check.count_mismatch == 30
    assert check.max_abs_diff > 1e-4


def test_conditional_pdfs_and_means():
    order, cell, cell_order, v = synthetic_cells(n_cells=4000, seed=4)
    pdfs = st.conditional_pdfs(v, cell_order, bins=30, groups=cell, n_boot=50, seed=1)
    assert list(pdfs) == [3, 4, 5, 6, 7, 8]
    for e, pdf in pdfs.items():
        assert np.sum(pdf.density * pdf.widths) == pytest.approx(1.0)  # default range covers all of v
        assert pdf.n == np.count_nonzero(cell_order == e)
        assert pdf.n_units == np.count_nonzero(order == e)
        np.testing.assert_array_equal(pdf.edges, pdfs[3].edges)  # common bins
    e, mean, err = st.conditional_means(v, cell_order, groups=cell, n_boot=200, seed=1)
    np.testing.assert_array_equal(e, np.arange(3, 9))
    np.testing.assert_allclose(mean, 0.2 * e, rtol=0.05)  # gamma(2, 0.1 e) has mean 0.2 e
    assert np.all(np.abs(mean - 0.2 * e) < 4 * err)
    # per-order streams: a PDF does not depend on which other orders are present
    only5 = st.conditional_pdfs(v[cell_order == 5], cell_order[cell_order == 5], bins=pdfs[5].edges,
                                groups=cell[cell_order == 5], n_boot=50, seed=1)
    np.testing.assert_array_equal(only5[5].error, pdfs[5].error)


# ------------------------------------------------------------------------------------------------ collapse metric


def test_ks_distance():
    assert st.ks_distance([1, 2, 3], [1, 2, 3]) == 0.0
    assert st.ks_distance([0, 1], [2, 3]) == 1.0
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=400), rng.normal(0.3, 1, size=300)
    from scipy.stats import ks_2samp

    assert st.ks_distance(a, b) == pytest.approx(ks_2samp(a, b).statistic)


@pytest.mark.parametrize("metric", ["ks", "l1"])
def test_collapse_metric_same_distribution(metric):
    rng = np.random.default_rng(31)
    samples = [rng.gamma(2.0, 0.5, size=n) for n in (8000, 9000, 10_000)]
    res = st.collapse_metric(samples, metric=metric, n_boot=100, seed=1)
    assert res.ratio < 1.3
    assert res.p_value > 0.01
    assert res.null.shape == (300,)
    assert res.pairwise[res.worst_pair] == res.spread


@pytest.mark.parametrize("metric", ["ks", "l1"])
def test_collapse_metric_different_distributions(metric):
    rng = np.random.default_rng(32)
    n = 20_000  # gamma k = 2 vs k = 3, both of mean 1
    samples = [rng.gamma(2.0, 0.5, size=n), rng.gamma(2.0, 0.5, size=n), rng.gamma(3.0, 1 / 3, size=n)]
    res = st.collapse_metric(samples, metric=metric, n_boot=100, seed=1)
    assert res.ratio > 4
    assert res.p_value == 0.0
    assert 2 in res.worst_pair


def test_collapse_metric_pooled_null_and_groups():
    rng = np.random.default_rng(33)
    groups, samples = [], []
    for _ in range(4):
        base = rng.gamma(2.0, 0.5, size=2000)
        samples.append(np.repeat(base, 4) + 1e-3 * rng.standard_normal(8000))  # 4 correlated values per cell
        groups.append(np.repeat(np.arange(2000), 4))
    naive = st.collapse_metric(samples, n_boot=60, seed=2)
    cluster = st.collapse_metric(samples, groups=groups, n_boot=60, seed=2)
    pooled = st.collapse_metric(samples, groups=groups, n_boot=60, seed=2, null="pooled")
    assert cluster.null_q95 > 1.5 * naive.null_q95  # clusters carry less information than their size says
    assert cluster.ratio < 1.3
    assert naive.ratio > cluster.ratio
    assert pooled.null.shape == (60,) and pooled.ratio < 1.3


# ------------------------------------------------------------------------------------------------ shape vs gamma


def test_shape_gamma_correlation():
    rng = np.random.default_rng(41)
    e_values = np.array([3, 4, 5, 6, 7])
    orders, aspects, gammas = [], [], []
    for mu_index in range(5):  # five systems; more elongated cells at higher "mu"
        order = rng.choice(e_values, size=4000)
        aspect = 1.0 + rng.exponential(0.2 + 0.05 * mu_index + 0.03 * order)
        orders.append(order)
        aspects.append(aspect)
        mean_aspect = np.array([aspect[order == e].mean() for e in e_values])
        gammas.append(1.2 - 0.5 * mean_aspect)  # gamma falls exactly linearly with the mean aspect ratio
    res = st.shape_gamma_correlation(e_values, gammas, orders, aspects, n_boot=200, seed=1)
    np.testing.assert_allclose(res.r, -1.0, atol=1e-12)
    assert res.within_e == pytest.approx(-1.0) and res.pooled == pytest.approx(-1.0)
    np.testing.assert_array_equal(res.n_systems, 5)
    assert np.all(res.r_interval[:, 1] <= -0.9)  # aspect-ratio noise only: the line stays a line
    # a missing order (nan gamma in 3 of 5 systems) has too few systems for r
    for g in gammas[:3]:
        g[0] = np.nan
    res2 = st.shape_gamma_correlation(e_values, gammas, orders, aspects, n_boot=0)
    assert math.isnan(res2.r[0]) and res2.n_systems[0] == 2
    assert np.isnan(res2.r_interval).all()


def test_shape_gamma_correlation_accepts_gamma_ratios():
    e_values = np.array([3, 4])
    rng = np.random.default_rng(42)
    orders = [rng.choice(e_values, 200) for _ in range(3)]
    aspects = [1 + rng.random(200) * (k + 1) for k in range(3)]
    ratios = [st.gamma_ratio([4, 3], [0.2, 0.1 + 0.01 * k], [0.001, 0.001]) for k in range(3)]
    res = st.shape_gamma_correlation(e_values, ratios, orders, aspects, n_boot=50)
    # nan aspect ratios (cells that wrap) are left out, not an error
    aspects_nan = [np.where(np.arange(200) < 5, np.nan, a) for a in aspects]
    res_nan = st.shape_gamma_correlation(e_values, ratios, orders, aspects_nan, n_boot=0)
    keep = np.arange(200) >= 5
    assert res_nan.mean_aspect[0, 0] == pytest.approx(aspects[0][keep & (orders[0] == 3)].mean())
    np.testing.assert_allclose(res.gamma[:, 0], [(0.1 + 0.01 * k) / st.v_rpc(3) for k in range(3)])
    assert res.r[0] > 0.9


# ------------------------------------------------------------------------------------------------ bad input


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: st.normalised_volumes([1.0, 2.0, np.nan], 1.0), "area must be finite; element 2 is nan"),
        (lambda: st.normalised_volumes([1.0], -1.0), "mean_grain_area must be > 0"),
        (lambda: st.u_values([0.0, 0.0]), "all zero"),
        (lambda: st.histogram_pdf(np.ones((2, 2))), "x must be 1-D"),
        (lambda: st.histogram_pdf([]), "x is empty"),
        (lambda: st.histogram_pdf([1.0, np.inf]), "x must be finite; element 1 is inf"),
        (lambda: st.histogram_pdf([1.0, 2.0], bins=0), "bins must be a positive integer"),
        (lambda: st.histogram_pdf([1.0, 2.0], bins=[0, 1, 1]), "must increase strictly"),
        (lambda: st.histogram_pdf([1.0, 2.0], range=(2, 1)), "range must be finite with lo < hi"),
        (lambda: st.histogram_pdf([1.0, 2.0], n_boot=1), "n_boot must be 0 or an integer >= 2"),
        (lambda: st.histogram_pdf([1.0, 2.0], groups=[1]), "groups must have one entry per value"),
        (lambda: st.histogram_pdf([1.0, 2.0], groups=[1, 1.5]), "groups must be integers; element 1 is 1.5"),
        (lambda: st.cell_order_distribution([3, 0, 4]), "order must be >= 1; element 1 is 0"),
        (lambda: st.euler_mean_order(2.0), "z must be finite and > 2"),
        (lambda: st.v_rpc([3, 2]), "e must be >= 3; element 1 is 2"),
        (lambda: st.gamma_ratio([3, 4], [0.1]), "e and vbar must have the same length; got 2 and 1"),
        (lambda: st.fit_sigma_r([0.0, 0.1], [1.0, 1.0], [0.1, 0.0]), "y_err must be > 0; element 1 is 0.0"),
        (lambda: st.truncated_gaussian(0.0, sigma_r=0.0), "sigma_r must be > 0"),
        (lambda: st.fit_pu([1.0, -1.0]), "u must be >= 0; element 1 is -1.0"),
        (lambda: st.fit_pu(np.ones(100), form="gauss"), "form must be one of"),
        (lambda: st.fit_pu(np.random.default_rng(0).random(20), bins=10), "bins have >= 5 values"),
        (lambda: st.decomposition_check([1.0, 2.0], [3], [3]), "v and cell_order must have the same length"),
        (lambda: st.conditional_means([1.0, 2.0], [3, 3.5]), "cell_order must be integers; element 1 is 3.5"),
        (lambda: st.collapse_metric([np.ones(3)]), "at least 2 systems"),
        (lambda: st.collapse_metric(np.ones(3)), "sequence of arrays"),
        (lambda: st.collapse_metric([np.ones(3), np.ones(3)], metric="chi2"), "metric must be 'ks' or 'l1'"),
        (lambda: st.collapse_metric([np.ones(3), np.ones(3)], groups=[None]), "one entry per sample"),
        (lambda: st.collapsed_order_density({"e": [3]}), "must be an OrderDistribution"),
        (
            lambda: st.shape_gamma_correlation([3], [[1.0], [1.0]], [[3], [3]], [[0.5], [1.0]]),
            "aspect_by_system[0] must be >= 1 and finite (or nan); element 0 is 0.5",
        ),
    ],
)
def test_bad_input_gives_a_one_line_value_error(call, message):
    with pytest.raises(ValueError) as info:
        call()
    text = str(info.value)
    assert message in text
    assert "\n" not in text


def test_fit_pu_shifted_form_recovers_a_cut():
    """u = c + Gamma(k=2, rate alpha): f(s) = A s with s = u - c, so the shifted form must find c and alpha."""
    from quadrons import statistics as S

    rng = np.random.default_rng(7)
    c, alpha = 0.2, 2.5
    u = c + rng.gamma(2.0, 1.0 / alpha, 200_000)
    fit = S.fit_pu(u, bins=60, form="s(s+a)/(1+bs)")
    assert fit.params["c"] == pytest.approx(c, abs=0.02)
    assert fit.params["alpha"] == pytest.approx(alpha, rel=0.05)
    plain = S.fit_pu(u, bins=60, form="u(u+a)/(1+bu)")
    assert fit.reduced_chi2 < plain.reduced_chi2


# ------------------------------------------------------------------------------------- the FCM's prediction of v


def test_vbar_prediction_is_the_decomposition_with_the_systems_own_q():
    order, cell, cell_order, v = synthetic_cells()
    means = st.conditional_means(v, cell_order, n_boot=0)
    own = dict(zip(means.e.tolist(), means.mean.tolist()))
    pred = st.vbar_prediction(order, own)
    # with the system's own v(e) the prediction is exactly its mean v (each cell of order e has e quadrons)
    assert pred.vbar == pytest.approx(v.mean(), rel=1e-12)
    assert pred.coverage == 1.0 and np.isclose(pred.weight.sum(), 1.0)
    q = np.array([np.mean(order == e) for e in pred.e])
    assert np.allclose(pred.weight, pred.e * q / order.mean())
    # a reference lower at every order predicts a lower mean (the FCM as a lower bound)
    lower = st.vbar_prediction(order, {e: 0.9 * m for e, m in own.items()})
    assert lower.vbar == pytest.approx(0.9 * v.mean(), rel=1e-12)


def test_vbar_prediction_extrapolates_gamma_above_the_largest_order():
    order = np.array([3, 4, 4, 9])
    ref = {3: 0.9 * st.v_rpc(3), 4: 0.8 * st.v_rpc(4)}
    pred = st.vbar_prediction(order, ref)
    assert pred.e.tolist() == [3, 4, 9]
    assert pred.vbar_by_order[2] == pytest.approx(0.8 * st.v_rpc(9))  # gamma held at its e = 4 value
    assert pred.coverage == pytest.approx((3 + 8) / 20)
    with pytest.raises(ValueError, match="extrapolate=True"):
        st.vbar_prediction(order, ref, extrapolate=False)
    with pytest.raises(ValueError, match="below the largest"):
        st.vbar_prediction(np.array([3, 5]), {3: 0.2, 6: 0.6})
    for bad, message in (({}, "empty"), ([0.2], "mapping"), ({2: 0.1}, "integers >= 3"), ({3: -1.0}, "positive")):
        with pytest.raises(ValueError, match=message):
            st.vbar_prediction(order, bad)


def test_collapse_metric_spread_error_is_the_sampling_error_of_the_ks_distance():
    """Two exponentials of rates 1 and 1.2 (20,000 values each): the KS distance sits at x* = ln 1.2 / 0.2, where its
    sampling error is sqrt(F_a(1-F_a)/n + F_b(1-F_b)/n) = 0.0048; the bootstrap gives it within 25 %. Each value
    repeated in clusters of 4 (4 times the values, the same information) with those clusters as the groups: the
    same error, where resampling the values alone would halve it."""
    rng = np.random.default_rng(35)
    n = 20_000
    a, b = rng.exponential(1.0, n), rng.exponential(1 / 1.2, n)
    res = st.collapse_metric([a, b], n_boot=300, seed=3)
    x = math.log(1.2) / 0.2
    fa, fb = 1 - math.exp(-x), 1 - math.exp(-1.2 * x)
    want = math.sqrt(fa * (1 - fa) / n + fb * (1 - fb) / n)
    assert res.spread_error == pytest.approx(want, rel=0.25)
    groups = [np.repeat(np.arange(n), 4)] * 2
    clustered = st.collapse_metric([np.repeat(a, 4), np.repeat(b, 4)], groups=groups, n_boot=300, seed=3)
    naive = st.collapse_metric([np.repeat(a, 4), np.repeat(b, 4)], n_boot=300, seed=3)
    assert clustered.spread_error == pytest.approx(want, rel=0.25)
    assert naive.spread_error < 0.7 * clustered.spread_error
