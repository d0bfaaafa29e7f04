"""The commands that make assemblies or report on them: ``pack``, ``initial``, ``ensemble`` and ``status``.
"""

from __future__ import annotations

import math
import os
import sys

from .common import check_writable, nearest_existing


def _grid_specs(preset, args) -> list:
    return preset.specs(mu_values=args.mu_values, initial_phis=args.initial_phis, seeds=args.seeds,
                        n_grains=args.grains)


def cmd_pack(args) -> int:
    from ..cache import Cache
    from ..dem.protocol import ProtocolParams
    from ..ensemble import check_protocol_params, compute_packing, run
    from ..network import contact_network

    params = ProtocolParams(n_grains=args.grains, mu=args.mu, initial_phi=args.initial_phi, seed=args.seed)
    check_protocol_params(params)
    out_dir = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(out_dir):
        raise ValueError(f"output folder {out_dir!r} does not exist")
    if os.path.isdir(args.out):
        raise ValueError(f"--out {args.out!r} is a folder; give the packing file to write (FILE.npz)")
    check_writable(out_dir, args.out)  # before the simulation, not after it
    cached = Cache(args.cache).packing(params)
    if not args.no_cache and not cached.is_file():
        check_writable(nearest_existing(cached.parent), cached)
    progress = not args.no_progress
    if args.no_cache:
        packing = compute_packing(params, progress=progress)
        source = "computed"
    else:
        source = "cache" if cached.is_file() else "computed (now cached)"
        packing = run([params], cache_dir=args.cache, progress=progress)[0]
    packing.save(args.out)
    net = contact_network(packing)
    meta = packing.metadata
    wall = meta.get("wall_s")
    lines = [
        ("n_grains", packing.n_grains),
        ("phi", f"{packing.phi:.6f}"),
        ("z_mean", f"{net.z_mean:.6f}"),
        ("rattler_fraction", f"{net.rattler_fraction:.6f}"),
        ("steps", meta.get("steps", "unknown")),
        ("wall_s", f"{wall:.3f}" if isinstance(wall, (int, float)) else "unknown"),
        ("source", source),
        ("out", args.out),
    ]
    for key, value in lines:
        print(f"{key:<17} {value}")
    return 0


def cmd_initial(args) -> int:
    from ..cache import Cache
    from ..dem.protocol import ProtocolParams, initial_packing
    from ..ensemble import check_protocol_params

    params = ProtocolParams(n_grains=args.grains, mu=0.0, initial_phi=args.initial_phi, seed=args.seed)
    check_protocol_params(params)
    out_dir = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(out_dir):
        raise ValueError(f"output folder {out_dir!r} does not exist")
    if os.path.isdir(args.out):
        raise ValueError(f"--out {args.out!r} is a folder; give the packing file to write (FILE.npz)")
    check_writable(out_dir, args.out)
    cache = None if args.no_cache else Cache(args.cache).initial
    source = "computed"
    if cache is not None:
        entry = Cache(args.cache).initial_state(params)
        source = "cache" if entry.is_file() else "computed (now cached)"
        if not entry.is_file():
            check_writable(nearest_existing(cache), entry)
            cache.mkdir(parents=True, exist_ok=True)
    packing = initial_packing(params, cache_dir=cache)
    packing.save(args.out)
    info = packing.metadata["initial_state"]
    lines = [
        ("n_grains", packing.n_grains),
        ("phi", f"{info['phi']:.12g}"),
        ("min_gap_D0", f"{info['min_gap']:.3e}"),
        ("contact_pressure", f"{info['contact_pressure']:g}"),
        ("events_per_disc", f"{info['events_per_disc']:.1f}"),
        ("collisions_per_disc", f"{info['collisions_per_disc']:.1f}"),
        ("pressure_Z", f"{info['pressure_z']:.4g}"),
        ("wall_s", f"{info['wall_s']:.3f}"),
        ("source", source),
        ("out", args.out),
    ]
    for key, value in lines:
        print(f"{key:<19} {value}")
    return 0


def cmd_ensemble(args) -> int:
    from ..ensemble import EnsembleError, EnsembleInterrupted, run, write_summary_csv
    from ..presets import get_preset

    preset = get_preset(args.preset)
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1; got {args.workers}")
    out_dir = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(out_dir):
        raise ValueError(f"output folder {out_dir!r} does not exist")
    check_writable(out_dir, args.out)  # before hours of DEM, not after
    from ..cache import Cache

    cache_packings = Cache(args.cache).packings
    check_writable(nearest_existing(cache_packings), cache_packings)
    specs = _grid_specs(preset, args)
    address = args.scheduler or os.environ.get("QUADRONS_SCHEDULER") or None
    progress = not args.no_progress
    try:
        if address:
            from ..ensemble import dask_client

            client = dask_client(address)
            try:
                packings = run(specs, executor=client.get_executor(), cache_dir=args.cache, progress=progress)
            finally:
                client.close()
        else:
            packings = run(specs, cache_dir=args.cache, progress=progress, workers=args.workers)
    except EnsembleInterrupted as exc:  # one line: what was saved; 128 + the signal (130 SIGINT, 143 SIGTERM)
        print(f"quadrons: {exc}", file=sys.stderr)
        return 128 + exc.signum
    except EnsembleError as exc:  # failed runs named in one line; the others went on and are cached
        print(f"quadrons: error: {exc}", file=sys.stderr)
        return 1
    write_summary_csv(packings, args.out)
    print(f"{len(packings)} assemblies of preset {preset.name!r}; summary written to {args.out}")
    return 0


def _duration(seconds) -> str:
    if not isinstance(seconds, (int, float)) or not math.isfinite(seconds):
        return "-"
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def cmd_status(args) -> int:
    import time

    from ..ensemble import status
    from ..presets import get_preset

    preset = get_preset(args.preset)
    specs = _grid_specs(preset, args)
    rows = status(specs, cache_dir=args.cache)
    now = time.time()
    print(f"{'assembly':<16} {'N':>6} {'state':<13} {'steps':>11} {'wall':>8} {'dx/tol':>8} {'df/tol':>8} "
          f"{'ds/tol':>8} {'gap0/D0':>8} {'p0':>3}  updated")
    for r in rows:
        if r.state == "damaged":  # what is wrong, in place of the figures it does not have
            print(f"{r.label:<16} {r.params.n_grains:>6} damaged ({r.problem})")
            continue
        q = r.ratios()
        figs = " ".join(f"{q[k]:8.2g}" if k in q else f"{'-':>8}"
                        for k in ("position_fluctuation", "force_fluctuation", "stress_error"))
        state = r.state if r.state != "done" or r.converged is not False else "done (max)"
        steps = f"{r.steps:,}" if isinstance(r.steps, int) else "-"
        ago = _duration(now - r.updated) + " ago" if r.updated is not None else "-"
        init = r.initial or {}
        gap = init.get("initial_min_gap")
        p0 = init.get("initial_contact_pressure")
        gap = f"{gap:8.1e}" if isinstance(gap, float) else f"{'-':>8}"
        p0 = f"{p0:3g}" if isinstance(p0, float) else f"{'-':>3}"
        print(f"{r.label:<16} {r.params.n_grains:>6} {state:<13} {steps:>11} {_duration(r.wall_s):>8} {figs} {gap} "
              f"{p0}  {ago}")
    n = {k: sum(r.state == k for r in rows) for k in ("done", "checkpointed", "not started", "damaged")}
    wall = sum(r.wall_s for r in rows if isinstance(r.wall_s, (int, float)))
    bad = f", {n['damaged']} damaged" if n["damaged"] else ""
    print(f"{n['done']} done, {n['checkpointed']} checkpointed, {n['not started']} not started{bad}, of {len(rows)} "
          f"assemblies of preset {preset.name!r} (DEM wall time so far {_duration(wall)})")
    if n["damaged"]:
        print("the next `quadrons ensemble` moves each damaged file aside (<name>.bad-<time>) and recomputes its run")
    return 0
