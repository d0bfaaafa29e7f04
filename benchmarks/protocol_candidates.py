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

Two rules, each fixed before the data it judges:

- **Rule A** (stop 17, before any seed but 0 was run): a candidate is *neutral* where every assembly's mean
  differences of phi and z lie within two standard errors of the difference (baseline and candidate scatter
  combined), as the issue asks ("phi and z within the seed-to-seed scatter"). Used for ``dt0.2``. Its flaw, seen in
  ``dt0.2``'s numbers: it is 30 tests (15 assemblies, 2 quantities), each failing a truly neutral candidate with
  probability about 0.12 at three seeds a side (Student's t with about 4 degrees of freedom, beyond 2), so a neutral
  candidate passes all 30 with probability about 0.884^30 = 2.5 %: the rule cannot say "neutral".
- **Rule B** (stop 18, 17 December 2026 23:15 UTC, before any run of ``relax`` or ``dev10``): neutral where (i) every
  assembly's mean difference is small against what the paper resolves, |dphi| <= 1e-3 (it prints phi to three
  decimals) and |dz| <= 0.02 (z's seed-to-seed scatter at N ~ 2,000), and (ii) there is no systematic shift: for each
  friction coefficient, the mean difference over the three initial states and the seeds lies within three standard
  errors (10 tests, about a 5 % family-wise error, Bonferroni). Used for every later candidate; reported for
  ``dt0.2`` too, but not used to decide it.
- **Rule C** (stop 21, before any run at the paper's size): the full-size check the issue asks for, one assembly of
  the slowest class, LIS (phi0 = 0.76) at mu = 0.2, seed 0, at the ``paper`` preset's size (19,834 discs): neutral
  where |dphi| <= 1e-3 and |dz| <= 0.02, rule B's margins (one seed gives no scatter, so no shift test).

Usage::

    NUMBA_NUM_THREADS=1 python benchmarks/protocol_candidates.py --candidates dem-5 dt0.2 --seeds 0 1 2 --workers 2
    python benchmarks/protocol_candidates.py --report             # the comparison of what is there, no runs
    python benchmarks/protocol_candidates.py --report --baseline dt0.2   # the later candidates against dt0.2
    python benchmarks/protocol_candidates.py --report --seeds 3 4 5      # only these seeds (a fresh test)
    # rule C: the full-size check, one run each
    NUMBA_NUM_THREADS=1 python benchmarks/protocol_candidates.py --preset paper --candidates dem-5 dt0.2 \
        --seeds 0 --mu 0.2 --initial-phi 0.76 --workers 2
    python benchmarks/protocol_candidates.py --report --preset paper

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

#: Candidate name -> the ProtocolParams fields it sets. ``dem-5``: the protocol the candidates were measured against
#: (time step 0.1 sqrt(m_min / kn)); ``dt0.2`` has been the default since it passed rules B and C, so every
#: candidate names its time step and keeps the cache key it was run with.
CANDIDATES = {
    "dem-5": {"dt_factor": 0.1},
    "dt0.2": {"dt_factor": 0.2},
    # the relaxation stage (Cundall's local damping, alpha = 0.7, PFC's customary value, on contact-carrying grains
    # once the stress is within 1 % of the target) and the servo's own gain on the stress anisotropy (10 x the
    # volumetric gain), each against the protocol in force; both fixed before any run
    "relax": {"dt_factor": 0.1, "relax_damping": 0.7},
    "dev10": {"dt_factor": 0.1, "servo_gain_dev": 10.0},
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


def specs_for(preset: str, candidate: str, seed: int, mu_values: list[float] | None = None,
              initial_phis: list[float] | None = None) -> list:
    """The preset's runs at ``seed`` (only ``mu_values`` and ``initial_phis`` where given), changed by ``candidate``."""
    from quadrons.presets import get_preset

    change = CANDIDATES[candidate]
    specs = get_preset(preset).specs(seeds=[seed], mu_values=mu_values, initial_phis=initial_phis)
    return [dataclasses.replace(s, **change) for s in specs]


def run(preset: str, candidates: list[str], seeds: list[int], workers: int, cache: str | None,
        mu_values: list[float] | None = None, initial_phis: list[float] | None = None) -> list[dict]:
    from quadrons import ensemble

    rows = []
    cpu = cpu_model()
    for seed in seeds:  # seed by seed, so that each finished seed can be compared at once
        for candidate in candidates:
            specs = specs_for(preset, candidate, seed, mu_values, initial_phis)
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


#: Rule B's equivalence margins (module docstring).
RULE_B_DPHI = 1e-3
RULE_B_DZ = 0.02
#: Rule B's standard errors for a systematic shift per friction coefficient.
RULE_B_SE = 3.0


def beyond_margins(per_assembly: dict) -> list[str]:
    """Rules B and C's margins on ``{(phi0, mu): {"phi": (d, se), "z_mean": (d, se)}}``: a line for each mean
    difference beyond |dphi| <= RULE_B_DPHI or |dz| <= RULE_B_DZ (none: within them everywhere)."""
    return [f"phi0 {a[0]:.2f} mu {a[1]:g}: |d{name}| {abs(q[name][0]):.5f} > {margin:g}"
            for a, q in sorted(per_assembly.items())
            for name, margin in (("phi", RULE_B_DPHI), ("z_mean", RULE_B_DZ)) if abs(q[name][0]) > margin]


def rule_b(per_assembly: dict) -> tuple[bool | None, list[str]]:
    """Rule B on ``{(phi0, mu): {"phi": (d, se), "z_mean": (d, se)}}`` (mean difference over the seeds and its
    standard error, nan with one seed): (neutral, or None when undecided; the lines that say why)."""
    lines = beyond_margins(per_assembly)
    ok = not lines
    for mu in sorted({a[1] for a in per_assembly}):
        group = [q for a, q in per_assembly.items() if a[1] == mu]
        for name in ("phi", "z_mean"):
            d = float(np.mean([q[name][0] for q in group]))
            se = math.sqrt(sum(q[name][1] ** 2 for q in group)) / len(group)
            if not math.isfinite(se):
                return None, ["one seed gives no scatter"]
            if abs(d) > RULE_B_SE * se:
                ok = False
                lines.append(f"mu {mu:g}: mean d{name} {d:+.5f} beyond {RULE_B_SE:g} se ({RULE_B_SE * se:.5f})")
    return ok, lines


def rule_c(per_assembly: dict) -> tuple[bool, list[str]]:
    """Rule C on one assembly's ``{(phi0, mu): {"phi": (d, nan), "z_mean": (d, nan)}}``: rule B's margins alone."""
    lines = beyond_margins(per_assembly)
    return not lines, lines


def report(preset: str, baseline: str = "dem-5", seeds: list[int] | None = None) -> None:
    """Print each candidate against ``baseline``, assembly by assembly, and the two rules' verdicts.

    ``seeds``: compare only these seeds (a fresh test on seeds a rule has not seen); None pools every seed the CSV
    holds for both.
    """
    rows = [r for r in read() if r["preset"] == preset and (seeds is None or int(r["seed"]) in seeds)]
    if not rows:
        print(f"no rows for preset {preset!r}" + (f" and seeds {seeds}" if seeds is not None else "") + f" in {OUT}")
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
        per_assembly = {}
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
                per_assembly.setdefault(a, {})[q] = (d, sd)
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
            print(f"largest |dphi| {worst['phi']:.5f}, |dz| {worst['z_mean']:.4f}; rule A: {said} "
                  "(neutral: every mean difference within 2 standard errors)")
            ok_b, why = rule_b(per_assembly)
            only = next(iter(per_assembly.values()))
            if len(per_assembly) == 1 and not any(math.isfinite(q[1]) for q in only.values()):
                # one assembly at one seed: the full-size check (rule C), rule B's margins without the shift test
                ok_c, why = rule_c(per_assembly)
                print(f"rule C: {'neutral' if ok_c else 'NOT neutral'} (|dphi| <= {RULE_B_DPHI:g} and |dz| <= "
                      f"{RULE_B_DZ:g}, one assembly, one seed)" + "".join(f"\n  {w}" for w in why))
                continue
            said_b = "undecided" if ok_b is None else "neutral" if ok_b else "NOT neutral"
            print(f"rule B: {said_b} (|dphi| <= {RULE_B_DPHI:g} and |dz| <= "
                  f"{RULE_B_DZ:g} everywhere, no shift beyond {RULE_B_SE:g} se at any mu)"
                  + "".join(f"\n  {w}" for w in why))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", default="default")
    ap.add_argument("--candidates", nargs="+", default=["dem-5", "dt0.2"], choices=sorted(CANDIDATES))
    ap.add_argument("--seeds", nargs="+", type=int, default=None,
                    help="seeds to run (default 0 1 2); with --report, the seeds compared (default: every seed)")
    ap.add_argument("--mu", nargs="+", type=float, default=None, help="only these friction coefficients")
    ap.add_argument("--initial-phi", nargs="+", type=float, default=None, help="only these initial states (phi0)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--cache", default=None, help="cache folder (default: the package's)")
    ap.add_argument("--report", action="store_true", help="only compare the rows already in the CSV")
    ap.add_argument("--baseline", default="dem-5", choices=sorted(CANDIDATES), help="what the others are compared with")
    args = ap.parse_args(argv)
    if not args.report:
        try:
            run(args.preset, args.candidates, args.seeds or [0, 1, 2], args.workers, args.cache, args.mu,
                args.initial_phi)
        except KeyboardInterrupt:
            print("interrupted: the running assemblies are checkpointed; the same command goes on", file=sys.stderr)
            return 130
    report(args.preset, baseline=args.baseline, seeds=args.seeds)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
