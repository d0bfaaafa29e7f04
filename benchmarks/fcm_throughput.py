#!/usr/bin/env python
"""Free cell model throughput: attempted and accepted cells per second of ``quadrons.freecell.free_cells``.

Usage::

    python benchmarks/fcm_throughput.py [--order 6] [--cells 1000000] [--threads T] [--json]

Times one call generating ``--cells`` accepted cells (after a small warm-up call that pays numba's compilation;
random numbers and the kernel both counted) and prints attempts per second, accepted cells per second and the
acceptance rate. ``--threads`` sets numba's thread count (the kernel's parallel loop gives the same cells for any
count). ``--all-orders`` times e = 3..10 in turn (a million accepted cells each by default). Not a test.
"""

from __future__ import annotations

import argparse
import json
import sys
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--order", type=int, default=6)
    ap.add_argument("--cells", type=int, default=1_000_000)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--all-orders", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if args.cells < 1 or args.order < 3:
        print("error: --cells must be >= 1 and --order >= 3", file=sys.stderr)
        return 1
    import numba

    from quadrons.freecell import free_cells

    if args.threads is not None:
        numba.set_num_threads(args.threads)
    orders = range(3, 11) if args.all_orders else [args.order]
    for e in orders:
        free_cells(e, 100, seed=123)  # warm-up (compilation is cached on disk after the first run)
        t0 = time.perf_counter()
        fc = free_cells(e, args.cells, seed=0)
        wall = time.perf_counter() - t0
        out = {
            "order": e,
            "threads": numba.get_num_threads(),
            "n_cells": fc.n_cells,
            "n_attempts": fc.n_attempts,
            "acceptance_rate": fc.acceptance_rate,
            "wall_s": wall,
            "attempts_per_s": fc.n_attempts / wall,
            "cells_per_s": fc.n_cells / wall,
            "gamma": fc.gamma,
        }
        if args.json:
            print(json.dumps(out))
        else:
            print(
                f"e = {e}: {fc.n_cells} cells accepted of {fc.n_attempts} attempts ({fc.acceptance_rate:.3f}) in "
                f"{wall:.2f} s on {out['threads']} thread(s): {out['attempts_per_s'] / 1e6:.2f} M attempts/s, "
                f"{out['cells_per_s'] / 1e3:.0f} k accepted cells/s; gamma_FCM = {fc.gamma:.4f}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
