"""Ensemble digests: the small, committable results of an ensemble (per-assembly numbers and binned PDFs).

A paper-scale ensemble takes hours of DEM and its packings weigh hundreds of megabytes; what the book draws from
them is small. A digest keeps, for every assembly (one :class:`~quadrons.structure.SystemStructure`):

- its bulk numbers: the tessellation's summary (z̄, φ, φ′, η_r, ē, v̄, ...) and the DEM run's (steps, wall time,
  convergence figures, cache key);
- the number of cells of each order e: :math:`Q(e)`, its bootstrap errors (cells resampled) and the σ_r collapse
  are recomputed from these counts *exactly* (each cell is one unit of that bootstrap);
- histograms on fixed edges (:data:`V_EDGES`, :data:`U_EDGES`, :func:`conditional_edges`) of :math:`v`, :math:`u`
  and of :math:`v` in cells of each order (:math:`P(v\\mid e)`, e = 3 ... :data:`MAX_ORDER`), as counts with
  cluster-bootstrap standard errors of the density (cells resampled, ``n_boot`` resamples, seeded);
- the conditional means :math:`\\bar v(e)` with bootstrap errors (and the numbers of cells and quadrons per order).

Beside the assemblies, the numbers the paper's claims are judged by, computed on the full records of the digested
assemblies as the chapters compute them (:func:`quadrons.evidence.evidence` for chapters 01-04;
:func:`quadrons.evidence.fcm_evidence` for chapters 05-06, from each packing tessellated with both grain vertices and
the free cell model drawn at the preset's size): ``evidence.json``, read by the verdicts chapter to judge the claims
at the digest's scale.

The edges are fixed, not fitted to the data, so a digest of part of an ensemble and a digest of all of it agree on
every assembly they share (the paper ensemble is digested as it completes). On disk (:meth:`EnsembleDigest.save`,
every file written atomically; :func:`load`): ``summary.csv`` (one row per assembly), ``order_counts.csv``,
``histograms.csv`` and ``conditional_means.csv`` (long tables keyed by ``assembly``), ``provenance.json`` (package
version, git commit, DEM model version, preset, bins, bootstrap settings, the assemblies present and missing).

:class:`AssemblyDigest` reads like a system record: :mod:`quadrons.figures` draws the scalar figures, Q(e), its
collapse, P(v), P(u), P(v|e), v̄(e) and γ(e) from digests as from full records (the PDFs on the stored bins).

Analysis side: imports the statistics, not the DEM (``structure`` tessellates; :func:`digest_ensemble` only reads
the cache).
"""

from __future__ import annotations

import csv
import io
import json
import math
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .assemblies import assembly_key, assembly_label
from .atomic import atomic_write
from .statistics import (  # the digest's fixed edges, re-exported
    U_EDGES,
    V_EDGES,
    ConditionalMeans,
    Pdf,
    conditional_edges,
    conditional_means,
    histogram_pdf,
)

__all__ = ["AssemblyDigest", "EnsembleDigest", "digest_assembly", "digest_ensemble", "load", "V_EDGES", "U_EDGES",
           "MAX_ORDER", "DIGEST_FORMAT", "conditional_edges"]

#: Largest cell order with its own P(v|e) histogram.
MAX_ORDER = 12
#: Version of the on-disk layout (in ``provenance.json``).
DIGEST_FORMAT = "quadrons-digest-1"

_SUMMARY_KEYS = ("z_mean", "phi", "phi_prime", "rattler_fraction", "n_rattlers", "e_mean", "e_mean_euler",
                 "v_mean", "v_mean_nonrattler", "n_cells", "n_quadrons", "mean_grain_area", "box_area",
                 "euler_characteristic", "n_islands", "n_wrapping_cells", "signed_area_sum")
_RUN_KEYS = ("steps", "wall_s", "cpu_s", "converged", "position_fluctuation", "force_fluctuation", "stress_error",
             "model_version", "cache_key")


@dataclass(frozen=True, eq=False)
class AssemblyDigest:
    """The digest of one assembly. Reads like a system record (see the module docstring).

    Attributes
    ----------
    key : str
        ``"<state>-mu<mu>-s<seed>"``, e.g. ``"LIS-mu10-s0"``.
    initial_state : str
    initial_phi : float
    mu : float
    seed : int
    n_grains : int
    summary : dict
        Bulk numbers (tessellation summary keys and the DEM run's: ``steps``, ``wall_s``, ``converged``, ...).
    order_counts : dict int -> int
        Cells of each order.
    pdfs : dict str -> Pdf
        ``"v"``, ``"u"`` and ``"v|<e>"`` (quadrons in cells of order e, normalised by their own number).
    conditional : ConditionalMeans
        :math:`\\bar v(e)` and its bootstrap error, e increasing.
    cells_by_order, quadrons_by_order : dict int -> int
    overflow : dict str -> int
        Values beyond the last edge, per histogram.
    """

    key: str
    initial_state: str
    initial_phi: float
    mu: float
    seed: int
    n_grains: int
    summary: dict
    order_counts: dict
    pdfs: dict
    conditional: ConditionalMeans
    cells_by_order: dict
    quadrons_by_order: dict
    overflow: dict = field(default_factory=dict)

    @property
    def order(self) -> np.ndarray:
        """The order of every cell (F,), rebuilt from the counts (cells in order of increasing e)."""
        es = sorted(self.order_counts)
        return np.repeat(np.array(es, dtype=np.int64), [int(self.order_counts[e]) for e in es])

    @property
    def label(self) -> str:
        return f"{self.initial_state}, μ = {self.mu:g}"

    def pdf(self, name: str) -> Pdf:
        """The stored histogram ``name`` (``"v"``, ``"u"``, ``"v|3"``, ...); KeyError names the ones there are.

        Parameters
        ----------
        name : str
            ``"v"``, ``"u"`` or ``"v|<e>"`` (an order with cells, e <= :data:`MAX_ORDER`).

        Returns
        -------
        Pdf
            The binned density on the digest's fixed edges, with its bootstrap errors.
        """
        try:
            return self.pdfs[name]
        except KeyError:
            raise KeyError(f"assembly {self.key} has no histogram {name!r}; it has {sorted(self.pdfs)}") from None

    def record(self) -> dict[str, Any]:
        """Scalar row: identity and summary (as :meth:`SystemStructure.record`)."""
        return {"assembly": self.key, "initial_state": self.initial_state, "initial_phi": self.initial_phi,
                "mu": self.mu, "seed": self.seed, "n_grains": self.n_grains, **self.summary}


def _run_numbers(metadata: Mapping[str, Any] | None) -> dict[str, Any]:
    meta = dict(metadata or {})
    conv = meta.get("convergence") or {}
    out = {"steps": meta.get("steps"), "wall_s": meta.get("wall_s"), "cpu_s": meta.get("cpu_s"),
           "converged": meta.get("converged"),
           "position_fluctuation": conv.get("position_fluctuation"), "force_fluctuation": conv.get("force_fluctuation"),
           "stress_error": conv.get("stress_error"), "model_version": meta.get("model_version"),
           "cache_key": meta.get("cache_key")}
    from .dem.protocol import initial_summary

    out.update(initial_summary(meta))
    return {k: v for k, v in out.items() if v is not None}


def digest_assembly(system: Any, metadata: Mapping[str, Any] | None = None, n_boot: int = 200,
                    seed: int = 0) -> AssemblyDigest:
    """Digest one :class:`~quadrons.structure.SystemStructure` (one seed of one assembly).

    Parameters
    ----------
    system : SystemStructure
    metadata : mapping, optional
        The packing's metadata (steps, wall time, convergence; ``cache_key`` if the caller adds it).
    n_boot : int
        Bootstrap resamples of the histogram and mean errors (cells resampled).
    seed : int
        Seed of the bootstraps (fixed: a digest is reproducible bit for bit).

    Returns
    -------
    AssemblyDigest
    """
    v = np.asarray(system.v, dtype=float)
    u = np.asarray(system.u, dtype=float)
    cell = np.asarray(system.cell, dtype=np.int64)
    cell_order = np.asarray(system.cell_order, dtype=np.int64)
    order = np.asarray(system.order, dtype=np.int64)
    if v.size == 0:
        raise ValueError(f"assembly {system.label} has no quadrons to digest")
    pdfs, overflow = {}, {}
    for name, x, edges, sel in (("v", v, V_EDGES, None), ("u", u, U_EDGES, None)):
        pdfs[name] = histogram_pdf(x, edges, groups=cell, n_boot=n_boot, seed=seed)
        overflow[name] = int(np.count_nonzero(x > edges[-1]))
    for e in range(3, MAX_ORDER + 1):
        sel = cell_order == e
        if np.count_nonzero(sel) == 0:
            continue
        edges = conditional_edges(e)
        pdfs[f"v|{e}"] = histogram_pdf(v[sel], edges, groups=cell[sel], n_boot=n_boot, seed=seed)
        overflow[f"v|{e}"] = int(np.count_nonzero(v[sel] > edges[-1]))
    means = conditional_means(v, cell_order, groups=cell, n_boot=n_boot, seed=seed)
    es, counts = np.unique(order, return_counts=True)
    cells_by_order = {int(e): int(np.unique(cell[cell_order == e]).size) for e in means.e}
    quadrons_by_order = {int(e): int(np.count_nonzero(cell_order == e)) for e in means.e}
    summary = {k: system.summary[k] for k in _SUMMARY_KEYS if k in system.summary}
    summary.update(_run_numbers(metadata))
    return AssemblyDigest(
        key=assembly_key(system.initial_state, system.mu, system.seed),
        initial_state=str(system.initial_state), initial_phi=float(system.initial_phi), mu=float(system.mu),
        seed=int(system.seed), n_grains=int(system.n_grains), summary=summary,
        order_counts={int(e): int(c) for e, c in zip(es, counts)}, pdfs=pdfs, conditional=means,
        cells_by_order=cells_by_order, quadrons_by_order=quadrons_by_order, overflow=overflow)


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(["git", *args], capture_output=True, text=True, timeout=10,
                             cwd=Path(__file__).resolve().parent)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def _git_commit() -> str | None:
    """The commit of the library's checkout, with ``+dirty`` when its tracked sources differ from it."""
    commit = _git("rev-parse", "HEAD")
    if not commit:
        return None
    dirty = _git("status", "--porcelain", "--untracked-files=no", "--", str(Path(__file__).resolve().parent))
    return commit + ("+dirty" if dirty else "")


@dataclass(frozen=True, eq=False)
class EnsembleDigest:
    """Digests of the assemblies of one ensemble, and where they came from.

    Attributes
    ----------
    assemblies : list of AssemblyDigest
        In the ensemble's order.
    provenance : dict
        ``format``, ``quadrons_version``, ``git_commit``, ``dem_model_version``, ``preset``, ``n_boot``, ``seed``,
        ``v_edges``/``u_edges`` (first, last, bins), ``max_order``, ``assemblies`` (keys present), ``missing``
        (keys of the preset not digested yet, damaged ones included), ``damaged`` (``{key: "file: reason"}``
        for the cached packings that could not be used), ``total_wall_s`` (sum of the DEM wall times), ``evidence`` (the
        chapters with evidence), ``fcm_cells`` and ``fcm_seed`` (the free cells behind chapters 05-06' evidence).
    evidence : dict
        ``{chapter: {name: value}}`` (:func:`quadrons.evidence.evidence` and
        :func:`quadrons.evidence.fcm_evidence`) over the digested assemblies; empty if not computed.
    """

    assemblies: list
    provenance: dict
    evidence: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.assemblies)

    def __iter__(self):
        return iter(self.assemblies)

    @property
    def complete(self) -> bool:
        """Whether every assembly of the preset is in the digest."""
        return not self.provenance.get("missing")

    def table(self):
        """The summary as a pandas DataFrame (one row per assembly)."""
        import pandas as pd

        return pd.DataFrame([a.record() for a in self.assemblies])

    # -------------------------------------------------------------------------------------------- writing
    def save(self, folder: str | Path) -> Path:
        """Write the five files (and ``evidence.json`` when there is evidence) into ``folder`` (created), each
        atomically. Returns the folder.

        ``provenance.json`` is written last, so a digest is complete once it is there; without evidence an
        ``evidence.json`` left in ``folder`` is removed.

        Parameters
        ----------
        folder : path-like
            The digest's folder.

        Returns
        -------
        Path
            ``folder``.
        """
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        rows = [a.record() for a in self.assemblies]
        columns = ["assembly", "initial_state", "initial_phi", "mu", "seed", "n_grains"]
        for r in rows:
            columns += [k for k in r if k not in columns]
        _write_csv(folder / "summary.csv", columns, rows)
        _write_csv(folder / "order_counts.csv", ["assembly", "e", "cells"],
                   [{"assembly": a.key, "e": e, "cells": c} for a in self.assemblies for e, c in
                    sorted(a.order_counts.items())])
        hist = []
        for a in self.assemblies:
            for name, pdf in a.pdfs.items():
                counts = pdf.counts
                for b in range(pdf.density.size):
                    hist.append({"assembly": a.key, "histogram": name, "bin_lo": pdf.edges[b], "bin_hi": pdf.edges[b + 1],
                                 "count": int(counts[b]), "density": pdf.density[b], "error": pdf.error[b],
                                 "n": pdf.n, "n_cells": pdf.n_units, "n_boot": pdf.n_boot,
                                 "overflow": a.overflow.get(name, 0)})
        _write_csv(folder / "histograms.csv", ["assembly", "histogram", "bin_lo", "bin_hi", "count", "density",
                                               "error", "n", "n_cells", "n_boot", "overflow"], hist)
        cm = [{"assembly": a.key, "e": int(e), "cells": a.cells_by_order.get(int(e)),
               "quadrons": a.quadrons_by_order.get(int(e)), "v_mean": m, "error": err}
              for a in self.assemblies for e, m, err in zip(a.conditional.e, a.conditional.mean, a.conditional.error)]
        _write_csv(folder / "conditional_means.csv", ["assembly", "e", "cells", "quadrons", "v_mean", "error"], cm)
        if self.evidence:
            with atomic_write(folder / "evidence.json", "w") as fh:
                json.dump(_jsonable(self.evidence), fh, indent=1, sort_keys=True)
                fh.write("\n")
        else:  # never leave another digest's evidence beside this one's tables
            (folder / "evidence.json").unlink(missing_ok=True)
        with atomic_write(folder / "provenance.json", "w") as fh:  # last: a digest is complete once it is there
            json.dump(_jsonable(self.provenance), fh, indent=1, sort_keys=True)
            fh.write("\n")
        return folder


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _fmt(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (float, np.floating)):
        return "nan" if not math.isfinite(float(value)) else repr(float(value))  # round-trips exactly
    return str(value)


def _write_csv(path: Path, columns: Sequence[str], rows: Sequence[Mapping[str, Any]]) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_fmt(r.get(c)) for c in columns])
    with atomic_write(path, "w") as fh:
        fh.write(buf.getvalue())


# ------------------------------------------------------------------------------------------------ reading
def _parse(value: str) -> Any:
    if value == "":
        return None
    if value in ("true", "false"):
        return value == "true"
    for kind in (int, float):
        try:
            return kind(value)
        except ValueError:
            pass
    return value


def _read_csv(path: Path, required: Sequence[str]) -> list[dict[str, Any]]:
    if not path.is_file():
        raise ValueError(f"digest file {path} is missing")
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        missing = [c for c in required if c not in (reader.fieldnames or [])]
        if missing:
            raise ValueError(f"{path}: missing column(s) {', '.join(missing)}")
        return [{k: _parse(v) for k, v in row.items()} for row in reader]


def load(folder: str | Path) -> EnsembleDigest:
    """Read a digest written by :meth:`EnsembleDigest.save`.

    Parameters
    ----------
    folder : path-like
        The digest's folder (with ``provenance.json`` of format :data:`DIGEST_FORMAT`).

    Returns
    -------
    EnsembleDigest
        Its assemblies, provenance and evidence (empty without ``evidence.json``; a null number read as NaN).

    Raises
    ------
    ValueError
        No ``provenance.json`` or another format, a file or column is missing, or the tables disagree (a histogram
        or count of an assembly that is not in ``summary.csv``, bins that do not join up).
    """
    folder = Path(folder)
    prov_path = folder / "provenance.json"
    if not prov_path.is_file():
        raise ValueError(f"{folder} is not a digest: no provenance.json")
    provenance = json.loads(prov_path.read_text())
    if provenance.get("format") != DIGEST_FORMAT:
        raise ValueError(f"{prov_path}: format {provenance.get('format')!r}, expected {DIGEST_FORMAT!r}")
    rows = _read_csv(folder / "summary.csv", ["assembly", "initial_state", "initial_phi", "mu", "seed", "n_grains"])
    counts = _read_csv(folder / "order_counts.csv", ["assembly", "e", "cells"])
    hists = _read_csv(folder / "histograms.csv", ["assembly", "histogram", "bin_lo", "bin_hi", "count", "density",
                                                  "error", "n", "n_cells", "n_boot", "overflow"])
    means = _read_csv(folder / "conditional_means.csv", ["assembly", "e", "cells", "quadrons", "v_mean", "error"])
    keys = [str(r["assembly"]) for r in rows]
    for name, table in (("order_counts.csv", counts), ("histograms.csv", hists), ("conditional_means.csv", means)):
        unknown = {str(r["assembly"]) for r in table} - set(keys)
        if unknown:
            raise ValueError(f"{folder / name}: assemblies not in summary.csv: {', '.join(sorted(unknown))}")
    out = []
    for r in rows:
        key = str(r["assembly"])
        oc = {int(c["e"]): int(c["cells"]) for c in counts if c["assembly"] == key}
        pdfs, overflow = {}, {}
        by_name: dict[str, list] = {}
        for h in hists:
            if h["assembly"] == key:
                by_name.setdefault(str(h["histogram"]), []).append(h)
        for name, hs in by_name.items():
            lo = np.array([h["bin_lo"] for h in hs], dtype=float)
            hi = np.array([h["bin_hi"] for h in hs], dtype=float)
            if not np.array_equal(lo[1:], hi[:-1]):
                raise ValueError(f"{folder / 'histograms.csv'}: the bins of {key} {name} do not join up")
            edges = np.append(lo, hi[-1])
            n = int(hs[0]["n"])
            pdfs[name] = Pdf(edges=edges, centres=0.5 * (edges[1:] + edges[:-1]),
                             density=np.array([h["density"] for h in hs], dtype=float),
                             error=np.array([np.nan if h["error"] is None else h["error"] for h in hs], dtype=float),
                             n=n, n_units=int(hs[0]["n_cells"]), n_boot=int(hs[0]["n_boot"]))
            overflow[name] = int(hs[0]["overflow"])
        ms = sorted((m for m in means if m["assembly"] == key), key=lambda m: m["e"])
        cond = ConditionalMeans(np.array([m["e"] for m in ms], dtype=np.int64),
                                np.array([m["v_mean"] for m in ms], dtype=float),
                                np.array([np.nan if m["error"] is None else m["error"] for m in ms], dtype=float))
        ident = ("assembly", "initial_state", "initial_phi", "mu", "seed", "n_grains")
        summary = {k: v for k, v in r.items() if k not in ident and v is not None}
        out.append(AssemblyDigest(
            key=key, initial_state=str(r["initial_state"]), initial_phi=float(r["initial_phi"]), mu=float(r["mu"]),
            seed=int(r["seed"]), n_grains=int(r["n_grains"]), summary=summary, order_counts=oc, pdfs=pdfs,
            conditional=cond, cells_by_order={int(m["e"]): int(m["cells"]) for m in ms},
            quadrons_by_order={int(m["e"]): int(m["quadrons"]) for m in ms}, overflow=overflow))
    evidence = {}
    ev_path = folder / "evidence.json"
    if ev_path.is_file():
        raw = json.loads(ev_path.read_text())
        evidence = {chapter: {k: (math.nan if v is None else v) for k, v in numbers.items()}
                    for chapter, numbers in raw.items()}
    return EnsembleDigest(assemblies=out, provenance=provenance, evidence=evidence)


# ------------------------------------------------------------------------------------------ from the cache
def digest_ensemble(specs: Sequence[Any], cache_dir: str | Path | None = None, preset: str | None = None,
                    n_boot: int = 200, seed: int = 0, allow_missing: bool = False,
                    progress: bool = False, with_evidence: bool = True, fcm_cells: int | None = None,
                    fcm_seed: int = 0) -> EnsembleDigest:
    """Digest the packings of ``specs`` that are in the cache (never runs the DEM).

    Parameters
    ----------
    specs : sequence of ProtocolParams
        The ensemble (e.g. ``get_preset("paper").specs()``).
    cache_dir : path, optional
        The cache (default :func:`quadrons.cache.default_cache_dir`).
    preset : str, optional
        Recorded in the provenance.
    n_boot : int
        Bootstrap resamples of the errors (see :func:`digest_assembly`); at least 20 with ``with_evidence``.
    seed : int
        Seed of the bootstraps.
    allow_missing : bool
        Digest what is there and list the rest under ``provenance["missing"]``; else a missing packing is an
        error that names it. A cached packing that cannot be used (unreadable, or not the run its key names:
        :func:`quadrons.cache.check_cached_packing`, checked for every assembly before any is digested) counts
        as missing, with its file and reason under ``provenance["damaged"]``; without ``allow_missing`` it is an
        error (one line) that names the assembly, the file and what is wrong. The digest never moves or rewrites
        a cache file (``quadrons ensemble`` does).
    progress : bool
        A tqdm bar over the assemblies.
    with_evidence : bool
        Also compute the numbers of the verdicts over the digested assemblies: :func:`quadrons.evidence.evidence`
        (chapters 01-04, with ``n_boot``) and :func:`quadrons.evidence.fcm_evidence` (chapters 05-06: each packing
        tessellated with the disc centre too, against ``fcm_cells`` free cells per order). It holds what these need
        of every packing at once (:class:`quadrons.evidence.TessellatedRun`, about 5 MB per paper-scale assembly)
        and the free cells of chapter 06's orders (some 1.5 GB at 1,000,000 per order).
    fcm_cells : int, optional
        Accepted free cells per order for chapters 05-06 (drawn through the cache and reused there); default the
        preset's (:attr:`quadrons.presets.Preset.fcm_cells`: paper 1,000,000), or 200,000 without a preset.
    fcm_seed : int
        Seed of the free cells (the chapters' ``fcm_seed``).

    Returns
    -------
    EnsembleDigest
    """
    from . import __version__
    from .cache import Cache, DamagedEntry, cache_key, check_cached_packing
    from .dem.protocol import DEM_MODEL_VERSION
    from .evidence import tessellate_runs
    from .progress import progress_bar
    from .structure import structure_of

    cache = Cache(cache_dir)
    present, missing, damaged = [], [], {}
    for spec in specs:
        path = cache.packing(spec)
        if not path.is_file():
            missing.append((spec, path))
            continue
        try:  # read it now: a damaged entry is named before hours of tessellation, not in the middle of them
            present.append((spec, path, check_cached_packing(path, spec)))
        except DamagedEntry as exc:
            damaged[assembly_label(spec.initial_phi, spec.mu, spec.seed)] = f"{cache.shown(path)}: {exc}"
            missing.append((spec, path))
    if with_evidence and int(n_boot) < 20:
        raise ValueError(f"n_boot = {n_boot}: the evidence needs n_boot >= 20 (its fits and collapse metrics, and "
                         "the null samples of chapter 06's equal-volume checks; or digest without evidence: "
                         "with_evidence=False)")
    if fcm_cells is None:
        from .presets import get_preset

        fcm_cells = get_preset(preset).fcm_cells if preset is not None else 200_000
    if int(fcm_cells) < 2:
        raise ValueError(f"fcm_cells = {fcm_cells}: the free cell model needs at least 2 cells per order")
    names = [assembly_label(s.initial_phi, s.mu, s.seed) for s, _ in missing]
    absent = [n for n in names if n not in damaged]
    if (absent or damaged) and not allow_missing:
        parts = [f"{len(absent)} packing(s) not in the cache: {', '.join(absent)}"] if absent else []
        if damaged:
            parts.append(f"{len(damaged)} cached packing(s) damaged: "
                         + "; ".join(f"{k} ({v})" for k, v in damaged.items()))
        raise ValueError("; ".join(parts) + " (run `quadrons ensemble` first: it recomputes what is missing and moves "
                         "damaged files aside; or digest what there is: allow_missing=True, `quadrons digest --partial`)")
    if not present:
        raise ValueError("none of the packings is in the cache: nothing to digest"
                         + (f" ({len(damaged)} damaged: {', '.join(damaged)})" if damaged else ""))
    assemblies, runs = [], []
    for spec, path, packing in progress_bar(iterable=present, disable=not progress, desc="digest", unit="assembly"):
        meta = dict(packing.metadata)
        meta["cache_key"] = cache_key(spec)
        if with_evidence:
            run = tessellate_runs([packing], [spec])[0]
            runs.append(run)
            system = run.record
        else:
            system = structure_of(packing, spec)
        assemblies.append(digest_assembly(system, meta, n_boot=n_boot, seed=seed))
    evidence = {}
    if with_evidence:
        from .evidence import evidence as compute_evidence
        from .evidence import fcm_evidence

        evidence = compute_evidence([r.record for r in runs], n_boot=n_boot)
        evidence.update(fcm_evidence(runs, int(fcm_cells), fcm_seed=fcm_seed, cache_dir=cache_dir, n_boot=n_boot,
                                     progress=progress))
    walls = [a.summary.get("wall_s") for a in assemblies]
    provenance = {
        "format": DIGEST_FORMAT, "quadrons_version": __version__, "git_commit": _git_commit(),
        "dem_model_version": DEM_MODEL_VERSION, "preset": preset, "n_boot": int(n_boot), "seed": int(seed),
        "v_edges": [float(V_EDGES[0]), float(V_EDGES[-1]), int(V_EDGES.size - 1)],
        "u_edges": [float(U_EDGES[0]), float(U_EDGES[-1]), int(U_EDGES.size - 1)], "max_order": MAX_ORDER,
        "conditional_edges": "50 bins on [0, 0.15 e]",
        "assemblies": [a.key for a in assemblies], "missing": names, "damaged": damaged,
        "total_wall_s": float(sum(w for w in walls if isinstance(w, (int, float)))),
        "evidence": sorted(evidence),
        "fcm_cells": int(fcm_cells) if with_evidence else None, "fcm_seed": int(fcm_seed) if with_evidence else None,
    }
    return EnsembleDigest(assemblies=assemblies, provenance=provenance, evidence=evidence)
