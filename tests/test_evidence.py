"""quadrons.evidence: the numbers the claims are judged by, the same from the records and from a digest."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from quadrons import digest, ensemble, evidence, statistics, structure
from quadrons.presets import get_preset
from quadrons.verdicts import RULES


@pytest.fixture(scope="module")
def smoke4():
    """The four smoke packings LIS and DIS at mu = 0.01 and 10, their specs and records."""
    specs = get_preset("smoke").specs(mu_values=[0.01, 10.0], initial_phis=[0.76, 0.84])
    packings = ensemble.run(specs, progress=False)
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
    # sigma_r: the fit on the collapsed Q(e) of every assembly (the same fit chapter 08 makes from a digest's counts)
    collapsed = [statistics.collapsed_order_density(statistics.cell_order_distribution(s.order, n_boot=20))
                 for s in systems]
    x, y, err = (np.concatenate(parts) for parts in zip(*collapsed))
    fit = statistics.fit_sigma_r(x, y, err if np.all(err > 0) else None)
    assert p03["sigma_r"] == fit.params["sigma_r"]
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
    ens = digest.digest_ensemble(specs, n_boot=20)
    direct = evidence.evidence(systems, n_boot=20)
    assert ens.provenance["evidence"] == sorted(direct)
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
