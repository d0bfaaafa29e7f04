"""Initial states on the verge of jamming (issue 17, section 1): growth rate against frictionless jamming density.

For each (N, phi0, rate, seed): hard discs grown by :func:`quadrons.dem.hard_discs.grow_event_driven`
(``--method event``, the default: Lubachevsky-Stillinger event-driven growth, rate = gamma) or
:func:`quadrons.dem.hard_discs.grow_hard_discs` (``--method mc``: Monte Carlo growth, rate per sweep) from the
size distribution of the protocol (log-normal diameters, sigma = 0.2, the box side from phi0 as
``protocol._draw_sizes`` makes it), then their frictionless jamming density by
:func:`quadrons.dem.hard_discs.jamming_density`. Prints one line per state (rate, sweeps or events, wall, min
gap, Z, phi_J) and appends it as JSON to ``benchmarks/out/initial_states.jsonl``.

Usage::

    NUMBA_NUM_THREADS=1 python benchmarks/initial_states.py --n 2000 --phi0 0.84 --rates 1e-1 3e-2 1e-2 1e-3
    NUMBA_NUM_THREADS=1 python benchmarks/initial_states.py --n 8000 --phi0 0.84 --rates 3e-2 --no-jamming
    NUMBA_NUM_THREADS=1 python benchmarks/initial_states.py --method mc --n 2000 --phi0 0.80 --rates 1e-4
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from pathlib import Path

import numpy as np

from quadrons.dem.hard_discs import grow_event_driven, grow_hard_discs, jamming_density
from quadrons.sizes import lognormal_diameters

OUT = Path(__file__).resolve().parent / "out" / "initial_states.jsonl"


def sizes(n: int, phi0: float, seed: int, sigma: float = 0.2):
    """The protocol's draw: generator after the radii, radii (N,), square box (2,)."""
    rng = np.random.default_rng(seed)
    radii = 0.5 * lognormal_diameters(n, sigma=sigma, rng=rng)
    side = math.sqrt(math.pi * float(np.sum(radii**2)) / phi0)
    return rng, radii, np.array([side, side])


def one(n: int, phi0: float, rate: float, seed: int, jam: bool, method: str = "event") -> dict:
    rng, radii, box = sizes(n, phi0, seed)
    row = {"method": method, "n": n, "phi0": phi0, "rate": rate, "seed": seed,
           "cpu": platform.processor() or platform.machine(), "threads": os.environ.get("NUMBA_NUM_THREADS")}
    try:
        if method == "event":
            x, r, info = grow_event_driven(radii, box, phi0, rng, gamma=rate)
        else:
            x, r, info = grow_hard_discs(radii, box, phi0, rng, rate=rate)
    except ValueError as e:
        row["error"] = str(e)
        return row
    if method == "event":
        row.update({k: info[k] for k in ("events", "events_per_disc", "growth_events_per_disc",
                                         "collisions_per_disc", "wall_s", "min_gap", "growth_z_max",
                                         "pressure_z")})
        row["us_per_event"] = 1e6 * info["wall_s"] / info["events"]
    else:
        row.update({k: info[k] for k in ("sweeps", "wall_s", "acceptance", "min_gap", "pressure_z",
                                         "failed_growth_steps", "projection_pops")})
        row["us_per_trial"] = 1e6 * info["wall_s"] / (n * info["sweeps"])
    if jam:
        t = time.perf_counter()
        phi_j, jinfo = jamming_density(x, r, box)
        row["phi_j"] = phi_j
        row["jamming_wall_s"] = time.perf_counter() - t
        row["jamming_relaxations"] = jinfo["relaxations"]
    return row


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[2000])
    ap.add_argument("--phi0", type=float, nargs="+", default=[0.84])
    ap.add_argument("--method", choices=["event", "mc"], default="event")
    ap.add_argument("--rates", type=float, nargs="+", default=[1e-1, 3e-2, 1e-2, 1e-3])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1])
    ap.add_argument("--no-jamming", action="store_true")
    a = ap.parse_args(argv)
    OUT.parent.mkdir(exist_ok=True)
    for n in a.n:
        for phi0 in a.phi0:
            for rate in a.rates:
                for seed in a.seeds:
                    row = one(n, phi0, rate, seed, not a.no_jamming, a.method)
                    print(json.dumps(row), flush=True)
                    with open(OUT, "a") as f:  # a log of measurements, appended line by line
                        f.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
