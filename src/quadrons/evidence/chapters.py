"""The numbers the chapters quote in their text beside the figures: the runs' convergence and initial states
(chapter 01), the mean quadron volume and the rattlers (02), Euler's relation and the decomposition of P(v) (03),
and the free cell model's sampling schemes and grain vertices (05).

They decide no verdict, but the text cites them (``{glue:text}``), so they are computed here, once, where they can
be tested: each chapter glues what these functions return (:meth:`quadrons.provenance.Provenance.glue_numbers`)
and records it in its provenance JSON. The ones a record gives (its ``summary``: ``z_mean``, ``phi``,
``phi_prime``, ``rattler_fraction``, ``v_mean``, ``v_mean_nonrattler``, ``e_mean``, ``euler_characteristic``,
``n_islands``, ``n_wrapping_cells``; its arrays ``v``, ``cell_order``, ``order``) are also part of
:func:`quadrons.evidence.evidence`, and so of a digest's evidence. Records are read through
:func:`quadrons.structure.record_value`; the arithmetic is the chapters' own, on pandas tables as they built them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .. import statistics
from ..assemblies import state_name
from ..structure import record_value

__all__ = ["convergence_numbers", "initial_state_table", "initial_state_numbers", "jamming_text", "vmean_numbers",
           "phi_prime_numbers", "euler_numbers", "decomposition_numbers", "scheme_differences",
           "fcm_vertex_numbers", "INITIAL_STATE_COLUMNS"]

#: The columns of :func:`initial_state_table`, after ``state`` and ``seed``.
INITIAL_STATE_COLUMNS = ("phi0", "N", "events per disc", "Z = PA/(N kT)", "smallest gap / D0", "contact pressure",
                         "phi_J")

_CONVERGENCE = ("position_fluctuation", "force_fluctuation", "stress_error")


def _frame(systems: Sequence[Any], keys: Sequence[str]) -> Any:
    """A DataFrame of the records' ``keys``, one row per record, each value as the record holds it."""
    import pandas as pd

    systems = list(systems)
    return pd.DataFrame({key: [record_value(s, key, k) for k, s in enumerate(systems)] for key in keys},
                        index=range(len(systems)))


def convergence_numbers(metadata: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """How the runs met the stopping rule (chapter 01): how many converged, the largest of each convergence figure
    and the range of the number of time steps.

    Parameters
    ----------
    metadata : sequence of mapping
        One per run: a packing's metadata (``converged``, ``steps`` and the figures under ``convergence``:
        ``position_fluctuation``, ``force_fluctuation``, ``stress_error``), or a digest's ``summary`` (the same
        names, flat).

    Returns
    -------
    dict
        ``n_converged`` (int), ``max_position_fluctuation``, ``max_force_fluctuation``, ``max_stress_error``
        (floats, the largest over the runs that have the figure; nan where none has it), ``steps_min``,
        ``steps_max`` (int).

    Raises
    ------
    ValueError
        No run, or a run without ``steps``.
    """
    import pandas as pd

    metadata = list(metadata)
    if not metadata:
        raise ValueError("metadata is empty: no run to report on")
    missing = [k for k, m in enumerate(metadata) if m.get("steps") is None]
    if missing:
        raise ValueError(f"run(s) {missing} have no 'steps' in their metadata")
    conv = pd.DataFrame([{key: (m.get("convergence") or m).get(key) for key in _CONVERGENCE} for m in metadata])
    out: dict[str, Any] = {"n_converged": int(sum(bool(m.get("converged")) for m in metadata))}
    for key in _CONVERGENCE:
        out[f"max_{key}"] = float(pd.to_numeric(conv[key], errors="coerce").max())
    out["steps_min"] = int(min(m["steps"] for m in metadata))
    out["steps_max"] = int(max(m["steps"] for m in metadata))
    return out


def initial_state_table(specs: Sequence[Any], packings: Sequence[Any],
                        jamming: Mapping[tuple[float, int, int], Mapping[str, Any]] | None = None) -> Any:
    """The initial states of the runs (chapter 01; the methods chapter, "Initial states"): each one's check and its
    generator's record, read from the packings' metadata, one row per initial state and seed (the frictions of
    one state and seed share it: the first run's row is kept).

    Parameters
    ----------
    specs : sequence of ProtocolParams
        The runs (``initial_phi``, ``seed``).
    packings : sequence of Packing
        Their packings, in the same order (``n_grains`` and the metadata's ``initial_state``: ``events_per_disc``,
        ``pressure_z``, ``min_gap``, ``contact_pressure``).
    jamming : mapping, optional
        ``(initial_phi, seed, n_grains) -> {"phi_j": ...}``, the initial states' frictionless jamming densities
        (:func:`quadrons.ensemble.jamming_densities`); they fill the column ``phi_J`` (None where absent).

    Returns
    -------
    pandas.DataFrame
        Columns ``state``, ``seed`` and :data:`INITIAL_STATE_COLUMNS` (the last, ``phi_J``, from ``jamming``); a
        figure the metadata lack is None.

    Raises
    ------
    ValueError
        ``specs`` and ``packings`` differ in length.
    """
    import pandas as pd

    specs, packings = list(specs), list(packings)
    if len(specs) != len(packings):
        raise ValueError(f"{len(specs)} specs but {len(packings)} packings")
    rows: dict[tuple[str, int], dict[str, Any]] = {}
    for s, p in zip(specs, packings):
        init = p.metadata.get("initial_state", {})
        jam = (jamming or {}).get((float(s.initial_phi), int(s.seed), int(p.n_grains))) or {}
        rows.setdefault((state_name(s.initial_phi), int(s.seed)), {
            "phi0": float(s.initial_phi), "N": p.n_grains, "events per disc": init.get("events_per_disc"),
            "Z = PA/(N kT)": init.get("pressure_z"), "smallest gap / D0": init.get("min_gap"),
            "contact pressure": init.get("contact_pressure"), "phi_J": jam.get("phi_j")})
    return pd.DataFrame([{"state": k[0], "seed": k[1], **v} for k, v in rows.items()],
                        columns=["state", "seed", *INITIAL_STATE_COLUMNS])


def initial_state_numbers(table: Any, verge_margin: float = 0.005) -> dict[str, Any]:
    """The initial states' check in numbers (chapter 01): the smallest gap between two discs of any initial
    state, the largest contact pressure the DEM's contact law finds on one (zero: no disc touches another), and,
    where the table has the column ``phi_J``, each initial state's frictionless jamming density (the mean over its
    seeds, and the range) with the dense state's margin above its phi0 (issue 17: "on the verge" is
    ``0 < phi_J - phi0 <= verge_margin`` for the dense state, phi0 = 0.84).

    Parameters
    ----------
    table : pandas.DataFrame or sequence of mapping
        :func:`initial_state_table` (its columns ``smallest gap / D0``, ``contact pressure``, and ``state``,
        ``phi0``, ``phi_J`` for the jamming densities).
    verge_margin : float
        The width of the verge above phi0 (:data:`quadrons.dem.protocol.VERGE_MARGIN`).

    Returns
    -------
    dict
        ``initial_gap_min`` (in D0) and ``initial_pressure_max`` (the largest absolute pressure); nan where no
        initial state has the figure. With jamming densities also, per initial state name X (``LIS``, ``IIS``,
        ``DIS``): ``phi_j_X`` (mean over seeds), ``phi_j_X_min``, ``phi_j_X_max``; and ``phi_j_margin_min``,
        ``phi_j_margin_max`` (the range of phi_J - phi0 over the states with phi0 = 0.84) and ``on_the_verge``
        ("yes" when every one lies in (0, verge_margin], "no" otherwise, "no dense state"); the figures of a
        state of the three that the table lacks are nan.
    """
    import pandas as pd

    table = table if isinstance(table, pd.DataFrame) else pd.DataFrame(list(table))
    gap = pd.to_numeric(table["smallest gap / D0"], errors="coerce")
    pressure = pd.to_numeric(table["contact pressure"], errors="coerce")
    out: dict[str, Any] = {"initial_gap_min": float(gap.min()), "initial_pressure_max": float(pressure.abs().max())}
    if "phi_J" not in table:
        return out
    jam = table.assign(phi_J=pd.to_numeric(table["phi_J"], errors="coerce")).dropna(subset=["phi_J"])
    for state in dict.fromkeys(("LIS", "IIS", "DIS", *jam["state"])):  # the paper's three always, nan if absent
        group = jam.loc[jam["state"] == state, "phi_J"]
        out[f"phi_j_{state}"] = float(group.mean()) if len(group) else math.nan
        out[f"phi_j_{state}_min"] = float(group.min()) if len(group) else math.nan
        out[f"phi_j_{state}_max"] = float(group.max()) if len(group) else math.nan
    dense = jam[np.isclose(jam["phi0"].astype(float), 0.84)]
    margin = dense["phi_J"] - dense["phi0"].astype(float)
    out["phi_j_margin_min"] = float(margin.min()) if len(dense) else math.nan
    out["phi_j_margin_max"] = float(margin.max()) if len(dense) else math.nan
    out["on_the_verge"] = ("not computed" if jam.empty else "no dense state" if not len(dense) else
                           "yes" if bool(((margin > 0) & (margin <= verge_margin)).all()) else "no")
    return out


def jamming_text(numbers: Mapping[str, Any], max_grains: int | None = None, verge_margin: float = 0.005) -> str:
    """One sentence on the initial states' frictionless jamming densities, for the text (chapter 01 and the
    methods chapter): the dense state's phi_J, its margin above phi0 = 0.84 and the verdict, then the loose and
    intermediate states'; or why there are none.

    Parameters
    ----------
    numbers : mapping
        :func:`initial_state_numbers` of a table with the column ``phi_J``.
    max_grains : int, optional
        The size above which the densities were not computed (named in the sentence when there are none).
    verge_margin : float
        The width of the verge above phi0 (:data:`quadrons.dem.protocol.VERGE_MARGIN`).

    Returns
    -------
    str
        Plain text (Unicode, no markup).
    """
    verdict = numbers.get("on_the_verge", "not computed")
    if verdict == "not computed":
        limit = f" (they are computed for states of at most {max_grains:,} discs)" if max_grains is not None else ""
        return f"The frictionless jamming densities of the initial states were not computed at this size{limit}."
    parts = []
    if verdict != "no dense state":
        lo, hi = numbers["phi_j_margin_min"], numbers["phi_j_margin_max"]
        spread = f"{lo:.4f} above φ0 = 0.84" if f"{lo:.4f}" == f"{hi:.4f}" else f"{lo:.4f} to {hi:.4f} above φ0 = 0.84"
        said = "on the verge" if verdict == "yes" else "not on the verge"
        parts.append(f"Without friction the dense initial state jams at φJ = {numbers['phi_j_DIS']:.4f} "
                     f"({spread}): {said} of jamming as read here (0 < φJ − 0.84 ≤ {verge_margin:g}).")
    others = [(name, numbers.get(f"phi_j_{name}", math.nan)) for name in ("LIS", "IIS")]
    others = [f"{v:.4f} ({name})" for name, v in others if math.isfinite(v)]
    if others:
        parts.append(("The others jam at " if parts else "Without friction the initial states jam at ")
                     + " and ".join(others) + ".")
    return " ".join(parts)


def vmean_numbers(systems: Sequence[Any]) -> dict[str, Any]:
    """The mean quadron volume against its two predictions (chapter 02, Sec. IV A), over the runs.

    The paper's v̄ = 1/((1 - η_r) φ z̄) holds for the mean over all quadrons only if the rattlers are as large as
    the other discs; v̄′ = 1/(φ′ z̄), with φ′ the non-rattlers' area fraction, holds for the quadrons of the
    non-rattlers exactly. Their ratio minus one, φ′/((1 - η_r) φ) - 1, is the gap between the non-rattlers' mean
    disc area and that of all discs.

    Parameters
    ----------
    systems : sequence of records
        One per run (:class:`~quadrons.structure.SystemStructure`, a digest's assemblies or mappings), with
        ``z_mean``, ``phi``, ``rattler_fraction``, ``phi_prime``, ``v_mean`` and ``v_mean_nonrattler``.

    Returns
    -------
    dict
        ``dev_all`` (the largest |v̄ / paper's form - 1|), ``dev_nonrattler`` (the largest |v̄′ (φ′ z̄) - 1|),
        ``gap_abs_mean`` and ``gap_max`` (mean and largest |gap|), ``rattler_size`` (``"smaller"`` when the mean gap
        is positive: the rattlers are smaller than the other discs, else ``"larger"``), ``phi_relation``
        (``"below"`` or ``"above"``: where the prediction with all discs lies against the exact one, as the mean
        gap says), ``vmean_min``, ``vmean_max``.
    """
    table = _frame(systems, ("z_mean", "phi", "rattler_fraction", "phi_prime", "v_mean", "v_mean_nonrattler"))
    z, phi, eta, phi_p = (table[c].to_numpy(dtype=float) for c in ("z_mean", "phi", "rattler_fraction", "phi_prime"))
    approx = 1.0 / ((1.0 - eta) * phi * z)  # the paper's 1 / ((1 - eta_r) phi z)
    exact = 1.0 / (phi_p * z)  # 1 / (phi' z) with phi' the non-rattler area fraction
    gap = approx / exact - 1.0
    return {"dev_all": float(np.max(np.abs(table["v_mean"] / approx - 1.0))),
            "dev_nonrattler": float(np.max(np.abs(table["v_mean_nonrattler"] / exact - 1.0))),
            "gap_abs_mean": float(np.mean(np.abs(gap))), "gap_max": float(np.max(np.abs(gap))),
            "rattler_size": "smaller" if np.mean(gap) > 0 else "larger",
            "phi_relation": "below" if np.mean(gap) > 0 else "above",
            "vmean_min": float(table["v_mean"].min()), "vmean_max": float(table["v_mean"].max())}


def phi_prime_numbers(systems: Sequence[Any]) -> dict[str, float]:
    """The non-rattlers' packing fraction φ′ and the rattler fraction η_r over the runs (chapter 02, Figs. 6-7).

    Parameters
    ----------
    systems : sequence of records
        One per run, with ``phi``, ``phi_prime`` and ``rattler_fraction``.

    Returns
    -------
    dict
        ``phi_gap_mean`` (the mean of φ - φ′), ``phi_prime_min``, ``phi_prime_max``, ``eta_min``, ``eta_max``.
    """
    table = _frame(systems, ("phi", "phi_prime", "rattler_fraction"))
    return {"phi_gap_mean": float((table["phi"] - table["phi_prime"]).mean()),
            "phi_prime_min": float(table["phi_prime"].min()), "phi_prime_max": float(table["phi_prime"].max()),
            "eta_min": float(table["rattler_fraction"].min()), "eta_max": float(table["rattler_fraction"].max())}


def euler_numbers(systems: Sequence[Any]) -> dict[str, Any]:
    """Euler's relation ē = 2 z̄/(z̄ - 2) and the topology of the contact networks over the runs (chapter 03).

    Parameters
    ----------
    systems : sequence of records
        One per run, with ``z_mean``, ``e_mean``, ``euler_characteristic``, ``n_islands`` and
        ``n_wrapping_cells``.

    Returns
    -------
    dict
        ``euler_max_dev`` (the largest |ē - 2 z̄/(z̄ - 2)|), ``n_nonzero_chi`` (runs whose network's Euler
        characteristic is not 0), ``n_islands`` and ``n_wrapping`` (the islands and wrapping cells of all runs),
        ``e_mean_min``, ``e_mean_max``.
    """
    table = _frame(systems, ("z_mean", "e_mean", "euler_characteristic", "n_islands", "n_wrapping_cells"))
    euler = statistics.euler_mean_order(table["z_mean"].to_numpy(dtype=float))
    return {"euler_max_dev": float(np.max(np.abs(table["e_mean"] - euler))),
            "n_nonzero_chi": int(np.count_nonzero(table["euler_characteristic"])),
            "n_islands": int(table["n_islands"].sum()), "n_wrapping": int(table["n_wrapping_cells"].sum()),
            "e_mean_min": float(table["e_mean"].min()), "e_mean_max": float(table["e_mean"].max())}


def decomposition_numbers(systems: Sequence[Any], bins: Any = 50) -> dict[str, Any]:
    """The decomposition P(v) = (1/ē) Σ_e e Q(e) P(v|e) checked run by run on common bins (chapter 03;
    :func:`quadrons.statistics.decomposition_check`).

    Parameters
    ----------
    systems : sequence of records
        One per run, with the arrays ``v``, ``cell_order`` (per quadron) and ``order`` (per cell).
    bins : int or array_like
        The histograms' bins.

    Returns
    -------
    dict
        ``decomposition_max`` (the largest difference between the two sides in any bin of any run) and
        ``decomposition_mismatch`` (the largest |n_q(e) - e N_c(e)| of any order of any run: 0 when every cell of
        order e has its e quadrons).

    Raises
    ------
    ValueError
        No run.
    """
    systems = list(systems)
    if not systems:
        raise ValueError("systems is empty: no decomposition to check")
    checks = [statistics.decomposition_check(record_value(s, "v", k), record_value(s, "cell_order", k),
                                             record_value(s, "order", k), bins=bins) for k, s in enumerate(systems)]
    return {"decomposition_max": float(max(c.max_abs_diff for c in checks)),
            "decomposition_mismatch": int(max(c.count_mismatch for c in checks))}


def scheme_differences(gamma: Any, base: str, alternatives: Mapping[str, str],
                       acceptance: Any = None) -> dict[str, Any]:
    """How far the free cell model's γ(e) moves when its cells are drawn another way (chapter 05).

    Parameters
    ----------
    gamma : mapping or pandas.DataFrame
        γ(e) of each sampling scheme: ``{scheme: {e: gamma}}`` (or the DataFrame of it, one column per scheme,
        one row per order).
    base : str
        The scheme the others are compared with.
    alternatives : mapping of str to str
        ``{scheme: key}``: the schemes compared and the key naming their numbers.
    acceptance : mapping or pandas.DataFrame, optional
        The acceptance rate of each scheme and order, as ``gamma``.

    Returns
    -------
    dict
        For each key: ``d_<key>_max`` (the largest |γ_scheme(e) - γ_base(e)| over the orders both have),
        ``d_<key>_argmax`` (its order), ``d_<key>_e_top`` (the difference at the highest of them, signed),
        ``e_top_<key>`` (that order) and, with ``acceptance``, ``acc_<key>_top`` (the scheme's acceptance at its
        highest order).

    Raises
    ------
    ValueError
        A scheme is not in ``gamma``, or shares no order with ``base``.
    """
    import pandas as pd

    frame = pd.DataFrame(gamma)
    acc = pd.DataFrame(acceptance) if acceptance is not None else None
    for name in [base, *alternatives]:
        if name not in frame.columns:
            raise ValueError(f"no scheme {name!r} in gamma (schemes: {', '.join(map(str, frame.columns))})")
    out: dict[str, Any] = {}
    for name, key in alternatives.items():
        diff = (frame[name] - frame[base]).dropna()
        if diff.empty:
            raise ValueError(f"the schemes {name!r} and {base!r} share no order")
        out[f"d_{key}_max"] = float(diff.abs().max())
        out[f"d_{key}_argmax"] = int(diff.abs().idxmax())
        out[f"d_{key}_e_top"] = float(diff.iloc[-1])
        out[f"e_top_{key}"] = int(diff.index[-1])
        if acc is not None:
            out[f"acc_{key}_top"] = float(acc[name].dropna().iloc[-1])
    return out


def fcm_vertex_numbers(gamma_centre: Mapping[int, float], gamma_centroid: Mapping[int, float],
                       orders: Sequence[int]) -> dict[str, float]:
    """The free cell model's γ with the centroid as the grain vertex, and its ratio to γ with the disc centre
    (chapter 05), at some orders.

    Parameters
    ----------
    gamma_centre, gamma_centroid : mapping of int to float
        γ(e) of the free cells with either vertex, by order (a dict or a pandas Series indexed by e).
    orders : sequence of int
        The orders wanted.

    Returns
    -------
    dict
        ``fcm_centroid_e<e>`` and ``fcm_vertex_ratio_e<e>`` (centroid over centre) for each order.
    """
    out: dict[str, float] = {}
    for e in orders:
        centroid = float(gamma_centroid[e])
        out[f"fcm_centroid_e{e}"] = centroid
        out[f"fcm_vertex_ratio_e{e}"] = float(centroid / float(gamma_centre[e]))
    return out
