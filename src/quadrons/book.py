"""Executing the book's chapter notebooks: papermill into ``book/_generated/``, re-running only what changed.

Every chapter ``notebooks/NAME.ipynb`` is executed by papermill, from the repository root (so relative paths such
as the packing cache mean what they mean on the command line), into ``book/_generated/NAME.ipynb``. Beside it,
``book/_generated/NAME.stamp.json`` records the :func:`quadrons.provenance.notebook_fingerprint` (the notebook's
sources, the library's sources, the lock) and the parameters it ran with.

**Staleness** (:func:`is_stale`): an executed copy is reused unless it is missing, its stamp is missing, the
fingerprint changed (the notebook, the library or the lock changed), it ran with another preset than the one
asked for, or (for a chapter that reads the others' numbers, such as the verdicts) one of those was re-executed.
Chapters run in name order, so the verdicts (07) come after the chapters they read. A copy made by ``quadrons run NOTEBOOK -y ...`` with custom parameters at the same preset is therefore
kept by the next ``make book`` (that is how the book shows it) until the code changes; ``make clean`` forgets it.

Execution writes a hidden partial file and renames it into place only on success, then writes the stamp: an
interrupted or failed run leaves the previous executed copy and stamp as they were.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any, Sequence

from .atomic import atomic_write
from .provenance import GENERATED_DIR, canonical_json, notebook_fingerprint

__all__ = ["chapters", "is_stale", "execute", "execute_file", "execute_stale", "cell_error", "main"]

NOTEBOOK_DIR = Path("notebooks")


def chapters(root: str | os.PathLike = ".") -> list[str]:
    """The chapter notebooks' names (``01_packing``, ...), sorted."""
    return sorted(p.stem for p in (Path(root) / NOTEBOOK_DIR).glob("*.ipynb"))


def _paths(name: str, root: Path) -> tuple[Path, Path, Path]:
    src = root / NOTEBOOK_DIR / f"{name}.ipynb"
    if not src.is_file():
        raise ValueError(f"no notebook {src} (chapters: {', '.join(chapters(root)) or 'none'})")
    out = root / GENERATED_DIR / f"{name}.ipynb"
    stamp = root / GENERATED_DIR / f"{name}.stamp.json"
    return src, out, stamp


def _read_stamp(stamp: Path) -> dict[str, Any] | None:
    try:
        return json.loads(stamp.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def _reads_chapters(src: Path) -> bool:
    import nbformat

    return bool(nbformat.read(str(src), as_version=4).metadata.get("quadrons", {}).get("reads_chapters"))


def _dependency_digest(name: str, root: Path) -> str | None:
    """For a chapter that reads the others' glued numbers (notebook metadata ``quadrons.reads_chapters``): the
    SHA-256 of the other chapters' stamps, so that it is re-executed whenever one of them is. None otherwise."""
    import hashlib

    src = root / NOTEBOOK_DIR / f"{name}.ipynb"
    if not _reads_chapters(src):
        return None
    h = hashlib.sha256()
    for other in chapters(root):
        if other == name:
            continue
        stamp = root / GENERATED_DIR / f"{other}.stamp.json"
        h.update(other.encode())
        h.update(stamp.read_bytes() if stamp.is_file() else b"missing")
    return h.hexdigest()


def is_stale(name: str, preset: str, root: str | os.PathLike = ".") -> tuple[bool, str]:
    """Whether chapter ``name`` must be re-executed for ``preset``, and why (one line)."""
    root = Path(root)
    src, out, stamp = _paths(name, root)
    if not out.is_file():
        return True, "never executed"
    rec = _read_stamp(stamp)
    if rec is None:
        return True, "no stamp"
    if rec.get("fingerprint") != notebook_fingerprint(src, root):
        return True, "the notebook, the library or the lock changed"
    if rec.get("parameters", {}).get("preset") != preset:
        return True, f"executed at preset {rec.get('parameters', {}).get('preset')!r}"
    if rec.get("depends") != _dependency_digest(name, root):
        return True, "a chapter it reads was re-executed"
    return False, "up to date"


def execute(name: str, parameters: dict[str, Any], root: str | os.PathLike = ".", progress: bool = True) -> Path:
    """Execute chapter ``name`` with ``parameters`` (``preset`` included) into ``book/_generated/``; write its stamp.

    Raises
    ------
    ValueError
        No such notebook, or a parameter papermill cannot pass.
    papermill.PapermillExecutionError
        A cell raised (the previous executed copy is left untouched); its ``notebook`` attribute names the
        notebook, and :func:`cell_error` makes the one line to show.
    """
    root = Path(root).resolve()
    src, out, stamp = _paths(name, root)
    canonical_json(parameters)
    fingerprint = notebook_fingerprint(src, root)
    depends = _dependency_digest(name, root)
    execute_file(src, out, parameters, root, progress=progress, shown=f"{NOTEBOOK_DIR / name}.ipynb")
    with atomic_write(stamp, "w", encoding="utf-8") as fh:
        fh.write(json.dumps({"fingerprint": fingerprint, "parameters": parameters, "depends": depends}, indent=2,
                            sort_keys=True) + "\n")
    return out


def execute_file(src: str | os.PathLike, out: str | os.PathLike, parameters: dict[str, Any],
                 root: str | os.PathLike = ".", progress: bool = True, shown: str | None = None) -> Path:
    """Execute the notebook file ``src`` with ``parameters`` into ``out`` (papermill, working folder ``root``).

    papermill writes a hidden partial file beside ``out``, renamed onto ``out`` only on success (then with the
    umask's permissions, as papermill opens it like any new file): a failed run leaves ``out`` as it was. No stamp
    (:func:`execute` adds it for a chapter).

    Raises
    ------
    papermill.PapermillExecutionError
        A cell raised; ``notebook`` (attribute) is ``shown`` or ``src``.
    """
    import papermill

    src, out = Path(src), Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(f".{out.stem}.partial.ipynb")
    try:
        papermill.execute_notebook(
            str(src), str(partial), parameters=dict(parameters), kernel_name="python3", cwd=str(root),
            progress_bar=progress,
        )
        os.replace(partial, out)
    except papermill.PapermillExecutionError as exc:
        exc.notebook = shown or str(src)
        raise
    finally:
        if partial.exists():
            partial.unlink()
    return out


def cell_error(exc) -> str:
    """The one line for a :class:`papermill.PapermillExecutionError`: the notebook, the cell, its error."""
    evalue = next((line.strip() for line in str(exc.evalue or "").splitlines() if line.strip()), "")
    where = getattr(exc, "notebook", None) or "the notebook"
    return (f"{where}: cell [{exc.exec_count}] raised {exc.ename}" + (f": {evalue}" if evalue else "")
            + "; the previous executed copy is unchanged")


def execute_stale(preset: str, root: str | os.PathLike = ".", names: Sequence[str] | None = None,
                  force: bool = False) -> list[str]:
    """Execute every stale chapter (or all with ``force``) at ``preset``; returns the names executed."""
    done = []
    for name in names or chapters(root):
        stale, why = is_stale(name, preset, root)
        if force or stale:
            print(f"execute {name} (preset {preset}): {'forced' if force and not stale else why}", flush=True)
            execute(name, {"preset": preset}, root)
            done.append(name)
        else:
            print(f"reuse   {name}: {why}", flush=True)
    return done


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m quadrons.book [--preset P] [--force] [NAME ...]``: execute the stale chapters (the Makefile's step)."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m quadrons.book")
    ap.add_argument("--preset", default="default")
    ap.add_argument("--force", action="store_true")
    ap.add_argument("--root", default=".")
    ap.add_argument("names", nargs="*")
    args = ap.parse_args(argv)
    from papermill import PapermillExecutionError

    try:
        execute_stale(args.preset, args.root, args.names or None, force=args.force)
    except ValueError as exc:
        print(f"quadrons.book: error: {exc}", file=sys.stderr)
        return 2
    except PapermillExecutionError as exc:  # a cell raised (a bad parameter, ...): one line, exit 2
        print(f"quadrons.book: error: {cell_error(exc)}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
