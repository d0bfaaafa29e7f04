"""The rules that turn numbers into verdicts on the paper's statistical claims.

The chapter *The paper versus this work* states, for every statistical claim of the paper, a rule: which numbers
decide it and the thresholds for *reproduced*, *partly* and *not reproduced*. The rules are here, as code, so that
the verdicts chapter applies them to the numbers of this build's chapters and to those of the paper-scale digest
alike, and so that the tests can check them.

A rule reads the numbers of one chapter (``Rule.chapter``; the chapters' glued values, or the
:mod:`quadrons.evidence` of a digest). A number that is missing or not finite makes the verdict
``"undetermined (no NAME)"``; a chapter that is not there at all gives ``None`` (the rule was not applied).

**Fixed in advance.** Every threshold a rule applies is in one table, :data:`THRESHOLDS` (rule key -> named
values and the rule in words), which the book prints (:func:`thresholds_markdown`); the rule bodies hold no
numbers of their own, and no threshold is chosen by looking at the data it judges. A rule's result is a
:class:`Verdict`: the verdict, the effect size it was decided on, that number's error where the evidence has one,
the threshold it was held against, and ``borderline`` when the effect lies within one error of that threshold.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from .assemblies import PAPER_E_CUT, PAPER_MU001, PAPER_SIGMA_R

__all__ = ["REPRODUCED", "PARTLY", "NOT", "SUPPORTED", "ONE_MU", "Verdict", "Criteria", "THRESHOLDS", "Rule",
           "RULES", "judge", "assess", "count", "thresholds_markdown", "as_json", "calibration"]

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
class Verdict:
    """What a rule concluded, and on what.

    Attributes
    ----------
    verdict : str
        *reproduced*, *partly*, *not reproduced* (or *supported* ...; ``"undetermined (...)"`` when it cannot say).
    effect : float or None
        The number the deciding threshold was applied to (its meaning: the rule's entry in :data:`THRESHOLDS`).
    error : float or None
        One standard error of ``effect`` where the evidence carries one.
    threshold : float or None
        The threshold ``effect`` was held against (the *reproduced* one, or the *partly* one when that decided).
    borderline : bool
        ``effect`` lies within one ``error`` of ``threshold``: the verdict could go either way.
    """

    verdict: str
    effect: float | None = None
    error: float | None = None
    threshold: float | None = None
    borderline: bool = False

    def __str__(self) -> str:
        return self.verdict


def _decided(verdict: str, effect=None, error=None, threshold=None) -> Verdict:
    """A Verdict, its ``borderline`` flag computed: effect within one error of the threshold."""
    borderline = bool(error is not None and threshold is not None and effect is not None
                      and math.isfinite(error) and abs(effect - threshold) <= error)
    f = (lambda x: None if x is None else float(x))
    return Verdict(verdict, f(effect), f(error), f(threshold), borderline)


@dataclass(frozen=True)
class Criteria:
    """A rule's thresholds and the rule in words (``{name}`` in the text stands for ``values[name]``).

    Parameters
    ----------
    values : mapping of str to float
        The named thresholds (``criteria["dz"]`` reads one).
    reproduced : str
        When the claim counts as *reproduced*, in words, with ``{name}`` placeholders.
    partly : str
        When it counts as *partly* reproduced, likewise.
    effect : str
        What the effect size is (printed as it is, never formatted).
    """

    values: Mapping[str, float] = field(default_factory=dict)
    reproduced: str = ""
    partly: str = ""
    effect: str = ""

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def text(self, which: str) -> str:
        """The text of field ``which`` with each ``{name}`` replaced by ``values[name]`` (``%g``).

        Parameters
        ----------
        which : {"reproduced", "partly"}
            The field.

        Returns
        -------
        str
        """
        return getattr(self, which).format(**{k: f"{v:g}" for k, v in self.values.items()})


#: Every rule's thresholds, fixed before the data they judge (the book prints this table). Paper values the rules
#: compare with are in :mod:`quadrons.assemblies` (``PAPER_MU001``, ``PAPER_SIGMA_R``, ``PAPER_E_CUT``).
THRESHOLDS: dict[str, Criteria] = {
    "mu001": Criteria(
        {"dz": 0.01, "dphi": 0.002},
        reproduced="every |Δz̄| ≤ {dz} and |Δφ| ≤ {dphi} from the paper's three values, and φ ordered LIS ≤ IIS ≤ DIS "
                   "as in the paper",
        partly="every |Δz̄| ≤ {dz}",
        effect="largest |Δz̄| from the paper"),
    "friction_lowers_z": Criteria(
        {"drop": 0.3},
        reproduced="z̄(μ = 0.01) − z̄(μ = 10) ≥ {drop} from each of the three initial states",
        partly="from some of them",
        effect="smallest drop of z̄ over the three states"),
    "lis_dis_mu10": Criteria(
        {"dphi": 0.01},
        reproduced="|φ(LIS) − φ(DIS)| ≤ {dphi} at μ = 10 and z̄(LIS) < z̄(DIS) (larger cells, by ē = 2z̄/(z̄ − 2))",
        partly="z̄(LIS) < z̄(DIS) only",
        effect="|φ(LIS) − φ(DIS)| at μ = 10"),
    "z_phi_prime": Criteria(
        {"ratio": 1.0},
        reproduced="z̄ scatters less about one curve in φ′ than in φ (rms ratio < {ratio})",
        partly="never",
        effect="rms in φ′ / rms in φ"),
    "pu_collapse": Criteria(
        {"ks": 0.05, "gain": 0.25, "partly": 0.10},
        reproduced="the largest pairwise KS distance between the assemblies' P(u) ≤ {ks} and ≤ {gain} × that of "
                   "P(v)",
        partly="≤ {partly}",
        effect="largest pairwise KS distance of P(u) (cluster-bootstrap error); the noise ratio is information"),
    "pu_tail": Criteria(
        {"lo": 1e-3, "hi": 1e-1, "curvature": 0.2, "slope": 0.10},
        reproduced="over the u where the pooled P(u) lies between {lo} and {hi} of its maximum, a parabola fitted to "
                   "ln P(u) departs from its chord by less than {curvature} and every assembly's slope of ln P(u) "
                   "is within {slope} of the pooled slope",
        partly="one of the two",
        effect="departure from a straight line (ln P units)"),
    "large_cells": Criteria(
        {},
        reproduced="the fraction of cells of order ≥ 6 is larger at the highest μ than at the lowest",
        partly="never",
        effect="fraction at high μ − fraction at low μ"),
    "qe_collapse": Criteria(
        {"ks": 0.05, "gain": 0.25, "partly": 0.10},
        reproduced="the largest pairwise KS distance of ē e Q(e) against e′ ≤ {ks} and ≤ {gain} × that of "
                   "e Q(e) against e",
        partly="≤ {partly}",
        effect="largest pairwise KS distance against e′ (cluster-bootstrap error)"),
    "qe_initial_state": Criteria(
        {"ks": 0.05},
        reproduced="at every μ the largest Kolmogorov–Smirnov distance between the Q(e) of two initial states "
                   "≤ {ks}",
        partly="at some μ",
        effect="largest KS distance over the μ (with its cluster-bootstrap error)"),
    "sigma_r": Criteria(
        {"paper": PAPER_SIGMA_R, "n_errors": 2.0, "close": 0.05, "partly": 0.15},
        reproduced="|σ_r − {paper}| ≤ max({n_errors} standard errors, {close} × {paper})",
        partly="|σ_r − {paper}| ≤ {partly} × {paper}",
        effect=f"|σ_r − {PAPER_SIGMA_R:g}|"),
    "cut": Criteria(
        {"e_cut": PAPER_E_CUT, "n_errors": 2.0, "partly": 0.3},
        reproduced="the freely fitted cut e′_c within {n_errors} cluster-bootstrap errors of {e_cut}",
        partly=f"within {{partly}} × {abs(PAPER_E_CUT):g} of it",
        effect=f"|e′_c − (−{abs(PAPER_E_CUT):g})|"),
    "pve_small": Criteria(
        {"ks": 0.05, "partly": 0.10},
        reproduced="the largest pairwise KS distance of P(v|e) ≤ {ks} at each of e = 3, 4, 5",
        partly="≤ {partly} at each",
        effect="largest of the three KS distances (cluster-bootstrap error)"),
    "pve_large": Criteria(
        {},
        reproduced="the KS distances of P(v|e) at e = 6 and at e = 8 both exceed the largest at e = 3–5",
        partly="one of them does",
        effect="number of the two above"),
    "rpc_bound": Criteria(
        {"n_errors": 2.0, "partly": 0.10},
        reproduced="no (assembly, e) point with γ(e) above 1 (v̄(e) above v_RPC(e)) by more than {n_errors} errors, "
                   "the grain vertex at the centroid of its contact points as in the paper (the same counts with the "
                   "disc centre, v_RPC's own vertex, are shown beside the verdict)",
        partly="at most {partly} of the points",
        effect="points above the bound beyond the errors"),
    "gamma_min": Criteria(
        {"min_cells": 100, "n_errors": 2.0},
        reproduced="for every initial state, the orders whose γ(e) (mean over its μ, at orders with ≥ {min_cells} "
                   "cells in each of its assemblies) lies within {n_errors} errors of the smallest include 5 or 6",
        partly="for some states",
        effect="states whose accepted orders meet {5, 6}"),
    "gamma_mu": Criteria(
        {},
        reproduced="γ(e) lower at the highest μ than at the lowest at e = 4, 5 and 6",
        partly="at one or two of them",
        effect="number of orders"),
    "shape_gamma": Criteria(
        {"r": -0.5},
        reproduced="within-order correlation of γ with the cells' elongation ≤ {r}, its upper bound < 0",
        partly="correlation < 0 with upper bound < 0",
        effect="within-order correlation r"),
    "fcm_mean": Criteria(
        {},
        reproduced="the FCM's v̄(e) below the DEM's at every e = 3–8, the gap widening with e",
        partly="below at e = 7 and 8",
        effect="gap at e = 8"),
    "negligible": Criteria(
        {"size": 0.02},
        reproduced="the grain-vertex effect below the FCM–DEM gap at e = 3, 4, and disc-size effects within {size}",
        partly="never",
        effect="-"),
    "fcm_gamma": Criteria(
        {"n_errors": 2.0},
        reproduced="the FCM's γ(e) does not rise after its minimum by more than {n_errors} errors at any higher order, "
                   "and its minimum lies past the DEM's (contact-point vertex, lowest and highest μ)",
        partly="the first half",
        effect="orders after the minimum with a rise beyond the errors"),
    "fcm_bound": Criteria(
        {"n_errors": 2.0, "partly": 0.10},
        reproduced="in no assembly does the FCM's prediction of v̄ exceed the DEM's by more than {n_errors} errors "
                   "(cluster-robust, cells as clusters)",
        partly="in at most {partly} of them",
        effect="assemblies above the bound beyond the errors"),
    "round_cells": Criteria(
        {"n_errors": 2.0},
        reproduced="at every order e = 5–8 the packings' mean cell aspect ratio (marginal, all μ) lies below the "
                   "free cells' by more than {n_errors} errors, and at every order the cells are more elongated at "
                   "the highest μ than at the lowest by more than {n_errors} errors",
        partly="one of the two halves",
        effect="orders where the packings' cells are the rounder (of those compared)"),
    "uniform_measure": Criteria(
        {"trials": 200, "lo": 0.02, "hi": 0.08},
        reproduced="(supported) both equal-volume tests reject after Bonferroni, once the test is calibrated: in at "
                   "least {trials} free-cell-against-free-cell trials at the sizes used it rejects at nominal 5% in "
                   "between {lo} and {hi} of them (otherwise *undetermined*)",
        partly="one of the two rejects",
        effect="false-rejection rate of the calibration"),
}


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
        ``decide(numbers) -> Verdict`` (or a verdict string); reads the chapter's numbers by name.
    reads : tuple of str
        The numbers it reads (``fcm_gamma`` also reads ``gamma_fcm_e<e_hi>``, named by a number it reads).
    shows : tuple of (chapter, name)
        Numbers shown beside the verdict but not read by it (``rpc_bound``: the same counts with the other grain
        vertex, from chapter 05); :meth:`shown` collects them.
    """

    key: str
    claim: str
    chapter: str
    decide: Callable[[Mapping[str, Any]], str]
    reads: tuple = ()
    shows: tuple = ()

    @property
    def criteria(self) -> Criteria:
        """Its thresholds and the rule in words (:data:`THRESHOLDS`)."""
        return THRESHOLDS[self.key]

    def assess(self, numbers: Mapping[str, Any] | None) -> Verdict | None:
        """The :class:`Verdict` on ``numbers`` (the chapter's); ``"undetermined (no NAME)"`` if a number it needs is
        missing or not finite; None without numbers.

        Parameters
        ----------
        numbers : mapping of str to number, or None
            The numbers of :attr:`chapter`, by name.

        Returns
        -------
        Verdict or None
        """
        if numbers is None:
            return None
        try:
            out = self.decide(_Numbers(numbers))
        except KeyError as exc:
            return Verdict(f"undetermined (no {exc.args[0]})")
        return out if isinstance(out, Verdict) else Verdict(str(out))

    def shown(self, numbers: Mapping[str, Mapping[str, Any] | None]) -> dict[str, Any]:
        """The numbers of :attr:`shows` in ``numbers`` (``{chapter: {name: value}}``), keyed ``"chapter/name"``;
        None for one that is missing or not finite.

        Parameters
        ----------
        numbers : mapping
            ``{chapter: {name: value}}``, every chapter's numbers (a chapter missing or None: its values None).

        Returns
        -------
        dict
            ``{"chapter/name": value or None}``, in the order of :attr:`shows`.
        """
        out = {}
        for chapter, name in self.shows:
            value = (numbers.get(chapter) or {}).get(name)
            if isinstance(value, float) and not math.isfinite(value):
                value = None
            out[f"{chapter}/{name}"] = value
        return out

    def apply(self, numbers: Mapping[str, Any] | None) -> str | None:
        """The verdict alone (:meth:`assess`).

        Parameters
        ----------
        numbers : mapping of str to number, or None
            The numbers of :attr:`chapter`, by name.

        Returns
        -------
        str or None
            The verdict string; None without numbers.
        """
        v = self.assess(numbers)
        return None if v is None else v.verdict


RULES: list[Rule] = []


def _rule(key: str, claim: str, chapter: str, reads: tuple[str, ...], shows: tuple[tuple[str, str], ...] = ()):
    def wrap(decide):
        RULES.append(Rule(key, claim, chapter, decide, tuple(reads), tuple(shows)))
        return decide
    return wrap


# ------------------------------------------------------------------------------------------- 01 packing
@_rule("mu001", "final states at mu = 0.01", "01_packing",
       reads=("z_LIS_mu001", "phi_LIS_mu001", "z_IIS_mu001", "phi_IIS_mu001", "z_DIS_mu001", "phi_DIS_mu001"))
def _mu001(p):
    t = THRESHOLDS["mu001"]
    zs = [p[f"z_{s}_mu001"] for s in PAPER_MU001]
    ps = [p[f"phi_{s}_mu001"] for s in PAPER_MU001]
    dz = max(abs(z - PAPER_MU001[s][0]) for z, s in zip(zs, PAPER_MU001))
    dp = max(abs(f - PAPER_MU001[s][1]) for f, s in zip(ps, PAPER_MU001))
    ordered = all(a <= b for a, b in zip(ps, ps[1:]))  # PAPER_MU001 is in the order LIS, IIS, DIS
    if dz <= t["dz"] and dp <= t["dphi"] and ordered:
        verdict = REPRODUCED
    else:
        verdict = PARTLY if dz <= t["dz"] else NOT
    return _decided(verdict, effect=dz, threshold=t["dz"])


@_rule("friction_lowers_z", "friction lowers z from near 4 towards 3", "01_packing",
       reads=("z_LIS_mu001", "z_LIS_mu10", "z_IIS_mu001", "z_IIS_mu10", "z_DIS_mu001", "z_DIS_mu10"))
def _friction_lowers_z(p):
    t = THRESHOLDS["friction_lowers_z"]
    drops = [p[f"z_{s}_mu001"] - p[f"z_{s}_mu10"] for s in ("LIS", "IIS", "DIS")]
    n = sum(d >= t["drop"] for d in drops)
    verdict = REPRODUCED if n == 3 else (PARTLY if n else NOT)
    return _decided(verdict, effect=min(drops), threshold=t["drop"])


@_rule("lis_dis_mu10", "LIS and DIS at mu = 10: similar phi, larger cells from LIS", "01_packing",
       reads=("phi_LIS_mu10", "phi_DIS_mu10", "z_LIS_mu10", "z_DIS_mu10"))
def _lis_dis_mu10(p):
    t = THRESHOLDS["lis_dis_mu10"]
    d = abs(p["phi_LIS_mu10"] - p["phi_DIS_mu10"])
    lower = p["z_LIS_mu10"] < p["z_DIS_mu10"]
    verdict = REPRODUCED if d <= t["dphi"] and lower else (PARTLY if lower else NOT)
    return _decided(verdict, effect=d, threshold=t["dphi"])


# ------------------------------------------------------------------------------------------ 02 phi prime
@_rule("z_phi_prime", "z(phi') one curve for all initial states", "02_phi_prime",
       reads=("zfit_rms_phi_prime", "zfit_rms_phi"))
def _z_phi_prime(p):
    t = THRESHOLDS["z_phi_prime"]
    r = p["zfit_rms_phi_prime"] / p["zfit_rms_phi"] if p["zfit_rms_phi"] > 0 else math.inf
    return _decided(REPRODUCED if r < t["ratio"] else NOT, effect=r, threshold=t["ratio"])


def _collapse(key: str, ks: float, ks_err: float | None, raw: float) -> Verdict:
    t = THRESHOLDS[key]
    if ks <= t["ks"] and ks <= t["gain"] * raw:
        return _decided(REPRODUCED, effect=ks, error=ks_err, threshold=t["ks"])
    return _decided(PARTLY if ks <= t["partly"] else NOT, effect=ks, error=ks_err, threshold=t["partly"])


@_rule("pu_collapse", "collapse of P(u)", "02_phi_prime",
       reads=("ks_u", "ks_u_err", "ks_v"))
def _pu_collapse(p):
    return _collapse("pu_collapse", p["ks_u"], p.get("ks_u_err"), p["ks_v"])


@_rule("pu_tail", "exponential tail of P(u) with a rational prefactor", "02_phi_prime",
       reads=("pu_tail_curvature", "pu_tail_slope_dev"))
def _pu_tail(p):
    t = THRESHOLDS["pu_tail"]
    straight = p["pu_tail_curvature"] < t["curvature"]
    one_rate = p["pu_tail_slope_dev"] <= t["slope"]
    verdict = REPRODUCED if straight and one_rate else (PARTLY if straight or one_rate else NOT)
    return _decided(verdict, effect=p["pu_tail_curvature"], threshold=t["curvature"])


# ----------------------------------------------------------------------------------------- 03 cell order
@_rule("large_cells", "more high-order cells at higher friction", "03_cell_order",
       reads=("mu_low", "mu_high", "large_low", "large_high"))
def _large_cells(p):
    if not p["mu_high"] > p["mu_low"]:
        return ONE_MU
    d = p["large_high"] - p["large_low"]
    return _decided(REPRODUCED if d > 0 else NOT, effect=d, threshold=0.0)


@_rule("qe_collapse", "collapse of e_mean e Q(e) against e'", "03_cell_order",
       reads=("ks_collapsed", "ks_collapsed_err", "ks_raw"))
def _qe_collapse(p):
    return _collapse("qe_collapse", p["ks_collapsed"], p.get("ks_collapsed_err"), p["ks_raw"])


_QE_TAGS = ("mu001", "mu01", "mu02", "mu05", "mu10")


@_rule("qe_initial_state", "Q(e) hardly depends on the initial state, at any mu", "03_cell_order",
       reads=tuple(f"qe_ks_{t}" for t in _QE_TAGS) + tuple(f"qe_ks_err_{t}" for t in _QE_TAGS))
def _qe_initial_state(p):
    t = THRESHOLDS["qe_initial_state"]
    ks = [p[f"qe_ks_{tag}"] for tag in _QE_TAGS]
    errs = [p[f"qe_ks_err_{tag}"] for tag in _QE_TAGS]
    n = sum(k <= t["ks"] for k in ks)
    worst = max(range(len(ks)), key=ks.__getitem__)
    verdict = REPRODUCED if n == len(ks) else (PARTLY if n else NOT)
    return _decided(verdict, effect=ks[worst], error=errs[worst], threshold=t["ks"])


@_rule("sigma_r", "sigma_r = 0.082", "03_cell_order",
       reads=("sigma_r", "sigma_r_err"))
def _sigma_r(p):
    t = THRESHOLDS["sigma_r"]
    d = abs(p["sigma_r"] - t["paper"])
    close = max(t["n_errors"] * p["sigma_r_err"], t["close"] * t["paper"])
    if d <= close:
        return _decided(REPRODUCED, effect=d, error=p["sigma_r_err"], threshold=close)
    return _decided(PARTLY if d <= t["partly"] * t["paper"] else NOT, effect=d, error=p["sigma_r_err"],
                    threshold=t["partly"] * t["paper"])


@_rule("cut", "the cut of the truncated Gaussian at e' = -0.076", "03_cell_order",
       reads=("e_cut_free", "e_cut_free_err"))
def _cut(p):
    t = THRESHOLDS["cut"]
    d = abs(p["e_cut_free"] - t["e_cut"])
    within = t["n_errors"] * p["e_cut_free_err"]
    if d <= within:
        return _decided(REPRODUCED, effect=d, error=p["e_cut_free_err"], threshold=within)
    limit = t["partly"] * abs(t["e_cut"])
    return _decided(PARTLY if d <= limit else NOT, effect=d, error=p["e_cut_free_err"], threshold=limit)


# ---------------------------------------------------------------------------------- 04 conditional PDFs
@_rule("pve_small", "collapse of P(v|e) for e <= 5", "04_conditional_pdfs",
       reads=("ks_e3", "ks_e4", "ks_e5", "ks_e3_err", "ks_e4_err", "ks_e5_err"))
def _pve_small(p):
    t = THRESHOLDS["pve_small"]
    ks = {e: p[f"ks_e{e}"] for e in (3, 4, 5)}
    worst = max(ks, key=ks.get)
    err = p.get(f"ks_e{worst}_err")  # an error is reported, not needed for the verdict
    if ks[worst] <= t["ks"]:
        return _decided(REPRODUCED, effect=ks[worst], error=err, threshold=t["ks"])
    return _decided(PARTLY if ks[worst] <= t["partly"] else NOT, effect=ks[worst], error=err, threshold=t["partly"])


@_rule("pve_large", "weaker collapse of P(v|e) at e = 6, 8", "04_conditional_pdfs",
       reads=("ks_e3", "ks_e4", "ks_e5", "ks_e6", "ks_e8"))
def _pve_large(p):
    small = max(p[f"ks_e{e}"] for e in (3, 4, 5))
    n = sum(p[f"ks_e{e}"] > small for e in (6, 8))
    return _decided(REPRODUCED if n == 2 else (PARTLY if n == 1 else NOT), effect=n, threshold=2)


@_rule("rpc_bound", "v_RPC(e) an upper bound on v(e)", "04_conditional_pdfs",
       reads=("n_above_rpc_sig", "n_points"),
       shows=(("05_free_cell_model", "n_above_rpc_sig_centre"), ("05_free_cell_model", "n_points_centre")))
def _rpc_bound(p):
    n, m = p["n_above_rpc_sig"], p["n_points"]
    limit = THRESHOLDS["rpc_bound"]["partly"] * m
    return _decided(REPRODUCED if n == 0 else (PARTLY if n <= limit else NOT), effect=n,
                    threshold=0 if n == 0 else limit)


@_rule("gamma_min", "gamma(e) has its minimum between e = 5 and 6", "04_conditional_pdfs",
       reads=("gamma_hit_LIS", "gamma_hit_IIS", "gamma_hit_DIS"))
def _gamma_min(p):
    n = sum(p[f"gamma_hit_{s}"] > 0 for s in ("LIS", "IIS", "DIS"))
    return _decided(REPRODUCED if n == 3 else (PARTLY if n else NOT), effect=n, threshold=3)


@_rule("gamma_mu", "gamma(e) decreases with mu", "04_conditional_pdfs",
       reads=("mu_low", "mu_high", "gamma_low_e4", "gamma_high_e4", "gamma_low_e5", "gamma_high_e5", "gamma_low_e6", "gamma_high_e6"))
def _gamma_mu(p):
    if not p["mu_high"] > p["mu_low"]:
        return ONE_MU
    n = sum(p[f"gamma_high_e{e}"] < p[f"gamma_low_e{e}"] for e in (4, 5, 6))
    return _decided(REPRODUCED if n == 3 else (PARTLY if n >= 1 else NOT), effect=n, threshold=3)


@_rule("shape_gamma", "gamma(e) correlates with the cells' elongation", "04_conditional_pdfs",
       reads=("r_within", "r_within_hi"))
def _shape_gamma(p):
    r, hi = p["r_within"], p["r_within_hi"]
    limit = THRESHOLDS["shape_gamma"]["r"]
    if r <= limit and hi < 0:
        return _decided(REPRODUCED, effect=r, threshold=limit)
    return _decided(PARTLY if r < 0 and hi < 0 else NOT, effect=r, threshold=limit)


# -------------------------------------------------------------------------------------- 05 free cell model
@_rule("fcm_mean", "the FCM's mean quadron volume is consistently lower, increasingly with e",
       "05_free_cell_model",
       reads=("d20_centroid_e3", "d20_centroid_e4", "d20_centroid_e5", "d20_centroid_e6", "d20_centroid_e7", "d20_centroid_e8"))
def _fcm_mean(p):
    d = [p[f"d20_centroid_e{e}"] for e in range(3, 9)]
    widening = all(b <= a for a, b in zip(d, d[1:]))
    if all(x < 0 for x in d) and widening:
        return _decided(REPRODUCED, effect=d[-1], threshold=0)
    return _decided(PARTLY if d[-1] < 0 and d[-2] < 0 else NOT, effect=d[-1], threshold=0)


@_rule("negligible", "grain vertex and disc sizes negligible next to mechanical stability", "05_free_cell_model",
       reads=("dem_vertex_e3", "dem_vertex_e4", "fcm_dem_gap_e3", "fcm_dem_gap_e4", "size_lo", "size_hi"))
def _negligible(p):
    ok = (p["dem_vertex_e3"] < abs(p["fcm_dem_gap_e3"]) and p["dem_vertex_e4"] < abs(p["fcm_dem_gap_e4"])
          and abs(p["size_lo"] - 1) <= THRESHOLDS["negligible"]["size"]
          and abs(p["size_hi"] - 1) <= THRESHOLDS["negligible"]["size"])
    return REPRODUCED if ok else NOT


@_rule("fcm_gamma", "the FCM's gamma(e) decreases and does not rise again", "05_free_cell_model",
       reads=("fcm_gamma_rises", "gamma_fcm_argmin", "argmin_centroid_low", "argmin_centroid_high"))
def _fcm_gamma(p):
    first = p["fcm_gamma_rises"] == 0
    second = max(int(p["argmin_centroid_low"]), int(p["argmin_centroid_high"])) < int(p["gamma_fcm_argmin"])
    return _decided(REPRODUCED if first and second else (PARTLY if first else NOT), effect=p["fcm_gamma_rises"],
                    threshold=0)


@_rule("fcm_bound", "the FCM gives a lower bound on the mean quadron volume", "05_free_cell_model",
       reads=("n_above_fcm_sig", "n_assemblies"))
def _fcm_bound(p):
    n, m = p["n_above_fcm_sig"], p["n_assemblies"]
    limit = THRESHOLDS["fcm_bound"]["partly"] * m
    return _decided(REPRODUCED if n == 0 else (PARTLY if n <= limit else NOT), effect=n,
                    threshold=0 if n == 0 else limit)


# ------------------------------------------------------------------------------------ 06 uniform measure
@_rule("round_cells", "stability favours round cells", "06_uniform_measure",
       reads=("n_round_orders", "n_rounder_marginal", "n_trend_orders", "n_elongating"))
def _round_cells(p):
    rounder = p["n_round_orders"] > 0 and p["n_rounder_marginal"] == p["n_round_orders"]
    elongating = p["n_trend_orders"] > 0 and p["n_elongating"] == p["n_trend_orders"]
    verdict = REPRODUCED if rounder and elongating else (PARTLY if rounder or elongating else NOT)
    return _decided(verdict, effect=p["n_rounder_marginal"], threshold=p["n_round_orders"])


@_rule("uniform_measure", "the uniform-measure assumption fails (for this proxy)", "06_uniform_measure",
       reads=("n_calib_trials", "false_rejection_rate", "n_bonf", "n_bonf_own"))
def _uniform_measure(p):
    t = THRESHOLDS["uniform_measure"]
    trials, rate = p["n_calib_trials"], p["false_rejection_rate"]
    if trials < t["trials"] or not t["lo"] <= rate <= t["hi"]:
        return Verdict(f"undetermined (the test is not calibrated: it rejects {rate:.1%} of {int(trials)} true "
                       f"nulls)", effect=float(rate), threshold=t["hi"] if rate > t["hi"] else t["lo"])
    a, b = p["n_bonf"] > 0, p["n_bonf_own"] > 0
    return _decided(SUPPORTED if a and b else ("partly" if a or b else "not supported"), effect=rate,
                    threshold=t["hi"])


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


def assess(numbers: Mapping[str, Mapping[str, Any] | None]) -> dict[str, Verdict | None]:
    """Every rule's :class:`Verdict` (as :func:`judge`, with the effect sizes, errors and thresholds).

    Parameters
    ----------
    numbers : mapping
        ``{chapter: {name: value}}``; a chapter left out (or None) leaves its rules unapplied (None).

    Returns
    -------
    dict
        ``{rule key: Verdict or None}``, in the order of :data:`RULES`.
    """
    return {r.key: r.assess(numbers.get(r.chapter)) for r in RULES}


def as_json(numbers: Mapping[str, Mapping[str, Any] | None], calibration: Mapping[str, Any] | None = None) -> dict:
    """The verdicts as one JSON-ready object: ``{"rules": [{"name", "claim", "chapter", "verdict", "effect",
    "error", "threshold", "borderline", "shown"}, ...], "calibration": {...}}`` (``quadrons verdicts --json``;
    ``shown``: :meth:`Rule.shown`, numbers beside the verdict that do not decide it).

    Parameters
    ----------
    numbers : mapping
        ``{chapter: {name: value}}``, as for :func:`assess`.
    calibration : mapping, optional
        Put under ``"calibration"`` as given (e.g. :func:`calibration`'s result); default empty.

    Returns
    -------
    dict
        Non-finite effects, errors, thresholds and shown numbers as None.
    """
    rules = []
    for r in RULES:
        v = r.assess(numbers.get(r.chapter))
        rules.append({"name": r.key, "claim": r.claim, "chapter": r.chapter,
                      "verdict": None if v is None else v.verdict,
                      "effect": None if v is None else _finite_or_none(v.effect),
                      "error": None if v is None else _finite_or_none(v.error),
                      "threshold": None if v is None else _finite_or_none(v.threshold),
                      "borderline": False if v is None else v.borderline,
                      "shown": {k: _plain(x) for k, x in r.shown(numbers).items()}})
    return {"rules": rules, "calibration": dict(calibration or {})}


def calibration(numbers: Mapping[str, Mapping[str, Any] | None]) -> dict:
    """The calibration of the tests behind the verdicts: for ``uniform_measure``, the number of FCM-against-FCM
    trials of the equal-volume test and the fraction rejected at nominal 5% (None where the numbers lack them).

    Parameters
    ----------
    numbers : mapping
        ``{chapter: {name: value}}``; reads chapter ``06_uniform_measure``'s ``n_calib_trials`` and
        ``false_rejection_rate``, or an older digest's ``n_tests`` and ``n_p05_calib``.

    Returns
    -------
    dict
        ``{"uniform_measure": {"trials": ..., "false_rejection_rate": ...}}``.
    """
    um = numbers.get("06_uniform_measure") or {}
    if "n_calib_trials" in um:
        return {"uniform_measure": {"trials": um.get("n_calib_trials"),
                                    "false_rejection_rate": um.get("false_rejection_rate")}}
    trials, rejected = um.get("n_tests"), um.get("n_p05_calib")  # an older digest: one trial per test pair
    rate = rejected / trials if isinstance(trials, (int, float)) and trials and isinstance(rejected, (int, float)) \
        else None
    return {"uniform_measure": {"trials": trials, "false_rejection_rate": rate}}


def _plain(x):
    """A number as JSON holds it: numpy scalars as Python ones, non-finite floats as None."""
    x = x.item() if hasattr(x, "item") else x
    return _finite_or_none(x) if isinstance(x, float) else x


def _finite_or_none(x):
    return None if x is None or not math.isfinite(x) else float(x)


def thresholds_markdown(style: str = "table") -> str:
    """:data:`THRESHOLDS` as Markdown: a table (rule, claim, *reproduced* if, *partly* if, effect size), or with
    ``style="list"`` one paragraph per rule, which prints in far fewer pages than a five-column table (the book).

    Parameters
    ----------
    style : {"table", "list"}
        The layout.

    Returns
    -------
    str
        The Markdown, rules in the order of :data:`RULES`.

    Raises
    ------
    ValueError
        Another ``style``.
    """
    if style == "list":
        items = []
        for r in RULES:
            c = r.criteria
            items.append(f"- **`{r.key}`**, {r.claim}. *Reproduced* if {c.text('reproduced')}; *partly* if "
                         f"{c.text('partly')}. Effect size: {c.effect}.")
        return "\n".join(items)
    if style != "table":
        raise ValueError(f"style must be 'table' or 'list'; got {style!r}")
    rows = ["| Rule | Claim | *Reproduced* if | *Partly* if | Effect size reported |", "|---|---|---|---|---|"]
    def cell(text: str) -> str:
        return text.replace("|", "\\|")  # |x| inside a table cell

    for r in RULES:
        c = r.criteria
        rows.append(f"| `{r.key}` | {cell(r.claim)} | {cell(c.text('reproduced'))} | {cell(c.text('partly'))} | "
                    f"{cell(c.effect)} |")
    return "\n".join(rows)


def count(verdicts: Mapping[str, str | None]) -> dict[str, int]:
    """How many verdicts are *reproduced* (or *supported*), *partly*, and were applied at all.

    Parameters
    ----------
    verdicts : mapping of str to (str or None)
        ``{rule key: verdict}`` as :func:`judge` returns it; None: not applied.

    Returns
    -------
    dict
        ``{"reproduced": int, "partly": int, "applied": int}``.
    """
    applied = [v for v in verdicts.values() if v is not None]
    return {"reproduced": sum(v in (REPRODUCED, SUPPORTED) for v in applied),
            "partly": sum(v == PARTLY for v in applied), "applied": len(applied)}
