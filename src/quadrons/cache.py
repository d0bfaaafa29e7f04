"""The content-addressed cache: where packings, checkpoints, initial states and free cells are kept, and their keys.

An entry is named by the SHA-256 of what it depends on (:func:`content_key`), so a changed parameter or model
version can never be served an old result. Layout (:class:`Cache`)::

    <cache>/packings/<key>.npz       a packing (DESIGN.md's .npz), written atomically: complete or absent
                                     (key: :func:`cache_key`, the run's ProtocolParams + DEM_MODEL_VERSION)
    <cache>/checkpoints/<key>.ckpt   the run's checkpoint while it runs (deleted once its packing is cached)
    <cache>/initial/<key>.npz        a grown initial state, shared by the runs of one N, phi0 and seed at every mu
                                     (key: :func:`initial_state_key`), written atomically
    <cache>/initial/<key>.jamming.json  its frictionless jamming density (JSON, atomically;
                                     :func:`quadrons.dem.protocol.initial_jamming_density`)
    <cache>/fcm/<key>.npz            an ensemble of free cells, radii and angles (:func:`cached_free_cells`; key:
                                     :func:`fcm_cache_key`, the canonical free-cell parameters + FCM_MODEL_VERSION)

The cache folder is, in order: the argument; the ``QUADRONS_CACHE`` environment variable; ``data/cache`` in the
source checkout when the package is imported from one (``<repo>/src/quadrons`` next to ``<repo>/pyproject.toml``,
the editable install of this project), so notebooks executed from any folder share it; otherwise ``data/cache``
under the current working directory (:func:`default_cache_dir`).

A cached packing is used only if it is the run its key names (:func:`check_cached_packing`); how a damaged entry is
set aside and recomputed, and the runs themselves, are :mod:`quadrons.ensemble`'s.

Imports no numba: the analysis side (digests, the book) reads the cache without the engine.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import atomic_write
from .checks import check_int
from .dem import params as dem_params  # its DEM_MODEL_VERSION is read at each call
from .dem.params import ProtocolParams
from .packing import Packing

__all__ = ["Cache", "content_key", "default_cache_dir", "canonical_params", "cache_key", "initial_state_key",
           "fcm_params", "fcm_cache_key", "cached_free_cells", "DamagedEntry", "check_cached_packing"]


# ---------------------------------------------------------------------- keys
def content_key(doc: Any, *, compact: bool = True) -> str:
    """SHA-256 hex digest of ``doc`` as canonical JSON: sorted keys, UTF-8.

    Parameters
    ----------
    doc : JSON-serialisable
        What the entry depends on.
    compact : bool
        True (every key but one): separators ``","`` and ``":"`` and no NaN or infinity allowed. False: ``json``'s
        default separators ``", "`` and ``": "`` (the initial-state key has always been written so; kept, so that
        every existing key keeps its bytes).

    Returns
    -------
    str
        64 hexadecimal digits.
    """
    if compact:
        text = json.dumps(doc, sort_keys=True, separators=(",", ":"), allow_nan=False)
    else:
        text = json.dumps(doc, sort_keys=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _field_kind(f: dataclasses.Field) -> str | None:
    t = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")
    t = t.replace(" ", "")
    if t in ("int",):
        return "int"
    if t in ("float",):
        return "float"
    return None


def canonical_params(params) -> dict[str, Any]:
    """``params.to_dict()`` with int and float fields cast to their declared types (numpy scalars too).

    Parameters
    ----------
    params : ProtocolParams
        Any dataclass with a ``to_dict()`` method; a field annotated ``int`` holding an integral value becomes an
        int, one annotated ``float`` a float (booleans are left as they are, as are fields ``to_dict`` leaves out).

    Returns
    -------
    dict
        The plain-type parameters, as :func:`cache_key` hashes them.
    """
    d = params.to_dict()
    for f in dataclasses.fields(params):
        if f.name not in d:
            continue
        kind = _field_kind(f)
        v = d[f.name]
        if kind == "int" and not isinstance(v, bool) and float(v) == int(v):
            d[f.name] = int(v)
        elif kind == "float" and not isinstance(v, bool):
            d[f.name] = float(v)
    return d


def cache_key(params, model_version: str | None = None) -> str:
    """SHA-256 hex digest naming one assembly: canonical parameters + DEM model version.

    Parameters
    ----------
    params : ProtocolParams
        The run.
    model_version : str, optional
        Default :data:`quadrons.dem.params.DEM_MODEL_VERSION` (read at each call).

    Returns
    -------
    str
        64 hexadecimal digits: :func:`content_key` of ``{"model_version": ..., "params": canonical_params(params)}``.
    """
    version = dem_params.DEM_MODEL_VERSION if model_version is None else model_version
    return content_key({"model_version": str(version), "params": canonical_params(params)})


def initial_state_key(params) -> str:
    """SHA-256 of what the initial state depends on: N, phi0, seed, the size distribution's sigma, the Verlet skin
    and :data:`~quadrons.dem.params.DEM_MODEL_VERSION` (not mu, nor anything of the compression).

    Parameters
    ----------
    params : ProtocolParams
        The run; only ``n_grains``, ``initial_phi``, ``seed``, ``size_sigma`` and ``skin`` are read.

    Returns
    -------
    str
        64 hexadecimal digits (:func:`content_key` with ``compact=False``).
    """
    ident = {"n_grains": int(params.n_grains), "initial_phi": float(params.initial_phi), "seed": int(params.seed),
             "size_sigma": float(params.size_sigma), "skin": float(params.skin),
             "model_version": dem_params.DEM_MODEL_VERSION}
    return content_key(ident, compact=False)


def initial_state_path(params, folder: str | os.PathLike) -> Path:
    """The file of the initial state of ``params`` in a folder of initial states (``<cache>/initial``)."""
    return Path(folder) / f"{initial_state_key(params)}.npz"


# ---------------------------------------------------------------------- layout
def _repo_root() -> Path | None:
    here = Path(__file__).resolve()
    if here.parent.parent.name == "src":
        root = here.parents[2]
        if (root / "pyproject.toml").is_file():
            return root
    return None


def default_cache_dir() -> Path:
    """``$QUADRONS_CACHE``, else ``<repo>/data/cache`` from a source checkout, else ``./data/cache``."""
    env = os.environ.get("QUADRONS_CACHE")
    if env:
        return Path(env).expanduser()
    root = _repo_root()
    return (root if root is not None else Path.cwd()) / "data" / "cache"


@dataclass(frozen=True, init=False)
class Cache:
    """One cache folder and where it keeps each entry (the module docstring's layout).

    Parameters
    ----------
    root : path or Cache, optional
        The cache folder; default :func:`default_cache_dir`. ``~`` is expanded. Nothing is created until written.

    Examples
    --------
    >>> from quadrons.dem.params import ProtocolParams
    >>> c = Cache("/tmp/c")
    >>> c.packing(ProtocolParams(n_grains=100, mu=0.1, initial_phi=0.8)).parent.as_posix()
    '/tmp/c/packings'
    """

    root: Path

    def __init__(self, root: str | os.PathLike | Cache | None = None) -> None:
        if isinstance(root, Cache):
            root = root.root
        object.__setattr__(self, "root", Path(root).expanduser() if root is not None else default_cache_dir())

    @property
    def packings(self) -> Path:
        """The folder of cached packings."""
        return self.root / "packings"

    @property
    def checkpoints(self) -> Path:
        """The folder of running runs' checkpoints."""
        return self.root / "checkpoints"

    @property
    def initial(self) -> Path:
        """The folder of grown initial states."""
        return self.root / "initial"

    @property
    def fcm(self) -> Path:
        """The folder of free-cell ensembles."""
        return self.root / "fcm"

    def packing(self, params) -> Path:
        """Where the packing of ``params`` (a ProtocolParams, or its :func:`cache_key`) is, or would be, kept.

        Parameters
        ----------
        params : ProtocolParams or str
            The run, or its key (used as given).

        Returns
        -------
        Path
            ``<cache>/packings/<key>.npz``.
        """
        return self.packings / f"{_key(params)}.npz"

    def checkpoint(self, params) -> Path:
        """Where the run of ``params`` (a ProtocolParams, or its :func:`cache_key`) keeps its checkpoint.

        Parameters
        ----------
        params : ProtocolParams or str
            The run, or its key (used as given).

        Returns
        -------
        Path
            ``<cache>/checkpoints/<key>.ckpt``.
        """
        return self.checkpoints / f"{_key(params)}.ckpt"

    def initial_state(self, params) -> Path:
        """Where the initial state of ``params`` is kept (shared by the runs that differ only in friction).

        Parameters
        ----------
        params : ProtocolParams
            The run.

        Returns
        -------
        Path
            ``<cache>/initial/<key>.npz``, key :func:`initial_state_key`.
        """
        return initial_state_path(params, self.initial)

    def free_cells(self, order: int, n_cells: int, seed: int = 0, **kwargs: Any) -> Path:
        """Where the free cells of these arguments (those of :func:`cached_free_cells`) are kept.

        Parameters
        ----------
        order : int
            Cell order e (>= 3).
        n_cells : int
            Accepted cells (>= 1).
        seed : int
            Seed of the ensemble (>= 0).
        **kwargs
            ``sigma``, ``median``, ``angles``, ``solved`` (part of the key); ``vertex``, ``max_attempts``,
            ``progress`` are accepted and ignored. Any other name is a ValueError.

        Returns
        -------
        Path
            ``<cache>/fcm/<key>.npz``, key :func:`fcm_cache_key`.
        """
        params, _ = _split_fcm_kwargs(order, n_cells, seed, kwargs)
        return self.fcm / f"{fcm_cache_key(params)}.npz"

    def shown(self, path: str | os.PathLike) -> str:
        """``path`` relative to the cache folder where it lies in it (``packings/<key>.npz``), else whole: how
        messages name an entry.

        Parameters
        ----------
        path : path-like
            A file, compared with the cache folder as given (not resolved).

        Returns
        -------
        str
            The relative path in POSIX form, or ``str(path)``.
        """
        try:
            return Path(path).relative_to(self.root).as_posix()
        except ValueError:
            return str(path)


def _key(params) -> str:
    return params if isinstance(params, str) else cache_key(params)


# ---------------------------------------------------------------------- packings
class DamagedEntry(ValueError):
    """A cache entry that cannot be used: unreadable, or not the run its key names. ``str()`` is the reason."""


def _mismatch(meta: dict, params) -> str | None:
    """None if the metadata ``meta`` of a cached packing names the run of ``params`` (its stored parameters and
    model version give the key of ``params``: :func:`cache_key` recomputed from them); else what differs."""
    stored, version = meta.get("params"), meta.get("model_version")
    if not meta:
        return "it has no metadata (its parameters and model version are unknown)"
    if not isinstance(stored, dict) or not stored:
        return "its metadata has no parameters"
    if version is None:
        return "its metadata has no model version"
    try:
        stored_params = ProtocolParams(**stored)
    except (TypeError, ValueError):
        stored_params = None
    if stored_params is not None and cache_key(stored_params, str(version)) == cache_key(params):
        return None
    wanted = canonical_params(params)
    have = canonical_params(stored_params) if stored_params is not None else stored
    names = [k for k in sorted(set(have) | set(wanted)) if have.get(k, "?") != wanted.get(k, "?")]
    parts = []
    if names:
        show = lambda d: ", ".join(f"{k}={d[k]!r}" if k in d else f"no {k}" for k in names)  # noqa: E731
        parts.append(f"it holds {show(have)}, not {show(wanted)}")
    if str(version) != str(dem_params.DEM_MODEL_VERSION):
        parts.append(f"{'its' if not parts else 'and'} model version is {version!r}, not {dem_params.DEM_MODEL_VERSION!r}")
    return " ".join(parts) or "its parameters do not give its key"


def check_cached_packing(path: str | os.PathLike, params) -> Packing:
    """The packing cached at ``path`` if it is the run of ``params``; else :class:`DamagedEntry` with the reason.

    Checked: the file is a readable ``.npz`` with the arrays of a packing (:meth:`Packing.load`, every member read,
    so a truncated or altered file fails its checksum), and its ``metadata`` holds the parameters and model version
    that give the cache key of ``params`` (a packing filed under another key, or one without metadata, is refused).
    Reads the file once; computes nothing else (no tessellation). A user's own packing without metadata is read
    by :meth:`Packing.load` as always: only the cache is strict.

    Parameters
    ----------
    path : path-like
        The cached file.
    params : ProtocolParams
        The run it is filed for.

    Returns
    -------
    Packing
        The packing read.

    Raises
    ------
    DamagedEntry
        Unreadable, empty, not an ``.npz`` archive, not a valid packing, or not the run of ``params``; ``str()`` is
        the reason.
    """
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(4)
    except OSError as exc:
        raise DamagedEntry(f"unreadable ({exc.strerror or exc})") from None
    if not head:
        raise DamagedEntry("empty")
    if not head.startswith(b"PK"):
        raise DamagedEntry("not an .npz archive (foreign or random bytes)")
    try:
        packing = Packing.load(path)
    except ValueError as exc:
        where = f"packing file {str(path)!r}"
        msg = str(exc)
        reason = msg[len(where):].strip(" :") if msg.startswith(where) else msg
        raise DamagedEntry(reason[3:] if reason.startswith("is ") else reason) from None
    problem = _mismatch(packing.metadata or {}, params)
    if problem is not None:
        raise DamagedEntry(problem)
    return packing


# ---------------------------------------------------------------------- free cells
#: Arrays of a cached :class:`~quadrons.freecell.FreeCells` (all float64, stored bit for bit).
#: What the free-cell cache stores: radii and angles; the areas and residuals are recomputed on reading by the
#: generating kernel (:func:`quadrons.freecell.cell_areas`), bit for bit, which halves the cache.
_FCM_ARRAYS = ("radii", "angles")


def fcm_params(order: int, n_cells: int, seed: int = 0, sigma: float | None = None, median: float = 1.0,
               angles: str = "simplex", solved: str = "consecutive") -> dict[str, Any]:
    """The canonical parameters naming one free-cell ensemble (the arguments of
    :func:`quadrons.freecell.free_cells` that change its cells), checked and cast to their types.

    ``vertex`` is not among them (both vertex choices' areas are stored; it only selects
    :attr:`~quadrons.freecell.FreeCells.v`), nor are ``max_attempts`` and ``progress`` (they change whether a
    request succeeds, not the cells it gives).

    Parameters
    ----------
    order : int
        Cell order e (>= 3).
    n_cells : int
        Accepted cells (>= 1).
    seed : int
        Seed of the ensemble (>= 0).
    sigma : float, optional
        Width of the log-normal diameters (>= 0); default :data:`quadrons.sizes.DEFAULT_SIGMA`.
    median : float
        Median diameter (> 0; length units, D0 = 1).
    angles : {"simplex", "uniform"}
        How the free turning angles are drawn.
    solved : {"consecutive", "spread"}
        Which three angles Newton solves.

    Returns
    -------
    dict
        order, n_cells, seed (int), sigma, median (float), angles, solved (str).

    Raises
    ------
    ValueError
        A value :func:`~quadrons.freecell.free_cells` would refuse (one line naming it).
    """
    from .freecell import ANGLE_SCHEMES, SOLVED_SCHEMES
    from .sizes import DEFAULT_SIGMA

    sigma = DEFAULT_SIGMA if sigma is None else sigma
    out = {
        "order": check_int("order (the cell order e)", order, 3),
        "n_cells": check_int("n_cells", n_cells, 1),
        "seed": check_int("seed", seed, 0),
    }
    for name, value, positive in (("sigma", sigma, False), ("median", median, True)):
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a number; got {value!r}") from None
        if isinstance(value, bool) or not math.isfinite(x) or x < 0 or (positive and x == 0):
            raise ValueError(f"{name} must be finite and {'> 0' if positive else '>= 0'}; got {value!r}")
        out[name] = x
    for name, value, allowed in (("angles", angles, ANGLE_SCHEMES), ("solved", solved, SOLVED_SCHEMES)):
        if value not in allowed:
            raise ValueError(f"{name} must be one of {', '.join(allowed)}; got {value!r}")
        out[name] = str(value)
    return out


def fcm_cache_key(params: dict[str, Any], model_version: str | None = None) -> str:
    """SHA-256 hex digest naming one free-cell ensemble: :func:`fcm_params` + the FCM model version
    (default :data:`quadrons.freecell.FCM_MODEL_VERSION`).

    Parameters
    ----------
    params : dict
        Keyword arguments of :func:`fcm_params` (``order``, ``n_cells``, and any of ``seed``, ``sigma``,
        ``median``, ``angles``, ``solved``); checked and made canonical again.
    model_version : str, optional
        Default :data:`quadrons.freecell.FCM_MODEL_VERSION`.

    Returns
    -------
    str
        64 hexadecimal digits.
    """
    if model_version is None:
        from .freecell import FCM_MODEL_VERSION as model_version
    return content_key({"model_version": str(model_version), "params": fcm_params(**params)})


def _split_fcm_kwargs(order, n_cells, seed, kwargs) -> tuple[dict[str, Any], dict[str, Any]]:
    extra = dict(kwargs)
    unknown = set(extra) - {"sigma", "median", "angles", "solved", "vertex", "max_attempts", "progress"}
    if unknown:
        raise ValueError(f"unknown free-cell parameter(s): {', '.join(sorted(unknown))}")
    key_args = {k: extra.pop(k) for k in ("sigma", "median", "angles", "solved") if k in extra}
    return fcm_params(order, n_cells, seed, **key_args), extra


def _save_free_cells(fc, params: dict[str, Any], path: Path) -> None:
    from .freecell import FCM_MODEL_VERSION
    meta = {"model_version": FCM_MODEL_VERSION, "params": params, "order": int(fc.order),
            "n_attempts": int(fc.n_attempts), "rejected": {k: int(v) for k, v in fc.rejected.items()},
            "mean_grain_area": float(fc.mean_grain_area)}
    arrays = {name: np.ascontiguousarray(getattr(fc, name), dtype=np.float64) for name in _FCM_ARRAYS}
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path, "wb") as fh:
        np.savez(fh, metadata=np.array(json.dumps(meta, sort_keys=True, allow_nan=False)), **arrays)


def _load_free_cells(path: Path, params: dict[str, Any], vertex: str):
    """The cached FreeCells at ``path`` with ``vertex`` selected, or None if absent or unreadable."""
    from .freecell import FCM_MODEL_VERSION, FreeCells

    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["metadata"][()]))
            arrays = {name: np.array(data[name]) for name in _FCM_ARRAYS}
        if meta.get("model_version") != FCM_MODEL_VERSION or meta.get("params") != params:
            raise ValueError("its parameters or model version do not match its key")
        n, e = arrays["radii"].shape
        if e != params["order"] or n != params["n_cells"]:
            raise ValueError(f"it holds {n} cells of order {e}")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        warnings.warn(f"ignoring unreadable free-cell cache entry {path.name} ({exc}); recomputing",
                      RuntimeWarning, stacklevel=3)
        return None
    from .freecell import cell_areas

    arrays["area_centre"], arrays["area_centroid"], arrays["closure_residual"] = cell_areas(
        arrays["radii"], arrays["angles"])
    for a in arrays.values():
        a.setflags(write=False)
    return FreeCells(order=int(meta["order"]), n_attempts=int(meta["n_attempts"]),
                     rejected={k: int(v) for k, v in meta["rejected"].items()}, vertex=vertex,
                     mean_grain_area=float(meta["mean_grain_area"]), parameters={**params, "vertex": vertex},
                     **arrays)


def cached_free_cells(order: int, n_cells: int, seed: int = 0, cache_dir: str | os.PathLike | None = None,
                      **kwargs: Any):
    """:func:`quadrons.freecell.free_cells` through the content-addressed cache.

    The ensemble is stored as ``<cache>/fcm/<key>.npz`` (:meth:`Cache.free_cells`; ``key`` from :func:`fcm_params` and
    :data:`~quadrons.freecell.FCM_MODEL_VERSION`), written atomically: the arrays ``radii`` and ``angles``
    (float64) and ``metadata`` (a JSON string: model version, parameters, attempts, rejections by reason, the mean
    grain area). Reading recomputes ``area_centre``, ``area_centroid`` and ``closure_residual`` with the kernel that
    made them (:func:`quadrons.freecell.cell_areas`), bit for bit, so the cache holds half the bytes. A second call
    with the same parameters reads the file; one with another ``vertex`` reads the same file (both vertices' areas
    are recomputed). An unreadable entry is recomputed, with a warning.

    Parameters
    ----------
    order : int
        Cell order e (>= 3), as in :func:`~quadrons.freecell.free_cells`.
    n_cells : int
        Accepted cells wanted (>= 1).
    seed : int
        Seed of ``numpy.random.default_rng`` (>= 0).
    cache_dir : path, optional
        Cache folder (default :func:`default_cache_dir`).
    **kwargs
        The other arguments of :func:`~quadrons.freecell.free_cells`: ``sigma``, ``median``, ``angles``,
        ``solved`` (part of the key), ``vertex``, ``max_attempts``, ``progress`` (not part of it).

    Returns
    -------
    quadrons.freecell.FreeCells
        Equal, array for array, to what ``free_cells(order, n_cells, seed, **kwargs)`` returns.
    """
    from . import freecell

    params, extra = _split_fcm_kwargs(order, n_cells, seed, kwargs)
    vertex = extra.pop("vertex", "centre")
    if vertex not in freecell.VERTICES:
        raise ValueError(f"vertex must be one of {', '.join(freecell.VERTICES)}; got {vertex!r}")
    path = Cache(cache_dir).fcm / f"{fcm_cache_key(params)}.npz"
    cached = _load_free_cells(path, params, vertex)
    if cached is not None:
        return cached
    fc = freecell.free_cells(vertex=vertex, **params, **extra)
    _save_free_cells(fc, params, path)
    return fc
