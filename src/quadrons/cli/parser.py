"""The argument parser of ``quadrons`` and every subcommand (:func:`build_parser`).
"""

from __future__ import annotations

import argparse

from .common import BOUNDARIES, finite_float, integer


class UsageError(Exception):
    pass


class Parser(argparse.ArgumentParser):
    """argparse that reports a usage problem as the one line ``quadrons: error: ...`` and exits 2."""

    def error(self, message: str):  # noqa: D401 - argparse API
        raise UsageError(message)


def _add_grid_arguments(parser: argparse.ArgumentParser) -> None:
    """The options that narrow or resize a preset's grid of assemblies (see :meth:`quadrons.presets.Preset.specs`)."""
    parser.add_argument("--mu-values", type=finite_float, nargs="+", default=None, metavar="MU",
                        help="friction coefficients (default: the preset's)")
    parser.add_argument("--initial-phis", type=finite_float, nargs="+", default=None, metavar="PHI",
                        help="initial packing fractions (default: the preset's)")
    parser.add_argument("--seeds", type=integer, nargs="+", default=None, metavar="S",
                        help="seeds (default: the preset's)")
    parser.add_argument("--grains", type=integer, default=None, metavar="N",
                        help="discs at phi0 = 0.82, the others scaled with phi0 (default: the preset's)")


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = Parser(prog="quadrons", description="Frictional disc packings and their quadron tessellation.")
    parser.add_argument("--version", action="version", version=f"quadrons {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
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
    e.add_argument("--workers", type=integer, default=None, metavar="K", help="local worker processes (default: all cores)")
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
    d.add_argument("--n-boot", type=integer, default=200, metavar="B", help="bootstrap resamples (default 200)")
    d.add_argument("--no-evidence", action="store_true",
                   help="leave out evidence.json (the verdicts' numbers; they need --n-boot >= 20)")
    d.add_argument("--fcm-cells", type=integer, default=None, metavar="K",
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
    fr.add_argument("--frame", type=integer, default=None, metavar="K",
                    help="which frame of a LAMMPS dump: 0-based, negative from the end (default: the last)")
    fr.add_argument("--all-frames", action="store_true",
                    help="every frame of each dump, each into DIR/NAME_tTIMESTEP/, one summary.csv row per frame")
    a.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    a.add_argument("--tol", type=finite_float, default=None,
                   help="geometric contact tolerance (length units): pairs with overlap > -TOL touch "
                        "(default 1e-6 x the mean diameter); used for files without contacts")
    a.add_argument("--from-geometry", action="store_true",
                   help="derive contacts from geometry even if the file lists them")
    a.add_argument("--max-overlap", type=finite_float, default=None, metavar="X",
                   help="largest accepted overlap / (r_i + r_j), in [0, 1) (default 0.1): a larger one in the file is "
                        "refused, naming the worst pair (the discs are not a packing of touching discs)")
    a.add_argument("--boundary", choices=BOUNDARIES, default=None,
                   help="periodicity of x and y, overriding the file's: p periodic, f bounded (walls, an "
                        "experiment's field of view); e.g. ff for a packing in a container (default: as the file "
                        "says; a LAMMPS data file or an .npz without 'periodic': pp)")

    f = sub.add_parser("fcm", help="the free cell model: quadrons of random closed cells of one order",
                       description="Generate accepted free cells of order E (paper, Section V) and write their "
                                   "quadrons (quadrons.csv) and summary (summary.json).")
    f.add_argument("--order", type=integer, required=True, metavar="E", help="cell order e (>= 3)")
    f.add_argument("--cells", type=integer, required=True, metavar="K", help="accepted cells to generate")
    f.add_argument("--seed", type=integer, default=0, help="random seed (default 0)")
    f.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    f.add_argument("--vertex", choices=("centre", "centroid"), default="centre",
                   help="grain vertex of the quadrons: the disc centre (the paper's choice, default) or the "
                        "contact-point centroid")
    f.add_argument("--angles", choices=("simplex", "uniform"), default="simplex",
                   help="how the e-3 free turning angles are drawn (default simplex)")
    f.add_argument("--solved", choices=("consecutive", "spread"), default="consecutive",
                   help="which three angles Newton solves (default consecutive)")
    f.add_argument("--sigma", type=finite_float, default=0.2, help="sigma of ln D (default 0.2)")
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
    i.add_argument("--frame", type=integer, default=None, metavar="K",
                   help="which frame of a LAMMPS dump: 0-based, negative from the end (default: the last)")
    i.add_argument("--tol", type=finite_float, default=None,
                   help="geometric contact tolerance (length units) for files without contacts")
    i.add_argument("--boundary", choices=BOUNDARIES, default=None,
                   help="periodicity of x and y, overriding the file's (p periodic, f bounded)")
    return parser


def _assembly_arguments(parser, mu: bool, phi_help: str) -> None:
    """The options naming one assembly (or its initial state) and where it goes: ``pack`` and ``initial``."""
    parser.add_argument("--grains", type=integer, required=True, metavar="N", help="number of discs")
    if mu:
        parser.add_argument("--mu", type=finite_float, required=True, help="friction coefficient (>= 0)")
    parser.add_argument("--initial-phi", type=finite_float, required=True, metavar="PHI", help=phi_help)
    parser.add_argument("--seed", type=integer, default=0, help="random seed (default 0)")
    parser.add_argument("--out", required=True, metavar="FILE.npz", help="packing file to write")
    parser.add_argument("--cache", default=None, metavar="DIR",
                        help="cache folder (default: $QUADRONS_CACHE or data/cache)")
    parser.add_argument("--no-cache", action="store_true",
                        help="compute directly, without reading or writing the cache")
