"""quadrons.digest: the committable summary of an ensemble, exact against the full records it digests."""

from __future__ import annotations

import json

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from quadrons import digest, figures, statistics, structure, verdicts
from quadrons.assemblies import assembly_label
from quadrons.cache import Cache, cache_key
from quadrons.cli import main
from quadrons.presets import get_preset


@pytest.fixture(scope="module")
def smoke(smoke_lis_dis_assemblies):
    """Three cached smoke packings (LIS at mu = 0.01 and 10, DIS at 10), their records and digests (the first
    three of ``conftest.py``'s four)."""
    specs, packings = (x[:3] for x in smoke_lis_dis_assemblies)
    systems = [structure.structure_of(p, s) for p, s in zip(packings, specs)]
    digests = [digest.digest_assembly(s, p.metadata, n_boot=50) for s, p in zip(systems, packings)]
    return specs, packings, systems, digests


def test_histograms_are_the_statistics_histograms(smoke):
    """The stored P(v), P(u), P(v|e) are statistics.histogram_pdf on the raw arrays with the fixed edges, bit for
    bit (same cluster bootstrap, same seed); counts and overflow add up to the number of values."""
    _, _, systems, digests = smoke
    for s, d in zip(systems, digests):
        ref = statistics.histogram_pdf(s.v, digest.V_EDGES, groups=s.cell, n_boot=50, seed=0)
        assert np.array_equal(d.pdf("v").density, ref.density)
        assert np.array_equal(d.pdf("v").error, ref.error, equal_nan=True)
        for name, x in (("v", s.v), ("u", s.u)):
            pdf = d.pdf(name)
            assert pdf.counts.sum() + d.overflow[name] == x.size == pdf.n
        for e in np.unique(s.cell_order):
            if e > digest.MAX_ORDER:
                continue
            sel = s.cell_order == e
            ref = statistics.histogram_pdf(s.v[sel], digest.conditional_edges(e), groups=s.cell[sel], n_boot=0)
            assert np.array_equal(d.pdf(f"v|{e}").density, ref.density)
            assert d.pdf(f"v|{e}").counts.sum() + d.overflow[f"v|{e}"] == sel.sum()


def test_order_counts_rebuild_q_of_e_exactly(smoke):
    """Q(e) and its cell bootstrap from the digest's counts equal those from the full record; and sum_e e N(e)
    = number of quadrons (each cell of order e has e quadrons), sum_e N(e) = number of cells."""
    _, _, systems, digests = smoke
    for s, d in zip(systems, digests):
        a = statistics.cell_order_distribution(s.order, n_boot=100, seed=3)
        b = statistics.cell_order_distribution(d.order, n_boot=100, seed=3)
        assert np.array_equal(a.e, b.e) and np.array_equal(a.q, b.q)
        assert np.allclose(a.error, b.error, rtol=0.5)  # same law, resampled in another cell order
        assert sum(d.order_counts.values()) == s.order.size == d.summary["n_cells"]
        assert sum(e * c for e, c in d.order_counts.items()) == s.v.size
        assert sum(d.quadrons_by_order.values()) == s.v.size


def test_conditional_means_match_the_raw_ones(smoke):
    _, _, systems, digests = smoke
    for s, d in zip(systems, digests):
        ref = statistics.conditional_means(s.v, s.cell_order, groups=s.cell, n_boot=50, seed=0)
        assert np.array_equal(ref.e, d.conditional.e)
        assert np.array_equal(ref.mean, d.conditional.mean)


def test_save_and_load_round_trip_exactly(smoke, tmp_path):
    specs, packings, systems, digests = smoke
    ens = digest.EnsembleDigest(assemblies=digests, provenance={"format": digest.DIGEST_FORMAT, "missing": []})
    ens.save(tmp_path / "d")
    back = digest.load(tmp_path / "d")
    assert [a.key for a in back] == [a.key for a in digests] == ["LIS-mu0.01-s0", "LIS-mu10-s0", "DIS-mu0.01-s0"]
    for a, b in zip(digests, back):
        assert a.summary == b.summary and a.order_counts == b.order_counts
        assert a.mu == b.mu and a.initial_state == b.initial_state and a.n_grains == b.n_grains
        assert sorted(a.pdfs) == sorted(b.pdfs)
        for name in a.pdfs:
            pa, pb = a.pdf(name), b.pdf(name)
            assert np.array_equal(pa.edges, pb.edges) and np.array_equal(pa.density, pb.density)
            assert np.array_equal(pa.error, pb.error, equal_nan=True) and pa.n == pb.n
        assert np.array_equal(a.conditional.mean, b.conditional.mean)
        assert np.array_equal(a.conditional.error, b.conditional.error, equal_nan=True)
    assert back.complete


def test_load_names_what_is_wrong(smoke, tmp_path):
    _, _, _, digests = smoke
    folder = digest.EnsembleDigest(assemblies=digests[:1], provenance={"format": digest.DIGEST_FORMAT}).save(
        tmp_path / "d")
    with pytest.raises(ValueError, match="not a digest"):
        digest.load(tmp_path)
    (folder / "order_counts.csv").write_text((folder / "order_counts.csv").read_text() + "XYZ-mu1-s0,4,1\n")
    with pytest.raises(ValueError, match="assemblies not in summary.csv: XYZ-mu1-s0"):
        digest.load(folder)
    (folder / "order_counts.csv").unlink()
    with pytest.raises(ValueError, match="order_counts.csv is missing"):
        digest.load(folder)
    (folder / "provenance.json").write_text(json.dumps({"format": "other"}))
    with pytest.raises(ValueError, match="format 'other'"):
        digest.load(folder)


def test_partial_and_full_digests_agree_on_shared_assemblies(smoke):
    """Fixed edges: digesting the first assembly alone or with the others gives it the same histograms."""
    specs = smoke[0]
    one = digest.digest_ensemble(specs[:1], n_boot=20, with_evidence=False)
    three = digest.digest_ensemble(specs, n_boot=20, with_evidence=False)
    assert one.provenance["missing"] == [] and three.provenance["assemblies"][0] == one.assemblies[0].key
    for name in one.assemblies[0].pdfs:
        assert np.array_equal(one.assemblies[0].pdf(name).density, three.assemblies[0].pdf(name).density)
    assert one.provenance["dem_model_version"] == three.assemblies[0].summary["model_version"]
    assert three.assemblies[0].summary["cache_key"] == cache_key(specs[0])


def test_missing_packings_are_named_or_listed(smoke, tmp_path):
    specs = smoke[0]
    other = get_preset("smoke").specs(mu_values=[0.01], initial_phis=[0.76], seeds=[987654])
    with pytest.raises(ValueError, match=r"1 packing\(s\) not in the cache: LIS-mu0.01-s987654"):
        digest.digest_ensemble(list(specs) + other)
    with pytest.raises(ValueError, match="needs n_boot >= 20"):
        digest.digest_ensemble(list(specs) + other, allow_missing=True, n_boot=0)
    part = digest.digest_ensemble(list(specs) + other, allow_missing=True, n_boot=0, with_evidence=False)
    assert part.provenance["missing"] == ["LIS-mu0.01-s987654"] and not part.complete and len(part) == 3
    with pytest.raises(ValueError, match="none of the packings"):
        digest.digest_ensemble(other, cache_dir=tmp_path, allow_missing=True)


def test_figures_draw_digests_like_records(smoke):
    """The figure functions take digests: stored curves for P(v), P(u), P(v|e); Q(e) and gamma(e) from the counts
    and stored means; a mixture of digests and full records is refused."""
    _, _, systems, digests = smoke
    fig = figures.fig_pv(digests, n_boot=10)
    ys = [l.get_ydata() for l in fig.axes[0].lines if (l.get_gid() or "").startswith("pdf:")]
    assert len(ys) == 3  # LIS and DIS, the paper's states, are shown by default
    for y, d in zip(ys, digests):
        dens = d.pdf("v").density
        assert np.array_equal(y, np.where(dens > 0, dens, np.nan), equal_nan=True)
    fig = figures.fig_conditional_pdfs(digests, (3, 4))
    assert any((l.get_gid() or "").startswith("pdf:3:") for l in fig.axes[0].lines)
    fig = figures.fig_gamma(digests, n_boot=10)
    assert [l.get_gid() for l in fig.axes[0].lines if (l.get_gid() or "").startswith("gamma:")]
    q_d = figures.fig_qe(digests, states=None).axes[0].lines
    q_s = figures.fig_qe(systems, states=None).axes[0].lines
    for a, b in zip(q_d, q_s):
        assert np.array_equal(a.get_ydata(), b.get_ydata())
    with pytest.raises(ValueError, match="mix digests"):
        figures.fig_pv([digests[0], systems[1]])


def test_cli_digest(smoke, tmp_path, capsys):
    assert main(["digest", "--preset", "smoke", "--out", str(tmp_path / "d"), "--partial", "--n-boot", "0",
                 "--no-evidence", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "digested into" in out
    back = digest.load(tmp_path / "d")
    assert len(back) >= 3 and back.provenance["preset"] == "smoke" and back.evidence == {}
    assert main(["digest", "--preset", "smoke", "--out", str(tmp_path / "d"), "--partial", "--n-boot", "0",
                 "--no-progress"]) == 2
    assert "needs n_boot >= 20" in capsys.readouterr().err
    assert main(["digest", "--preset", "smoke", "--out", str(tmp_path / "d"), "--partial", "--n-boot", "20",
                 "--no-progress"]) == 0
    capsys.readouterr()
    full = digest.load(tmp_path / "d")
    assert sorted(full.evidence) == ["01_packing", "02_phi_prime", "03_cell_order", "04_conditional_pdfs",
                                     "05_free_cell_model", "06_uniform_measure"]
    assert full.provenance["fcm_cells"] == get_preset("smoke").fcm_cells  # the preset's free cells
    # the verdicts of a digest: one line per rule, every rule judged
    assert main(["verdicts", str(tmp_path / "d")]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 24 and f"of 23 rules judged on {len(back)} assemblies" in lines[-1]
    assert lines[0].startswith("mu001") and not any("not judged" in line for line in lines)
    # --json: one object, every rule with its verdict, effect size, error, threshold and borderline flag
    assert main(["verdicts", str(tmp_path / "d"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["name"] for r in out["rules"]] == [r.key for r in verdicts.RULES]
    assert all(set(r) >= {"name", "verdict", "effect", "error", "threshold", "borderline"} for r in out["rules"])
    assert all(r["verdict"] for r in out["rules"])
    rpc = next(r for r in out["rules"] if r["name"] == "rpc_bound")  # both grain vertices: the disc centre's beside
    assert all(isinstance(x, int) and x >= 0 for x in rpc["shown"].values()) and len(rpc["shown"]) == 2
    assert set(out["calibration"]["uniform_measure"]) == {"trials", "false_rejection_rate"}
    # without the evidence of chapters 05-06 their rules are not judged
    ev = json.loads((tmp_path / "d" / "evidence.json").read_text())
    for chapter in ("05_free_cell_model", "06_uniform_measure"):
        del ev[chapter]
    (tmp_path / "d" / "evidence.json").write_text(json.dumps(ev))
    assert main(["verdicts", str(tmp_path / "d")]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert f"of 17 rules judged on {len(back)} assemblies" in lines[-1] and "not judged" in lines[-2]
    assert main(["digest", "--preset", "smoke", "--out", str(tmp_path / "e"), "--partial", "--n-boot", "0",
                 "--no-evidence", "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["verdicts", str(tmp_path / "e")]) == 2 and "has no evidence.json" in capsys.readouterr().err
    (tmp_path / "file").write_text("x")
    assert main(["digest", "--preset", "smoke", "--out", str(tmp_path / "file")]) == 2
    assert "not a folder" in capsys.readouterr().err


def test_a_damaged_cached_packing_is_named_or_listed_as_missing(smoke, tmp_path, capsys):
    """A truncated packing in the cache: the digest's one-line error names its assembly and file; ``--partial``
    lists it among the missing (provenance.json and stdout) and digests the rest, as the intact cache would; the
    digest moves nothing (the next ensemble does)."""
    import shutil

    specs, _, _, digests = smoke
    cache = tmp_path / "cache"
    (cache / "packings").mkdir(parents=True)
    for s in specs:
        shutil.copy(Cache().packing(s), Cache(cache).packing(s))
    bad = Cache(cache).packing(specs[1])
    bad.write_bytes(bad.read_bytes()[: bad.stat().st_size // 2])
    damaged = bad.read_bytes()
    label = assembly_label(specs[1].initial_phi, specs[1].mu, specs[1].seed)
    where = rf"{label} \(packings/{bad.name}: truncated or corrupt"
    with pytest.raises(ValueError, match=rf"^1 cached packing\(s\) damaged: {where}"):
        digest.digest_ensemble(specs, cache_dir=cache, n_boot=0, with_evidence=False)
    part = digest.digest_ensemble(specs, cache_dir=cache, allow_missing=True, n_boot=0, with_evidence=False)
    assert part.provenance["missing"] == [label] and list(part.provenance["damaged"]) == [label]
    assert [a.key for a in part] == [digests[0].key, digests[2].key]
    for got, want in zip(part, (digests[0], digests[2])):
        assert got.order_counts == want.order_counts and got.summary["steps"] == want.summary["steps"]
    assert bad.read_bytes() == damaged
    # the command line: one line naming it; --partial lists it as missing
    out = tmp_path / "d"
    args = ["digest", "--preset", "smoke", "--cache", str(cache), "--out", str(out), "--n-boot", "0",
            "--no-evidence", "--no-progress"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("quadrons: error: 12 packing(s) not in the cache")
    assert f"1 cached packing(s) damaged: {label} (packings/{bad.name}: truncated or corrupt" in err[0]
    assert main(args + ["--partial"]) == 0
    stdout = capsys.readouterr().out
    assert f"1 damaged in the cache, listed as missing: {label} (packings/{bad.name}: truncated" in stdout
    prov = json.loads((out / "provenance.json").read_text())
    assert label in prov["missing"] and len(prov["missing"]) == 13 and list(prov["damaged"]) == [label]
    assert len(digest.load(out)) == 2
