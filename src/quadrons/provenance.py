"""Provenance of the book's figures: which notebook, preset, parameters, packings and package version made each one.

Each chapter notebook opens a :class:`Provenance` with its name and its parameters (as papermill injected them),
hands it every figure it shows (:meth:`Provenance.show`: the figure is glued for its caption and saved
deterministically to ``book/_generated/figures/<notebook>/<name>.png``, its sha256 recorded), every number its text
quotes (:meth:`Provenance.glue`, :meth:`Provenance.glue_numbers`: glued for the text and recorded) and the runs
whose packings it used (:meth:`Provenance.packings`: their cache keys), and glues under each caption the line
:meth:`Provenance.caption` returns: notebook, preset, a short hash of the parameters, the package version and the
exact command that reproduces the chapter. :meth:`Provenance.write` stores
``book/_generated/<notebook>.provenance.json``, the chapter's numbers under ``"numbers"``: the verdicts chapter
reads them there (:func:`chapter_numbers`). After the build, :func:`write_manifest` merges every chapter's record
into ``book/_build/manifest.json``.

:func:`notebook_fingerprint` is what ``make book`` compares (through :mod:`quadrons.book`) to decide whether a
notebook must be re-executed: the SHA-256 of the notebook's cell sources, the library's source files and the lock.

Face side (used by notebooks and the build): imports matplotlib and myst-nb lazily, nothing of the DEM.
"""

from __future__ import annotations

import hashlib
import json
import os
import shlex
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

from .atomic import atomic_write

__all__ = [
    "reproduction_markdown",
    "write_reproduction",
    "Provenance",
    "canonical_json",
    "param_hash",
    "notebook_fingerprint",
    "write_manifest",
    "GENERATED_DIR",
    "FIGURE_DIR",
    "GENERATED_ENV",
    "generated_dir",
    "chapter_numbers",
    "json_scalar",
]

#: Where papermill's executed notebooks and the provenance records live (relative to the repository root).
GENERATED_DIR = Path("book/_generated")
#: Where the figures are saved, one folder per notebook.
FIGURE_DIR = GENERATED_DIR / "figures"
#: Environment variable naming another folder for the records and figures (a test's temporary book copy).
GENERATED_ENV = "QUADRONS_GENERATED"


def generated_dir(root: str | os.PathLike = ".") -> Path:
    """``$QUADRONS_GENERATED`` if set, else ``<root>/book/_generated``.

    Parameters
    ----------
    root : str or path-like
        The repository root (default the working directory); ignored when ``$QUADRONS_GENERATED`` is set.

    Returns
    -------
    Path
        The folder of the executed notebooks, their provenance records and figures (not created here).
    """
    env = os.environ.get(GENERATED_ENV)
    return Path(env) if env else Path(root) / GENERATED_DIR


def canonical_json(obj: Any) -> str:
    """JSON with sorted keys, no spaces, floats by repr: the same object always gives the same text.

    Parameters
    ----------
    obj : object
        Anything ``json.dumps`` takes, and numpy scalars and arrays (as their Python values and lists), sets
        (sorted) and paths (as strings); nan and infinities are written as JSON's ``NaN``, ``Infinity``.

    Returns
    -------
    str
        The canonical JSON text.

    Raises
    ------
    TypeError
        Some part of ``obj`` is none of these.
    """

    def default(o: Any) -> Any:
        try:
            import numpy as np

            if isinstance(o, np.generic):
                return o.item()
            if isinstance(o, np.ndarray):
                return o.tolist()
        except ImportError:  # pragma: no cover
            pass
        if isinstance(o, (set, frozenset)):
            return sorted(o)
        if isinstance(o, Path):
            return str(o)
        raise TypeError(f"not JSON-serialisable: {type(o).__name__}")

    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=default, allow_nan=True)


def json_scalar(value: Any) -> tuple[bool, Any]:
    """Whether ``value`` is a number or a string that a chapter's record keeps, and the value as JSON writes it.

    Parameters
    ----------
    value : object
        A glued value.

    Returns
    -------
    is_scalar : bool
        True for None, a bool, an int, a float (nan and infinities included), a str, or a numpy scalar of one
        of these kinds; False for anything else (a figure, Markdown, a list, ...).
    scalar : object
        The value as a plain Python None, bool, int, float or str (a numpy scalar converted); None when not a
        scalar.
    """
    try:
        import numpy as np

        if isinstance(value, (np.bool_, np.integer, np.floating, np.str_)):
            value = value.item()
    except ImportError:  # pragma: no cover
        pass
    if value is None or isinstance(value, bool):
        return True, value
    if isinstance(value, int):
        return True, int(value)
    if isinstance(value, float):
        return True, float(value)
    if isinstance(value, str):
        return True, str(value)
    return False, None


def param_hash(parameters: dict[str, Any], length: int = 10) -> str:
    """Short SHA-256 of the canonical JSON of a notebook's parameters.

    Parameters
    ----------
    parameters : dict
        The notebook's parameters (JSON-serialisable, :func:`canonical_json`).
    length : int
        Hexadecimal digits kept.

    Returns
    -------
    str
        The first ``length`` hexadecimal digits of the SHA-256 of :func:`canonical_json` of ``parameters``.
    """
    return hashlib.sha256(canonical_json(parameters).encode()).hexdigest()[:length]


def _package_version() -> str:
    from . import __version__

    return __version__


def _library_files(root: Path) -> list[Path]:
    src = root / "src" / "quadrons"
    return sorted(p for p in src.rglob("*.py") if "__pycache__" not in p.parts)


def notebook_fingerprint(notebook: str | os.PathLike, root: str | os.PathLike = ".") -> str:
    """SHA-256 of what an executed notebook depends on besides its parameters.

    Covers the notebook's cell types and sources (not its outputs or metadata), every ``src/quadrons/**/*.py``
    (path and content), ``environment.lock``, and the files under the paths (relative to the root) that the
    notebook's metadata lists in ``quadrons.reads_data`` (committed data such as ``book/data/paper``).
    :mod:`quadrons.book` stores it with the parameters in a stamp beside the executed copy; a changed fingerprint
    makes the copy stale.

    Parameters
    ----------
    notebook : str or path-like
        The notebook file (``.ipynb``), read with nbformat.
    root : str or path-like
        The repository root: the library's sources, ``environment.lock`` and the ``reads_data`` paths are found
        under it.

    Returns
    -------
    str
        The SHA-256, 64 hexadecimal digits.
    """
    import nbformat

    root = Path(root)
    nb = nbformat.read(str(notebook), as_version=4)
    h = hashlib.sha256()
    for cell in nb.cells:
        h.update(cell.cell_type.encode())
        h.update(b"\0")
        h.update(cell.source.encode())
        h.update(b"\1")
    for path in _library_files(root):
        h.update(str(path.relative_to(root)).encode())
        h.update(b"\0")
        h.update(path.read_bytes())
    lock = root / "environment.lock"
    if lock.is_file():
        h.update(lock.read_bytes())
    for path in data_files(nb.metadata.get("quadrons", {}).get("reads_data", []), root):
        h.update(b"data\0" + str(path.relative_to(root)).encode() + b"\0")  # reads_data paths are relative
        h.update(path.read_bytes())
    return h.hexdigest()


def data_files(paths: Iterable[str], root: str | os.PathLike = ".") -> list[Path]:
    """The files under ``paths`` (files or folders, relative to ``root``), sorted; missing paths give none."""
    root = Path(root)
    out: list[Path] = []
    for rel in paths:
        p = root / rel
        if p.is_file():
            out.append(p)
        elif p.is_dir():
            out.extend(q for q in p.rglob("*") if q.is_file())
    return sorted(set(out))


def _reproduce_command(notebook: str, parameters: dict[str, Any]) -> str:
    preset = parameters.get("preset", "default")
    rest = {k: v for k, v in parameters.items() if k != "preset" and v is not None}
    cmd = f"quadrons run notebooks/{notebook}.ipynb --preset {preset}"
    if rest:
        yaml_text = "; ".join(f"{k}: {json.dumps(v)}" for k, v in sorted(rest.items()))
        cmd += " -y " + shlex.quote("{" + yaml_text.replace("; ", ", ") + "}")
    return cmd


@dataclass
class Provenance:
    """Records what one executed chapter notebook made.

    Parameters
    ----------
    notebook : str
        The chapter's name, e.g. ``"02_phi_prime"``.
    parameters : dict
        The notebook's parameters as executed (JSON-serialisable).
    root : path-like
        The repository root (the notebooks run from it).

    Attributes
    ----------
    figures : dict
        ``{name: {"file", "sha256", "bytes"}}`` of every figure saved (:meth:`figure`, :meth:`show`).
    cache_keys : list of str
        The cache keys of the packings read (:meth:`packings`).
    data_files : dict
        ``{file: sha256}`` of the committed data read (:meth:`data`).
    numbers : dict
        ``{name: value}`` of every number and string glued (:meth:`glue`), as plain Python values.
    """

    notebook: str
    parameters: dict[str, Any]
    root: Path = field(default_factory=lambda: Path("."))
    figures: dict[str, dict[str, Any]] = field(default_factory=dict)
    cache_keys: list[str] = field(default_factory=list)
    data_files: dict[str, str] = field(default_factory=dict)
    numbers: dict[str, Any] = field(default_factory=dict)
    #: the names glued with something that is not a number (figures, Markdown): not recorded, but not reusable
    #: for a number either
    glued_objects: set[str] = field(default_factory=set, init=False, repr=False)

    def __post_init__(self) -> None:
        self.root = Path(self.root)
        if not self.notebook or "/" in self.notebook:
            raise ValueError(f"notebook must be a chapter name like '02_phi_prime'; got {self.notebook!r}")
        canonical_json(self.parameters)  # fails early on an unserialisable parameter

    @property
    def hash(self) -> str:
        return param_hash(self.parameters)

    @property
    def preset(self) -> str:
        return str(self.parameters.get("preset", "default"))

    def packings(self, specs: Iterable[Any]) -> list[str]:
        """Record the cache keys of the runs (ProtocolParams) whose packings the chapter used; returns them.

        Parameters
        ----------
        specs : iterable of ProtocolParams
            The runs' parameters (:func:`quadrons.cache.cache_key` of each is recorded, once, in
            :attr:`cache_keys`, in the order first seen).

        Returns
        -------
        list of str
            The cache key of each of ``specs``, in order (repeats included).
        """
        from .cache import cache_key

        keys = [cache_key(s) for s in specs]
        for k in keys:
            if k not in self.cache_keys:
                self.cache_keys.append(k)
        return keys

    def data(self, path: str | os.PathLike) -> dict[str, str]:
        """Record the committed data files under ``path`` (relative to the root) that the chapter read, with their
        sha256; returns ``{file: sha256}``.

        Parameters
        ----------
        path : str or path-like
            A file or folder, relative to :attr:`root` (a folder: every file under it); a missing path records
            nothing.

        Returns
        -------
        dict
            ``{file: sha256}`` of the files recorded (added to :attr:`data_files`), each file relative to the root
            where it lies under it, else as found.
        """
        def name(p: Path) -> str:  # relative to the root where it lies under it, else as given
            try:
                return str(p.resolve().relative_to(self.root.resolve()))
            except ValueError:
                return str(p)

        files = {name(p): hashlib.sha256(p.read_bytes()).hexdigest() for p in data_files([str(path)], self.root)}
        self.data_files.update(files)
        return files

    def figure(self, name: str, fig: Any, dpi: int = 150) -> Path:
        """Save ``fig`` as ``figures/<notebook>/<name>.png`` (deterministic bytes) and record it; returns the path.

        Parameters
        ----------
        name : str
            The figure's name, a plain identifier (no slash, backslash or space): the file's stem.
        fig : matplotlib.figure.Figure
            The figure (saved with no timestamp or software tag, so the same figure gives the same bytes).
        dpi : int
            Resolution of the saved PNG.

        Returns
        -------
        Path
            The saved file, under :func:`generated_dir` of the root; recorded in :attr:`figures` with its sha256
            and size.

        Raises
        ------
        ValueError
            ``name`` is not a plain identifier.
        """
        if not name or any(c in name for c in "/\\ "):
            raise ValueError(f"figure name must be a plain identifier; got {name!r}")
        gen = generated_dir(self.root)
        folder = gen / "figures" / self.notebook
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{name}.png"
        with atomic_write(path, "wb") as fh:
            # no timestamp or software tag in the file: same figure, same bytes
            fig.savefig(fh, format="png", dpi=dpi, metadata={"Software": None})
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        self.figures[name] = {
            "file": os.path.relpath(path, gen.parent.parent),  # relative to the book tree's root
            "sha256": digest,
            "bytes": path.stat().st_size,
        }
        return path

    def glue(self, name: str, value: Any) -> None:
        """Glue ``value`` under ``name`` for the text (``myst_nb.glue``, not displayed) and, when it is a number or
        a string (:func:`json_scalar`), record it in :attr:`numbers` (the provenance JSON's ``"numbers"``).

        Figures and Markdown are glued, not recorded. The value glued is the one given (its repr is what the book
        formats); the one recorded is its plain Python form. Nothing is returned, so that a cell ending with the
        call shows nothing (a cell's last value is its output).

        Parameters
        ----------
        name : str
            The name the text cites (``{glue:text}`name```).
        value : object
            A number, a string, a bool or None (recorded), or anything myst-nb glues (a figure, Markdown).

        Raises
        ------
        ValueError
            ``name`` is not a non-empty string, or was glued already with another value (a number recorded
            before, by another cell, under the same name; nan equals nan), or with a figure or Markdown.
        """
        if not isinstance(name, str) or not name:
            raise ValueError(f"a glue name must be a non-empty string; got {name!r}")
        scalar, plain = json_scalar(value)
        if scalar:
            if name in self.glued_objects:
                raise ValueError(f"{name!r} is glued twice: first with a figure or Markdown, then with {value!r}")
            if name in self.numbers and canonical_json(self.numbers[name]) != canonical_json(plain):
                raise ValueError(f"{name!r} is glued twice with different values: {self.numbers[name]!r} and "
                                 f"{plain!r}")
        elif name in self.numbers:
            raise ValueError(f"{name!r} is glued twice: first with the number {self.numbers[name]!r}, then with a "
                             f"{type(value).__name__}")
        from myst_nb import glue

        glue(name, value, display=False)
        if scalar:
            self.numbers[name] = plain
        else:
            self.glued_objects.add(name)

    def glue_numbers(self, numbers: Any) -> None:
        """:meth:`glue` every item of ``numbers``, in order (nothing returned: a cell ending with the call shows
        nothing).

        Parameters
        ----------
        numbers : mapping or iterable of (str, object)
            The names and values, e.g. the ``numbers`` dict of a :mod:`quadrons.evidence` result.

        Raises
        ------
        ValueError
            As :meth:`glue`, for the first name that fails (the names before it are glued).
        """
        for name, value in dict(numbers.items() if hasattr(numbers, "items") else numbers).items():
            self.glue(name, value)

    def show(self, name: str, fig: Any, dpi: int = 150) -> Any:
        """Glue the figure ``fig`` under ``name`` for its caption (not displayed) and save and record it
        (:meth:`figure`).

        Parameters
        ----------
        name : str
            The figure's name (a plain identifier: its caption's ``{glue:figure}`` and its file's stem).
        fig : matplotlib.figure.Figure
            The figure.
        dpi : int
            Resolution of the saved PNG.

        Returns
        -------
        matplotlib.figure.Figure
            ``fig``, so that a cell ending with the call shows it in Jupyter.

        Raises
        ------
        ValueError
            ``name`` is not a plain identifier, or was glued with a number.
        """
        if not name or any(c in name for c in "/\\ "):
            raise ValueError(f"figure name must be a plain identifier; got {name!r}")
        self.glue(name, fig)
        self.figure(name, fig, dpi=dpi)
        return fig

    def caption(self) -> str:
        """The provenance line under a caption (Markdown): notebook, preset, parameter hash, version, command.

        Returns
        -------
        str
            One Markdown line, the same for every figure of the chapter (a chapter has one parameter set).
        """
        cmd = _reproduce_command(self.notebook, self.parameters)
        return (
            f"*Made by* `notebooks/{self.notebook}.ipynb`, preset `{self.preset}`, parameters `{self.hash}`, "
            f"quadrons {_package_version()}. *Reproduce:* `{cmd}`"
        )

    def record(self) -> dict[str, Any]:
        """The chapter's provenance record, as :meth:`write` stores it.

        Returns
        -------
        dict
            ``notebook``, ``source`` (the notebook's path), ``preset``, ``parameters``, ``parameters_hash``
            (:func:`param_hash`), ``quadrons_version``, ``cache_keys``, ``data_files``, ``figures``, ``numbers``
            (copies of the attributes) and ``reproduce`` (the ``quadrons run`` command that executes it again).
        """
        return {
            "notebook": self.notebook,
            "source": f"notebooks/{self.notebook}.ipynb",
            "preset": self.preset,
            "parameters": self.parameters,
            "parameters_hash": self.hash,
            "quadrons_version": _package_version(),
            "cache_keys": list(self.cache_keys),
            "data_files": dict(self.data_files),
            "figures": dict(self.figures),
            "numbers": dict(self.numbers),
            "reproduce": _reproduce_command(self.notebook, self.parameters),
        }

    def write(self) -> Path:
        """Write ``book/_generated/<notebook>.provenance.json`` atomically; returns its path."""
        path = generated_dir(self.root) / f"{self.notebook}.provenance.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_write(path, "w", encoding="utf-8") as fh:
            fh.write(json.dumps(self.record(), indent=2, sort_keys=True, default=str) + "\n")
        return path


def chapter_numbers(chapter: str, root: str | os.PathLike = ".") -> dict[str, Any]:
    """The numbers an executed chapter recorded (:meth:`Provenance.glue`): the ``"numbers"`` of
    ``<generated>/<chapter>.provenance.json`` (:func:`generated_dir` of ``root``).

    Used by the verdicts chapter, which reads the other chapters' numbers rather than recomputing them.

    Parameters
    ----------
    chapter : str
        The chapter's name, e.g. ``"02_phi_prime"``.
    root : path-like
        The repository root.

    Returns
    -------
    dict
        ``{name: value}``: numbers (nan included), strings, booleans and None, as the chapter glued them.

    Raises
    ------
    ValueError
        The record is missing (the chapter was not executed), unreadable, or has no numbers (it was written before
        chapters recorded them).
    """
    path = generated_dir(root) / f"{chapter}.provenance.json"
    if not path.is_file():
        raise ValueError(f"{path} is missing: the chapter {chapter} was not executed")
    try:
        rec = json.loads(path.read_text(encoding="utf-8"))
    except ValueError as exc:
        raise ValueError(f"{path} is not a provenance record: {exc}") from None
    if not isinstance(rec, dict) or not isinstance(rec.get("numbers"), dict):
        raise ValueError(f"{path} records no numbers: the chapter {chapter} was executed before chapters recorded "
                         "them; execute it again")
    return dict(rec["numbers"])


def write_manifest(root: str | os.PathLike = ".", notebooks: Sequence[str] | None = None,
                   out: str | os.PathLike | None = None) -> dict[str, Any]:
    """Merge the chapters' provenance records into ``book/_build/manifest.json``; check every figure file.

    Parameters
    ----------
    root : path-like
        Repository root.
    notebooks : sequence of str, optional
        Chapters expected (default: every ``*.provenance.json`` present).
    out : path-like, optional
        Destination (default ``<root>/book/_build/manifest.json``).

    Returns
    -------
    dict
        ``{"figures": [...], "notebooks": {...}}``: one entry per figure with its file, sha256, notebook,
        parameters and cache keys.

    Raises
    ------
    ValueError
        A chapter has no record, or a figure file is missing, empty, or differs from its recorded sha256.
    """
    root = Path(root)
    gen = root / GENERATED_DIR
    if notebooks is None:
        records = sorted(gen.glob("*.provenance.json"))
    else:
        records = [gen / f"{n}.provenance.json" for n in notebooks]
    figures = []
    chapters = {}
    for path in records:
        if not path.is_file():
            raise ValueError(f"{path} is missing: the chapter {path.name.split('.')[0]} was not executed")
        rec = json.loads(path.read_text(encoding="utf-8"))
        chapters[rec["notebook"]] = {k: rec[k] for k in rec if k != "figures"}
        for name, fig in sorted(rec["figures"].items()):
            f = root / fig["file"]
            if not f.is_file() or f.stat().st_size == 0:
                raise ValueError(f"figure {name} of {rec['notebook']} ({fig['file']}) is missing or empty")
            digest = hashlib.sha256(f.read_bytes()).hexdigest()
            if digest != fig["sha256"]:
                raise ValueError(f"figure {name} of {rec['notebook']} ({fig['file']}) changed after it was recorded")
            figures.append({
                "figure": name,
                "file": fig["file"],
                "sha256": digest,
                "notebook": rec["notebook"],
                "parameters": rec["parameters"],
                "parameters_hash": rec["parameters_hash"],
                "cache_keys": rec["cache_keys"],
                "quadrons_version": rec["quadrons_version"],
            })
    manifest = {"figures": figures, "notebooks": chapters}
    out = Path(out) if out is not None else root / "book" / "_build" / "manifest.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(out, "w", encoding="utf-8") as fh:
        fh.write(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return manifest


def _chapter_title(gen: Path, name: str) -> str:
    """The first heading of the executed chapter ``name`` (its name if it has none)."""
    try:
        nb = json.loads((gen / f"{name}.ipynb").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return name
    for cell in nb.get("cells", []):
        if cell.get("cell_type") == "markdown":
            for line in "".join(cell.get("source", [])).splitlines():
                if line.startswith("# "):
                    return line[2:].strip()
    return name


def reproduction_markdown(gen: str | os.PathLike | None = None) -> str:
    """The appendix *Reproducing this book*: per executed chapter (its provenance record), the parameters it ran
    with, the packings and data it read, and the ``quadrons run`` command that executes it again.

    Parameters
    ----------
    gen : path, optional
        The folder of the executed chapters and their records (default :func:`generated_dir`).

    Returns
    -------
    str
        Markdown (MyST), one section per chapter; a line saying so when no chapter has been executed.
    """
    gen = Path(gen) if gen is not None else generated_dir()
    records = sorted(gen.glob("*.provenance.json"))
    if not records:
        return "No chapter has been executed in this build (`make book` executes them).\n"
    out = []
    for path in records:
        rec = json.loads(path.read_text(encoding="utf-8"))
        name = rec["notebook"]
        out.append(f"## {_chapter_title(gen, name)}\n")
        given = {k: v for k, v in sorted(rec["parameters"].items()) if v is not None}
        default = sorted(k for k, v in rec["parameters"].items() if v is None)
        n_keys = len(rec.get("cache_keys", []))
        lines = [f"Notebook `{rec['source']}`, executed at preset `{rec.get('preset')}` with quadrons "
                 f"{rec.get('quadrons_version')} (parameter hash `{rec.get('parameters_hash')}`). "
                 + (f"It read {n_keys:,} packings of the cache (their keys are in `book/_build/manifest.json`)"
                    if n_keys else "It read no packing")
                 + (f" and the data files {', '.join(f'`{f}`' for f in sorted(rec.get('data_files') or {}))}"
                    if rec.get("data_files") else "")
                 + f"; {len(rec.get('figures', {}))} figures.\n"]
        # the parameters in one sentence each (a table per chapter took a third of the appendix's pages)
        given.pop("preset", None)  # said above
        if given:
            lines.append("Parameters: " + ", ".join(f"`{k}` = `{canonical_json(v)}`" for k, v in given.items())
                         + ".\n")
        if default:
            lines.append("Left unset (the preset's values; the default cache): " + ", ".join(f"`{k}`" for k in default)
                         + ".\n")
        lines.append(f"```console\n$ {rec['reproduce']}\n```\n")
        out.append("\n".join(lines))
    return "\n".join(out)


def write_reproduction(gen: str | os.PathLike | None = None) -> Path:
    """Write :func:`reproduction_markdown` to ``<gen>/reproducing.md`` (atomically); returns the path. The
    appendix page (``book/reproducing.md``) includes it.

    Parameters
    ----------
    gen : str or path-like, optional
        The folder of the executed chapters and their records, where the file is written (created if missing;
        default :func:`generated_dir`).

    Returns
    -------
    Path
        ``<gen>/reproducing.md``.
    """
    gen = Path(gen) if gen is not None else generated_dir()
    gen.mkdir(parents=True, exist_ok=True)
    out = gen / "reproducing.md"
    with atomic_write(out, "w", encoding="utf-8") as fh:
        fh.write(reproduction_markdown(gen))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m quadrons.provenance manifest|fingerprint|reproduction ...`` (used by the Makefile)."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m quadrons.provenance")
    sub = ap.add_subparsers(dest="cmd", required=True)
    m = sub.add_parser("manifest")
    m.add_argument("--root", default=".")
    m.add_argument("--out", default=None)
    m.add_argument("notebooks", nargs="*")
    f = sub.add_parser("fingerprint")
    f.add_argument("notebook")
    f.add_argument("--root", default=".")
    r = sub.add_parser("reproduction")
    r.add_argument("--root", default=".")
    args = ap.parse_args(argv)
    try:
        if args.cmd == "manifest":
            man = write_manifest(args.root, args.notebooks or None, args.out)
            print(f"manifest: {len(man['figures'])} figures from {len(man['notebooks'])} chapters")
        elif args.cmd == "reproduction":
            print(f"appendix: {write_reproduction(generated_dir(args.root))}")
        else:
            print(notebook_fingerprint(args.notebook, args.root))
    except ValueError as exc:
        print(f"provenance: error: {exc}", file=__import__("sys").stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
