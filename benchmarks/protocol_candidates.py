"""Fewer steps to rest, the final state unchanged (issue 17, section 2): a protocol candidate against the protocol in
force, preset by preset and seed by seed.

Each candidate is a set of :class:`quadrons.dem.protocol.ProtocolParams` fields changed from the preset's
(``dt0.2``: the time step 0.2 sqrt(m_min / kn) instead of 0.1; ``relax``: the relaxation stage; ``dev10``: the
servo's own gain on the stress anisotropy; ``dt0.2+relax`` and ``dt0.2+dev10``: either on top of dt0.2; see
:data:`CANDIDATES`). The runs go through
:func:`quadrons.ensemble.run` with the packing cache, so they are resumable (Ctrl-C keeps a checkpoint of every
running assembly; the same command goes on) and a run already made is read back, not repeated: the baseline at
seed 0 of the ``default`` preset is the book's own packing. From the same initial states (the initial state does
not depend on the protocol's parameters) every assembly ends where it ends; the comparison is

- per assembly (initial state, mu): the candidate's phi and z minus the baseline's, mean over the seeds, against
  the baseline's seed-to-seed scatter (the standard deviation over its seeds, and its standard error of a mean);
- the steps to rest: the total, the median and the largest per assembly, and their ratios.

A candidate is *neutral* where every assembly's mean differences of phi and z lie within two standard errors of
the difference (baseline and candidate scatter combined), decided before the runs, as the issue asks ("phi and z
within the seed-to-seed scatter").

Usage::

    NUMBA_NUM_THREADS=1 python benchmarks/protocol_candidates.py --candidates dem-5 dt0.2 --seeds 0 1 2 --workers 2
    python benchmarks/protocol_candidates.py --report             # the comparison of what is there, no runs
    python benchmarks/protocol_candidates.py --report --baseline dt0.2   # the later candidates against dt0.2

Rows are appended to ``benchmarks/out/protocol_candidates.csv`` (one per run, with the CPU model).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import os
import platform
import sys
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent / "out" / "protocol_candidates.csv"

#: Candidate name -> the ProtocolParams fields it changes (``dem-5``: the protocol in force).
CANDIDATES = {
    "dem-5": {},
    "dt0.2": {"dt_factor": 0.2},
    # the relaxation stage (Cundall's local damping, alpha = 0.7, PFC's customary value, on contact-carrying grains
    # once the stress is within 1 % of the target) and the servo's own gain on the stress anisotropy (10 x the
    # volumetric gain), each against the protocol in force; both fixed before any run
    "relax": {"relax_damping": 0.7},
    "dev10": {"servo_gain_dev": 10.0},
    # the same on top of dt0.2 (compare with --baseline dt0.2)
    "dt0.2+relax": {"dt_factor": 0.2, "relax_damping": 0.7},
    "dt0.2+dev10": {"dt_factor": 0.2, "servo_gain_dev": 10.0},
}

COLUMNS = ("candidate", "preset", "seed", "initial_phi", "mu", "n_grains", "phi", "z_mean", "steps", "wall_s", "cpu")


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def specs_for(preset: str, candidate: str, seed: int) -> list:
    from quadrons.presets import get_preset

    change = CANDIDATES[candidate]
    return [dataclasses.replace(s, **change) for s in get_preset(preset).specs(seeds=[seed])]


def run(preset: str, candidates: list[str], seeds: list[int], workers: int, cache: str | None) -> list[dict]:
    from quadrons import ensemble

    rows = []
    cpu = cpu_model()
    for seed in seeds:  # seed by seed, so that each finished seed can be compared at once
        for candidate in candidates:
            specs = specs_for(preset, candidate, seed)
            print(f"{candidate} seed {seed}: {len(specs)} assemblies", file=sys.stderr, flush=True)
            packings = ensemble.run(specs, cache_dir=cache, workers=workers, progress=True)
            block = [{"candidate": candidate, "preset": preset, "seed": seed, "initial_phi": r["initial_phi"],
                      "mu": r["mu"], "n_grains": r["n_grains"], "phi": r["phi"], "z_mean": r["z_mean"],
                      "steps": r["steps"], "wall_s": r["wall_s"], "cpu": cpu}
                     for r in ensemble.summary_table(packings)]
            append(block)  # kept as soon as the block is done
            rows += block
    return rows


def append(rows: list[dict]) -> None:
    """Add ``rows`` to :data:`OUT`, replacing the rows of the same (candidate, preset, seed, initial_phi, mu)."""
    key = (lambda r: (r["candidate"], r["preset"], str(int(float(r["seed"]))), f"{float(r['initial_phi']):g}",
                      f"{float(r['mu']):g}"))
    old = read()
    new = {key(r): r for r in old}
    new.update({key(r): r for r in rows})
    OUT.parent.mkdir(parents=True, exist_ok=True)
    tmp = OUT.with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        for r in new.values():
            w.writerow({c: r.get(c) for c in COLUMNS})
    os.replace(tmp, OUT)


def read() -> list[dict]:
    if not OUT.is_file():
        return []
    with OUT.open() as fh:
        return list(csv.DictReader(fh))


def report(preset: str, baseline: str = "dem-5") -> None:
    rows = [r for r in read() if r["preset"] == preset]
    if not rows:
        print(f"no rows for preset {preset!r} in {OUT}")
        return
    by: dict[tuple, dict[str, list]] = {}
    for r in rows:
        a = (float(r["initial_phi"]), float(r["mu"]))
        by.setdefault(a, {}).setdefault(r["candidate"], []).append(r)
    names = sorted({r["candidate"] for r in rows}, key=lambda c: (c != baseline, c))
    for cand in names:
        if cand == baseline:
            continue
        worst = {"phi": 0.0, "z_mean": 0.0}
        neutral, decided = True, False
        steps_b, steps_c, lines = [], [], []
        for a in sorted(by):
            base, other = by[a].get(baseline, []), by[a].get(cand, [])
            seeds = sorted({r["seed"] for r in base} & {r["seed"] for r in other})
            if not seeds:
                continue
            b = {s: next(r for r in base if r["seed"] == s) for s in seeds}
            c = {s: next(r for r in other if r["seed"] == s) for s in seeds}
            parts = [f"phi0 {a[0]:.2f} mu {a[1]:<5g} seeds {len(seeds)}"]
            for q in ("phi", "z_mean"):
                xb = np.array([float(b[s][q]) for s in seeds])
                xc = np.array([float(c[s][q]) for s in seeds])
                d = float(np.mean(xc - xb))
                # the scatter of a mean difference: both protocols' seed-to-seed scatter
                sd = math.sqrt((np.var(xb, ddof=1) + np.var(xc, ddof=1)) / len(seeds)) if len(seeds) > 1 else math.nan
                if math.isfinite(sd):
                    neutral &= abs(d) <= 2 * sd
                    decided = True
                worst[q] = max(worst[q], abs(d))
                parts.append(f"d{q} {d:+.5f} (2 se {2 * sd:.5f})")
            sb = [int(float(b[s]["steps"])) for s in seeds]
            sc = [int(float(c[s]["steps"])) for s in seeds]
            steps_b += sb
            steps_c += sc
            parts.append(f"steps {np.mean(sb):,.0f} -> {np.mean(sc):,.0f}")
            lines.append("  ".join(parts))
        print(f"== {cand} against {baseline} ({preset})")
        print("\n".join(lines))
        if steps_b:
            print(f"steps: total {sum(steps_b):,} -> {sum(steps_c):,} (x{sum(steps_b) / sum(steps_c):.2f} fewer); "
                  f"median {np.median(steps_b):,.0f} -> {np.median(steps_c):,.0f}; "
                  f"largest {max(steps_b):,} -> {max(steps_c):,}")
            said = ("undecided: one seed gives no scatter" if not decided else
                    "neutral" if neutral else "NOT neutral")
            print(f"largest |dphi| {worst['phi']:.5f}, |dz| {worst['z_mean']:.4f}; {said} "
                  "(neutral: every mean difference within 2 standard errors)")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", default="default")
    ap.add_argument("--candidates", nargs="+", default=["dem-5", "dt0.2"], choices=sorted(CANDIDATES))
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--cache", default=None, help="cache folder (default: the package's)")
    ap.add_argument("--report", action="store_true", help="only compare the rows already in the CSV")
    ap.add_argument("--baseline", default="dem-5", choices=sorted(CANDIDATES), help="what the others are compared with")
    args = ap.parse_args(argv)
    if not args.report:
        try:
            run(args.preset, args.candidates, args.seeds, args.workers, args.cache)
        except KeyboardInterrupt:
            print("interrupted: the running assemblies are checkpointed; the same command goes on", file=sys.stderr)
            return 130
    report(args.preset, baseline=args.baseline)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
