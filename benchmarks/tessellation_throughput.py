#!/usr/bin/env python
"""Tessellation throughput: quadrons per second of ``quadrons.tessellate`` on a ~20,000-disc DEM packing.

The packing: a DEM packing of the protocol (``--packing FILE.npz``, any packing file), or by default the smoke
preset's LIS mu = 10 assembly from the cache (computed once if absent), replicated periodically
(``Packing.replicate``) until it holds at least ``--grains`` discs. A replica is a genuine periodic packing with
the original's statistics, so the figure is that of a real 20,000-disc packing of this size distribution.

Usage::

    python benchmarks/tessellation_throughput.py [--grains 20000] [--packing FILE] [--repeat 5] [--json]

Prints quadrons per second (the best of ``--repeat`` timed calls after one warm-up call that pays numba's
compilation), with the contact-network step (rattlers, components) included: the time of ``tessellate(packing)``
from a packing object to the finished tables. Then, on that tessellation's quadrons, the cluster bootstrap of
P(v) that every chapter draws (``statistics.histogram_pdf``: 60 bins, whole cells resampled, 200 resamples; best
of ``--repeat``), reported as ``bootstrap_s``. Not a test.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--grains", type=int, default=20000, help="replicate the packing to at least this many discs")
    ap.add_argument("--packing", help="a packing file (.npz or LAMMPS dump); default: the smoke LIS mu=10 assembly")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if args.grains < 1 or args.repeat < 1:
        print("error: --grains and --repeat must be positive", file=sys.stderr)
        return 1

    from quadrons import ensemble, load_packing
    from quadrons.presets import get_preset
    from quadrons.tessellation import tessellate

    if args.packing:
        try:
            base = load_packing(args.packing)
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
    else:
        spec = get_preset("smoke").specs(mu_values=[10.0], initial_phis=[0.76])
        base = ensemble.run(spec, progress=False)[0]
    k = max(1, math.ceil(math.sqrt(args.grains / base.n_grains)))
    packing = base.replicate(k, k) if k > 1 else base
    tessellate(packing)  # warm-up: numba compilation, scipy imports
    best = math.inf
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        t = tessellate(packing)
        best = min(best, time.perf_counter() - t0)
    from quadrons.statistics import histogram_pdf

    v = abs(t.signed_area) / t.box.prod() * t.n_quadrons  # any positive variable; the cost does not depend on it
    histogram_pdf(v, 60, groups=t.cell, n_boot=200, seed=0)
    boot = math.inf
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        histogram_pdf(v, 60, groups=t.cell, n_boot=200, seed=0)
        boot = min(boot, time.perf_counter() - t0)
    out = {
        "n_grains": packing.n_grains,
        "replicas": k * k,
        "n_quadrons": t.n_quadrons,
        "n_cells": t.n_cells,
        "wall_s": best,
        "quadrons_per_s": t.n_quadrons / best,
        "bootstrap_s": boot,
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"N = {out['n_grains']} discs ({k}x{k} replicas), {out['n_quadrons']} quadrons, {out['n_cells']} cells: "
            f"{best * 1e3:.1f} ms -> {out['quadrons_per_s'] / 1e6:.2f} M quadrons/s; bootstrap of P(v) "
            f"(200 resamples of the cells): {boot * 1e3:.0f} ms"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
