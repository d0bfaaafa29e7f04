"""Write the golden numbers of the current model versions: ``python tests/golden/make_golden.py [dem] [fcm]``.

Each model version has one small seeded result here, ``tests/golden/<version>.json`` (:data:`DEM_MODEL_VERSION`,
:data:`FCM_MODEL_VERSION`), recomputed by ``tests/test_golden.py``. When a change of the arithmetic makes that test
fail, bump the model version (``quadrons.dem.params.DEM_MODEL_VERSION`` or
``quadrons.freecell.FCM_MODEL_VERSION``: the cache keys then name new packings) and run this script to add the new
version's entry. It refuses to overwrite an existing entry: an entry records what a version computed, so the
files of older versions stay as a record (the test checks the current version only).

What an entry holds (JSON; floats written with ``repr``, which round-trips exactly):

* ``dem-*``: the packing protocol (:func:`quadrons.dem.protocol.run_protocol`, the very code path of a cached
  packing) on 64 discs at phi0 = 0.82, mu = 0.5, seed 0, stopped after three convergence windows of 500 steps
  (``max_steps = 3 check_every``; the protocol has no other stop knob, and these are cache-key fields like any
  other), compressed 50 times faster than the presets (inertial number 0.05): the hard-disc start has gaps
  everywhere, and at 1e-3 no contact forms within 1,500 steps (22 carry force at 0.05). Positions, radii, box, the force-carrying contacts and their forces, steps, dt, and the initial state's
  record; plus the initial state alone at phi0 = 0.84 (``initial_only``, the smoke preset's 205 discs). From dem-5 the initial states are grown
  as hard discs by event-driven growth with the module constants ``INITIAL_*`` of :mod:`quadrons.dem.protocol`
  (up to dem-4 they were FIRE quenches, and ``initial_only`` was a jammed state at phi0 = 0.88, which dem-5 refuses
  as unreachable).
* ``fcm-*``: :func:`quadrons.freecell.free_cells` draws of 20 cells of orders 4 and 6 (seed 0): radii, turning
  angles, both quadron areas, attempts and rejections.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

#: The seeded DEM run of an entry: ~64 discs, three windows. Both DEM parts are pinned at the time step they were
#: recorded with (0.1, the default until issue 17 made it 0.2), so a change of the default is not a change of them.
DEM_RUN = {"n_grains": 64, "mu": 0.5, "initial_phi": 0.82, "seed": 0, "check_every": 500, "max_steps": 1500,
           "inertial_number": 0.05, "dt_factor": 0.1}
#: A second initial state alone: the dense one of the smoke preset (205 discs), grown to the verge of jamming (64
#: discs at seed 0 jam first, at phi = 0.8398: small systems scatter widely about their jamming density).
DEM_INITIAL_ONLY = {"n_grains": 205, "mu": 0.5, "initial_phi": 0.84, "seed": 0, "dt_factor": 0.1}
#: The free cell draws of an entry: (order, cells, seed).
FCM_DRAWS = [(4, 20, 0), (6, 20, 0)]


def _floats(a) -> list:
    return np.asarray(a, dtype=np.float64).tolist()


def compute_dem() -> dict:
    """The DEM golden numbers of the code as it is now (see the module docstring)."""
    from quadrons.dem.protocol import DEM_MODEL_VERSION, ProtocolParams, initial_state, run_protocol

    params = ProtocolParams(**DEM_RUN)
    p = run_protocol(params, progress=False)
    meta = p.metadata
    init = {k: v for k, v in meta["initial_state"].items() if k not in ("wall_s", "rng_state")}
    x2, r2, box2, info2 = initial_state(ProtocolParams(**DEM_INITIAL_ONLY))
    info2 = {k: v for k, v in info2.items() if k not in ("wall_s", "rng_state")}
    return {
        "model_version": DEM_MODEL_VERSION,
        "run": {
            "params": params.to_dict(),
            "steps": int(meta["steps"]),
            "converged": bool(meta["converged"]),
            "positions": _floats(p.positions),
            "radii": _floats(p.radii),
            "box": _floats(p.box),
            "contacts": np.asarray(p.contacts, dtype=np.int64).tolist(),
            "forces": _floats(p.forces),
            "dt": float(meta["protocol"]["dt"]),
            "initial_state": init,
        },
        "initial_only": {
            "params": ProtocolParams(**DEM_INITIAL_ONLY).to_dict(),
            "positions": _floats(x2),
            "radii": _floats(r2),
            "box": _floats(box2),
            "initial_state": info2,
        },
    }


def compute_fcm() -> dict:
    """The free cell model's golden numbers of the code as it is now (see the module docstring)."""
    from quadrons.freecell import FCM_MODEL_VERSION, free_cells

    draws = []
    for order, n_cells, seed in FCM_DRAWS:
        fc = free_cells(order, n_cells, seed=seed)
        draws.append({
            "order": order, "n_cells": n_cells, "seed": seed,
            "radii": _floats(fc.radii), "angles": _floats(fc.angles),
            "area_centre": _floats(fc.area_centre), "area_centroid": _floats(fc.area_centroid),
            "n_attempts": int(fc.n_attempts), "rejected": {k: int(v) for k, v in fc.rejected.items()},
        })
    return {"model_version": FCM_MODEL_VERSION, "draws": draws}


def current_versions() -> dict[str, str]:
    from quadrons.dem.protocol import DEM_MODEL_VERSION
    from quadrons.freecell import FCM_MODEL_VERSION

    return {"dem": DEM_MODEL_VERSION, "fcm": FCM_MODEL_VERSION}


def entry_path(version: str) -> Path:
    return HERE / f"{version}.json"


def write_entry(kind: str) -> Path:
    """Compute and write the current version's entry of ``kind`` ("dem" or "fcm"); FileExistsError if it exists."""
    path = entry_path(current_versions()[kind])
    if path.exists():
        raise FileExistsError(f"{path} exists: an entry records what its model version computed and is never "
                              f"rewritten; bump the model version for new numbers")
    data = compute_dem() if kind == "dem" else compute_fcm()
    from quadrons.atomic import atomic_write

    with atomic_write(path, "w") as fh:
        fh.write(json.dumps(data, indent=1) + "\n")
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("kinds", nargs="*", metavar="{dem,fcm}", help="which entries (default: both)")
    args = ap.parse_args(argv)
    for kind in args.kinds:
        if kind not in ("dem", "fcm"):
            ap.error(f"unknown entry {kind!r}: choose dem or fcm")
    status = 0
    for kind in args.kinds or ["dem", "fcm"]:
        try:
            print(f"wrote {write_entry(kind)}")
        except FileExistsError as exc:
            print(f"make_golden: {exc}", file=sys.stderr)
            status = 1
    return status


if __name__ == "__main__":
    sys.exit(main())
