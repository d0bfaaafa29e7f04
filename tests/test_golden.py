"""Golden numbers: each model version is tied to the numbers it computes (tests/golden/<version>.json).

``DEM_MODEL_VERSION`` and ``FCM_MODEL_VERSION`` are part of the cache keys: a cached packing or free-cell draw is
served as current as long as the version is. Here a small seeded result of the current version is recomputed and
compared with its committed entry (written by ``tests/golden/make_golden.py``, which refuses to overwrite one). A
change of the arithmetic therefore fails here until the version is bumped and a new entry added; the entries of
older versions stay in tests/golden/ as a record of what they computed (only the current version is checked).

Why the tolerances hold on any CPU. Two parts behave differently:

* The initial states (dem-5: hard discs grown by event-driven molecular dynamics) are chaotic: one radius moved by
  1 ulp gives another state altogether (measured on the entry's 64 discs: positions 0.27 of the box apart, 12,839
  events instead of 12,893). No tolerance can come from the method there; what holds instead is that the growth is
  the same bits on every machine: the radii come from :func:`quadrons.sizes.portable_exp` (correctly rounded
  operations, not numpy's SIMD exp, which differs by an ulp between CPUs), the thermal velocities from numpy's
  PCG64 normals, and the event arithmetic uses +, -, x, /, sqrt and floor only (each correctly rounded in IEEE
  754; numba contracts nothing into fused multiply-adds without fastmath), with its own integer random numbers.
  ``make test-portable`` checks exactly that: it recomputes this entry with numba compiling for a generic x86-64
  and numpy's SIMD paths switched off, and the initial states must agree to the same 1e-9 of the box (in fact
  they agree bit for bit). A failure of the initial state alone on a new CPU therefore means that its arithmetic
  is not IEEE-754 (or a compiler contracted an expression): a finding about the platform, not a tolerance to widen.
* The DEM run that follows (64 discs, phi0 = 0.82, inertial number 0.05, three windows of 500 steps) differs
  between code generations by rounding (the order of the force sums numba's vectoriser picks), at most an ulp or
  so per operation, and is compared after so few steps that such a difference cannot grow to the tolerance.
  Measured by starting a second run from the same initial state with every position moved 1 ulp up or down at
  random: 1.1e-12 of the box after 1,500 steps (the entry; 3.4e-9 after 3,000: the compression, a chaotic
  dynamics once contacts form, grows a difference by orders of magnitude per thousand steps), 900 times below
  the tolerance of 1e-9 of the box on positions (dem-4's run, from a FIRE quench, had 4.2e-13). Forces are
  compared on the scale kn x box (1e-9 kn L): a contact force is kn times an overlap, the difference of two
  lengths, so a position error e moves it by about kn e however small the force (measured 5.5e-13 kn L, a margin
  of 1,800; a relative tolerance on forces would not do, the forces being tiny). The same contacts
  touch in both runs; no overlap or gap of the entry is within reach of the position tolerance (checked below),
  so the contact list is compared exactly.
* Free cells (orders 4 and 6): over all 65,536 attempts of the first block, radii moved by 1 ulp give the same
  acceptance of every attempt and angles within 1.3e-13 rad, areas within 1e-13 of the mean area: margins of
  about 7,000 under 1e-9. Counts (attempts, rejections by reason) are compared exactly.

Integer results (steps, contacts, iterations, counts) must be equal.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from quadrons.dem.protocol import DEM_MODEL_VERSION
from quadrons.freecell import FCM_MODEL_VERSION

GOLDEN = Path(__file__).resolve().parent / "golden"

#: Relative tolerance: positions / box side, forces / (kn box side), radii, angles / rad, areas / mean area.
REL = 1e-9


def _make_golden():
    spec = importlib.util.spec_from_file_location("make_golden", GOLDEN / "make_golden.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _entry(version: str) -> dict:
    path = GOLDEN / f"{version}.json"
    if not path.exists():
        pytest.fail(f"no golden numbers for model version {version}: add tests/golden/{version}.json "
                    f"(python tests/golden/make_golden.py; an entry is written once per version)")
    return json.loads(path.read_text())


def _min_image(d, box):
    d = np.asarray(d, dtype=np.float64)
    return d - box * np.round(d / box)


def _close(problems: list, name: str, got, want, scale: float) -> None:
    got, want = np.asarray(got, dtype=np.float64), np.asarray(want, dtype=np.float64)
    if got.shape != want.shape:
        problems.append(f"{name}: shape {got.shape} != {want.shape}")
        return
    err = float(np.abs(got - want).max() / scale) if got.size else 0.0
    if not err <= REL:
        problems.append(f"{name}: differs by {err:.3g} (relative), tolerance {REL:g}")


def _equal(problems: list, name: str, got, want) -> None:
    if got != want:
        problems.append(f"{name}: {got!r} != {want!r}")


def compare_dem(got: dict, want: dict) -> list[str]:
    """What differs between two DEM entries (empty if they agree within the tolerances of the module docstring)."""
    problems: list[str] = []
    for part in ("run", "initial_only"):
        g, w = got[part], want[part]
        _equal(problems, f"{part}.params", g["params"], w["params"])
        box = np.asarray(w["box"], dtype=np.float64)
        side = float(box.max())
        _close(problems, f"{part}.radii", g["radii"], w["radii"], float(np.max(w["radii"])))
        _close(problems, f"{part}.box", g["box"], w["box"], side)
        if np.shape(g["positions"]) == np.shape(w["positions"]):  # compared through the periodic boundary
            shift = _min_image(np.subtract(g["positions"], w["positions"]), box)
            _close(problems, f"{part}.positions", shift, np.zeros_like(shift), side)
        else:
            problems.append(f"{part}.positions: shape {np.shape(g['positions'])} != {np.shape(w['positions'])}")
        gi, wi = g["initial_state"], w["initial_state"]
        for key in ("method", "events", "collisions", "growth_events", "contacts", "contact_pressure",
                    "max_contact_force"):
            _equal(problems, f"{part}.initial_state.{key}", gi.get(key), wi.get(key))
        # a gap is a difference of lengths: on the box's scale, like the positions
        _close(problems, f"{part}.initial_state.min_gap", gi.get("min_gap"), wi.get("min_gap"), side)
        _close(problems, f"{part}.initial_state.pressure_z", gi.get("pressure_z"), wi.get("pressure_z"),
               float(wi.get("pressure_z") or 1.0))
    g, w = got["run"], want["run"]
    for key in ("steps", "converged", "contacts"):
        _equal(problems, f"run.{key}", g[key], w[key])
    _close(problems, "run.dt", g["dt"], w["dt"], float(w["dt"]))
    if g["contacts"] == w["contacts"]:
        _close(problems, "run.forces", g["forces"], w["forces"], float(np.max(w["box"])))  # kn = 1
    return problems


def compare_fcm(got: dict, want: dict) -> list[str]:
    """What differs between two free-cell entries."""
    problems: list[str] = []
    _equal(problems, "draws", [(d["order"], d["n_cells"], d["seed"]) for d in got["draws"]],
           [(d["order"], d["n_cells"], d["seed"]) for d in want["draws"]])
    for g, w in zip(got["draws"], want["draws"]):
        name = f"order {w['order']}"
        _equal(problems, f"{name}: n_attempts", g["n_attempts"], w["n_attempts"])
        _equal(problems, f"{name}: rejected", g["rejected"], w["rejected"])
        _close(problems, f"{name}: radii", g["radii"], w["radii"], float(np.max(w["radii"])))
        _close(problems, f"{name}: angles", g["angles"], w["angles"], 1.0)
        for key in ("area_centre", "area_centroid"):
            _close(problems, f"{name}: {key}", g[key], w[key], float(np.mean(np.abs(w[key]))))
    return problems


def _fail_changed(version: str, constant: str, problems: list[str]) -> None:
    pytest.fail(f"the arithmetic changed: the numbers of {version} are no longer what tests/golden/{version}.json "
                f"recorded ({'; '.join(problems[:6])}). If the change is meant, bump {constant} (the cache keys then "
                f"name new results) and add its entry with python tests/golden/make_golden.py")


@pytest.fixture(scope="module")
def make_golden():
    return _make_golden()


def test_dem_numbers_are_those_of_the_model_version(make_golden):
    """The current DEM_MODEL_VERSION's entry, recomputed: the protocol itself (initial_state's growth with the
    INITIAL_* constants, the compression, three windows) and the dense initial state alone."""
    want = _entry(DEM_MODEL_VERSION)
    assert want["model_version"] == DEM_MODEL_VERSION
    got = make_golden.compute_dem()
    problems = compare_dem(got, want)
    if problems:
        _fail_changed(DEM_MODEL_VERSION, "quadrons.dem.params.DEM_MODEL_VERSION", problems)


def test_dem_entry_initial_states_are_checked_hard_discs_and_its_contacts_are_safe():
    """The entry's two initial states (phi0 = 0.82 and 0.84) passed their check (no overlap, no force, phi = phi0)
    and come from the growth with the protocol's constants; and the entry is safely away from thresholds for the
    exact comparison of the contact list: every stored contact overlaps, and every other pair of the final state is
    apart, by more than the 2e-9 L a gap can move within the position tolerance."""
    from quadrons.dem.protocol import INITIAL_EQUILIBRATION, INITIAL_GROWTH_RATE, INITIAL_PHI_START

    want = _entry(DEM_MODEL_VERSION)
    for part in ("run", "initial_only"):
        init = want[part]["initial_state"]
        assert init["method"] == "event-driven-growth" and init["gamma"] == INITIAL_GROWTH_RATE
        assert init["phi_start"] == INITIAL_PHI_START and init["min_gap"] > 0 and init["contacts"] == 0
        assert init["contact_pressure"] == 0.0 and init["max_contact_force"] == 0.0
        assert init["collisions_per_disc"] > INITIAL_EQUILIBRATION and init["phi0"] == want[part]["params"]["initial_phi"]
    r = want["run"]
    x, radii, box = (np.asarray(r[k], dtype=np.float64) for k in ("positions", "radii", "box"))
    i, j = np.triu_indices(radii.size, k=1)
    d = _min_image(x[j] - x[i], box)
    gap = np.hypot(d[:, 0], d[:, 1]) - radii[i] - radii[j]
    touching = {tuple(c) for c in r["contacts"]}
    mask = np.array([(a, b) in touching for a, b in zip(i.tolist(), j.tolist())])
    assert mask.sum() == len(touching) > 10  # stored pairs are i < j; the compression has begun
    # every stored contact overlaps; a pair may overlap without force when it closed in the last step's drift, after
    # that step's force evaluation (the entry has one, overlapping 4.9e-7 D0, far from either threshold)
    assert np.all(gap[mask] < 0) and np.count_nonzero(gap[~mask] <= 0) <= 2
    # within the position tolerance a gap moves by at most 2 REL L: no contact can form or break in the comparison
    assert np.abs(gap).min() > 2 * REL * box.max()


def test_fcm_numbers_are_those_of_the_model_version(make_golden):
    """The current FCM_MODEL_VERSION's entry, recomputed: seeded free-cell draws of orders 4 and 6."""
    want = _entry(FCM_MODEL_VERSION)
    assert want["model_version"] == FCM_MODEL_VERSION
    got = make_golden.compute_fcm()
    problems = compare_fcm(got, want)
    if problems:
        _fail_changed(FCM_MODEL_VERSION, "quadrons.freecell.FCM_MODEL_VERSION", problems)


def test_every_entry_is_named_for_its_version():
    """Old entries are kept as a record: each file is valid JSON and says which version it is."""
    files = sorted(GOLDEN.glob("*.json"))
    assert {p.stem for p in files} >= {DEM_MODEL_VERSION, FCM_MODEL_VERSION}
    for path in files:
        assert json.loads(path.read_text())["model_version"] == path.stem


def test_a_change_of_the_numbers_is_caught():
    """The comparison fails on a change of one position by 1e-8 of the box, of one force, of a contact or of a
    free-cell count, and passes on the entry itself."""
    dem = _entry(DEM_MODEL_VERSION)
    assert compare_dem(dem, dem) == []
    moved = json.loads(json.dumps(dem))
    moved["run"]["positions"][5][0] += 1e-8 * max(dem["run"]["box"])
    assert any("run.positions" in p for p in compare_dem(moved, dem))
    pushed = json.loads(json.dumps(dem))
    pushed["run"]["forces"][0][1] += 1e-8 * max(dem["run"]["box"])
    assert any("run.forces" in p for p in compare_dem(pushed, dem))
    fewer = json.loads(json.dumps(dem))
    fewer["run"]["contacts"] = fewer["run"]["contacts"][1:]
    assert any("run.contacts" in p for p in compare_dem(fewer, dem))
    fcm = _entry(FCM_MODEL_VERSION)
    assert compare_fcm(fcm, fcm) == []
    other = json.loads(json.dumps(fcm))
    other["draws"][0]["n_attempts"] += 1
    assert any("n_attempts" in p for p in compare_fcm(other, fcm))


def test_missing_entry_fails_naming_the_file():
    with pytest.raises(pytest.fail.Exception, match=r"add tests/golden/dem-999\.json"):
        _entry("dem-999")


def test_make_golden_never_overwrites_an_entry(make_golden, monkeypatch, tmp_path):
    """An entry records what its version computed: writing the current version's entry again is refused, and the
    file is left as it was (nothing is computed)."""
    monkeypatch.setattr(make_golden, "HERE", tmp_path)
    path = tmp_path / f"{FCM_MODEL_VERSION}.json"
    path.write_text("{}")
    monkeypatch.setattr(make_golden, "compute_fcm", lambda: pytest.fail("computed although the entry exists"))
    with pytest.raises(FileExistsError, match="never rewritten"):
        make_golden.write_entry("fcm")
    assert path.read_text() == "{}"
    assert make_golden.main(["fcm"]) == 1
