"""quadrons.verdicts: the rules that judge the paper's claims, on numbers whose verdict is known."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pytest

from quadrons import verdicts
from quadrons.evidence import PAPER_MU001
from quadrons.verdicts import NOT, PARTLY, REPRODUCED, RULES, judge


def rule(key):
    return next(r for r in RULES if r.key == key)


def paper_state(dz=0.0, dphi=0.0, spread=0.0):
    """The mu = 0.01 numbers of chapter 01: the paper's, shifted by (dz, dphi), LIS and DIS pushed apart by spread."""
    out = {}
    for k, (state, (z, phi)) in enumerate(PAPER_MU001.items()):
        out[f"z_{state}_mu001"] = z + dz + spread * (k - 1)
        out[f"phi_{state}_mu001"] = phi + dphi
    return out


def test_rules_have_unique_keys_and_known_chapters():
    keys = [r.key for r in RULES]
    assert len(keys) == len(set(keys)) == 23
    assert {r.chapter for r in RULES} == {"01_packing", "02_phi_prime", "03_cell_order", "04_conditional_pdfs",
                                          "05_free_cell_model", "06_uniform_measure"}


def test_final_states_at_low_friction():
    """Reproduced: z within 0.01 and phi within 0.002 of the paper's, phi rising LIS <= IIS <= DIS; partly: z alone."""
    r = rule("mu001")
    assert r.apply(paper_state()) == REPRODUCED
    assert r.apply(paper_state(dz=0.009, dphi=-0.0019)) == REPRODUCED
    assert r.apply(paper_state(dz=0.009, dphi=-0.004)) == PARTLY  # phi off by more than 0.002
    flat = {**paper_state(), "phi_IIS_mu001": 0.8415, "phi_DIS_mu001": 0.8415}  # within 0.002 of 0.842 and 0.843
    assert r.apply(flat) == REPRODUCED  # 0.840 <= 0.8415 <= 0.8415: ordered (ties allowed)
    reversed_ = {**paper_state(), "phi_LIS_mu001": 0.8415, "phi_IIS_mu001": 0.8410}  # within 0.002, not ordered
    assert r.apply(reversed_) == PARTLY
    assert r.apply(paper_state(dz=0.05)) == NOT
    v = r.assess(paper_state(dz=0.004))
    assert v.effect == pytest.approx(0.004) and v.threshold == 0.01 and v.error is None and not v.borderline


def test_missing_or_nan_numbers_are_undetermined_and_named():
    numbers = paper_state()
    numbers["z_IIS_mu001"] = math.nan
    assert rule("mu001").apply(numbers) == "undetermined (no z_IIS_mu001)"
    del numbers["z_IIS_mu001"]
    assert rule("mu001").apply(numbers) == "undetermined (no z_IIS_mu001)"
    assert rule("mu001").apply({**paper_state(), "z_LIS_mu001": None}) == "undetermined (no z_LIS_mu001)"


def test_friction_and_the_two_states_at_high_friction():
    """friction_lowers_z: a drop of at least 0.3 from every initial state (a change of 0.014, dem-4's DIS at the
    paper's size, is not friction lowering z)."""
    base = {"z_LIS_mu001": 3.95, "z_IIS_mu001": 3.945, "z_DIS_mu001": 3.94, "z_LIS_mu10": 3.10, "z_IIS_mu10": 3.2,
            "z_DIS_mu10": 3.25, "phi_LIS_mu10": 0.800, "phi_DIS_mu10": 0.805}
    assert rule("friction_lowers_z").apply(base) == REPRODUCED
    assert rule("friction_lowers_z").apply({**base, "z_DIS_mu10": 3.926}) == PARTLY  # DIS drops by 0.014 only
    assert rule("friction_lowers_z").apply({**base, "z_LIS_mu10": 3.9, "z_IIS_mu10": 3.9, "z_DIS_mu10": 3.9}) == NOT
    v = rule("friction_lowers_z").assess(base)
    assert v.effect == pytest.approx(0.69) and v.threshold == 0.3
    assert rule("lis_dis_mu10").apply(base) == REPRODUCED
    assert rule("lis_dis_mu10").apply({**base, "phi_DIS_mu10": 0.82}) == PARTLY
    assert rule("lis_dis_mu10").apply({**base, "z_LIS_mu10": 3.3}) == NOT


def test_collapse_rules():
    """Collapses are judged on the effect size, the largest pairwise KS distance, not on its ratio to the noise
    (which tightens as the sample grows): reproduced at <= 0.05 and <= 0.25 x the unscaled variable's; partly at
    <= 0.10."""
    pu = rule("pu_collapse")
    assert pu.apply({"ks_u": 0.03, "ks_u_err": 0.004, "ks_v": 0.20}) == REPRODUCED
    assert pu.apply({"ks_u": 0.03, "ks_u_err": 0.004, "ks_v": 0.10}) == PARTLY  # rescaling gained too little
    assert pu.apply({"ks_u": 0.08, "ks_u_err": 0.004, "ks_v": 0.50}) == PARTLY
    assert pu.apply({"ks_u": 0.12, "ks_u_err": 0.004, "ks_v": 0.50}) == NOT
    assert pu.apply({"ks_u": 0.03, "ks_v": 0.20}) == REPRODUCED  # an older digest: no error, no verdict lost
    v = pu.assess({"ks_u": 0.052, "ks_u_err": 0.004, "ks_v": 0.5})
    assert v.verdict == PARTLY and v.threshold == 0.10 and v.error == 0.004
    assert pu.assess({"ks_u": 0.048, "ks_u_err": 0.004, "ks_v": 0.5}).borderline
    qe = rule("qe_collapse")
    assert qe.apply({"ks_collapsed": 0.04, "ks_collapsed_err": 0.01, "ks_raw": 0.3}) == REPRODUCED
    assert qe.apply({"ks_collapsed": 0.078, "ks_collapsed_err": 0.005, "ks_raw": 0.3}) == PARTLY
    small = {"ks_e3": 0.02, "ks_e4": 0.03, "ks_e5": 0.04} | {f"ks_e{e}_err": 0.005 for e in (3, 4, 5)}
    assert rule("pve_small").apply(small) == REPRODUCED
    assert rule("pve_small").apply({**small, "ks_e5": 0.09}) == PARTLY
    assert rule("pve_small").assess({**small, "ks_e5": 0.11}).effect == 0.11
    assert rule("pve_small").apply({**small, "ks_e5": 0.11}) == NOT
    assert rule("pve_large").apply({**small, "ks_e6": 0.05, "ks_e8": 0.06}) == REPRODUCED
    assert rule("pve_large").apply({**small, "ks_e6": 0.03, "ks_e8": 0.06}) == PARTLY
    assert rule("pve_large").apply({**small, "ks_e6": 0.03, "ks_e8": 0.01}) == NOT


def test_sigma_r_and_the_cut():
    """sigma_r: reproduced within max(2 errors, 5 % of 0.082); partly within 15 %; an error far below the model's
    systematics no longer makes a 7 % difference a failure."""
    assert rule("sigma_r").apply({"sigma_r": 0.085, "sigma_r_err": 0.002}) == REPRODUCED
    assert rule("sigma_r").apply({"sigma_r": 0.0785, "sigma_r_err": 0.0001}) == REPRODUCED  # 4.3 %, tiny error
    assert rule("sigma_r").apply({"sigma_r": 0.0761, "sigma_r_err": 0.0002}) == PARTLY  # 7.2 %
    assert rule("sigma_r").apply({"sigma_r": 0.094, "sigma_r_err": 0.002}) == PARTLY  # within 15 %
    assert rule("sigma_r").apply({"sigma_r": 0.096, "sigma_r_err": 0.002}) == NOT
    assert rule("sigma_r").apply({"sigma_r": 0.090, "sigma_r_err": 0.004}) == REPRODUCED  # within 2 errors
    edge = rule("sigma_r").assess({"sigma_r": 0.0861, "sigma_r_err": 0.001})  # 0.0041 against 0.0041 +- 0.001
    assert edge.verdict == REPRODUCED and edge.borderline and edge.error == 0.001
    # the cut: fitted freely, reproduced within 2 bootstrap errors of -0.076, partly within 30 % (0.0228); data
    # reaching below the cut no longer fail it by themselves
    assert rule("cut").apply({"e_cut_free": -0.07, "e_cut_free_err": 0.004}) == REPRODUCED
    assert rule("cut").apply({"e_cut_free": -0.09, "e_cut_free_err": 0.004}) == PARTLY
    assert rule("cut").apply({"e_cut_free": -0.12, "e_cut_free_err": 0.004}) == NOT
    v = rule("cut").assess({"e_cut_free": -0.085, "e_cut_free_err": 0.004})
    assert v.verdict == PARTLY and v.threshold == pytest.approx(0.0228) and v.error == 0.004


def test_gamma_rules():
    assert rule("rpc_bound").apply({"n_above_rpc_sig": 0, "n_points": 40}) == REPRODUCED
    assert rule("rpc_bound").apply({"n_above_rpc_sig": 4, "n_points": 40}) == PARTLY  # 10 %
    assert rule("rpc_bound").apply({"n_above_rpc_sig": 5, "n_points": 40}) == NOT
    hits = {"gamma_hit_LIS": 1.0, "gamma_hit_IIS": 1.0, "gamma_hit_DIS": 1.0}
    assert rule("gamma_min").apply(hits) == REPRODUCED
    assert rule("gamma_min").apply({**hits, "gamma_hit_DIS": 0.0}) == PARTLY
    assert rule("gamma_min").apply({k: 0.0 for k in hits}) == NOT
    falling = ({f"gamma_low_e{e}": 0.9 for e in (4, 5, 6)} | {f"gamma_high_e{e}": 0.8 for e in (4, 5, 6)}
               | {"mu_low": 0.01, "mu_high": 10.0})
    assert rule("gamma_mu").apply(falling) == REPRODUCED
    assert rule("gamma_mu").apply({**falling, "gamma_high_e6": 0.95}) == PARTLY
    # one friction coefficient (a partial digest): low and high are the same assemblies, nothing to compare
    assert rule("gamma_mu").apply({**falling, "mu_high": 0.01}) == verdicts.ONE_MU
    assert rule("shape_gamma").apply({"r_within": -0.6, "r_within_hi": -0.2}) == REPRODUCED
    assert rule("shape_gamma").apply({"r_within": -0.3, "r_within_hi": -0.1}) == PARTLY
    assert rule("shape_gamma").apply({"r_within": -0.6, "r_within_hi": 0.1}) == NOT


def test_uniform_measure_needs_a_calibrated_test():
    """At least 200 calibration trials with a false-rejection rate in [2%, 8%], or undetermined (saying why)."""
    base = {"n_calib_trials": 240, "false_rejection_rate": 0.05, "n_bonf": 3, "n_bonf_own": 2}
    r = rule("uniform_measure")
    assert r.apply(base) == verdicts.SUPPORTED
    assert r.apply({**base, "n_bonf_own": 0}) == "partly"
    assert r.apply({**base, "n_bonf": 0, "n_bonf_own": 0}) == "not supported"
    assert r.apply({**base, "false_rejection_rate": 0.2}) == \
        "undetermined (the test is not calibrated: it rejects 20.0% of 240 true nulls)"
    assert r.apply({**base, "false_rejection_rate": 0.01}).startswith("undetermined (the test is not calibrated")
    assert r.apply({**base, "n_calib_trials": 150}).startswith("undetermined (the test is not calibrated")


def test_judge_leaves_absent_chapters_unjudged_and_counts():
    numbers = {"01_packing": {**paper_state(), "z_LIS_mu10": 3.1, "z_IIS_mu10": 3.2, "z_DIS_mu10": 3.2,
                              "phi_LIS_mu10": 0.80, "phi_DIS_mu10": 0.80},
               "03_cell_order": {"large_low": 0.1, "large_high": 0.3, "mu_low": 0.01, "mu_high": 10.0}}
    out = judge(numbers)
    assert list(out) == [r.key for r in RULES]
    assert out["mu001"] == out["friction_lowers_z"] == out["lis_dis_mu10"] == out["large_cells"] == REPRODUCED
    assert out["sigma_r"] == "undetermined (no sigma_r)"
    assert out["pu_collapse"] is None and out["uniform_measure"] is None
    n = verdicts.count(out)
    assert n == {"reproduced": 4, "partly": 0, "applied": 8}  # chapter 01 (3 rules) and 03 (5 rules)


@pytest.mark.parametrize("value", [float("inf"), float("-inf")])
def test_infinite_numbers_are_not_numbers(value):
    assert rule("large_cells").apply({"large_low": value, "large_high": 0.2, "mu_low": 0.01, "mu_high": 10.0}) \
        == "undetermined (no large_low)"


def test_large_cells_needs_two_frictions():
    assert rule("large_cells").apply({"large_low": 0.1, "large_high": 0.1, "mu_low": 0.5, "mu_high": 0.5}) \
        == verdicts.ONE_MU


class _Recorder(Mapping):
    """Numbers that remember which were asked for: all ``value``, or increasing / decreasing in the order asked."""

    def __init__(self, mode):
        self.mode, self.asked = mode, []

    def __getitem__(self, key):
        if key not in self.asked:
            self.asked.append(key)
        k = self.asked.index(key)
        return {"zero": 0.0, "one": 1.0, "up": 3.0 + k, "down": 100.0 - k}[self.mode]

    def __iter__(self):
        return iter(())

    def __len__(self):
        return 0


@pytest.mark.parametrize("r", RULES, ids=lambda r: r.key)
def test_rules_read_only_the_numbers_they_declare(r):
    """Rule.reads lists the numbers a rule decides on (the verdicts chapter shows them at both sizes)."""
    asked = set()
    for mode in ("zero", "one", "up", "down"):
        rec = _Recorder(mode)
        r.decide(rec)
        asked |= set(rec.asked)
    extra = asked - set(r.reads)
    assert not extra, f"rule {r.key} reads {sorted(extra)} but does not declare them"
    assert len(set(r.reads)) == len(r.reads)


def test_every_rule_has_its_thresholds_in_the_table_and_the_book_prints_it():
    assert set(verdicts.THRESHOLDS) == {r.key for r in RULES}
    table = verdicts.thresholds_markdown().splitlines()
    assert len(table) == 2 + len(RULES) and all(line.count(" | ") >= 4 for line in table[2:])
    row = next(line for line in table if line.startswith("| `mu001`"))
    assert "\\|Δz̄\\| ≤ 0.01" in row and "0.002" in row  # the values, from the table; |x| escaped in a cell
    for r in RULES:
        for which in ("reproduced", "partly"):
            assert "{" not in r.criteria.text(which), (r.key, which)  # every placeholder names a value
    listed = verdicts.thresholds_markdown("list").splitlines()
    assert len(listed) == len(RULES) and all(line.startswith("- **`") for line in listed)
    assert "|Δz̄| ≤ 0.01" in listed[0] and "*partly* if" in listed[0]  # no escaping outside a table
    with pytest.raises(ValueError, match="style must be"):
        verdicts.thresholds_markdown("prose")


def test_as_json_lists_every_rule_with_its_effect_and_threshold():
    import json

    numbers = {"01_packing": {**paper_state(dz=0.02), "z_LIS_mu10": 3.1, "z_IIS_mu10": 3.2, "z_DIS_mu10": 3.2,
                              "phi_LIS_mu10": 0.80, "phi_DIS_mu10": 0.80},
               "06_uniform_measure": {"n_calib_trials": 200, "n_calib_rejections": 9, "false_rejection_rate": 0.045}}
    out = json.loads(json.dumps(verdicts.as_json(numbers, verdicts.calibration(numbers))))
    assert [r["name"] for r in out["rules"]] == [r.key for r in RULES]
    mu = out["rules"][0]
    assert mu["verdict"] == NOT and mu["effect"] == pytest.approx(0.02) and mu["threshold"] == 0.01
    assert mu["error"] is None and mu["borderline"] is False
    assert next(r for r in out["rules"] if r["name"] == "sigma_r")["verdict"] is None  # chapter not there
    assert out["calibration"] == {"uniform_measure": {"trials": 200, "false_rejection_rate": 0.045}}
    # numbers shown beside a verdict without deciding it: the RPC bound with the disc-centre vertex (chapter 05)
    rpc = next(r for r in out["rules"] if r["name"] == "rpc_bound")
    assert rpc["shown"] == {"05_free_cell_model/n_above_rpc_sig_centre": None, "05_free_cell_model/n_points_centre": None}
    numbers["05_free_cell_model"] = {"n_above_rpc_sig_centre": np.int64(3), "n_points_centre": 40}
    numbers["04_conditional_pdfs"] = {"n_above_rpc_sig": 0, "n_points": 40}
    out = json.loads(json.dumps(verdicts.as_json(numbers)))
    rpc = next(r for r in out["rules"] if r["name"] == "rpc_bound")
    assert rpc["verdict"] == REPRODUCED  # decided on the paper's vertex alone
    assert rpc["shown"] == {"05_free_cell_model/n_above_rpc_sig_centre": 3, "05_free_cell_model/n_points_centre": 40}
    assert all(r["shown"] == {} for r in out["rules"] if r["name"] != "rpc_bound")


def test_qe_initial_state_rule():
    """Reproduced if Q(e) of the initial states agree to KS <= 0.05 at every mu; partly at some; the effect is the
    worst mu's KS with its error."""
    tags = ("mu001", "mu01", "mu02", "mu05", "mu10")
    base = {f"qe_ks_{t}": 0.02 for t in tags} | {f"qe_ks_err_{t}": 0.005 for t in tags}
    r = rule("qe_initial_state")
    assert r.apply(base) == REPRODUCED
    v = r.assess({**base, "qe_ks_mu10": 0.40, "qe_ks_err_mu10": 0.006})
    assert v.verdict == PARTLY and v.effect == 0.40 and v.error == 0.006 and v.threshold == 0.05
    assert r.apply({f"qe_ks_{t}": 0.3 for t in tags} | {f"qe_ks_err_{t}": 0.005 for t in tags}) == NOT
    assert r.assess({**base, "qe_ks_mu05": 0.053, "qe_ks_err_mu05": 0.004}).borderline
    assert r.apply({**base, "qe_ks_mu02": math.nan}) == "undetermined (no qe_ks_mu02)"


def test_pu_tail_rule():
    """Straight in ln P (a parabola departs by < 0.2) and one rate (slopes within 10 %): reproduced; one: partly."""
    r = rule("pu_tail")
    assert r.apply({"pu_tail_curvature": 0.05, "pu_tail_slope_dev": 0.04}) == REPRODUCED
    assert r.apply({"pu_tail_curvature": 0.5, "pu_tail_slope_dev": 0.04}) == PARTLY
    assert r.apply({"pu_tail_curvature": 0.05, "pu_tail_slope_dev": 0.2}) == PARTLY
    assert r.apply({"pu_tail_curvature": 0.5, "pu_tail_slope_dev": 0.2}) == NOT


def test_fcm_bound_counts_a_violation_only_beyond_two_errors():
    r = rule("fcm_bound")
    assert r.apply({"n_above_fcm_sig": 0, "n_assemblies": 15}) == REPRODUCED
    assert r.apply({"n_above_fcm_sig": 1, "n_assemblies": 15}) == PARTLY  # 1 <= 1.5
    assert r.apply({"n_above_fcm_sig": 2, "n_assemblies": 15}) == NOT


def test_fcm_gamma_rule():
    """Reproduced: no significant rise after the FCM's minimum, and that minimum past the DEM's; partly: the first."""
    base = {"fcm_gamma_rises": 0, "gamma_fcm_argmin": 12, "argmin_centroid_low": 6, "argmin_centroid_high": 5}
    r = rule("fcm_gamma")
    assert r.apply(base) == REPRODUCED
    assert r.apply({**base, "argmin_centroid_low": 12}) == PARTLY
    assert r.apply({**base, "fcm_gamma_rises": 2}) == NOT


def test_round_cells_rule():
    base = {"n_round_orders": 4, "n_rounder_marginal": 4, "n_trend_orders": 4, "n_elongating": 4}
    r = rule("round_cells")
    assert r.apply(base) == REPRODUCED
    assert r.apply({**base, "n_elongating": 2}) == PARTLY
    assert r.apply({**base, "n_rounder_marginal": 3}) == PARTLY
    assert r.apply({**base, "n_rounder_marginal": 3, "n_elongating": 0}) == NOT
    assert r.apply({**base, "n_round_orders": 0, "n_rounder_marginal": 0, "n_trend_orders": 0,
                    "n_elongating": 0}) == NOT  # nothing compared: nothing shown
