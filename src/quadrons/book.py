"""Executing the book's chapter notebooks: papermill into ``book/_generated/``, re-running only what changed.

Every chapter ``notebooks/NAME.ipynb`` is executed by papermill, from the repository root (so relative paths such
as the packing cache mean what they mean on the command line), into ``book/_generated/NAME.ipynb``. Beside it,
``book/_generated/NAME.stamp.json`` records the :func:`quadrons.provenance.notebook_fingerprint` (the notebook's
sources, the library's sources, the lock) and the parameters it ran with.

**Staleness** (:func:`is_stale`): an executed copy is reused unless it is missing, its stamp is missing, the
fingerprint changed (the notebook, the library or the lock changed), it ran with another preset than the one
asked for, or (for a chapter that reads the others' numbers, such as the verdicts) one of those was re-executed.
Chapters run in name order, so the verdicts (07) come after the chapters they read. A copy made by
``quadrons run NOTEBOOK -y ...`` with custom parameters at the same preset is therefore kept by the next
``make book`` (that is how the book shows it) until the code changes; ``make clean`` forgets it.

Execution writes a hidden partial file and renames it into place only on success, then writes the stamp: an
interrupted or failed run leaves the previous executed copy and stamp as they were.

**The article view** (:func:`article_view`): the executed copy is what the book shows, so after papermill has run a
chapter its code cells are tagged for reading. A cell whose outputs the page shows (a figure, a table, Markdown)
keeps them with its code folded behind a toggle (``hide-input``); a cell that shows nothing (it only computes,
glues, records provenance, or prints) is removed from the page (``remove-cell``), its glued values still there for
the text; plain-text reprs and printed streams are dropped from the outputs. A cell tagged ``show-input`` in the
source keeps its code visible. The PDF carries no code at all (``make pdf`` builds with myst-nb's
``nb_remove_code_source``).

**Progress** (:func:`plan`): before it executes anything, ``make book`` says which chapters it will execute and why,
how many of the preset's packings the cache lacks (the chapters compute them), and an estimate of the time left:
each chapter's duration the last time it ran (kept in its stamp as ``wall_s``) and, for the missing packings, the
mean DEM wall time of the preset's packings already cached. Before each chapter it prints its place in the plan and
the time left.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from .atomic import atomic_write
from .provenance import GENERATED_DIR, canonical_json, notebook_fingerprint

__all__ = ["chapters", "is_stale", "execute", "execute_file", "execute_stale", "cell_error", "BookPlan", "plan",
           "packings_missing", "article_view", "RICH_MIMES", "pdf_config", "build_stamp", "main"]

#: The output types a page shows as content; an output with only ``text/plain`` is a repr, not part of the article.
RICH_MIMES = ("text/html", "text/markdown", "text/latex", "image/png", "image/svg+xml", "image/jpeg",
              "application/pdf")

NOTEBOOK_DIR = Path("notebooks")


def chapters(root: str | os.PathLike = ".") -> list[str]:
    """The chapter notebooks' names (``01_packing``, ...), sorted.

    Parameters
    ----------
    root : path-like
        The repository root; the chapters are its ``notebooks/*.ipynb``.

    Returns
    -------
    list of str
        The notebooks' stems, sorted; empty if there are none.
    """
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
    """Whether chapter ``name`` must be re-executed for ``preset``, and why (one line).

    Parameters
    ----------
    name : str
        The chapter (``notebooks/NAME.ipynb``).
    preset : str
        The preset it is to be executed at.
    root : path-like
        The repository root.

    Returns
    -------
    stale : bool
        True if the executed copy or its stamp is missing, the fingerprint changed, it ran at another preset, or
        (for a chapter that reads the others) a chapter it reads was re-executed.
    why : str
        The reason, one line (``"up to date"`` when not stale).

    Raises
    ------
    ValueError
        No such notebook.
    """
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

    The stamp records the notebook's fingerprint, ``parameters``, the digest of the chapters it reads (if any) and
    the wall time of the run (``wall_s``, seconds).

    Parameters
    ----------
    name : str
        The chapter (``notebooks/NAME.ipynb``).
    parameters : dict
        The papermill parameters; must be canonical-JSON serialisable.
    root : path-like
        The repository root, also papermill's working folder.
    progress : bool
        Show papermill's progress bar.

    Returns
    -------
    Path
        The executed copy, ``book/_generated/NAME.ipynb``.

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
    t0 = time.perf_counter()
    execute_file(src, out, parameters, root, progress=progress, shown=f"{NOTEBOOK_DIR / name}.ipynb")
    wall = round(time.perf_counter() - t0, 1)
    with atomic_write(stamp, "w", encoding="utf-8") as fh:
        fh.write(json.dumps({"fingerprint": fingerprint, "parameters": parameters, "depends": depends,
                             "wall_s": wall}, indent=2, sort_keys=True) + "\n")
    return out


def execute_file(src: str | os.PathLike, out: str | os.PathLike, parameters: dict[str, Any],
                 root: str | os.PathLike = ".", progress: bool = True, shown: str | None = None) -> Path:
    """Execute the notebook file ``src`` with ``parameters`` into ``out`` (papermill, working folder ``root``).

    papermill writes a hidden partial file beside ``out``, tagged for reading (:func:`article_view`) and renamed
    onto ``out`` only on success: a failed run leaves ``out`` as it was. No stamp (:func:`execute` adds it for a
    chapter).

    Parameters
    ----------
    src : path-like
        The notebook to execute.
    out : path-like
        The executed copy (its folder is created).
    parameters : dict
        The papermill parameters.
    root : path-like
        papermill's working folder.
    progress : bool
        Show papermill's progress bar.
    shown : str, optional
        How the notebook is named in an error (the ``notebook`` attribute); default ``str(src)``.

    Returns
    -------
    Path
        ``out``.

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
        import nbformat

        nb = article_view(nbformat.read(str(partial), as_version=4))
        with atomic_write(partial, "w", encoding="utf-8") as fh:
            nbformat.write(nb, fh)
        os.replace(partial, out)
    except papermill.PapermillExecutionError as exc:
        exc.notebook = shown or str(src)
        raise
    finally:
        if partial.exists():
            partial.unlink()
    return out


def _is_glue(output: Any) -> bool:
    return "scrapbook" in (output.get("metadata") or {})


def _is_rich(output: Any) -> bool:
    return output.get("output_type") in ("display_data", "execute_result") and any(
        m in (output.get("data") or {}) for m in RICH_MIMES)


def article_view(nb: Any) -> Any:
    """Tag an executed notebook's code cells for reading, in place (see the module docstring); returns ``nb``.

    Glued outputs (``myst_nb.glue``, metadata ``scrapbook``) are always kept, shown or not: the text reads them.
    Of the others a cell keeps only the rich ones (:data:`RICH_MIMES`), none under ``remove-output``, no image in
    a cell that glues images, and no image that a glued output of the notebook holds too (the figure is shown once,
    where its caption is); with none left it is tagged ``remove-cell``, otherwise ``hide-input`` (unless
    ``show-input``). A cell tagged ``parameters`` or ``injected-parameters`` is always tagged ``remove-cell``.

    Parameters
    ----------
    nb : nbformat.NotebookNode
        The executed notebook (nbformat version 4).

    Returns
    -------
    nbformat.NotebookNode
        ``nb`` itself, modified.
    """
    glued_images = {o["data"][k] for c in nb.cells if c.get("cell_type") == "code" for o in c.get("outputs", [])
                    if _is_glue(o) for k in (o.get("data") or {}) if "image/" in k}

    def image(o: Any) -> bool:  # a glued output's keys carry a prefix ("application/papermill.record/image/png")
        return any("image/" in k or k.endswith("application/pdf") for k in (o.get("data") or {}))

    for cell in nb.cells:
        if cell.get("cell_type") != "code":
            continue
        meta = cell.setdefault("metadata", {})
        tags = list(meta.get("tags") or [])
        hidden = "remove-output" in tags or "remove_output" in tags
        # a figure shown by its captioned glue is not shown a second time as a cell's output: no image of a cell
        # that glues images (a figure drawn twice need not give the same bytes: constrained layout may move a
        # label by a pixel), and no image whose bytes a glued output of the notebook holds
        glues_images = any(_is_glue(o) and image(o) for o in cell.get("outputs", []))
        outputs = [o for o in cell.get("outputs", []) if _is_glue(o) or (
            _is_rich(o) and not hidden and not (glues_images and image(o))
            and not any(v in glued_images for k, v in (o.get("data") or {}).items() if k.startswith("image/")))]
        cell["outputs"] = outputs
        shown = [o for o in outputs if not _is_glue(o) or not (o["metadata"]["scrapbook"].get("mime_prefix"))]
        if not shown or "parameters" in tags or "injected-parameters" in tags:
            new = "remove-cell"
        elif "show-input" in tags:
            new = None
        else:
            new = "hide-input"
        if new and new not in tags:
            tags.append(new)
        meta["tags"] = tags
    return nb


def build_stamp(root: str | os.PathLike = ".") -> tuple[str, str]:
    """(the commit, the build date) printed on the PDF's title page: ``git rev-parse --short=12 HEAD`` of ``root``
    (with ``+changes`` when the work tree differs from it; ``"not a git checkout"`` otherwise) and the date, from
    ``$SOURCE_DATE_EPOCH`` when set (reproducible builds), else today (UTC), as ``YYYY-MM-DD``.

    Parameters
    ----------
    root : path-like
        The folder git is run in.

    Returns
    -------
    commit : str
        The short commit, possibly with ``+changes`` (tracked files only), or ``"not a git checkout"``.
    date : str
        ``YYYY-MM-DD``.
    """
    import datetime
    import subprocess

    try:
        head = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=root, capture_output=True, text=True,
                              timeout=30)
        commit = head.stdout.strip() if head.returncode == 0 and head.stdout.strip() else "not a git checkout"
        if head.returncode == 0:
            dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                                   capture_output=True, text=True, timeout=30)
            if dirty.returncode == 0 and dirty.stdout.strip():
                commit += "+changes"
    except (OSError, subprocess.SubprocessError):
        commit = "not a git checkout"
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    when = (datetime.datetime.fromtimestamp(int(epoch), datetime.timezone.utc) if epoch and epoch.isdigit()
            else datetime.datetime.now(datetime.timezone.utc))
    return commit, when.strftime("%Y-%m-%d")


def pdf_config(root: str | os.PathLike = ".", out: str | os.PathLike | None = None) -> Path:
    """Write the PDF build's configuration: ``_config.yml`` with no code in the output (myst-nb's
    ``nb_remove_code_source``), the commit and build date on the title page (:func:`build_stamp`), and its local
    extensions' paths made absolute (Jupyter Book resolves them against the configuration file's folder).

    Parameters
    ----------
    root : path
        The book's root (with ``_config.yml``).
    out : path, optional
        Where to write it; default ``<root>/_build/_config_pdf.yml``.

    Returns
    -------
    Path
        The file, for ``jupyter-book build ROOT --builder pdflatex --config FILE``.
    """
    import yaml

    root = Path(root).resolve()
    cfg = yaml.safe_load((root / "_config.yml").read_text(encoding="utf-8"))
    sphinx = cfg.setdefault("sphinx", {})
    local = sphinx.get("local_extensions") or {}
    sphinx["local_extensions"] = {k: str((root / v).resolve()) for k, v in local.items()}
    conf = sphinx.setdefault("config", {})
    conf["nb_remove_code_source"] = True
    commit, date = build_stamp(root)
    conf["release"] = commit
    conf["today"] = date
    elements = conf.setdefault("latex_elements", {})
    elements["releasename"] = "Commit"
    # An article, not a manual (issue 19's page budget: 89 pages at the default preset in the manual class, 63 so):
    # - Sphinx's "howto" class: a chapter is a numbered section that follows the text before it, not a new page
    #   under a half-page "Chapter N" heading;
    cfg.setdefault("latex", {}).setdefault("latex_documents", {})["theme"] = "howto"
    elements["extraclassoptions"] = "oneside"
    # - figures float (top, bottom, or a page of floats) instead of standing where the text is (float's H), which
    #   left the rest of a page empty whenever the next figure did not fit; the text refers to each by number;
    elements["figure_align"] = "htbp"
    #   and LaTeX's float parameters are an article's, not its cautious defaults: a figure may take up to 90 % of a
    #   page's text area, so that a page with a figure keeps a few lines of text rather than becoming a float page
    elements["preamble"] = (elements.get("preamble") or "") + (
        "\n\\renewcommand{\\topfraction}{0.9}\\renewcommand{\\bottomfraction}{0.8}"
        "\\renewcommand{\\textfraction}{0.07}\\renewcommand{\\floatpagefraction}{0.75}"
        "\\setcounter{topnumber}{3}\\setcounter{bottomnumber}{2}\\setcounter{totalnumber}{4}\n")
    # - the contents list the chapters only; the margins of a printed article (0.85 in by 0.8 in, not Sphinx's
    #   one inch); tables in \footnotesize (the comparison chapter's table of claims: 5 pages in \small);
    elements["tocdepth"] = "\\setcounter{tocdepth}{1}"
    elements["geometry"] = "\\usepackage[hmargin=0.85in,vmargin=0.8in]{geometry}"
    elements["preamble"] = (elements.get("preamble") or "") + (
        "\n\\AtBeginEnvironment{longtable}{\\footnotesize}\n\\AtBeginEnvironment{tabulary}{\\footnotesize}\n")
    # - figures at figures.PRINT_SCALE of their size (capped at the text width, as Sphinx does).
    from .figures import PRINT_SCALE

    # Sphinx's \sphinxincludegraphics sizes an image itself (graphicx's Gin defaults do not reach it): give it the
    # scale; with a scale it no longer caps the width at the text width, which the figures keep to by themselves
    elements["preamble"] = (elements.get("preamble") or "") + (
        "\n\\let\\quadronsincludegraphics\\sphinxincludegraphics\n"
        f"\\renewcommand*{{\\sphinxincludegraphics}}[2][]{{\\quadronsincludegraphics[scale={PRINT_SCALE:g},#1]{{#2}}}}\n")
    out = Path(out) if out is not None else root / "_build" / "_config_pdf.yml"
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(out, "w", encoding="utf-8") as fh:
        fh.write("# Written by quadrons.book.pdf_config from _config.yml: edit that one.\n")
        yaml.safe_dump(cfg, fh, sort_keys=False, allow_unicode=True, width=120)
    return out


def cell_error(exc) -> str:
    """The one line for a :class:`papermill.PapermillExecutionError`: the notebook, the cell, its error.

    Parameters
    ----------
    exc : papermill.PapermillExecutionError
        The error; its ``notebook`` attribute (set by :func:`execute_file`) names the notebook, if present.

    Returns
    -------
    str
        ``"NOTEBOOK: cell [N] raised ENAME: first line of the message; the previous executed copy is unchanged"``.
    """
    evalue = next((line.strip() for line in str(exc.evalue or "").splitlines() if line.strip()), "")
    where = getattr(exc, "notebook", None) or "the notebook"
    return (f"{where}: cell [{exc.exec_count}] raised {exc.ename}" + (f": {evalue}" if evalue else "")
            + "; the previous executed copy is unchanged")


@dataclass(frozen=True)
class BookPlan:
    """What ``make book`` is about to do (:func:`plan`).

    Attributes
    ----------
    preset : str
    steps : list of (name, execute, why, last_wall_s)
        Every chapter in order: whether it will be executed, why (one line), and how long it took the last time it
        ran (seconds; None if never timed).
    packings_total, packings_missing : int
        The preset's assemblies and how many of them the packing cache lacks (the chapters compute them).
    packing_wall_s : float or None
        Mean DEM wall time of the preset's packings already cached (seconds per packing, one process), None if
        none is.
    """

    preset: str
    steps: list = field(default_factory=list)
    packings_total: int = 0
    packings_missing: int = 0
    packing_wall_s: float | None = None

    @property
    def to_execute(self) -> list[str]:
        return [name for name, run, _, _ in self.steps if run]

    def seconds_left(self, done: Sequence[str] = ()) -> float | None:
        """Estimated seconds for the chapters not yet in ``done`` (their last durations) plus the missing
        packings (on one process per core, as :func:`quadrons.ensemble.run` computes them); None if any part has no
        estimate.

        Parameters
        ----------
        done : sequence of str
            The chapters already executed. Once any is, the missing packings count as computed (the first chapter
            computes them) and no longer add to the estimate.

        Returns
        -------
        float or None
            Seconds.
        """
        total = 0.0
        for name, run, _, last in self.steps:
            if run and name not in done:
                if last is None:
                    return None
                total += last
        if self.packings_missing and not done:
            if self.packing_wall_s is None:
                return None
            # computed by a pool of one process per core (ensemble.run's default)
            total += self.packings_missing * self.packing_wall_s / min(self.packings_missing, os.cpu_count() or 1)
        return total

    def describe(self) -> str:
        """The plan in a few lines."""
        n = len(self.to_execute)
        lines = [f"book at preset {self.preset!r}: {n} of {len(self.steps)} chapters to execute"
                 + (f" ({', '.join(self.to_execute)})" if n else "")]
        if self.packings_missing:
            per = (f", about {_duration(self.packing_wall_s)} each (the mean of the cached ones)"
                   if self.packing_wall_s is not None else ", none cached yet to time them by")
            lines.append(f"packings: {self.packings_missing} of {self.packings_total} not in the cache, computed by the "
                         f"first chapter that reads them{per}")
        else:
            lines.append(f"packings: all {self.packings_total} in the cache")
        left = self.seconds_left()
        lines.append(f"estimated time: {_duration(left)}" if left is not None else
                     "estimated time: unknown (a chapter or packing has never been timed here)")
        return "\n".join(lines)


def _duration(seconds: float | None) -> str:
    if seconds is None or not math.isfinite(seconds):
        return "unknown"
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def packings_missing(preset: str, cache_dir: str | os.PathLike | None = None) -> tuple[int, int, float | None]:
    """(assemblies of ``preset``, how many the packing cache lacks, mean DEM wall seconds of the cached ones).

    Parameters
    ----------
    preset : str
        A preset's name (:func:`quadrons.presets.get_preset`).
    cache_dir : path-like, optional
        The packing cache; default the default cache (:class:`quadrons.cache.Cache`).

    Returns
    -------
    total : int
        The preset's assemblies.
    missing : int
        How many have no cached packing file.
    wall_s : float or None
        Mean of the ``wall_s`` metadata (seconds) of the cached packings that have one; None if none has. A cached
        file that cannot be read is neither missing nor timed.

    Raises
    ------
    ValueError
        Unknown preset.
    """
    from .cache import Cache
    from .packing import load_packing
    from .presets import get_preset

    specs = get_preset(preset).specs()
    missing, walls = 0, []
    for spec in specs:
        path = Cache(cache_dir).packing(spec)
        if not path.is_file():
            missing += 1
            continue
        try:
            wall = (load_packing(path).metadata or {}).get("wall_s")
        except (OSError, ValueError):
            continue
        if isinstance(wall, (int, float)) and math.isfinite(wall):
            walls.append(float(wall))
    return len(specs), missing, (sum(walls) / len(walls) if walls else None)


def plan(preset: str, root: str | os.PathLike = ".", names: Sequence[str] | None = None, force: bool = False,
         cache_dir: str | os.PathLike | None = None) -> BookPlan:
    """What :func:`execute_stale` would do: the chapters to execute and why, the packings the cache lacks, the
    estimated time (see :class:`BookPlan`).

    Parameters
    ----------
    preset : str
        The preset to execute at. An unknown one gives no packing counts (the chapters report it when they run).
    root : path-like
        The repository root.
    names : sequence of str, optional
        The chapters to consider, in this order; default all (:func:`chapters`).
    force : bool
        Execute every chapter, stale or not (the reason given is then ``"forced"``).
    cache_dir : path-like, optional
        The packing cache to count; default the default one, as the notebooks read.

    Returns
    -------
    BookPlan
    """
    root = Path(root)
    steps = []
    for name in names or chapters(root):
        stale, why = is_stale(name, preset, root)
        rec = _read_stamp(root / GENERATED_DIR / f"{name}.stamp.json") or {}
        last = rec.get("wall_s") if isinstance(rec.get("wall_s"), (int, float)) else None
        steps.append((name, bool(force or stale), "forced" if force and not stale else why, last))
    try:  # the cache the chapters read (cache_dir=None: the default one, as in the notebooks)
        total, missing, wall = packings_missing(preset, cache_dir)
    except ValueError:  # an unknown preset: the chapters say so when they run
        total, missing, wall = 0, 0, None
    return BookPlan(preset, steps, total, missing, wall)


def execute_stale(preset: str, root: str | os.PathLike = ".", names: Sequence[str] | None = None,
                  force: bool = False) -> list[str]:
    """Execute every stale chapter (or all with ``force``) at ``preset``, saying first what it will do and, before
    each chapter, its place and the time left (:func:`plan`); returns the names executed.

    Each chapter is executed with parameters ``{"preset": preset}``; the plan counts the default packing cache.

    Parameters
    ----------
    preset : str
        The preset to execute at.
    root : path-like
        The repository root.
    names : sequence of str, optional
        The chapters to consider; default all.
    force : bool
        Execute them all, stale or not.

    Returns
    -------
    list of str
        The chapters executed, in order.
    """
    p = plan(preset, root, names, force)
    print(p.describe(), flush=True)
    todo = p.to_execute
    done: list[str] = []
    t0 = time.perf_counter()
    for name, run, why, last in p.steps:
        if run:
            left = p.seconds_left(done)
            print(f"[{len(done) + 1}/{len(todo)}] execute {name} (preset {preset}): {why}"
                  + (f"; it took {_duration(last)} last time" if last is not None else "")
                  + (f"; about {_duration(left)} left" if left is not None else ""), flush=True)
            execute(name, {"preset": preset}, root)
            done.append(name)
        else:
            print(f"reuse   {name}: {why}", flush=True)
    if done:
        print(f"executed {len(done)} chapters in {_duration(time.perf_counter() - t0)}", flush=True)
    return done


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m quadrons.book [--preset P] [--force] [NAME ...]``: execute the stale chapters (the Makefile's step).

    Then writes the appendix "Reproducing this book". ``--root DIR`` sets the repository root;
    ``--pdf-config FILE`` only writes the PDF build's configuration (:func:`pdf_config`) and exits.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments; default ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status: 0, or 2 after a one-line error (a ValueError, or a cell that raised).
    """
    import argparse

    ap = argparse.ArgumentParser(prog="python -m quadrons.book")
    ap.add_argument("--preset", default="default")
    ap.add_argument("--force", action="store_true")
    ap.add_argument("--root", default=".")
    ap.add_argument("--pdf-config", metavar="FILE", default=None,
                    help="only write the PDF build's configuration to FILE (pdf_config) and exit")
    ap.add_argument("names", nargs="*")
    args = ap.parse_args(argv)
    if args.pdf_config:
        print(pdf_config(args.root, args.pdf_config))
        return 0
    from papermill import PapermillExecutionError

    try:
        execute_stale(args.preset, args.root, args.names or None, force=args.force)
        from .provenance import generated_dir, write_reproduction

        write_reproduction(generated_dir(args.root))  # the appendix "Reproducing this book"
    except ValueError as exc:
        print(f"quadrons.book: error: {exc}", file=sys.stderr)
        return 2
    except PapermillExecutionError as exc:  # a cell raised (a bad parameter, ...): one line, exit 2
        print(f"quadrons.book: error: {cell_error(exc)}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
