#!/usr/bin/env python
"""Tessellation throughput: quadrons per second of ``quadrons.tessellate`` on a ~20,000-disc DEM packing.

The packing: a DEM packing of the protocol (``--packing FILE.npz``, any packing file), or by default the smoke
preset's LIS mu = 10 assembly from the cache (computed once if absent), replicated periodically
(``Packing.replicate``) until it holds at least ``--grains`` discs. A replica is a genuine periodic packing with
the original's statistics, so the figure is that of a real 20,000-disc packing of this size distribution.

Usage::

    python benchmarks/tessellation_throughput.py [--grains 20000] [--packing FILE] [--repeat 5] [--json] [--tilted]

Prints quadrons per second (the best of ``--repeat`` timed calls after one warm-up call that pays numba's
compilation), with the contact-network step (rattlers, components) included: the time of ``tessellate(packing)``
from a packing object to the finished tables. Then, on that tessellation's quadrons, the cluster bootstrap of
P(v) that every chapter draws (``statistics.histogram_pdf``: 60 bins, whole cells resampled, 200 resamples; best
of ``--repeat``), reported as ``bootstrap_s``. Not a test.

``--tilted`` also times the sheared-box path: three copies of the packing in the tilted cell spanned by
(3 Lx, 0) and (Lx, Ly) (a sublattice of its own periodicity, so the same infinite packing as its orthogonal 3 x 1
replica), both tessellated with contacts from geometry (``tessellate(..., from_geometry=True)``): the tilted
image search against the periodic tree on the same discs (``tilted_wall_s``, ``orthogonal_geometry_wall_s``).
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
    ap.add_argument("--tilted", action="store_true", help="also time a tilted (sheared) box, contacts from geometry")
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
    extra = {}
    if args.tilted:
        import numpy as np

        from quadrons.packing import Packing

        lx, ly = packing.box
        tilted = Packing(positions=np.vstack([packing.positions + [k * lx, 0.0] for k in range(3)]),
                         radii=np.tile(packing.radii, 3), box=[3 * lx, ly], tilt=lx)
        flat = packing.replicate(3, 1)
        flat = Packing(positions=flat.positions, radii=flat.radii, box=flat.box)
        for name, p in (("orthogonal_geometry_wall_s", flat), ("tilted_wall_s", tilted)):
            tessellate(p, from_geometry=True)
            best_p = math.inf
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                tp = tessellate(p, from_geometry=True)
                best_p = min(best_p, time.perf_counter() - t0)
            extra[name] = best_p
        extra["tilted_n_grains"] = tilted.n_grains
        extra["tilted_quadrons_per_s"] = tp.n_quadrons / extra["tilted_wall_s"]
    out = {
        "n_grains": packing.n_grains,
        "replicas": k * k,
        "n_quadrons": t.n_quadrons,
        "n_cells": t.n_cells,
        "wall_s": best,
        "quadrons_per_s": t.n_quadrons / best,
        "bootstrap_s": boot,
        **extra,
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"N = {out['n_grains']} discs ({k}x{k} replicas), {out['n_quadrons']} quadrons, {out['n_cells']} cells: "
            f"{best * 1e3:.1f} ms -> {out['quadrons_per_s'] / 1e6:.2f} M quadrons/s; bootstrap of P(v) "
            f"(200 resamples of the cells): {boot * 1e3:.0f} ms"
        )
        if extra:
            print(f"tilted box, 3 copies = {extra['tilted_n_grains']} discs, contacts from geometry: "
                  f"{extra['tilted_wall_s'] * 1e3:.1f} ms ({extra['tilted_quadrons_per_s'] / 1e6:.2f} M quadrons/s); "
                  f"the same discs in the orthogonal 3 x 1 replica: {extra['orthogonal_geometry_wall_s'] * 1e3:.1f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
