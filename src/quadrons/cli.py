"""The ``quadrons`` command line.

``quadrons pack --grains N --mu MU --initial-phi PHI --seed S --out FILE.npz``
    Makes one assembly (through the cache, see :mod:`quadrons.ensemble`), writes it to FILE.npz (DESIGN.md's
    format) and prints N, phi, z_mean, rattler fraction, steps and the run's wall time.
``quadrons initial --grains N --initial-phi PHI --seed S --out FILE.npz [--cache DIR | --no-cache]``
    Writes the initial state that ``pack`` starts from (hard discs grown to PHI and checked,
    :func:`quadrons.dem.protocol.initial_state`; from the cache's ``initial/`` when there) as a packing with no
    contacts, and prints its check: the smallest gap (D0), the contact pressure (zero), phi, and the generator's
    record (events and collisions per disc, its reduced pressure Z). A PHI the growth cannot reach is one error,
    nothing written.
``quadrons ensemble --preset P --out SUMMARY.csv [--cache DIR] [--workers K] [--scheduler tcp://host:8786]``
    Runs (or reuses from the cache) the preset's assemblies and writes the summary CSV. With ``--scheduler`` (or
    ``QUADRONS_SCHEDULER``) the runs go to a Dask distributed cluster. Interrupted (SIGINT, SIGTERM), it stops the
    running assemblies at their next window with their checkpoints, starts no other, caches every one that
    finishes and says in one line what was saved (exit status 130 or 143; see :mod:`quadrons.ensemble`); a failed
    assembly is named in one line, after the others have finished (exit status 1).
``quadrons status --preset P [--cache DIR]``
    Where each assembly of the preset stands in the cache: done, checkpointed (its step, wall time and convergence
    figures over their tolerances), not started, or damaged (a packing or checkpoint that cannot be used: unreadable,
    or another run's; with the reason); ``gap0/D0`` and ``p0`` are its initial state's check (smallest gap in D0
    and contact pressure: zero), also for a run not started whose initial state is grown. Reads the cache only,
    after checking what it reports.
``quadrons analyze PACKING [PACKING ...] --out DIR [--frame K | --all-frames] [--tol TOL] [--from-geometry] ...``
    Tessellates a packing (our .npz, one without contacts, a 2D LAMMPS dump or data file) and writes
    ``DIR/quadrons.csv`` (one row per quadron: grain, cell, cell_order, area, rx, ry, Rx, Ry; sorted by grain),
    ``DIR/cells.csv`` (one row per cell), ``DIR/grains.csv`` (one row per grain: index, the file's atom id, rattler
    flag, centroid) and ``DIR/summary.json`` (DESIGN.md's keys and extras). DIR is written as a whole
    (:func:`quadrons.atomic.atomic_folder`: a temporary sibling, then swapped in; an earlier result in it is
    replaced, anything else in it is kept): a bad packing, a full disk or an interruption leaves DIR exactly as it was.
    Discs whose contact edges cross (the cells do not tile the box) are refused, naming the worst pair. With several
    packings, each one's files go to ``DIR/NAME/`` (NAME: its file name without the extension) and
    ``DIR/summary.csv`` gets one row per file (``file, name, frame, timestep, error``, the DESIGN keys, the extras,
    ``coordinate_digits``);
    a file that cannot be read gets its error in that row and on stderr, the others are analysed, and the exit
    status is 2. ``--frame K`` picks a frame of a LAMMPS dump (default the last); ``--all-frames`` analyses every
    frame, each into ``DIR/NAME_tTIMESTEP/``. A batch's unit of writing is the whole DIR too.
``quadrons fcm --order E --cells K --seed S --out DIR [--vertex centre|centroid] [--angles ...] [--solved ...]``
    Generates K accepted free cells of order E (the free cell model, :mod:`quadrons.freecell`) and writes
    ``DIR/quadrons.csv`` (cell, disc, area, v) and ``DIR/summary.json`` (order, n_cells, acceptance_rate, v_mean,
    v_rpc, gamma, the Newton failures and the parameters); v is normalised by the parent distribution's mean
    grain area. DIR is written as a whole, as for ``analyze``.
``quadrons run NOTEBOOK [--preset P] [-y YAML] [-f FILE.yaml] [-p NAME VALUE] [--out FILE.ipynb]``
    Re-executes one chapter notebook with new parameters into ``book/_generated/`` (papermill, from the
    repository root); the next ``make book`` (or ``make html``) shows it. Lists and mappings go through YAML
    (``-y "mu_values: [0.1, 10]"``); ``-p`` passes a number or a string. A notebook file that is not a chapter is
    run as given into ``--out`` (default ``NAME.executed.ipynb`` beside it). A cell that raises is bad input: one
    line naming the notebook, the cell and its error, exit status 2.
``quadrons info PACKING [--frame K] [--tol TOL]``
    Reads a packing (our .npz, one without contacts, a 2D LAMMPS dump or data file) and prints N, phi, phi',
    z_mean and the rattler counts.

Bad input ends with one line ``quadrons: error: ...`` on stderr and exit status 2, no traceback. ``--out`` is
checked writable (a temporary file made and removed there) before any simulation; a write error names the user's
path, ``quadrons: error: cannot write PATH: reason`` (:mod:`quadrons.atomic`), never a temporary file.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from typing import Sequence

__all__ = ["main", "build_parser"]

EXIT_USAGE = 2


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage problem as the one line ``quadrons: error: ...`` and exits 2."""

    def error(self, message: str):  # noqa: D401 - argparse API
        raise _UsageError(message)


def _finite_float(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"must be finite; got {text!r}")
    return x


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None


def _add_grid_arguments(parser: argparse.ArgumentParser) -> None:
    """The options that narrow or resize a preset's grid of assemblies (see :meth:`quadrons.presets.Preset.specs`)."""
    parser.add_argument("--mu-values", type=_finite_float, nargs="+", default=None, metavar="MU",
                        help="friction coefficients (default: the preset's)")
    parser.add_argument("--initial-phis", type=_finite_float, nargs="+", default=None, metavar="PHI",
                        help="initial packing fractions (default: the preset's)")
    parser.add_argument("--seeds", type=_integer, nargs="+", default=None, metavar="S",
                        help="seeds (default: the preset's)")
    parser.add_argument("--grains", type=_integer, default=None, metavar="N",
                        help="discs at phi0 = 0.82, the others scaled with phi0 (default: the preset's)")


def _grid_specs(preset, args) -> list:
    return preset.specs(mu_values=args.mu_values, initial_phis=args.initial_phis, seeds=args.seeds,
                        n_grains=args.grains)


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = _Parser(prog="quadrons", description="Frictional disc packings and their quadron tessellation.")
    parser.add_argument("--version", action="version", version=f"quadrons {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    p = sub.add_parser("pack", help="make one static packing", description="Make one static packing (one assembly).")
    _assembly_arguments(p, mu=True, phi_help="packing fraction of the initial state, in (0, 0.9) (the paper: 0.76, "
                                             "0.82, 0.84)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")

    n = sub.add_parser("initial", help="write the initial state of an assembly (hard discs at phi0, no contacts)",
                       description="Write the initial state that `pack` starts from: hard discs grown to PHI by "
                                   "event-driven growth, checked, as a packing with no contacts.")
    _assembly_arguments(n, mu=False, phi_help="packing fraction, in (0, 0.9) (the paper: 0.76, 0.82, 0.84)")

    e = sub.add_parser("ensemble", help="run a preset's assemblies",
                       description="Run (or reuse from the cache) a preset's assemblies; write the summary CSV. "
                                   "Resumable: Ctrl-C or SIGTERM stops the running assemblies at the end of their "
                                   "convergence window (check_every steps) with a checkpoint, starts no new one, "
                                   "keeps every one that finishes and prints one line saying what was saved (exit "
                                   "status 130 or 143); a second one stops at once. The same command resumes them. "
                                   "A failed run is named in one line (exit status 1) after the others finish.")
    e.add_argument("--preset", required=True, help="smoke, default or paper")
    e.add_argument("--out", required=True, metavar="SUMMARY.csv", help="summary CSV to write")
    e.add_argument("--cache", default=None, metavar="DIR", help="cache folder (default: $QUADRONS_CACHE or data/cache)")
    e.add_argument("--workers", type=_integer, default=None, metavar="K", help="local worker processes (default: all cores)")
    _add_grid_arguments(e)
    e.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="Dask scheduler, e.g. tcp://host:8786 (default: $QUADRONS_SCHEDULER, else local processes)")
    e.add_argument("--no-progress", action="store_true", help="no progress bar")

    t = sub.add_parser("status", help="where each assembly of a preset stands in the cache (done, checkpointed, ...)",
                       description="For each assembly of a preset: done (its packing is cached), checkpointed (a run "
                                   "started: its step, wall time and the three convergence figures over their "
                                   "tolerances, all below 1 at convergence) or not started. Reads the cache only.")
    t.add_argument("--preset", required=True, help="smoke, default or paper")
    t.add_argument("--cache", default=None, metavar="DIR", help="cache folder (default: $QUADRONS_CACHE or data/cache)")
    _add_grid_arguments(t)

    d = sub.add_parser("digest", help="digest a preset's cached packings: summary and binned PDFs (small, committable)",
                       description="Digest the cached packings of a preset (never runs the DEM): summary.csv, "
                                   "order_counts.csv, histograms.csv, conditional_means.csv, evidence.json (the "
                                   "numbers the verdicts judge, quadrons.evidence), provenance.json "
                                   "(quadrons.digest). The book reads book/data/paper/.")
    d.add_argument("--preset", required=True, help="smoke, default or paper")
    d.add_argument("--out", required=True, metavar="DIR", help="folder to write (created)")
    d.add_argument("--cache", default=None, metavar="DIR", help="cache folder (default: $QUADRONS_CACHE or data/cache)")
    d.add_argument("--partial", action="store_true",
                   help="digest the packings there are and list the missing ones (default: all must be cached)")
    d.add_argument("--n-boot", type=_integer, default=200, metavar="B", help="bootstrap resamples (default 200)")
    d.add_argument("--no-evidence", action="store_true",
                   help="leave out evidence.json (the verdicts' numbers; they need --n-boot >= 20)")
    d.add_argument("--fcm-cells", type=_integer, default=None, metavar="K",
                   help="free cells per order behind the evidence of chapters 05-06 (default: the preset's)")
    d.add_argument("--no-progress", action="store_true", help="no progress bar")

    a = sub.add_parser("analyze", help="tessellate a packing: quadrons.csv, cells.csv, grains.csv, summary.json",
                       description="Tessellate a packing (our .npz, an .npz without contacts, a 2D LAMMPS dump "
                                   "with id, x y and radius or diameter columns (the last frame unless --frame or "
                                   "--all-frames), or a LAMMPS data file of atom style sphere; plain or gzip) into "
                                   "quadrons; or several, each into DIR/NAME/, with one summary.csv row per file.")
    a.add_argument("packing", metavar="PACKING", nargs="+",
                   help="packing file; with several, each one's files go to DIR/NAME/ (NAME: the file name without "
                        "its extension) and DIR/summary.csv gets one row per file")
    a.add_argument("--no-progress", action="store_true", help="no progress bar (several files)")
    fr = a.add_mutually_exclusive_group()
    fr.add_argument("--frame", type=_integer, default=None, metavar="K",
                    help="which frame of a LAMMPS dump: 0-based, negative from the end (default: the last)")
    fr.add_argument("--all-frames", action="store_true",
                    help="every frame of each dump, each into DIR/NAME_tTIMESTEP/, one summary.csv row per frame")
    a.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    a.add_argument("--tol", type=_finite_float, default=None,
                   help="geometric contact tolerance (length units): pairs with overlap > -TOL touch "
                        "(default 1e-6 x the mean diameter); used for files without contacts")
    a.add_argument("--from-geometry", action="store_true",
                   help="derive contacts from geometry even if the file lists them")
    a.add_argument("--max-overlap", type=_finite_float, default=None, metavar="X",
                   help="largest accepted overlap / (r_i + r_j), in [0, 1) (default 0.1): a larger one in the file is "
                        "refused, naming the worst pair (the discs are not a packing of touching discs)")
    a.add_argument("--boundary", choices=BOUNDARIES, default=None,
                   help="periodicity of x and y, overriding the file's: p periodic, f bounded (walls, an "
                        "experiment's field of view); e.g. ff for a packing in a container (default: as the file "
                        "says; a LAMMPS data file or an .npz without 'periodic': pp)")

    f = sub.add_parser("fcm", help="the free cell model: quadrons of random closed cells of one order",
                       description="Generate accepted free cells of order E (paper, Section V) and write their "
                                   "quadrons (quadrons.csv) and summary (summary.json).")
    f.add_argument("--order", type=_integer, required=True, metavar="E", help="cell order e (>= 3)")
    f.add_argument("--cells", type=_integer, required=True, metavar="K", help="accepted cells to generate")
    f.add_argument("--seed", type=_integer, default=0, help="random seed (default 0)")
    f.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    f.add_argument("--vertex", choices=("centre", "centroid"), default="centre",
                   help="grain vertex of the quadrons: the disc centre (the paper's choice, default) or the "
                        "contact-point centroid")
    f.add_argument("--angles", choices=("simplex", "uniform"), default="simplex",
                   help="how the e-3 free turning angles are drawn (default simplex)")
    f.add_argument("--solved", choices=("consecutive", "spread"), default="consecutive",
                   help="which three angles Newton solves (default consecutive)")
    f.add_argument("--sigma", type=_finite_float, default=0.2, help="sigma of ln D (default 0.2)")
    f.add_argument("--no-progress", action="store_true", help="no progress bar")

    r = sub.add_parser("run", help="re-execute one chapter notebook with new parameters into book/_generated/",
                       description="Re-execute one chapter notebook (papermill, from the repository root) with new "
                                   "parameters into book/_generated/; the next `make book` shows it.")
    r.add_argument("notebook", metavar="NOTEBOOK",
                   help="notebooks/NAME.ipynb or NAME (e.g. 02_phi_prime): a chapter, executed into "
                        "book/_generated/; or the path of any other notebook, executed into --out")
    r.add_argument("--preset", default=None, help="smoke, default or paper (default: the notebook's own, default)")
    r.add_argument("-y", "--yaml", action="append", default=[], metavar="YAML",
                   help='parameters as inline YAML, e.g. -y "mu_values: [0.1, 10]" (repeatable)')
    r.add_argument("-f", "--parameters-file", action="append", default=[], metavar="FILE.yaml",
                   help="parameters from a YAML file (repeatable)")
    r.add_argument("-p", "--parameter", nargs=2, action="append", default=[], metavar=("NAME", "VALUE"),
                   help="one parameter; VALUE is read as a number if it is one, else as a string")
    r.add_argument("--root", default=".", help="repository root (default: the current folder)")
    r.add_argument("--out", default=None, metavar="FILE.ipynb",
                   help="where the executed copy of a notebook that is not a chapter goes (default: beside it, "
                        "NAME.executed.ipynb); a chapter always goes to book/_generated/")

    v = sub.add_parser("verdicts", help="judge the paper's claims on a digest's evidence",
                       description="Apply the rules of quadrons.verdicts to the evidence.json of a digest (made by "
                                   "`quadrons digest`): one line per claim, its chapter and its verdict (claims of "
                                   "chapters the digest does not carry are listed as not judged).")
    v.add_argument("digest", metavar="DIR", help="digest folder (with evidence.json)")
    v.add_argument("--json", action="store_true",
                   help='print one JSON object: {"rules": [{"name", "verdict", "effect", "error", "threshold", '
                        '"borderline"}, ...], "calibration": {...}}')

    i = sub.add_parser("info", help="read a packing file and print its contact statistics",
                       description="Read a packing (our .npz, an .npz without contacts, a 2D LAMMPS dump or data "
                                   "file) and print N, phi, phi', z_mean and the rattler counts.")
    i.add_argument("packing", metavar="PACKING", help="packing file")
    i.add_argument("--frame", type=_integer, default=None, metavar="K",
                   help="which frame of a LAMMPS dump: 0-based, negative from the end (default: the last)")
    i.add_argument("--tol", type=_finite_float, default=None,
                   help="geometric contact tolerance (length units) for files without contacts")
    i.add_argument("--boundary", choices=BOUNDARIES, default=None,
                   help="periodicity of x and y, overriding the file's (p periodic, f bounded)")
    return parser


def _assembly_arguments(parser, mu: bool, phi_help: str) -> None:
    """The options naming one assembly (or its initial state) and where it goes: ``pack`` and ``initial``."""
    parser.add_argument("--grains", type=_integer, required=True, metavar="N", help="number of discs")
    if mu:
        parser.add_argument("--mu", type=_finite_float, required=True, help="friction coefficient (>= 0)")
    parser.add_argument("--initial-phi", type=_finite_float, required=True, metavar="PHI", help=phi_help)
    parser.add_argument("--seed", type=_integer, default=0, help="random seed (default 0)")
    parser.add_argument("--out", required=True, metavar="FILE.npz", help="packing file to write")
    parser.add_argument("--cache", default=None, metavar="DIR",
                        help="cache folder (default: $QUADRONS_CACHE or data/cache)")
    parser.add_argument("--no-cache", action="store_true",
                        help="compute directly, without reading or writing the cache")


def _cmd_pack(args) -> int:
    from .cache import Cache
    from .dem.protocol import ProtocolParams
    from .ensemble import check_protocol_params, compute_packing, run
    from .network import contact_network

    params = ProtocolParams(n_grains=args.grains, mu=args.mu, initial_phi=args.initial_phi, seed=args.seed)
    check_protocol_params(params)
    out_dir = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(out_dir):
        raise ValueError(f"output folder {out_dir!r} does not exist")
    if os.path.isdir(args.out):
        raise ValueError(f"--out {args.out!r} is a folder; give the packing file to write (FILE.npz)")
    _check_writable(out_dir, args.out)  # before the simulation, not after it
    cached = Cache(args.cache).packing(params)
    if not args.no_cache and not cached.is_file():
        _check_writable(_nearest_existing(cached.parent), cached)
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


def _cmd_initial(args) -> int:
    from .cache import Cache
    from .dem.protocol import ProtocolParams, initial_packing
    from .ensemble import check_protocol_params

    params = ProtocolParams(n_grains=args.grains, mu=0.0, initial_phi=args.initial_phi, seed=args.seed)
    check_protocol_params(params)
    out_dir = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(out_dir):
        raise ValueError(f"output folder {out_dir!r} does not exist")
    if os.path.isdir(args.out):
        raise ValueError(f"--out {args.out!r} is a folder; give the packing file to write (FILE.npz)")
    _check_writable(out_dir, args.out)
    cache = None if args.no_cache else Cache(args.cache).initial
    source = "computed"
    if cache is not None:
        entry = Cache(args.cache).initial_state(params)
        source = "cache" if entry.is_file() else "computed (now cached)"
        if not entry.is_file():
            _check_writable(_nearest_existing(cache), entry)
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


def _cmd_ensemble(args) -> int:
    from .ensemble import EnsembleError, EnsembleInterrupted, run, write_summary_csv
    from .presets import get_preset

    preset = get_preset(args.preset)
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1; got {args.workers}")
    out_dir = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(out_dir):
        raise ValueError(f"output folder {out_dir!r} does not exist")
    _check_writable(out_dir, args.out)  # before hours of DEM, not after
    from .cache import Cache

    cache_packings = Cache(args.cache).packings
    _check_writable(_nearest_existing(cache_packings), cache_packings)
    specs = _grid_specs(preset, args)
    address = args.scheduler or os.environ.get("QUADRONS_SCHEDULER") or None
    progress = not args.no_progress
    try:
        if address:
            from .ensemble import dask_client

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


def _cmd_status(args) -> int:
    import time

    from .ensemble import status
    from .presets import get_preset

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


def _cmd_digest(args) -> int:
    from .digest import digest_ensemble
    from .presets import get_preset

    preset = get_preset(args.preset)
    if args.n_boot < 0:
        raise ValueError(f"--n-boot must be >= 0; got {args.n_boot}")
    if os.path.exists(args.out) and not os.path.isdir(args.out):
        raise ValueError(f"--out {args.out!r} exists and is not a folder")
    _check_writable(_nearest_existing(args.out), args.out)  # before ten minutes of tessellation
    d = digest_ensemble(preset.specs(), cache_dir=args.cache, preset=preset.name, n_boot=args.n_boot,
                        allow_missing=args.partial, progress=not args.no_progress,
                        with_evidence=not args.no_evidence, fcm_cells=args.fcm_cells)
    d.save(args.out)
    damaged = d.provenance.get("damaged") or {}
    absent = [k for k in d.provenance["missing"] if k not in damaged]
    print(f"{len(d)} assemblies of preset {preset.name!r} digested into {args.out}"
          + (f"; {len(absent)} not in the cache yet: {', '.join(absent)}" if absent else "")
          + (f"; {len(damaged)} damaged in the cache, listed as missing: "
             + "; ".join(f"{k} ({v})" for k, v in damaged.items()) if damaged else ""))
    return 0


def _json_safe(value):
    """JSON has no NaN or infinity: write them as null; numpy scalars as Python numbers."""
    import numpy as np

    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def _check_writable(folder, shown) -> None:
    """Check, before any computation, that files can be made in ``folder``: create and remove a temporary file there.

    Raises OSError ``cannot write SHOWN: reason`` (``SHOWN``: the user's path, ``--out`` or the cache file). A
    probe, not a permission-bit test: it sees read-only file systems, ACLs and root alike (root ignores the bits).
    It cannot foresee a disk that fills up during the run; that write error names ``SHOWN`` too.
    """
    import tempfile

    from .atomic import write_error

    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".quadrons-write-check.", suffix=".tmp")
    except OSError as exc:
        raise write_error(exc, shown) from None
    os.close(fd)
    os.unlink(probe)


def _nearest_existing(path):
    """``path`` or its nearest ancestor that exists (where a folder to be created would be made)."""
    from pathlib import Path

    path = Path(os.path.abspath(path))
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


#: The files one analysis writes into its folder.
ANALYSIS_FILES = ("quadrons.csv", "cells.csv", "grains.csv", "summary.json")
#: The files ``quadrons fcm`` writes into its folder.
FCM_FILES = ("quadrons.csv", "summary.json")


def _output_folder(path: str, files: Sequence[str] = ANALYSIS_FILES, batches: bool = True):
    """``--out DIR`` as a Path: an existing folder, or a new one whose parent exists; checked before any computation.

    DIR is written as a whole (:func:`quadrons.atomic.atomic_folder`: built in a temporary sibling, then swapped
    in), so an existing DIR's earlier results (``files``; with ``batches``, also a batch's ``summary.csv`` and
    subfolders holding ``files``) and our hidden temporary files are replaced; anything else in it (the user's own
    files, the packing itself) is carried over into the new folder unchanged (hard links). The parent must be
    writable (the temporary sibling and the swap are made there).

    Returns
    -------
    out : Path
    keep : list of str
        The entries of an existing DIR that are not this command's results, for ``atomic_folder(out, keep)``.
    """
    from pathlib import Path

    out = Path(path)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} exists and is not a folder")
    if not out.exists() and not out.parent.is_dir():
        raise ValueError(f"the parent of --out {str(out)!r} does not exist")
    if out.is_dir():
        if out.resolve() == Path.cwd().resolve() or out.resolve() == out.resolve().parent:
            raise ValueError(f"--out {str(out)!r} is the current folder (or /): the output folder is replaced as a "
                             f"whole; name a folder of its own")

        def ours(entry, names, sub: bool) -> bool:
            if entry.name.startswith(".") and entry.name.endswith(".tmp"):
                return True
            if entry.is_file() and not entry.is_symlink():
                return entry.name in names or (sub and entry.name == "summary.csv")
            return sub and entry.is_dir() and not entry.is_symlink() and all(ours(e, names, False)
                                                                                for e in entry.iterdir())

        keep = sorted(e.name for e in out.iterdir() if not ours(e, files, batches))
    else:
        keep = []
    _check_writable(out.resolve().parent if out.is_symlink() else (out.parent if str(out.parent) else "."), path)
    return out, keep


def analysis_files(packing, tessellation, source: str) -> dict[str, str]:
    """The text of ``quadrons.csv``, ``cells.csv`` and ``summary.json`` for a tessellated packing."""
    import io
    import json

    import numpy as np

    from . import __version__

    def table(cols: dict, ints: set[str]) -> str:
        buf = io.StringIO()
        names = list(cols)
        buf.write(",".join(names) + "\n")
        arr = np.column_stack([np.asarray(cols[n], dtype=np.float64) for n in names]) if names else np.zeros((0, 0))
        fmt = ",".join("%d" if n in ints else "%.17g" for n in names)
        np.savetxt(buf, arr, fmt=fmt, delimiter=",")
        return buf.getvalue().replace("nan", "")

    t = tessellation
    by_grain = np.argsort(t.grain, kind="stable")
    q = {k: v[by_grain] for k, v in t.quadron_table().items()}
    ids = packing.metadata.get("atom_ids")
    ids = np.asarray(ids, dtype=np.int64) if ids is not None and len(ids) == packing.n_grains else np.arange(packing.n_grains)
    g = {
        "grain": np.arange(packing.n_grains),
        "file_id": ids,
        "x": packing.positions[:, 0],
        "y": packing.positions[:, 1],
        "radius": packing.radii,
        "rattler": t.network.rattlers.astype(np.int64),
        "in_network": t.in_network.astype(np.int64),
        "contacts": t.network.degree,
        "centroid_x": t.grain_centroids[:, 0],
        "centroid_y": t.grain_centroids[:, 1],
    }
    c = t.cell_table()
    c["wraps"] = c["wraps"].astype(np.int64)
    c["boundary"] = c["boundary"].astype(np.int64)
    summary = t.summary()
    if "coordinate_digits" in packing.metadata:
        summary["coordinate_digits"] = packing.metadata["coordinate_digits"]
    summary.update(
        {
            "source": source,
            "quadrons_version": __version__,
            "conventions": {
                "r": "p_a - p_b: anticlockwise around the grain (clockwise around the cell)",
                "R": "cell centroid - grain centroid",
                "area": "|V_q| = |R x r| / 2; the signed areas sum to box_area (for a bounded packing to the area "
                "inside the network's outer boundary)",
                "boundary": "box_periodic: p periodic, f bounded, per axis; a bounded packing's outer face is not a "
                "cell, and cells with a grain on it are flagged (cells.csv boundary) and left out of the *_interior "
                "statistics",
                "v": "V_q / mean_grain_area (mean disc area over all grains)",
                "cell_order": "grain visits around the cell (a grain met twice counts twice)",
                "islands": "components other than the largest are dropped and counted",
                "grain": "0-based index in the file's order (LAMMPS dumps: ascending atom id; grains.csv maps "
                "grain to file_id)",
            },
        }
    )
    return {
        "quadrons.csv": table(q, {"grain", "cell", "cell_order"}),
        "grains.csv": table(g, {"grain", "file_id", "rattler", "in_network", "contacts"}),
        "cells.csv": table(c, {"cell", "order", "distinct_grains", "wraps", "boundary"}),
        "summary.json": json.dumps(_json_safe(summary), indent=2, sort_keys=False, allow_nan=False) + "\n",
    }


#: The keys of ``summary.json`` that DESIGN.md fixes, in its order: the first columns of a batch's summary.csv.
SUMMARY_KEYS = ("n_grains", "n_rattlers", "rattler_fraction", "z_mean", "phi", "phi_prime", "n_cells", "e_mean",
                "n_quadrons", "mean_grain_area", "v_mean", "sum_area", "box_area")


def _analysis_name(path: str) -> str:
    """The folder name of one packing of a batch: its file name without ``.gz`` and then one more extension."""
    from pathlib import PurePath

    name = PurePath(path).name
    if name.endswith(".gz"):
        name = name[:-3]
    stem = PurePath(name).stem
    return stem if stem and stem not in (".", "..") else name


def _analyze_packing(packing, source: str, out, args):
    """Tessellate ``packing`` and write its four files into ``out``; return the tessellation's summary."""
    from .atomic import atomic_write
    from .tessellation import DEFAULT_MAX_OVERLAP, tessellate

    max_overlap = DEFAULT_MAX_OVERLAP if args.max_overlap is None else args.max_overlap  # checked: in [0, 1)
    t = tessellate(packing, tol=args.tol, from_geometry=True if args.from_geometry else None, max_overlap=max_overlap)
    _check_tiling(packing, t)
    files = analysis_files(packing, t, source=source)
    out.mkdir(exist_ok=True)
    for name, text in files.items():
        with atomic_write(out / name, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
    return t.summary()


#: Relative tolerance of the signed-area sum against the box area: each quadron's area is computed to a few ulps of
#: its own size, and the areas of a tiling are positive and sum to the box, so the rounding of the sum is at most
#: about Q x 1e-16 of the box area (1e-11 for 100,000 quadrons); 1e-9 leaves a factor 100 and still sees one
#: misplaced quadron of any real size.
TILING_RTOL = 1e-9


def _check_tiling(packing, t) -> None:
    """Refuse a tessellation that is not a tiling of the periodic box (contact edges that cross: the discs overlap
    too much to be a packing, e.g. random discs with a large ``--max-overlap``): V - E + F must be 0 and the signed
    areas must sum to the box area when no cell winds around the box (a winding cell, a network that does not span
    the box, gets the warning instead). The error names the most overlapping tessellated pair."""
    import numpy as np

    from .network import contact_geometry

    if packing.periodic != (True, True) or t.n_wrapping_cells or not t.n_cells:
        return  # a bounded packing's Euler characteristic is checked by tessellate itself
    area_sum = float(t.signed_area.sum())
    euler_ok = t.euler_characteristic == t.euler_expected
    if euler_ok and abs(area_sum - t.box_area) <= TILING_RTOL * t.box_area:
        return
    geom = contact_geometry(packing, t.contacts)
    rel = geom.overlap / (packing.radii[t.contacts[:, 0]] + packing.radii[t.contacts[:, 1]])
    k = int(np.argmax(rel))
    a, b = (int(g) for g in t.contacts[k])
    raise ValueError(
        f"the contacts cross each other, so the cells do not tile the box (V - E + F = {t.euler_characteristic}, not "
        f"{t.euler_expected}; signed areas sum to {area_sum:.6g}, not the box area {t.box_area:.6g}): not a packing "
        f"of touching discs; the most overlapping pair, grains {a} and {b}, overlaps by {100 * rel[k]:.3g}% of their "
        f"radii sum")


#: Fewer significant digits than this in a file's coordinates, with contacts from geometry, get a warning.
MIN_COORDINATE_DIGITS = 10


def _precision_warning(summary, metadata) -> str | None:
    """A warning when the file printed its coordinates too coarsely for contacts from geometry (LAMMPS' default
    dump format %g keeps 6 digits: in a box of 100 diameters that is 1e-4 D, far above the contact tolerance)."""
    digits = metadata.get("coordinate_digits")
    if digits is None or digits >= MIN_COORDINATE_DIGITS or not summary.get("contacts_from_geometry"):
        return None
    return (f"the file prints coordinates with {digits} significant digits: contacts from geometry are uncertain at "
            f"that precision; write the dump with 'dump_modify ID format float %.17g'")


#: ``--boundary`` values: the periodicity of x and y, p periodic, f bounded.
BOUNDARIES = ("pp", "pf", "fp", "ff")


def _with_boundary(packing, boundary: str | None):
    """The packing with the periodic axes of ``--boundary`` (None: as read)."""
    if boundary is None:
        return packing
    import dataclasses

    periodic = (boundary[0] == "p", boundary[1] == "p")
    if periodic == packing.periodic:
        return packing
    meta = dict(packing.metadata)
    meta["boundary"] = f"{boundary} (given with --boundary)"
    try:
        return dataclasses.replace(packing, periodic=periodic, metadata=meta)
    except ValueError as exc:
        raise ValueError(f"--boundary {boundary}: {exc}") from None


def _analyze_one(path: str, out, args):
    """Read one packing file (``--frame``) and analyse it into ``out``; return (summary, packing metadata)."""
    from .packing import load_packing

    packing = _with_boundary(load_packing(path, args.frame), args.boundary)
    return _analyze_packing(packing, str(path), out, args), packing.metadata


def _batch_items(args, names, out):
    """(file, name, callable giving (summary, metadata) or raising ValueError) for every packing of a batch: one per
    file, or with ``--all-frames`` one per frame (named NAME_tTIMESTEP), read one at a time."""
    from .packing import lammps_frames

    for path, name in zip(args.packing, names):
        if not args.all_frames:
            yield path, name, (lambda path=path, name=name: _analyze_one(path, out / name, args))
            continue
        frames = lammps_frames(path)
        used: set[str] = set()
        k = 0
        while True:
            try:
                packing = _with_boundary(next(frames), args.boundary)
            except StopIteration:
                break
            except ValueError as exc:
                def fail(exc=exc):
                    raise exc
                yield path, f"{name}_frame{k}", fail
                break
            ts = packing.metadata.get("timestep")
            sub = name if ts is None else f"{name}_t{ts}"
            if sub in used:
                sub = f"{sub}_{k}"
            used.add(sub)
            source = str(path) if ts is None else f"{path} (frame {k}, timestep {ts})"
            yield path, sub, (lambda p=packing, src=source, sub=sub:
                              (_analyze_packing(p, src, out / sub, args), p.metadata))
            k += 1


def _cmd_analyze(args) -> int:
    from .atomic import atomic_folder

    if args.max_overlap is not None and not 0 <= args.max_overlap < 1:
        raise ValueError(f"--max-overlap must be in [0, 1) (the largest accepted overlap / (r_i + r_j); default "
                         f"0.1); got {args.max_overlap:g}: a larger overlap means the discs are not a packing of "
                         f"touching discs, and its tessellation would be meaningless")
    out, keep = _output_folder(args.out)
    if len(args.packing) > 1 or args.all_frames:
        return _analyze_many(args, out, keep)
    with atomic_folder(out, keep) as tmp:  # DIR as a whole: all four new files, or DIR as it was
        s, meta = _analyze_one(args.packing[0], tmp, args)
    lines = [
        ("n_grains", s["n_grains"]),
        ("contacts", f"{s['n_contacts']} ({'from geometry' if s['contacts_from_geometry'] else 'from the file'})"),
        ("n_rattlers", f"{s['n_rattlers']} (single pass {s['n_rattlers_single_pass']})"),
        ("z_mean", f"{s['z_mean']:.6f}"),
        ("phi", f"{s['phi']:.6f}"),
        ("phi_prime", f"{s['phi_prime']:.6f}"),
        ("n_cells", s["n_cells"]),
        ("e_mean", f"{s['e_mean']:.6f} (Euler 2z/(z-2): {s['e_mean_euler']:.6f})"),
        ("n_quadrons", s["n_quadrons"]),
        ("v_mean", f"{s['v_mean']:.6f}"),
        ("area check", f"sum of signed areas {s['signed_area_sum']:.10g} vs box {s['box_area']:.10g}"),
        ("out", str(out)),
    ]
    if s.get("box_tilt"):
        lines.insert(1, ("box tilt", f"xy = {s['box_tilt']:.10g} (a sheared periodic box)"))
    if s.get("box_periodic", "pp") != "pp":
        k = next(i for i, (key, _) in enumerate(lines) if key == "e_mean")
        lines[k] = ("e_mean", f"{s['e_mean']:.6f} (over all {s['n_cells']} cells)")
        k = next(i for i, (key, _) in enumerate(lines) if key == "area check")
        lines[k] = ("area", f"sum of signed areas {s['signed_area_sum']:.10g}: the area inside the network's outer "
                            f"boundary (the box: {s['box_area']:.10g})")
        lines.insert(1, ("boundary", f"{s['box_periodic']} (p periodic, f bounded): {s['n_outer_faces']} outer "
                                     f"face(s) dropped, {s['n_boundary_cells']} cells along them"))
        lines.insert(k + 1, ("Euler", f"V - E + F = {s['euler_characteristic']} (expected {s['euler_expected']})"))
        lines.insert(k + 2, ("interior", f"{s['n_interior_cells']} cells away from the edges: e_mean "
                                         f"{s['e_mean_interior']:.6f}, v_mean {s['v_mean_interior']:.6f}; "
                                         f"{s['n_interior_grains']} grains off the edges: z_mean "
                                         f"{s['z_mean_interior']:.6f}"))
    if s["n_islands"]:
        lines.insert(3, ("islands", f"{s['n_islands']} dropped ({s['n_island_grains']} grains)"))
    if s["n_wrapping_cells"]:
        lines.append(("warning", f"{s['n_wrapping_cells']} cells wind around the box: the network does not span it"))
    coarse = _precision_warning(s, meta)
    if coarse:
        lines.append(("warning", coarse))
    if meta.get("source") == "lammps-data" and args.boundary is None:
        lines.append(("note", "a LAMMPS data file does not record its boundary: the box was read as periodic in x "
                              "and y (a run with walls is not a periodic packing: give --boundary ff, pf or fp)"))
    for key, value in lines:
        print(f"{key:<17} {value}")
    return 0


def _analyze_many(args, out, keep=()) -> int:
    """Several packings: each into ``out/NAME/``, then ``out/summary.csv`` with one row per file (a file that
    cannot be analysed gets its row with the error and no numbers, and a line on stderr; the exit status is then 2)."""
    import csv
    import io

    from .atomic import atomic_folder, atomic_write
    from .progress import progress_bar

    names = [_analysis_name(p) for p in args.packing]
    seen: dict[str, str] = {}
    for path, name in zip(args.packing, names):
        if name in seen:
            raise ValueError(f"{seen[name]!r} and {path!r} would both be written to {str(out / name)!r}; "
                             f"rename one (a batch names each output folder after its file)")
        seen[name] = path
    # DIR as a whole (quadrons.atomic.atomic_folder): every NAME/ and summary.csv new, or DIR as it was
    with atomic_folder(out, keep) as tmp:
        rows, extras, failed = [], [], 0
        bar = progress_bar(total=None if args.all_frames else len(names), desc="analyze", unit="packing",
                           disable=args.no_progress)
        for path, name, analyse in _batch_items(args, names, tmp):
            try:
                s, meta = analyse()
            except ValueError as exc:
                failed += 1
                message = " ".join(str(exc).split())
                print(f"quadrons: error: {message}", file=sys.stderr)
                rows.append({"file": path, "name": name, "error": message})
            else:
                scalars = {k: v for k, v in s.items() if isinstance(v, (bool, int, float, str)) or v is None}
                extras += [k for k in scalars if k not in SUMMARY_KEYS and k not in extras]
                where = {k: meta[k] for k in ("frame", "timestep", "coordinate_digits") if k in meta}
                coarse = _precision_warning(s, meta)
                if coarse:
                    print(f"quadrons: warning: {name}: {coarse}", file=sys.stderr)
                rows.append({"file": path, "name": name, "error": "", **where, **scalars})
            bar.update(1)
        bar.close()
        columns = ["file", "name", "frame", "timestep", "error", *SUMMARY_KEYS, *extras, "coordinate_digits"]
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=columns, restval="", lineterminator="\n")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
        with atomic_write(tmp / "summary.csv", "w", encoding="utf-8", newline="") as fh:
            fh.write(buf.getvalue())
    done = len(rows) - failed
    print(f"{done} of {len(rows)} packings analysed into {out}/NAME/; one row each in {out / 'summary.csv'}"
          + (f"; {failed} could not be analysed (the 'error' column)" if failed else ""))
    return 2 if failed else 0


def _cmd_fcm(args) -> int:
    import io
    import json

    import numpy as np

    from . import __version__
    from .atomic import atomic_folder, atomic_write
    from .freecell import free_cells

    out, keep = _output_folder(args.out, FCM_FILES, batches=False)
    fc = free_cells(args.order, args.cells, seed=args.seed, sigma=args.sigma, angles=args.angles,
                    solved=args.solved, vertex=args.vertex, progress=not args.no_progress)
    n, e = fc.radii.shape
    area = fc.area
    buf = io.StringIO()
    buf.write("cell,disc,area,v\n")
    table = np.column_stack([np.repeat(np.arange(n), e), np.tile(np.arange(e), n), area.ravel(), fc.v])
    np.savetxt(buf, table, fmt="%d,%d,%.17g,%.17g")
    summary = _json_safe({**fc.summary(), "quadrons_version": __version__})
    with atomic_folder(out, keep) as tmp:  # DIR as a whole: both new files, or DIR as it was
        with atomic_write(tmp / "quadrons.csv", "w", encoding="utf-8", newline="") as fh:
            fh.write(buf.getvalue())
        with atomic_write(tmp / "summary.json", "w", encoding="utf-8") as fh:
            fh.write(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    for key in ("order", "n_cells", "n_attempts", "acceptance_rate", "n_no_root", "n_newton_failures", "v_mean",
                "v_rpc", "gamma"):
        value = summary[key]
        print(f"{key:<17} {value:.6g}" if isinstance(value, float) else f"{key:<17} {value}")
    print(f"{'out':<17} {out}")
    return 0


def _cmd_run(args) -> int:
    from pathlib import Path

    import yaml

    from .book import NOTEBOOK_DIR, execute, execute_file
    from .presets import preset_names

    src, name = _run_target(args.notebook, Path(args.root))
    if src is None and args.out is not None:
        raise ValueError(f"--out is for a notebook that is not a chapter; chapter {name} is executed into "
                         f"book/_generated/{name}.ipynb")
    params: dict = {}
    for path in args.parameters_file:
        try:
            data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
        except (OSError, yaml.YAMLError) as exc:
            raise ValueError(f"cannot read parameters file {path!r}: {str(exc).splitlines()[0]}") from None
        if not isinstance(data, dict):
            raise ValueError(f"parameters file {path!r} must hold a mapping of names to values")
        params.update(data)
    for text in args.yaml:
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ValueError(f"bad YAML {text!r}: {str(exc).splitlines()[0]}") from None
        if not isinstance(data, dict):
            raise ValueError(f"-y needs a mapping such as 'mu_values: [0.1, 10]'; got {text!r}")
        params.update(data)
    for key, value in args.parameter:
        try:
            params[key] = int(value)
        except ValueError:
            try:
                params[key] = float(value)
            except ValueError:
                params[key] = value
    if args.preset is not None:
        params["preset"] = args.preset
    params.setdefault("preset", "default")
    if params["preset"] not in preset_names():
        raise ValueError(f"unknown preset {params['preset']!r}; choose one of {', '.join(preset_names())}")
    if src is None:
        out = execute(name, params, root=args.root)
        print(f"executed {NOTEBOOK_DIR / name}.ipynb with {params} -> {out}")
        print("the next `make book` (or `make html`) shows it")
        return 0
    out = Path(args.out) if args.out is not None else src.with_name(f"{name}.executed.ipynb")
    if out.suffix != ".ipynb":
        raise ValueError(f"--out {str(out)!r} must name a notebook file (.ipynb)")
    if out.resolve() == src.resolve():
        raise ValueError(f"--out {str(out)!r} is the notebook itself; name another file")
    if not out.parent.is_dir():
        raise ValueError(f"the folder of {str(out)!r} does not exist")
    _check_writable(out.parent, out)
    execute_file(src, out, params, root=Path(args.root).resolve(), shown=str(args.notebook))
    print(f"executed {args.notebook} with {params} -> {out}")
    print(f"not a chapter of the book ({NOTEBOOK_DIR}/): `make book` does not show it")
    return 0


def _run_target(notebook: str, root):
    """What ``quadrons run NOTEBOOK`` executes: ``(None, NAME)`` for the chapter ``ROOT/notebooks/NAME.ipynb``, or
    ``(path, NAME)`` for any other notebook file.

    NOTEBOOK is a chapter's name (``02_phi_prime``), or a path: an absolute one, or a relative one read from the
    current folder, else from ROOT (``notebooks/NAME.ipynb`` with ``--root``). A path that is that chapter's own
    file is the chapter; any other file is run as given (never the chapter of the same name).
    """
    from pathlib import Path

    from .book import NOTEBOOK_DIR

    given = Path(notebook)
    name = given.name.removesuffix(".ipynb")
    is_path = given.suffix == ".ipynb" or len(given.parts) > 1
    if not is_path:
        return None, name
    candidates = [given] if given.is_absolute() else [given, root / given]
    found = next((c for c in candidates if c.is_file()), None)
    if found is None:
        if given.exists():
            raise ValueError(f"{notebook!r} is not a notebook file")
        if len(given.parts) == 1 and not given.is_absolute():
            return None, name  # NAME.ipynb alone: the chapter of that name (as before)
        raise ValueError(f"no notebook {notebook!r}")
    chapter = root / NOTEBOOK_DIR / f"{name}.ipynb"
    if chapter.is_file() and chapter.resolve() == found.resolve():
        return None, name
    return found, name


def _cmd_verdicts(args) -> int:
    from .digest import load
    from .evidence import digest_evidence
    from .verdicts import RULES, as_json, assess, calibration, count, judge

    d = load(args.digest)
    if not d.evidence:
        raise ValueError(f"{args.digest} has no evidence.json (digest it again without --no-evidence)")
    numbers = digest_evidence(d)  # with the numbers its order counts decide, where it predates them
    if args.json:
        import json

        print(json.dumps(as_json(numbers, calibration(numbers)), indent=1))
        return 0
    out = judge(numbers)
    full = assess(numbers)
    width = max(len(r.claim) for r in RULES)
    for r in RULES:
        v = full[r.key]
        said = out[r.key] or "not judged (no numbers of this chapter in the digest)"
        if v is not None and v.effect is not None and v.threshold is not None:
            err = f" ± {v.error:.3g}" if v.error is not None else ""
            said += f" ({v.effect:.4g}{err} against {v.threshold:.4g}{'; borderline' if v.borderline else ''})"
        beside = r.shown(numbers)
        if beside:
            said += "; shown beside it: " + ", ".join(
                f"{k.split('/')[-1]} = {'not in this digest' if x is None else x}" for k, x in beside.items())
        print(f"{r.key:<18} {r.claim:<{width}}  {r.chapter:<20} {said}")
    n = count(out)
    missing = d.provenance.get("missing") or []
    print(f"{n['reproduced']} reproduced, {n['partly']} partly, of {n['applied']} rules judged on {len(d)} assemblies"
          + (f" ({len(missing)} of the preset not digested)" if missing else ""))
    return 0


def _cmd_info(args) -> int:
    from .network import contact_network
    from .packing import load_packing

    packing = _with_boundary(load_packing(args.packing, args.frame), args.boundary)
    net = contact_network(packing, tol=args.tol)
    lines = [
        ("n_grains", packing.n_grains),
        *([("frame", f"{packing.metadata['frame']} (timestep {packing.metadata['timestep']})")]
          if "frame" in packing.metadata else []),
        ("box", " ".join(f"{x:.6g}" for x in packing.box)
         + (f" (tilted: xy = {packing.tilt:.6g})" if packing.tilt != 0.0 else "")
         + ("" if packing.doubly_periodic else
            f" (bounded: {''.join('p' if f else 'f' for f in packing.periodic)}, p periodic, f bounded)")),
        ("contacts", f"{net.contacts.shape[0]} ({'from geometry' if net.from_geometry else 'from the file'})"),
        ("phi", f"{net.phi:.6f}"),
        ("phi_prime", f"{net.phi_prime:.6f}"),
        ("z_mean", f"{net.z_mean:.6f}"),
        ("n_rattlers", f"{net.n_rattlers} (single pass {net.n_rattlers_single_pass})"),
        ("rattler_fraction", f"{net.rattler_fraction:.6f}"),
    ]
    for key, value in lines:
        print(f"{key:<17} {value}")
    return 0


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """``warnings.showwarning`` of the command line: one line ``quadrons: warning: ...`` on stderr, without the
    source file, line and code that Python's default shows (a user cannot act on those)."""
    text = " ".join(str(message).split()) or category.__name__
    try:
        print(f"quadrons: warning: {text}", file=sys.stderr if file is None else file)
    except (OSError, ValueError):  # stderr closed: nowhere to warn
        pass


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``quadrons`` console script; returns the exit status. Warnings (a damaged cache entry
    moved aside, ...) are shown as one line each, ``quadrons: warning: ...`` (:func:`_show_warning`)."""
    import warnings

    shown = warnings.showwarning
    warnings.showwarning = _show_warning
    try:
        return _main(argv)
    finally:
        warnings.showwarning = shown


def _main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = None
    try:
        args = parser.parse_args(argv)
        if args.command == "pack":
            return _cmd_pack(args)
        if args.command == "initial":
            return _cmd_initial(args)
        if args.command == "ensemble":
            return _cmd_ensemble(args)
        if args.command == "digest":
            return _cmd_digest(args)
        if args.command == "status":
            return _cmd_status(args)
        if args.command == "analyze":
            return _cmd_analyze(args)
        if args.command == "fcm":
            return _cmd_fcm(args)
        if args.command == "run":
            return _cmd_run(args)
        if args.command == "info":
            return _cmd_info(args)
        if args.command == "verdicts":
            return _cmd_verdicts(args)
        raise _UsageError(f"unknown command {args.command!r}")
    except (_UsageError, ValueError, OSError) as exc:
        if isinstance(exc, OSError) and getattr(exc, "destination", None) and exc.strerror:
            exc = ValueError(exc.strerror)  # a write error: "cannot write PATH: reason", the user's path
        message = (str(exc).strip() or type(exc).__name__).splitlines()[0]
        print(f"quadrons: error: {message}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt as exc:
        detail = f" ({exc})" if str(exc) else ""
        # (an ensemble's runs report their own interrupt: this one came before or after them)
        resume = "; finished assemblies are cached: the same command resumes" \
            if getattr(args, "command", None) == "ensemble" else ""
        print(f"quadrons: error: interrupted{detail}{resume}", file=sys.stderr)
        return 128 + (getattr(exc, "signum", None) or 2)  # 130 for SIGINT; 143 for a run() stopped by SIGTERM
    except Exception as exc:  # a notebook cell that raised (`quadrons run` names the notebook): one line, exit 2
        if type(exc).__name__ != "PapermillExecutionError":
            raise
        from .book import cell_error

        print(f"quadrons: error: {cell_error(exc)}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
