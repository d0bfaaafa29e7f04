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

import sys
from typing import Sequence

from .analysis import cmd_analyze, cmd_info
from .chapters import cmd_run
from .freecells import cmd_fcm
from .parser import UsageError, build_parser
from .results import cmd_digest, cmd_verdicts
from .runs import cmd_ensemble, cmd_initial, cmd_pack, cmd_status

__all__ = ["main", "build_parser"]

EXIT_USAGE = 2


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
    moved aside, ...) are shown as one line each, ``quadrons: warning: ...`` (:func:`_show_warning`).

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after the program name; default ``sys.argv[1:]``.

    Returns
    -------
    int
        The command's exit status; 2 after a one-line ``quadrons: error: ...`` (bad input, a write error, a
        notebook cell that raised); 128 + the signal number (130 for SIGINT) when interrupted.
    """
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
            return cmd_pack(args)
        if args.command == "initial":
            return cmd_initial(args)
        if args.command == "ensemble":
            return cmd_ensemble(args)
        if args.command == "digest":
            return cmd_digest(args)
        if args.command == "status":
            return cmd_status(args)
        if args.command == "analyze":
            return cmd_analyze(args)
        if args.command == "fcm":
            return cmd_fcm(args)
        if args.command == "run":
            return cmd_run(args)
        if args.command == "info":
            return cmd_info(args)
        if args.command == "verdicts":
            return cmd_verdicts(args)
        raise UsageError(f"unknown command {args.command!r}")
    except (UsageError, ValueError, OSError) as exc:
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
        from ..book import cell_error

        print(f"quadrons: error: {cell_error(exc)}", file=sys.stderr)
        return EXIT_USAGE
