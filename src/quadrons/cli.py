"""The ``quadrons`` command line.

``quadrons pack --grains N --mu MU --initial-phi PHI --seed S --out FILE.npz``
    Makes one assembly (through the cache, see :mod:`quadrons.ensemble`), writes it to FILE.npz (DESIGN.md's
    format) and prints N, phi, z_mean, rattler fraction, steps and the run's wall time.
``quadrons ensemble --preset P --out SUMMARY.csv [--cache DIR] [--workers K] [--scheduler tcp://host:8786]``
    Runs (or reuses from the cache) the preset's assemblies and writes the summary CSV. With ``--scheduler`` (or
    ``QUADRONS_SCHEDULER``) the runs go to a Dask distributed cluster.
``quadrons info PACKING [--tol TOL]``
    Reads a packing (our .npz, one without contacts, or a 2D LAMMPS dump) and prints N, phi, phi', z_mean and the
    rattler counts.

Bad input ends with one line ``quadrons: error: ...`` on stderr and exit status 2, no traceback.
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


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = _Parser(prog="quadrons", description="Frictional disc packings and their quadron tessellation.")
    parser.add_argument("--version", action="version", version=f"quadrons {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    p = sub.add_parser("pack", help="make one static packing", description="Make one static packing (one assembly).")
    p.add_argument("--grains", type=_integer, required=True, metavar="N", help="number of discs")
    p.add_argument("--mu", type=_finite_float, required=True, help="friction coefficient (>= 0)")
    p.add_argument("--initial-phi", type=_finite_float, required=True, metavar="PHI",
                   help="packing fraction of the initial state, in (0, 0.9) (the paper: 0.76, 0.82, 0.84)")
    p.add_argument("--seed", type=_integer, default=0, help="random seed (default 0)")
    p.add_argument("--out", required=True, metavar="FILE.npz", help="packing file to write")
    p.add_argument("--cache", default=None, metavar="DIR", help="cache folder (default: $QUADRONS_CACHE or data/cache)")
    p.add_argument("--no-cache", action="store_true", help="compute directly, without reading or writing the cache")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")

    e = sub.add_parser("ensemble", help="run a preset's assemblies",
                       description="Run (or reuse from the cache) a preset's assemblies; write the summary CSV.")
    e.add_argument("--preset", required=True, help="smoke, default or paper")
    e.add_argument("--out", required=True, metavar="SUMMARY.csv", help="summary CSV to write")
    e.add_argument("--cache", default=None, metavar="DIR", help="cache folder (default: $QUADRONS_CACHE or data/cache)")
    e.add_argument("--workers", type=_integer, default=None, metavar="K", help="local worker processes (default: all cores)")
    e.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="Dask scheduler, e.g. tcp://host:8786 (default: $QUADRONS_SCHEDULER, else local processes)")
    e.add_argument("--no-progress", action="store_true", help="no progress bar")

    i = sub.add_parser("info", help="read a packing file and print its contact statistics",
                       description="Read a packing (our .npz, an .npz without contacts, or a 2D LAMMPS dump) and "
                                   "print N, phi, phi', z_mean and the rattler counts.")
    i.add_argument("packing", metavar="PACKING", help="packing file")
    i.add_argument("--tol", type=_finite_float, default=None,
                   help="geometric contact tolerance (length units) for files without contacts")
    return parser


def _cmd_pack(args) -> int:
    from .dem.protocol import ProtocolParams
    from .ensemble import check_protocol_params, compute_packing, packing_path, run
    from .network import contact_network

    params = ProtocolParams(n_grains=args.grains, mu=args.mu, initial_phi=args.initial_phi, seed=args.seed)
    check_protocol_params(params)
    out_dir = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(out_dir):
        raise ValueError(f"output folder {out_dir!r} does not exist")
    progress = not args.no_progress
    if args.no_cache:
        packing = compute_packing(params, progress=progress)
        source = "computed"
    else:
        source = "cache" if packing_path(params, args.cache).is_file() else "computed (now cached)"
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


def _cmd_ensemble(args) -> int:
    from .ensemble import run, write_summary_csv
    from .presets import get_preset

    preset = get_preset(args.preset)
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1; got {args.workers}")
    out_dir = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(out_dir):
        raise ValueError(f"output folder {out_dir!r} does not exist")
    specs = preset.specs()
    address = args.scheduler or os.environ.get("QUADRONS_SCHEDULER") or None
    progress = not args.no_progress
    if address:
        from distributed import Client

        try:
            client = Client(address, timeout="30s")
        except (OSError, TimeoutError) as exc:
            raise ValueError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
        try:
            packings = run(specs, executor=client.get_executor(), cache_dir=args.cache, progress=progress)
        finally:
            client.close()
    else:
        packings = run(specs, cache_dir=args.cache, progress=progress, workers=args.workers)
    write_summary_csv(packings, args.out)
    print(f"{len(packings)} assemblies of preset {preset.name!r}; summary written to {args.out}")
    return 0


def _cmd_info(args) -> int:
    from .network import contact_network
    from .packing import load_packing

    packing = load_packing(args.packing)
    net = contact_network(packing, tol=args.tol)
    lines = [
        ("n_grains", packing.n_grains),
        ("box", " ".join(f"{x:.6g}" for x in packing.box)),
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


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``quadrons`` console script; returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command == "pack":
            return _cmd_pack(args)
        if args.command == "ensemble":
            return _cmd_ensemble(args)
        if args.command == "info":
            return _cmd_info(args)
        raise _UsageError(f"unknown command {args.command!r}")
    except (_UsageError, ValueError, OSError) as exc:
        message = (str(exc).strip() or type(exc).__name__).splitlines()[0]
        print(f"quadrons: error: {message}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("quadrons: error: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
