"""quadrons.evidence: the numbers the claims are judged by, the same from the records and from a digest."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from quadrons import digest, ensemble, evidence, statistics, structure
from quadrons.verdicts import RULES


@pytest.fixture(scope="module")
def smoke4(smoke_lis_dis_assemblies):
    """The four smoke packings LIS and DIS at mu = 0.01 and 10, their specs and records (``conftest.py``)."""
    specs, packings = smoke_lis_dis_assemblies
    systems = [structure.structure_of(p, s) for p, s in zip(packings, specs)]
    return specs, systems


def test_packing_numbers_are_means_over_seeds_and_nan_where_absent():
    rows = [{"initial_state": "LIS", "mu": 0.01, "z_mean": 3.9, "phi": 0.83},
            {"initial_state": "LIS", "mu": 0.01, "z_mean": 4.0, "phi": 0.85},
            {"initial_state": "DIS", "mu": 10.0, "z_mean": 3.2, "phi": 0.80},
            {"initial_state": "DIS", "mu": 0.5, "z_mean": 3.5, "phi": 0.82}]
    n = evidence.packing_numbers(rows)
    assert n["z_LIS_mu001"] == pytest.approx(3.95) and n["phi_LIS_mu001"] == pytest.approx(0.84)
    assert n["z_DIS_mu10"] == 3.2 and n["phi_DIS_mu10"] == 0.80
    assert math.isnan(n["z_IIS_mu001"]) and math.isnan(n["z_DIS_mu001"]) and math.isnan(n["phi_LIS_mu10"])
    assert len(n) == 12
    records = [SimpleNamespace(initial_state=r["initial_state"], mu=r["mu"], summary={"z_mean": r["z_mean"],
                                                                                        "phi": r["phi"]}) for r in rows]
    back = evidence.packing_numbers(records)  # records keep z_mean and phi in their summary
    assert all(back[k] == n[k] or (math.isnan(back[k]) and math.isnan(n[k])) for k in n)


def test_z_phi_scatter_vanishes_on_one_curve():
    """z exactly quadratic in phi' (and not in phi): no scatter about one curve in phi', some in phi."""
    rng = np.random.default_rng(1)
    phi_prime = np.linspace(0.70, 0.80, 9)
    phi = phi_prime + rng.uniform(0.0, 0.03, phi_prime.size)
    z = 3.0 + 40.0 * (phi_prime - 0.70) ** 2 + 2.0 * (phi_prime - 0.70)
    systems = [SimpleNamespace(summary={"z_mean": a, "phi": b, "phi_prime": c}) for a, b, c in zip(z, phi, phi_prime)]
    n = evidence.z_phi_scatter(systems)
    assert n["zfit_rms_phi_prime"] < 1e-10 < n["zfit_rms_phi"]
    assert n["zfit_ratio"] < 1e-6


def test_evidence_gives_every_number_the_rules_read(smoke4):
    specs, systems = smoke4
    ev = evidence.evidence(systems, n_boot=20)
    assert sorted(ev) == sorted(evidence.CHAPTERS)
    for r in RULES:
        if r.chapter in evidence.CHAPTERS:
            missing = set(r.reads) - set(ev[r.chapter])
            assert not missing, f"rule {r.key} reads {sorted(missing)}, which evidence() does not compute"


def test_evidence_agrees_with_the_records(smoke4):
    specs, systems = smoke4
    ev = evidence.evidence(systems, n_boot=20)
    by = {(s.initial_state, s.mu): s for s in systems}
    p01 = ev["01_packing"]
    assert p01["z_LIS_mu001"] == by["LIS", 0.01].summary["z_mean"]
    assert p01["phi_DIS_mu10"] == by["DIS", 10.0].summary["phi"]
    assert math.isnan(p01["z_IIS_mu001"])  # no IIS among these four
    p03 = ev["03_cell_order"]
    low = [float(np.mean(s.order >= 6)) for s in systems if s.mu == 0.01]
    assert p03["large_low"] == pytest.approx(np.mean(low), rel=1e-15)
    # sigma_r: the unweighted fit on the collapsed Q(e) of every assembly (the same fit chapter 08 makes from a
    # digest's counts)
    collapsed = [statistics.collapsed_order_density(statistics.cell_order_distribution(s.order, n_boot=0))
                 for s in systems]
    x, y, _ = (np.concatenate(parts) for parts in zip(*collapsed))
    fit = statistics.fit_sigma_r(x, y, None)
    assert p03["sigma_r"] == pytest.approx(fit.params["sigma_r"], rel=1e-7)  # inputs 1 ulp apart; curve_fit xtol 1.5e-8
    assert p03["e_cut_free_err"] > 0 and p03["ks_collapsed"] > 0
    p04 = ev["04_conditional_pdfs"]
    assert 0 <= p04["n_above_rpc"] <= p04["n_points"] > 0
    assert p04["argmin_low"] in range(3, 13) and p04["mu_low"] == 0.01 and p04["mu_high"] == 10.0
    p02 = ev["02_phi_prime"]
    assert p02["pu_form"] in statistics.PU_FORMS and p02["ratio_u"] > 0 and p02["alpha"] > 0


def test_evidence_is_deterministic(smoke4):
    specs, systems = smoke4
    a = evidence.evidence(systems, n_boot=20)
    b = evidence.evidence(systems, n_boot=20)
    for chapter in a:
        assert a[chapter].keys() == b[chapter].keys()
        for k in a[chapter]:
            x, y = a[chapter][k], b[chapter][k]
            assert x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y)), (chapter, k)


def test_digest_carries_the_evidence_exactly(smoke4, tmp_path):
    specs, systems = smoke4
    ens = digest.digest_ensemble(specs, n_boot=20, fcm_cells=FCM_CELLS)
    direct = evidence.evidence(systems, n_boot=20)
    packings = ensemble.run(specs, progress=False)
    direct.update(evidence.fcm_evidence(evidence.tessellate_runs(packings, specs), FCM_CELLS, n_boot=20))
    assert ens.provenance["evidence"] == sorted(direct) == sorted(evidence.CHAPTERS + evidence.FCM_CHAPTERS)
    assert ens.provenance["fcm_cells"] == FCM_CELLS and ens.provenance["fcm_seed"] == 0
    ens.save(tmp_path / "d")
    back = digest.load(tmp_path / "d")
    for chapter, numbers in direct.items():
        for k, x in numbers.items():
            y = back.evidence[chapter][k]
            assert x == y or (math.isnan(x) and math.isnan(y)), (chapter, k, x, y)
    # a digest saved without evidence into the same folder must not keep the old one
    digest.EnsembleDigest(assemblies=ens.assemblies, provenance=ens.provenance).save(tmp_path / "d")
    assert not (tmp_path / "d" / "evidence.json").exists() and digest.load(tmp_path / "d").evidence == {}


def test_evidence_of_nothing_is_an_error():
    with pytest.raises(ValueError, match="systems is empty"):
        evidence.evidence([])


# ------------------------------------------------------------------------------ chapters 05-06: the free cell model
FCM_CELLS = 2000  # per order: enough for every number to be defined, fast


@pytest.fixture(scope="module")
def fcm_runs(smoke4):
    """The four smoke packings tessellated with both vertices, and a small free cell model at every order."""
    specs, _ = smoke4
    packings = ensemble.run(specs, progress=False)
    runs = evidence.tessellate_runs(packings, specs)
    free = {e: ensemble.cached_free_cells(e, FCM_CELLS, seed=0, angles="simplex", solved="consecutive")
            for e in evidence.FCM_ORDERS}
    return runs, free


def test_tessellated_runs_carry_both_vertices(smoke4, fcm_runs):
    """Each run: the records equal structure_of with either vertex; the quadron areas of the disc-centre cells sum
    to the cells' areas, and with either vertex to the box's (the vertex moves area between cells, never out of the
    packing)."""
    from quadrons import tessellate

    specs, systems = smoke4
    runs, _ = fcm_runs
    packings = ensemble.run(specs, progress=False)
    for r, s, spec, p in zip(runs, systems, specs, packings):
        assert (r.mu, r.initial_phi, r.seed) == (spec.mu, spec.initial_phi, spec.seed)
        assert np.array_equal(r.record.v, s.v) and np.array_equal(r.record.order, s.order)
        centre = tessellate(p, grain_vertex="centre")
        assert np.array_equal(r.record_centre.v, structure.structure_of(p, spec, tessellation=centre).v)
        assert not np.array_equal(r.record.v, r.record_centre.v)  # the vertex does move area
        box = p.box[0] * p.box[1] / centre.mean_grain_area
        assert r.cells["v"].sum() == pytest.approx(r.cells["volume"].sum(), rel=1e-12)
        if not np.any(centre.wraps):
            assert r.cells["volume"].sum() == pytest.approx(box, rel=1e-12)
            assert r.record.v.sum() == pytest.approx(box, rel=1e-12) and r.record_centre.v.sum() == pytest.approx(box, rel=1e-12)
        assert r.cells["order"].size == r.record_centre.n_cells
        visits = sum(n for n, _ in r.disc_area_visits.values())
        assert visits == centre.cell_order.size  # every quadron is one grain visit


def test_free_cell_evidence_agrees_with_direct_computation(fcm_runs):
    runs, free = fcm_runs
    fce = evidence.free_cell_evidence(runs, free)
    n = fce.numbers
    assert (n["e_lo"], n["e_hi"]) == (3, 12)
    for e, fc in free.items():
        assert n[f"gamma_fcm_e{e}"] == fc.gamma
    assert n["gamma_fcm_min"] == min(fc.gamma for fc in free.values())
    # the mean quadron volume does not depend on the vertex (the areas tile the box either way)
    assert n["vbar_change"] < 1e-12
    # gamma(3) with the disc centre minus with the centroid, averaged over the assemblies that have >= 5 triangles
    diffs = []
    for r in runs:
        g = []
        for rec in (r.record, r.record_centre):
            sel = rec.cell_order == 3
            g.append(rec.v[sel].mean() / statistics.v_rpc(3) if np.count_nonzero(rec.order == 3) >= 5 else np.nan)
        diffs.append(g[1] - g[0])
    assert n["dem_vertex_e3"] == pytest.approx(np.nanmean(diffs), rel=1e-12)
    assert n["fcm_dem_gap_e3"] == pytest.approx(free[3].gamma - fce.by_order.loc[3, "centroid"], rel=1e-15)
    # the bound of Fig. 21: the prediction with each assembly's own Q(e)
    below = 0
    for s in fce.assemblies:
        pred = statistics.vbar_prediction(s.order, {e: fc.v_mean for e, fc in free.items()})
        below += pred.vbar < s.v.mean()
    assert n["n_below"] == below and n["n_assemblies"] == len(runs) == 4
    assert 0 <= n["n_above_fcm_sig"] <= len(runs) - below  # only those above the bound can be above it by 2 errors
    # Fig. 20 at mu = 10: FCM mean minus the packings' pooled mean, per order
    v10 = np.concatenate([s.v[s.cell_order == 4] for s in fce.assemblies if s.mu == 10.0])
    assert n["mu20"] == 10.0 and n["d20_centroid_e4"] == pytest.approx(free[4].v_mean - v10.mean(), rel=1e-12)
    assert n["mu_low"] == 0.01 and n["argmin_centroid_low"] in range(3, 13)
    assert 0.5 < n["size_lo"] <= n["size_hi"] < 1.5
    # the RPC bound with the disc-centre vertex: the points are the (assembly, e >= 3) with >= 5 cells, and gamma
    # is each one's mean centre-vertex quadron volume over v_RPC(e), computed here directly
    points = above = 0
    for s in fce.assemblies_centre:
        for e in range(3, int(s.order.max()) + 1):
            if np.count_nonzero(s.order == e) >= 5:
                points += 1
                above += s.v[s.cell_order == e].mean() / statistics.v_rpc(e) > 1
    assert n["n_points_centre"] == points > 0 and n["n_above_rpc_centre"] == above
    assert 0 <= n["n_above_rpc_sig_centre"] <= above


def test_uniform_measure_evidence_counts_its_tests(fcm_runs):
    runs, free = fcm_runs
    ume = evidence.uniform_measure_evidence(runs, free, n_boot=20, n_null=50, min_cells=5)
    n = ume.numbers
    # the comparisons: every (order, friction) with at least min_cells cells that have an aspect ratio
    expected = []
    for e in evidence.UNIFORM_ORDERS:
        for mu in (0.01, 10.0):
            cells = sum(np.count_nonzero((r.record_centre.order == e) & np.isfinite(r.record_centre.aspect_ratio))
                        for r in runs if r.mu == mu)
            assert ume.counts.loc[e, f"mu = {mu:g}"] == cells
            if cells >= 5:
                expected.append((e, mu))
    assert ume.pairs == expected and n["n_pairs"] == n["n_tests"] == len(expected) > 0
    assert len(ume.divergences) == 2 * len(expected) and len(ume.tests) == len(expected)
    assert 0 <= n["n_bonf"] <= n["n_p05"] <= n["n_tests"] and n["p_min"] == 1 / 51
    assert (ume.equal_volume["p"] >= n["p_min"]).all() and (ume.equal_volume["p"] <= 1).all()
    assert n["n_rounder"] == int((ume.equal_volume["packings - model, mean aspect"] < 0).sum())
    with pytest.raises(ValueError, match=r"no ensemble of order\(s\) \[9\]"):
        evidence.uniform_measure_evidence(runs, {e: free[e] for e in range(3, 9)}, orders=[3, 9])


def test_fcm_evidence_gives_every_number_the_rules_read(fcm_runs):
    runs, _ = fcm_runs
    ev = evidence.fcm_evidence(runs, FCM_CELLS, n_boot=20)
    assert sorted(ev) == sorted(evidence.FCM_CHAPTERS)
    for r in RULES:
        if r.chapter in evidence.FCM_CHAPTERS:
            missing = set(r.reads) - set(ev[r.chapter])
            assert not missing, f"rule {r.key} reads {sorted(missing)}, which fcm_evidence() does not compute"
    # fcm_evidence keeps only the means of the orders chapter 06 does not compare: the same numbers as the full model
    runs, free = fcm_runs
    full = evidence.free_cell_evidence(runs, free).numbers
    assert full.keys() == ev["05_free_cell_model"].keys()
    for k, x in full.items():
        y = ev["05_free_cell_model"][k]
        assert x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y)), k
    again = evidence.fcm_evidence(runs, FCM_CELLS, n_boot=20)  # the free cells now come from the cache
    for chapter in ev:
        for k, x in ev[chapter].items():
            y = again[chapter][k]
            assert x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y)), (chapter, k)


def test_fcm_evidence_of_nothing_is_an_error(fcm_runs):
    runs, free = fcm_runs
    with pytest.raises(ValueError, match="runs is empty"):
        evidence.free_cell_evidence([], free)
    with pytest.raises(ValueError, match="free_cells is empty"):
        evidence.free_cell_evidence(runs, {})


def _orders(state, mu, counts):
    """A record of cells of orders 3, 4, ... with the given counts."""
    order = np.repeat(np.arange(3, 3 + len(counts)), counts)
    return SimpleNamespace(initial_state=state, mu=mu, order=order)


def test_qe_initial_state_ks_is_the_largest_cdf_gap_with_a_bootstrap_error():
    """Two states with the same Q(e) at mu = 0.01 give a KS of 0 (and an error of the size of the sampling noise,
    ~ 1/sqrt(n)); at mu = 10 moving 10 % of the cells from e = 4 to e = 6 gives KS = 0.1 exactly; a mu with one
    state only is nan."""
    same = [400, 400, 200]
    moved = [400, 300, 200, 100]  # cells of order 3, 4, 5, 6
    rows = [_orders("LIS", 0.01, same), _orders("DIS", 0.01, same), _orders("LIS", 10.0, [400, 400, 200, 0]),
            _orders("DIS", 10.0, moved), _orders("IIS", 10.0, [400, 400, 200]), _orders("LIS", 0.5, same)]
    n = evidence.qe_initial_state_ks(rows, n_boot=400)
    assert n["qe_ks_mu001"] == 0.0 and 0.005 < n["qe_ks_err_mu001"] < 0.03
    assert n["qe_ks_mu10"] == pytest.approx(0.1, abs=1e-12) and 0 < n["qe_ks_err_mu10"] < 0.03
    assert math.isnan(n["qe_ks_mu05"]) and math.isnan(n["qe_ks_err_mu05"]) and math.isnan(n["qe_ks_mu01"])
    assert evidence.mu_tag(0.01) == "mu001" and evidence.mu_tag(0.2) == "mu02" and evidence.mu_tag(10) == "mu10"


def test_free_cut_bootstrap_error_shrinks_as_one_over_root_n():
    """The cut's cluster-bootstrap error is a sampling error: four times the cells (same Q(e)) halve it, to within
    the bootstrap's own scatter (200 resamples: about 5 % on each error)."""
    q = np.array([0.12, 0.40, 0.26, 0.12, 0.06, 0.03, 0.01])  # orders 3..9, an e_mean near 4.5

    def records(scale):
        counts = np.round(q * 4000 * scale).astype(int)
        return [_orders("LIS", 0.01, counts), _orders("DIS", 0.01, np.roll(counts, 0))]

    e1 = evidence.free_cut_bootstrap(records(1), n_boot=200, seed=1)
    e4 = evidence.free_cut_bootstrap(records(4), n_boot=200, seed=1)
    assert 0 < e4 < e1 and 1.6 < e1 / e4 < 2.5
    assert math.isnan(evidence.free_cut_bootstrap(records(1), n_boot=1))


def test_gamma_minimum_sets_accept_every_order_within_two_errors():
    """gamma per state: the mean over its assemblies at the orders every one of them has >= 100 cells of; the
    accepted set is every order within 2 errors of the smallest (error of the difference)."""
    from quadrons.statistics import GammaRatio

    e = np.array([3, 4, 5, 6, 7, 8])
    deep = GammaRatio(e, np.array([0.95, 0.90, 0.85, 0.858, 0.90, 0.80]), np.full(6, 0.005))
    flat = GammaRatio(e, np.array([0.95, 0.90, 0.87, 0.86, 0.90, 0.80]), np.full(6, 0.005))
    many = np.repeat(e, [500, 500, 500, 500, 500, 20])  # order 8 too rare in this assembly: left out everywhere
    rare = np.repeat(e, [500, 500, 500, 500, 500, 500])
    n = evidence.gamma_minimum_sets(["LIS", "LIS", "DIS"], [deep, deep, flat], [many, rare, rare])
    # LIS: min at 5 (0.85); 6 at 0.858 is within 2 x hypot(0.0035, 0.0035) = 0.010 of it, 4 (0.90) is not; the
    # 0.80 at e = 8 is left out (20 cells in one assembly)
    assert n["gamma_argmin_LIS"] == 5 and n["gamma_set_LIS"] == "5,6" and n["gamma_hit_LIS"] == 1.0
    # DIS alone has all orders: the minimum is 0.80 at e = 8, nothing else within 2 errors
    assert n["gamma_argmin_DIS"] == 8 and n["gamma_set_DIS"] == "8" and n["gamma_hit_DIS"] == 0.0
    assert math.isnan(n["gamma_hit_IIS"]) and n["gamma_set_IIS"] == ""


def test_rpc_bound_numbers_count_points_and_violations():
    from quadrons.statistics import GammaRatio

    a = GammaRatio(np.array([3, 4]), np.array([1.05, 0.9]), np.array([0.01, 0.01]))
    b = GammaRatio(np.array([3, 4, 5]), np.array([1.005, 0.8, 0.7]), np.array([0.01, 0.01, 0.01]))
    assert evidence.rpc_bound_numbers([a, b]) == {"n_points": 5, "n_above_rpc": 2, "n_above_rpc_sig": 1}
    assert evidence.rpc_bound_numbers([a], "_centre") == {"n_points_centre": 2, "n_above_rpc_centre": 1,
                                                          "n_above_rpc_sig_centre": 1}


def test_rpc_violations_count_only_beyond_two_errors():
    from quadrons.statistics import GammaRatio

    g = GammaRatio(np.array([3, 4, 5, 6]), np.array([1.03, 1.01, 0.9, 1.002]), np.array([0.01, 0.01, 0.01, np.nan]))
    assert evidence.rpc_violations([g]) == 2  # 1.03 (3 errors above) and 1.002 (no error: above at all)
    assert evidence.rpc_violations([g], n_errors=5) == 1


def test_pu_tail_numbers_see_an_exponential_tail_and_its_rate():
    """Gamma-distributed u (shape 2, scale 1/2: ln P = ln u - 2u, nearly straight far out) against a tail of
    density exp(-(u/1.5)^4) (ln P quartic): the first departs from a line by little over its range and its slope is
    near -2 + 1/u (-1.7 at u = 3.5); the second bends by more than the rule's 0.2. Two assemblies whose rates
    differ by 20 % differ in slope by more than 10 %."""
    from quadrons.digest import U_EDGES

    st = statistics
    rng = np.random.default_rng(8)
    expo = [st.histogram_pdf(rng.gamma(2.0, 0.5, 400_000), U_EDGES, n_boot=0) for _ in range(2)]
    n = evidence.pu_tail_numbers(expo)
    assert n["pu_tail_curvature"] < 0.1 and n["pu_tail_slope_dev"] < 0.05
    assert -2.0 < n["pu_tail_slope"] < -1.5 and n["pu_tail_lo"] < n["pu_tail_hi"]
    quartic = [st.histogram_pdf(1.5 * rng.gamma(0.25, 1.0, 400_000) ** 0.25, U_EDGES, n_boot=0) for _ in range(2)]
    assert evidence.pu_tail_numbers(quartic)["pu_tail_curvature"] > 0.2  # about 0.3: bent, by the rule
    mixed = [expo[0], st.histogram_pdf(rng.gamma(2.0, 0.6, 400_000), U_EDGES, n_boot=0)]
    assert evidence.pu_tail_numbers(mixed)["pu_tail_slope_dev"] > 0.10


def test_cluster_mean_error_is_the_error_of_independent_clusters():
    """Values repeated 4 times within each cluster carry the information of one value per cluster: the error is
    that of the 5,000 independent values, sigma / sqrt(5000), within the 2 % a sample of 5,000 gives; resampling the
    20,000 values as independent would halve it."""
    rng = np.random.default_rng(4)
    base = rng.normal(1.0, 0.3, 5000)
    err = evidence.cluster_mean_error(np.repeat(base, 4), np.repeat(np.arange(5000), 4))
    assert err == pytest.approx(0.3 / math.sqrt(5000), rel=0.03)
    assert evidence.cluster_mean_error(base, np.arange(5000)) == pytest.approx(base.std(ddof=1) / math.sqrt(5000),
                                                                               rel=1e-3)


def test_fcm_rises_count_only_rises_beyond_two_errors_after_the_minimum():
    gamma = {8: 0.90, 9: 0.88, 10: 0.885, 11: 0.91, 12: 0.89}
    err = {e: 0.004 for e in gamma}
    # minimum at 9; 10 lies 0.005 above (< 2 x 0.0057), 11 lies 0.03 above, 12 0.01 above (> 0.0113? no: 0.010)
    assert evidence.fcm_rises(gamma, err) == 1
    assert evidence.fcm_rises(gamma, {e: 0.0 for e in gamma}) == 3  # without errors every rise counts
    assert evidence.fcm_rises({3: 0.9, 4: 0.8}, {}) == 0  # minimum at the last order: nothing after it


def test_marginal_roundness_counts_orders_beyond_two_errors():
    """Packing cells of aspect ~ 1.2 against free cells of ~ 1.5 (2,000 each): rounder at every order; the highest
    mu's cells more elongated (1.3 against 1.1); a model with the packings' own shapes: rounder at none."""
    rng = np.random.default_rng(6)

    def cells(mean, n=2000):
        return 1 + rng.exponential(mean - 1, n)

    orders = np.repeat([5, 6, 7, 8], 500)
    dem = {0.01: {"aspect": cells(1.1), "order": orders}, 10.0: {"aspect": cells(1.3), "order": orders}}
    fcm = {e: {"aspect": cells(1.5)} for e in (5, 6, 7, 8)}
    n = evidence.marginal_roundness(dem, fcm)
    assert n["n_round_orders"] == n["n_rounder_marginal"] == 4 and n["n_trend_orders"] == n["n_elongating"] == 4
    assert -0.4 < n["d_aspect_marginal_e6"] < -0.2
    same = {e: {"aspect": np.concatenate([dem[0.01]["aspect"][orders == e], dem[10.0]["aspect"][orders == e]])}
            for e in (5, 6, 7, 8)}
    assert evidence.marginal_roundness(dem, same)["n_rounder_marginal"] == 0


def test_sigma_r_per_assembly_fits_each_assembly_and_its_trend_with_z():
    """Three assemblies whose Q(e) are the same: the same sigma_r each; their spread in z then gives no trend
    (slope 0 to the fit's precision)."""
    counts = [120, 400, 260, 130, 60, 20, 10]
    rows = []
    for state, z in (("LIS", 3.9), ("IIS", 3.6), ("DIS", 3.3)):
        r = _orders(state, 0.01, counts)
        r.summary = {"z_mean": z}
        rows.append(r)
    n = evidence.sigma_r_per_assembly(rows)
    assert n["sigma_r_LIS_mu001"] == n["sigma_r_DIS_mu001"] and 0.03 < n["sigma_r_LIS_mu001"] < 0.2
    assert abs(n["sigma_r_z_slope"]) < 1e-9 and n["sigma_r_min"] == n["sigma_r_max"]


# ------------------------------------------------------------------- the numbers the chapters' text quotes (chapters)
def test_convergence_numbers_read_packing_metadata_and_digest_summaries():
    metadata = [{"converged": True, "steps": 1200, "convergence": {"position_fluctuation": 1e-10,
                                                                   "force_fluctuation": 3e-7, "stress_error": 2e-4}},
                {"converged": False, "steps": 900, "convergence": {"position_fluctuation": 4e-10,
                                                                    "force_fluctuation": None, "stress_error": 1e-4}},
                {"converged": True, "steps": 5000}]  # no convergence figures
    n = evidence.convergence_numbers(metadata)
    assert n == {"n_converged": 2, "max_position_fluctuation": 4e-10, "max_force_fluctuation": 3e-7,
                 "max_stress_error": 2e-4, "steps_min": 900, "steps_max": 5000}
    assert type(n["n_converged"]) is int and type(n["steps_min"]) is int
    # a digest's summary holds the same names, flat
    flat = [{k: v for k, v in m.items() if k != "convergence"} | m.get("convergence", {}) for m in metadata]
    assert evidence.convergence_numbers(flat) == n
    only = evidence.convergence_numbers([{"steps": 3}])
    assert only["n_converged"] == 0 and math.isnan(only["max_stress_error"]) and only["steps_max"] == 3
    with pytest.raises(ValueError, match="no 'steps'"):
        evidence.convergence_numbers([{"steps": 3}, {"converged": True}])
    with pytest.raises(ValueError, match="metadata is empty"):
        evidence.convergence_numbers([])


def test_initial_state_table_has_one_row_per_state_and_seed():
    def run(phi0, seed, mu, gap, pressure):
        spec = SimpleNamespace(initial_phi=phi0, seed=seed, mu=mu)
        packing = SimpleNamespace(n_grains=100, metadata={"initial_state": {
            "events_per_disc": 50.0, "pressure_z": 8.0, "min_gap": gap, "contact_pressure": pressure}})
        return spec, packing

    runs = [run(0.76, 0, 0.01, 1e-3, 0.0), run(0.76, 0, 10.0, 9.0, 9.0),  # the same initial state: first row kept
            run(0.84, 0, 0.01, 2e-4, -3e-12), run(0.84, 1, 0.01, 5e-4, 1e-12)]
    table = evidence.initial_state_table(*zip(*runs))
    assert list(table.columns) == ["state", "seed", *evidence.INITIAL_STATE_COLUMNS]
    assert list(zip(table["state"], table["seed"])) == [("LIS", 0), ("DIS", 0), ("DIS", 1)]
    assert table["smallest gap / D0"].tolist() == [1e-3, 2e-4, 5e-4]
    n = evidence.initial_state_numbers(table)
    assert (n["initial_gap_min"], n["initial_pressure_max"]) == (2e-4, 3e-12)  # the largest |pressure|
    again = evidence.initial_state_numbers(table.to_dict("records"))
    assert (again["initial_gap_min"], again["initial_pressure_max"], again["on_the_verge"]) == (
        2e-4, 3e-12, "not computed")
    bare = evidence.initial_state_table([SimpleNamespace(initial_phi=0.82, seed=0)],
                                        [SimpleNamespace(n_grains=10, metadata={})])
    assert bare["state"].tolist() == ["IIS"] and math.isnan(evidence.initial_state_numbers(bare)["initial_gap_min"])
    with pytest.raises(ValueError, match="2 specs but 1 packings"):
        evidence.initial_state_table([runs[0][0], runs[1][0]], [runs[0][1]])


def test_initial_state_numbers_judge_the_verge_from_the_dense_states_jamming_densities():
    def run(phi0, seed):
        return (SimpleNamespace(initial_phi=phi0, seed=seed, mu=0.1),
                SimpleNamespace(n_grains=100, metadata={"initial_state": {"min_gap": 1e-3, "contact_pressure": 0.0}}))

    runs = [run(0.76, 0), run(0.84, 0), run(0.84, 1)]
    jam = {(0.76, 0, 100): {"phi_j": 0.8431}, (0.84, 0, 100): {"phi_j": 0.8429}, (0.84, 1, 100): {"phi_j": 0.8449}}
    table = evidence.initial_state_table(*zip(*runs), jamming=jam)
    assert table["phi_J"].tolist() == [0.8431, 0.8429, 0.8449]
    n = evidence.initial_state_numbers(table)
    assert n["phi_j_LIS"] == 0.8431 and n["phi_j_DIS_min"] == 0.8429 and n["phi_j_DIS_max"] == 0.8449
    assert n["phi_j_DIS"] == pytest.approx(0.8439, abs=1e-12)
    assert n["phi_j_margin_min"] == pytest.approx(0.0029, abs=1e-12) and n["on_the_verge"] == "yes"
    assert math.isnan(n["phi_j_IIS"])  # the paper's three states always have their figures
    # one dense state jammed 0.0051 above phi0, past the margin: not on the verge; one at phi0 itself: neither
    for phi_j in (0.8451, 0.84):
        jam[(0.84, 1, 100)] = {"phi_j": phi_j}
        assert evidence.initial_state_numbers(evidence.initial_state_table(*zip(*runs), jamming=jam))[
            "on_the_verge"] == "no"
    # without jamming densities: nan figures and no verdict, and the text says they were not computed
    bare = evidence.initial_state_numbers(evidence.initial_state_table(*zip(*runs)))
    assert bare["on_the_verge"] == "not computed" and math.isnan(bare["phi_j_DIS"])
    assert evidence.jamming_text(bare, max_grains=5000) == ("The frictionless jamming densities of the initial "
                                                            "states were not computed at this size (they are "
                                                            "computed for states of at most 5,000 discs).")


def test_jamming_text_gives_the_dense_states_margin_and_verdict_then_the_others():
    n = {"phi_j_DIS": 0.8445, "phi_j_margin_min": 0.0045, "phi_j_margin_max": 0.0045, "on_the_verge": "yes",
         "phi_j_LIS": 0.8440, "phi_j_IIS": math.nan}
    text = evidence.jamming_text(n)
    assert text == ("Without friction the dense initial state jams at φJ = 0.8445 (0.0045 above φ0 = 0.84): "
                    "on the verge of jamming as read here (0 < φJ − 0.84 ≤ 0.005). The others jam at 0.8440 (LIS).")
    n |= {"phi_j_margin_max": 0.0066, "on_the_verge": "no", "phi_j_IIS": 0.8441}
    text = evidence.jamming_text(n)
    assert "(0.0045 to 0.0066 above φ0 = 0.84): not on the verge" in text and "jam at 0.8440 (LIS) and 0.8441 (IIS)." in text
    assert evidence.jamming_text({"on_the_verge": "no dense state", "phi_j_LIS": 0.844}) == (
        "Without friction the initial states jam at 0.8440 (LIS).")


def _volume_records(rattlers_smaller: bool):
    """Runs whose mean volumes are the paper's prediction (all quadrons, off by 1 % in the second run) and the
    exact one (the non-rattlers), with phi' above or below (1 - eta_r) phi."""
    out = []
    for k, (z, phi, eta) in enumerate([(3.9, 0.84, 0.05), (3.5, 0.82, 0.10), (3.2, 0.80, 0.15)]):
        phi_prime = (1.0 - eta) * phi * (1.02 if rattlers_smaller else 0.97)
        out.append(SimpleNamespace(summary={
            "z_mean": z, "phi": phi, "rattler_fraction": eta, "phi_prime": phi_prime,
            "v_mean": (1.01 if k == 1 else 1.0) / ((1.0 - eta) * phi * z), "v_mean_nonrattler": 1.0 / (phi_prime * z)}))
    return out


def test_vmean_numbers_measure_the_two_predictions_of_the_mean_volume():
    n = evidence.vmean_numbers(_volume_records(rattlers_smaller=True))
    assert n["dev_all"] == pytest.approx(0.01, rel=1e-12) and n["dev_nonrattler"] < 1e-14
    assert n["gap_abs_mean"] == pytest.approx(0.02, rel=1e-12) and n["gap_max"] == pytest.approx(0.02, rel=1e-12)
    assert (n["rattler_size"], n["phi_relation"]) == ("smaller", "below")
    v = [s.summary["v_mean"] for s in _volume_records(True)]
    assert (n["vmean_min"], n["vmean_max"]) == (min(v), max(v))
    m = evidence.vmean_numbers(_volume_records(rattlers_smaller=False))
    assert (m["rattler_size"], m["phi_relation"]) == ("larger", "above") and m["gap_max"] == pytest.approx(0.03)


def test_phi_prime_numbers_are_the_ranges_over_the_runs():
    rows = [{"phi": 0.84, "phi_prime": 0.80, "rattler_fraction": 0.05},
            {"phi": 0.82, "phi_prime": 0.76, "rattler_fraction": 0.08}]
    n = evidence.phi_prime_numbers(rows)
    assert n["phi_gap_mean"] == pytest.approx(0.05) and (n["phi_prime_min"], n["phi_prime_max"]) == (0.76, 0.80)
    assert (n["eta_min"], n["eta_max"]) == (0.05, 0.08)
    with pytest.raises(ValueError, match="rattler_fraction"):
        evidence.phi_prime_numbers([{"phi": 0.8, "phi_prime": 0.7}])


def test_euler_numbers_measure_the_departure_from_euler():
    z = np.array([4.0, 3.5, 3.0])
    e = 2 * z / (z - 2)  # 4, 4.667, 6
    rows = [{"z_mean": z[0], "e_mean": e[0], "euler_characteristic": 0, "n_islands": 0, "n_wrapping_cells": 0},
            {"z_mean": z[1], "e_mean": e[1] + 0.003, "euler_characteristic": 1, "n_islands": 2, "n_wrapping_cells": 1},
            {"z_mean": z[2], "e_mean": e[2] - 0.001, "euler_characteristic": -2, "n_islands": 1, "n_wrapping_cells": 0}]
    n = evidence.euler_numbers(rows)
    assert n["euler_max_dev"] == pytest.approx(0.003, rel=1e-9)
    assert (n["n_nonzero_chi"], n["n_islands"], n["n_wrapping"]) == (2, 3, 1)
    assert n["e_mean_min"] == 4.0 and n["e_mean_max"] == pytest.approx(5.999)
    exact = evidence.euler_numbers([{**r, "e_mean": float(x)} for r, x in zip(rows, e)])
    assert exact["euler_max_dev"] == 0.0


def test_decomposition_numbers_hold_to_round_off_and_count_a_missing_quadron():
    rng = np.random.default_rng(3)
    order = rng.integers(3, 9, 200)  # per cell
    cell_order = np.repeat(order, order)  # e quadrons per cell of order e
    record = {"v": rng.gamma(4.0, 0.1, cell_order.size), "cell_order": cell_order, "order": order}
    n = evidence.decomposition_numbers([record, record], bins=20)
    assert n["decomposition_max"] < 1e-12 and n["decomposition_mismatch"] == 0
    short = {"v": record["v"][1:], "cell_order": cell_order[1:], "order": order}  # one quadron of a cell lost
    bad = evidence.decomposition_numbers([record, short], bins=20)
    assert bad["decomposition_mismatch"] == 1 and bad["decomposition_max"] > 1e-6
    with pytest.raises(ValueError, match="systems is empty"):
        evidence.decomposition_numbers([])


def test_scheme_differences_find_the_largest_and_the_top_order():
    gamma = {"main": {3: 1.10, 4: 1.05, 5: 1.02, 6: 1.00, 7: 1.01},
             "uniform": {3: 1.12, 4: 1.01, 5: 1.03},  # fewer orders: compared where both have them
             "spread": {3: 1.10, 4: 1.05, 5: 1.02, 6: 1.00, 7: 1.04}}
    acceptance = {"main": {e: 0.5 for e in range(3, 8)}, "uniform": {3: 0.4, 4: 0.2, 5: 0.05},
                  "spread": {e: 0.3 for e in range(3, 8)}}
    n = evidence.scheme_differences(gamma, "main", {"uniform": "u", "spread": "s"}, acceptance=acceptance)
    assert n["d_u_max"] == pytest.approx(0.04) and n["d_u_argmax"] == 4
    assert n["d_u_e_top"] == pytest.approx(0.01) and n["e_top_u"] == 5 and n["acc_u_top"] == 0.05
    assert n["d_s_max"] == pytest.approx(0.03) and n["d_s_argmax"] == 7 and n["e_top_s"] == 7
    assert n["d_s_e_top"] == pytest.approx(0.03) and n["acc_s_top"] == 0.3
    assert "acc_u_top" not in evidence.scheme_differences(gamma, "main", {"uniform": "u"})
    with pytest.raises(ValueError, match="no scheme 'other'"):
        evidence.scheme_differences(gamma, "main", {"other": "o"})


def test_fcm_vertex_numbers_are_the_centroid_gamma_and_its_ratio():
    n = evidence.fcm_vertex_numbers({3: 1.2, 12: 1.0}, {3: 0.9, 12: 1.05}, (3, 12))
    assert n == {"fcm_centroid_e3": 0.9, "fcm_vertex_ratio_e3": 0.9 / 1.2, "fcm_centroid_e12": 1.05,
                 "fcm_vertex_ratio_e12": 1.05}


def test_evidence_carries_the_numbers_the_text_quotes(smoke4):
    """evidence() holds chapters 02's and 03's text numbers, computed as the chapters compute them (on the table of
    the runs' records), and a digest's evidence completes them from its summary where it predates them."""
    import pandas as pd

    specs, systems = smoke4
    ev = evidence.evidence(systems, n_boot=20)
    table = pd.DataFrame(structure.records(systems))
    p02, p03 = ev["02_phi_prime"], ev["03_cell_order"]
    assert p02["vmean_min"] == table["v_mean"].min() and p02["eta_max"] == table["rattler_fraction"].max()
    approx = 1.0 / ((1.0 - table["rattler_fraction"]) * table["phi"] * table["z_mean"])
    assert p02["dev_all"] == float(np.max(np.abs(table["v_mean"] / approx - 1.0)))
    assert p02["rattler_size"] in ("smaller", "larger") and p02["dev_nonrattler"] < 1e-9  # exact for non-rattlers
    assert p03["n_islands"] == int(table["n_islands"].sum()) and p03["e_mean_max"] == table["e_mean"].max()
    assert p03["euler_max_dev"] < 1e-9 and p03["decomposition_mismatch"] == 0 and p03["decomposition_max"] < 1e-9
    assert evidence.decomposition_numbers(systems, bins=50) == {k: p03[k] for k in ("decomposition_max",
                                                                                   "decomposition_mismatch")}
    # an old digest (its evidence without these numbers) is completed from its own summary table
    runs = [SimpleNamespace(summary={**s.summary, "steps": 10 * (k + 1), "converged": True})
            for k, s in enumerate(systems)]
    old = {"01_packing": {"z_LIS_mu001": 1.0}, "02_phi_prime": {"pu_tail_curvature": 0.0},
           "03_cell_order": {"e_cut_free_err": 0.0, "ks_collapsed": 0.0, "qe_ks_x": 0.0}}

    class Digest(list):
        evidence = old

    done = evidence.digest_evidence(Digest(runs))
    assert done["01_packing"]["n_converged"] == len(runs) and done["01_packing"]["steps_max"] == 10 * len(runs)
    assert all(done["02_phi_prime"][k] == p02[k] for k in ("dev_all", "gap_max", "phi_gap_mean", "eta_min"))
    assert all(done["03_cell_order"][k] == p03[k] for k in ("euler_max_dev", "n_islands", "n_wrapping"))
    assert "decomposition_max" not in done["03_cell_order"]  # a digest keeps no quadron volumes
    assert old["02_phi_prime"] == {"pu_tail_curvature": 0.0}  # the digest itself is left as it was
    Digest.evidence = {"02_phi_prime": {"pu_tail_curvature": 0.0, "dev_all": -1.0}}
    assert evidence.digest_evidence(Digest(runs))["02_phi_prime"] == {"pu_tail_curvature": 0.0, "dev_all": -1.0}
