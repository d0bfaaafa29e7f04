"""The rules that turn numbers into verdicts on the paper's statistical claims.

The chapter *The paper versus this work* states, for every statistical claim of the paper, a rule: which numbers
decide it and the thresholds for *reproduced*, *partly* and *not reproduced*. The rules are here, as code, so that
the verdicts chapter applies them to the numbers of this build's chapters and to those of the paper-scale digest
alike, and so that the tests can check them.

A rule reads the numbers of one chapter (``Rule.chapter``; the chapters' glued values, or the
:mod:`quadrons.evidence` of a digest). A number that is missing or not finite makes the verdict
``"undetermined (no NAME)"``; a chapter that is not there at all gives ``None`` (the rule was not applied).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["REPRODUCED", "PARTLY", "NOT", "SUPPORTED", "ONE_MU", "Rule", "RULES", "judge", "count"]

REPRODUCED, PARTLY, NOT = "reproduced", "partly", "not reproduced"
SUPPORTED = "supported"
#: The verdict of a rule that compares low and high friction on numbers from one friction coefficient.
ONE_MU = "undetermined (one friction coefficient only)"


class _Numbers(Mapping):
    """A chapter's numbers, where a missing or non-finite entry raises ``KeyError`` naming it."""

    def __init__(self, values: Mapping[str, Any]):
        self._values = values

    def __getitem__(self, key: str) -> Any:
        value = self._values[key]  # KeyError: missing
        if value is None or (isinstance(value, float) and not math.isfinite(value)):
            raise KeyError(key)
        return value

    def __iter__(self):
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)


@dataclass(frozen=True)
class Rule:
    """One claim and its rule.

    Attributes
    ----------
    key : str
        Short name (the glue name is ``verdict_<key>``).
    claim : str
        The claim, in a few words.
    chapter : str
        The chapter whose numbers decide it (``"01_packing"`` ...).
    decide : callable
        ``decide(numbers) -> str``; reads the chapter's numbers by name.
    reads : tuple of str
        The numbers it reads (``fcm_gamma`` also reads ``gamma_fcm_e<e_hi>``, named by a number it reads).
    """

    key: str
    claim: str
    chapter: str
    decide: Callable[[Mapping[str, Any]], str]
    reads: tuple = ()

    def apply(self, numbers: Mapping[str, Any] | None) -> str | None:
        """The verdict on ``numbers`` (the chapter's), ``"undetermined (no NAME)"`` if a number it needs is
        missing or not finite, None without numbers."""
        if numbers is None:
            return None
        try:
            return self.decide(_Numbers(numbers))
        except KeyError as exc:
            return f"undetermined (no {exc.args[0]})"


RULES: list[Rule] = []


def _rule(key: str, claim: str, chapter: str, reads: tuple[str, ...]):
    def wrap(decide):
        RULES.append(Rule(key, claim, chapter, decide, tuple(reads)))
        return decide
    return wrap


# ------------------------------------------------------------------------------------------- 01 packing
@_rule("mu001", "final states at mu = 0.01", "01_packing",
       reads=("z_LIS_mu001", "phi_LIS_mu001", "z_IIS_mu001", "phi_IIS_mu001", "z_DIS_mu001", "phi_DIS_mu001"))
def _mu001(p):
    from .evidence import PAPER_MU001

    zs = [p[f"z_{s}_mu001"] for s in PAPER_MU001]
    ps = [p[f"phi_{s}_mu001"] for s in PAPER_MU001]
    dz = [abs(z - PAPER_MU001[s][0]) for z, s in zip(zs, PAPER_MU001)]
    dp = [abs(f - PAPER_MU001[s][1]) for f, s in zip(ps, PAPER_MU001)]
    if max(dz) <= 0.01 and max(dp) <= 0.005:
        return REPRODUCED
    return PARTLY if max(zs) - min(zs) <= 0.01 and max(ps) - min(ps) <= 0.005 else NOT


@_rule("friction_lowers_z", "friction lowers z from near 4 towards 3", "01_packing",
       reads=("z_LIS_mu001", "z_LIS_mu10", "z_DIS_mu001", "z_DIS_mu10"))
def _friction_lowers_z(p):
    zs = [p["z_LIS_mu001"], p["z_LIS_mu10"], p["z_DIS_mu001"], p["z_DIS_mu10"]]
    ok = all(3 <= z <= 4 for z in zs) and zs[1] < zs[0] and zs[3] < zs[2]
    return REPRODUCED if ok else NOT


@_rule("lis_dis_mu10", "LIS and DIS at mu = 10: similar phi, larger cells from LIS", "01_packing",
       reads=("phi_LIS_mu10", "phi_DIS_mu10", "z_LIS_mu10", "z_DIS_mu10"))
def _lis_dis_mu10(p):
    similar = abs(p["phi_LIS_mu10"] - p["phi_DIS_mu10"]) <= 0.01
    lower = p["z_LIS_mu10"] < p["z_DIS_mu10"]
    return REPRODUCED if similar and lower else (PARTLY if lower else NOT)


# ------------------------------------------------------------------------------------------ 02 phi prime
@_rule("z_phi_prime", "z(phi') one curve for all initial states", "02_phi_prime",
       reads=("zfit_rms_phi_prime", "zfit_rms_phi"))
def _z_phi_prime(p):
    return REPRODUCED if p["zfit_rms_phi_prime"] < p["zfit_rms_phi"] else NOT


def _collapse(ratio: float, raw: float) -> str:
    if ratio <= 1 and ratio < raw:
        return REPRODUCED
    return PARTLY if ratio < raw else NOT


@_rule("pu_collapse", "collapse of P(u)", "02_phi_prime",
       reads=("ratio_u", "ratio_v"))
def _pu_collapse(p):
    return _collapse(p["ratio_u"], p["ratio_v"])


@_rule("pu_tail", "exponential tail of P(u) with a rational prefactor", "02_phi_prime",
       reads=("pu_chi2",))
def _pu_tail(p):
    return REPRODUCED if p["pu_chi2"] <= 2 else PARTLY


# ----------------------------------------------------------------------------------------- 03 cell order
@_rule("large_cells", "more high-order cells at higher friction", "03_cell_order",
       reads=("mu_low", "mu_high", "large_low", "large_high"))
def _large_cells(p):
    if not p["mu_high"] > p["mu_low"]:
        return ONE_MU
    return REPRODUCED if p["large_high"] > p["large_low"] else NOT


@_rule("qe_collapse", "collapse of e_mean e Q(e) against e'", "03_cell_order",
       reads=("ratio_collapsed", "ratio_raw"))
def _qe_collapse(p):
    return _collapse(p["ratio_collapsed"], p["ratio_raw"])


@_rule("sigma_r", "sigma_r = 0.082", "03_cell_order",
       reads=("sigma_r", "sigma_r_err"))
def _sigma_r(p):
    d = abs(p["sigma_r"] - 0.082)
    if d <= 2 * p["sigma_r_err"]:
        return REPRODUCED
    return PARTLY if d <= 0.2 * 0.082 else NOT


@_rule("cut", "the cut of the truncated Gaussian at e' = -0.076", "03_cell_order",
       reads=("n_below_cut", "e_cut_free"))
def _cut(p):
    if p["n_below_cut"] > 0:
        return NOT
    return REPRODUCED if abs(p["e_cut_free"] + 0.076) <= 0.02 else PARTLY


# ---------------------------------------------------------------------------------- 04 conditional PDFs
@_rule("pve_small", "collapse of P(v|e) for e <= 5", "04_conditional_pdfs",
       reads=("ratio_e3", "ratio_e4", "ratio_e5"))
def _pve_small(p):
    r = [p[f"ratio_e{e}"] for e in (3, 4, 5)]
    return REPRODUCED if max(r) <= 1 else (PARTLY if max(r) <= 2 else NOT)


@_rule("pve_large", "weaker collapse of P(v|e) at e = 6, 8", "04_conditional_pdfs",
       reads=("ratio_e3", "ratio_e4", "ratio_e5", "ratio_e6", "ratio_e8"))
def _pve_large(p):
    small = max(p[f"ratio_e{e}"] for e in (3, 4, 5))
    n = sum(p[f"ratio_e{e}"] > small for e in (6, 8))
    return REPRODUCED if n == 2 else (PARTLY if n == 1 else NOT)


@_rule("rpc_bound", "v_RPC(e) an upper bound on v(e)", "04_conditional_pdfs",
       reads=("n_above_rpc", "n_points"))
def _rpc_bound(p):
    n, m = p["n_above_rpc"], p["n_points"]
    return REPRODUCED if n == 0 else (PARTLY if n <= 0.05 * m else NOT)


@_rule("gamma_min", "gamma(e) has its minimum between e = 5 and 6", "04_conditional_pdfs",
       reads=("argmin_low", "argmin_high"))
def _gamma_min(p):
    n = sum(int(p[k]) in (5, 6) for k in ("argmin_low", "argmin_high"))
    return REPRODUCED if n == 2 else (PARTLY if n == 1 else NOT)


@_rule("gamma_mu", "gamma(e) decreases with mu", "04_conditional_pdfs",
       reads=("mu_low", "mu_high", "gamma_low_e4", "gamma_high_e4", "gamma_low_e5", "gamma_high_e5", "gamma_low_e6", "gamma_high_e6"))
def _gamma_mu(p):
    if not p["mu_high"] > p["mu_low"]:
        return ONE_MU
    n = sum(p[f"gamma_high_e{e}"] < p[f"gamma_low_e{e}"] for e in (4, 5, 6))
    return REPRODUCED if n == 3 else (PARTLY if n >= 1 else NOT)


@_rule("shape_gamma", "gamma(e) correlates with the cells' elongation", "04_conditional_pdfs",
       reads=("r_within", "r_within_hi"))
def _shape_gamma(p):
    r, hi = p["r_within"], p["r_within_hi"]
    if r <= -0.5 and hi < 0:
        return REPRODUCED
    return PARTLY if r < 0 and hi < 0 else NOT


# -------------------------------------------------------------------------------------- 05 free cell model
@_rule("fcm_mean", "the FCM's mean quadron volume is consistently lower, increasingly with e",
       "05_free_cell_model",
       reads=("d20_centroid_e3", "d20_centroid_e4", "d20_centroid_e5", "d20_centroid_e6", "d20_centroid_e7", "d20_centroid_e8"))
def _fcm_mean(p):
    d = [p[f"d20_centroid_e{e}"] for e in range(3, 9)]
    widening = all(b <= a for a, b in zip(d, d[1:]))
    if all(x < 0 for x in d) and widening:
        return REPRODUCED
    return PARTLY if d[-1] < 0 and d[-2] < 0 else NOT


@_rule("negligible", "grain vertex and disc sizes negligible next to mechanical stability", "05_free_cell_model",
       reads=("dem_vertex_e3", "dem_vertex_e4", "fcm_dem_gap_e3", "fcm_dem_gap_e4", "size_lo", "size_hi"))
def _negligible(p):
    ok = (p["dem_vertex_e3"] < abs(p["fcm_dem_gap_e3"]) and p["dem_vertex_e4"] < abs(p["fcm_dem_gap_e4"])
          and abs(p["size_lo"] - 1) <= 0.02 and abs(p["size_hi"] - 1) <= 0.02)
    return REPRODUCED if ok else NOT


@_rule("fcm_gamma", "the FCM's gamma(e) decreases and does not rise again", "05_free_cell_model",
       reads=("e_hi", "gamma_fcm_argmin", "gamma_fcm_min", "argmin_centroid_low", "argmin_centroid_high"))
def _fcm_gamma(p):
    e_hi = int(p["e_hi"])
    first = int(p["gamma_fcm_argmin"]) >= e_hi - 1 and p[f"gamma_fcm_e{e_hi}"] - p["gamma_fcm_min"] < 0.01
    second = max(int(p["argmin_centroid_low"]), int(p["argmin_centroid_high"])) < int(p["gamma_fcm_argmin"])
    return REPRODUCED if first and second else (PARTLY if first else NOT)


@_rule("fcm_bound", "the FCM gives a lower bound on the mean quadron volume", "05_free_cell_model",
       reads=("n_below", "n_assemblies"))
def _fcm_bound(p):
    n, m = p["n_below"], p["n_assemblies"]
    return REPRODUCED if n == m else (PARTLY if n > m / 2 else NOT)


# ------------------------------------------------------------------------------------ 06 uniform measure
@_rule("round_cells", "stability favours round cells", "06_uniform_measure",
       reads=("n_rounder", "n_tests", "d_aspect_median"))
def _round_cells(p):
    return REPRODUCED if p["n_rounder"] > p["n_tests"] / 2 and p["d_aspect_median"] < 0 else NOT


@_rule("uniform_measure", "the uniform-measure assumption fails (for this proxy)", "06_uniform_measure",
       reads=("n_p05_calib", "n_tests", "n_bonf", "n_bonf_own"))
def _uniform_measure(p):
    calibrated = p["n_p05_calib"] <= max(1, 0.1 * p["n_tests"])
    a, b = p["n_bonf"] > 0, p["n_bonf_own"] > 0
    if not calibrated:
        return "undetermined (the test is not calibrated)"
    return SUPPORTED if a and b else ("partly" if a or b else "not supported")


def judge(numbers: Mapping[str, Mapping[str, Any] | None]) -> dict[str, str | None]:
    """Every rule's verdict.

    Parameters
    ----------
    numbers : mapping
        ``{chapter: {name: value}}``; a chapter left out (or None) leaves its rules unapplied (verdict None).

    Returns
    -------
    dict
        ``{rule key: verdict}``, in the order of :data:`RULES`.
    """
    return {r.key: r.apply(numbers.get(r.chapter)) for r in RULES}


def count(verdicts: Mapping[str, str | None]) -> dict[str, int]:
    """How many verdicts are *reproduced* (or *supported*), *partly*, and were applied at all."""
    applied = [v for v in verdicts.values() if v is not None]
    return {"reproduced": sum(v in (REPRODUCED, SUPPORTED) for v in applied),
            "partly": sum(v == PARTLY for v in applied), "applied": len(applied)}
