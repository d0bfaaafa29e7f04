#!/usr/bin/env python
"""DEM throughput: disc-steps per second of the quadrons engine (and of LAMMPS) on a jammed 2D state.

The system of issue 2, section 6 (and issue 6, section 2): N polydisperse discs (log-normal diameters, median 1,
sigma 0.2) in a fixed doubly periodic square box at phi ~ 0.84 (0.845 by default, just above the jamming point
of the FIRE quench that makes the state; see ``jammed_state.py``), all at rest, friction mu = 0.5, kn = 1,
kt = kn / 4, normal damping gamma_n = 0.5, disc mass D^2, time step 0.05 sqrt(m_min / kn).
Throughput = N * steps / wall time of the timed run (a warm-up run, which also pays numba's compilation,
comes first and is not timed).

Usage::

    python benchmarks/dem_throughput.py --grains 20000 --threads 1 [--steps S] [--json] [--vs-lammps]

``--vs-lammps`` runs LAMMPS' ``gran/hooke/history`` (deck ``benchmarks/lammps/in.bench``) on the very same
positions, radii and box in the same invocation. ``--protocol`` times one assembly of the packing protocol
to convergence instead (``quadrons.dem.protocol.run_protocol``).

Not a test: it prints figures. Exit status 1 with a one-line message on bad input or when nothing could be run.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import jammed_state  # noqa: E402
import lammps_runner  # noqa: E402

KN = 1.0
KT_RATIO = 0.25
GAMMA_N = 0.5


class EngineUnavailable(RuntimeError):
    """The quadrons DEM engine cannot be imported (not written yet, or broken)."""


def time_step(radii: np.ndarray, kn: float = KN) -> float:
    """0.05 sqrt(m_min / kn) with disc mass m = D^2 = 4 r^2 (time units)."""
    return 0.05 * math.sqrt(float(np.min(2.0 * radii)) ** 2 / kn)


def default_steps(n: int) -> int:
    """About 1e8 disc-steps (some ten seconds at LAMMPS' speed), at least 200 steps."""
    return max(200, int(round(1e8 / n / 100.0)) * 100)


def run_quadrons(positions, radii, box, mu, dt, steps, threads, warmup=None) -> dict:
    """Time the quadrons engine: one warm-up call (numba compilation included), then one timed call.

    Parameters
    ----------
    positions : ndarray, shape (N, 2); radii : ndarray, shape (N,); box : ndarray, shape (2,)
        The state (length units).
    mu : float
        Coulomb friction coefficient.
    dt : float
        Time step (time units).
    steps : int
        Timed steps.
    threads : int
        numba threads (``numba.set_num_threads``).
    warmup : int or None
        Warm-up steps (default: a tenth of ``steps``, at least 50).

    Returns
    -------
    dict with ``engine``, ``n_grains``, ``steps``, ``wall_s``, ``threads``, ``disc_steps_per_s``.
    """
    try:
        import numba

        from quadrons.dem.neighbours import spatial_order
        from quadrons.dem.simulation import Simulation
    except Exception as exc:  # the engine is being written; any import failure means "not available"
        raise EngineUnavailable(f"quadrons DEM engine not available ({type(exc).__name__}: {exc})") from exc
    if threads > numba.config.NUMBA_NUM_THREADS:
        raise ValueError(f"--threads {threads} exceeds numba's maximum of {numba.config.NUMBA_NUM_THREADS}")
    numba.set_num_threads(int(threads))
    warmup = max(50, steps // 10) if warmup is None else int(warmup)
    # number the grains cell by cell, as the protocol does (LAMMPS sorts its atoms spatially too)
    order = spatial_order(np.asarray(positions), np.asarray(box), float(np.mean(2 * np.asarray(radii))))
    sim = Simulation(
        np.array(positions)[order], np.array(radii)[order], np.array(box),
        mu=mu, kn=KN, kt_ratio=KT_RATIO, gamma_n=GAMMA_N, dt=dt,
    )
    if warmup > 0:
        sim.run(warmup)
    t0 = time.perf_counter()
    stats = sim.run(int(steps))
    wall = time.perf_counter() - t0
    n = int(np.asarray(radii).size)
    out = {
        "engine": "quadrons",
        "n_grains": n,
        "steps": int(steps),
        "wall_s": wall,
        "threads": int(threads),
        "disc_steps_per_s": n * steps / wall,
    }
    # like-for-like checks, where the engine reports them: contacts per disc at the end, neighbour rebuilds
    for key, name in (("n_contacts", "contacts_per_disc"), ("rebuilds", "rebuilds")):
        if hasattr(stats, key):
            value = getattr(stats, key)
            out[name] = 2.0 * value / n if key == "n_contacts" else int(value)
    return out


def run_protocol_assembly(n, mu, initial_phi, seed) -> dict:
    """Wall time and steps of one packing-protocol assembly to convergence (``run_protocol``)."""
    try:
        from quadrons.dem.protocol import ProtocolParams, run_protocol
    except Exception as exc:
        raise EngineUnavailable(f"quadrons DEM protocol not available ({type(exc).__name__}: {exc})") from exc
    t0 = time.perf_counter()
    try:
        packing = run_protocol(ProtocolParams(n_grains=n, mu=mu, initial_phi=initial_phi, seed=seed), progress=False)
    except NotImplementedError as exc:
        raise EngineUnavailable(f"quadrons DEM protocol not implemented yet ({exc})") from exc
    wall = time.perf_counter() - t0
    meta = packing.metadata
    return {
        "engine": "quadrons protocol",
        "n_grains": packing.n_grains,
        "mu": mu,
        "initial_phi": initial_phi,
        "seed": seed,
        "steps": meta.get("steps"),
        "wall_s": wall,
        "phi": packing.phi,
        "convergence": meta.get("convergence"),
    }


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--grains", type=int, required=True, help="number of discs N")
    p.add_argument("--threads", type=int, default=1, help="numba threads of the quadrons engine (default 1)")
    p.add_argument("--steps", type=int, default=None, help="timed steps (default ~1e8/N, at least 200)")
    p.add_argument("--warmup", type=int, default=None, help="untimed warm-up steps (default steps/10, >= 50)")
    p.add_argument("--json", action="store_true", help="print one JSON line")
    p.add_argument("--vs-lammps", action="store_true", help="also run LAMMPS on the same state")
    p.add_argument("--lammps-ranks", type=int, default=1, help="MPI ranks of the LAMMPS run (default 1)")
    p.add_argument("--repeat", type=int, default=1, help="time each engine R times, report the fastest")
    p.add_argument("--mu", type=float, default=0.5, help="friction coefficient (default 0.5)")
    p.add_argument("--phi", type=float, default=0.845, help="packing fraction of the state (default 0.845)")
    p.add_argument("--seed", type=int, default=0, help="seed of the state (default 0)")
    p.add_argument("--skin", type=float, default=0.3, help="LAMMPS neighbour skin (default 0.3)")
    p.add_argument("--protocol", action="store_true",
                   help="instead: wall time of one protocol assembly (N grains, mu, --initial-phi) to convergence")
    p.add_argument("--initial-phi", type=float, default=0.84, help="initial state of --protocol (default 0.84, DIS)")
    return p


def _check(args) -> None:
    if args.grains < 2:
        raise ValueError(f"--grains must be >= 2; got {args.grains}")
    if args.threads < 1:
        raise ValueError(f"--threads must be >= 1; got {args.threads}")
    if args.steps is not None and args.steps < 1:
        raise ValueError(f"--steps must be >= 1; got {args.steps}")
    if args.warmup is not None and args.warmup < 0:
        raise ValueError(f"--warmup must be >= 0; got {args.warmup}")
    if args.lammps_ranks < 1:
        raise ValueError(f"--lammps-ranks must be >= 1; got {args.lammps_ranks}")
    if args.repeat < 1:
        raise ValueError(f"--repeat must be >= 1; got {args.repeat}")
    if not (math.isfinite(args.mu) and args.mu >= 0):
        raise ValueError(f"--mu must be finite and >= 0; got {args.mu}")
    if not 0 < args.phi < 0.9:
        raise ValueError(f"--phi must be in (0, 0.9); got {args.phi}")
    if not 0 < args.initial_phi < 0.9:
        raise ValueError(f"--initial-phi must be in (0, 0.9); got {args.initial_phi}")


def _fmt(r: dict) -> str:
    if "threads" in r:
        extra = f"{r['threads']} thread(s)"
    else:
        cpu = r.get("cpu_use_pct")
        extra = f"{r['ranks']} rank(s), CPU use " + (f"{cpu:.0f}%" if cpu is not None else "unknown")
    return (f"{r['engine']:<26s} {r['disc_steps_per_s'] / 1e6:8.2f} M disc-steps/s  "
            f"({r['n_grains']} discs x {r['steps']} steps in {r['wall_s']:.2f} s; {extra})")


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        _check(args)
        if args.protocol:
            res = run_protocol_assembly(args.grains, args.mu, args.initial_phi, args.seed)
            print(json.dumps(res) if args.json else
                  f"protocol assembly N={res['n_grains']} mu={res['mu']}: {res['steps']} steps, {res['wall_s']:.1f} s")
            return 0
        if args.vs_lammps and lammps_runner.find_lammps() is None:
            raise RuntimeError("LAMMPS not found (apt-get install lammps, or set LAMMPS_EXE)")
        state = jammed_state.load_or_make(args.grains, phi=args.phi, seed=args.seed, verbose=not args.json)
        dt = time_step(state.radii)
        steps = args.steps if args.steps is not None else default_steps(args.grains)
        warmup = args.warmup if args.warmup is not None else max(50, steps // 10)
        if not args.json:
            m = state.metadata
            print(f"state: N={state.n_grains} phi={state.phi:.4f} z={m['contacts_per_disc']:.2f} "
                  f"mean overlap={m['mean_overlap']:.1e} box={state.box[0]:.3f} dt={dt:.5f} mu={args.mu}")
        out: dict = {}
        ours = None
        try:
            best = None
            for _ in range(args.repeat):
                r = run_quadrons(state.positions, state.radii, state.box, args.mu, dt, steps, args.threads, warmup)
                best = r if best is None or r["disc_steps_per_s"] > best["disc_steps_per_s"] else best
            ours = best
            out.update(ours)
            if not args.json:
                print(_fmt(ours))
        except EngineUnavailable as exc:
            if not args.vs_lammps:
                raise
            print(str(exc), file=sys.stderr)
            out.update({"engine": "quadrons", "available": False, "n_grains": state.n_grains, "steps": steps,
                        "wall_s": None, "threads": args.threads, "disc_steps_per_s": None})
        if args.vs_lammps:
            best = None
            for _ in range(args.repeat):
                r = lammps_runner.run_lammps(state.positions, state.radii, state.box, dt, steps, warmup,
                                             ranks=args.lammps_ranks, skin=args.skin,
                                             workdir=jammed_state.OUT_DIR / "lammps")
                best = r if best is None or r["disc_steps_per_s"] > best["disc_steps_per_s"] else best
            out["lammps"] = best
            if ours is not None:
                out["ratio_vs_lammps"] = ours["disc_steps_per_s"] / best["disc_steps_per_s"]
            if not args.json:
                print(_fmt(best))
                if ours is not None:
                    print(f"quadrons / lammps: {out['ratio_vs_lammps']:.2f}")
        if args.json:
            print(json.dumps(out))
        return 0
    except (ValueError, RuntimeError) as exc:
        print(f"error: {str(exc).splitlines()[0] if isinstance(exc, ValueError) else exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
