"""Per-system structure: one record per assembly with what the structure figures and statistics need.

The results chapters (notebooks 02-04) look at the same few things of every assembly: its bulk numbers (z̄, φ, φ′,
η_r, ē, v̄, from :meth:`quadrons.tessellation.Tessellation.summary`) and a handful of per-quadron and per-cell
arrays. :func:`structure_of` tessellates one packing and keeps exactly those in a :class:`SystemStructure`;
:func:`structures` does it for a list of runs, through the ensemble's cache. :func:`pool_seeds` merges the
realisations (seeds) of one assembly into one record, and :func:`pooled` concatenates one array over several records
with globally distinct cell ids (the bootstrap units).

The record format that :mod:`quadrons.figures` reads (a :class:`SystemStructure`, or any mapping with the same names):

================  ==================  ==================================================================================
name              type                meaning
================  ==================  ==================================================================================
mu                float               friction coefficient
initial_phi       float               packing fraction of the initial state (0.76 LIS, 0.82 IIS, 0.84 DIS)
initial_state     str                 its name (derived from ``initial_phi``; a mapping may give it instead)
seed              int                 realisation (-1 after :func:`pool_seeds`)
n_grains          int                 discs N (all, rattlers included)
summary           dict                :meth:`Tessellation.summary` (z_mean, phi, phi_prime, rattler_fraction, e_mean,
                                      e_mean_euler, v_mean, v_mean_nonrattler, ...); a mapping may give the keys at
                                      top level instead
v                 ndarray (Q,)        :math:`v = V_q/\\bar V_g`, :math:`\\bar V_g` the mean disc area of **all** N
                                      grains (DESIGN.md ``v_mean``); dimensionless
u                 ndarray (Q,)        :math:`u = V_q/\\bar V_q = v/\\bar v`; dimensionless, mean 1
cell_order        ndarray (Q,) int    order e of each quadron's cell
cell              ndarray (Q,) int    cell id of each quadron (row of ``order``): the bootstrap unit
order             ndarray (F,) int    order e of each cell
aspect_ratio      ndarray (F,)        aspect ratio of each cell (>= 1; nan for a degenerate cell)
================  ==================  ==================================================================================

Only quadrons and cells of non-wrapping cells (:attr:`Tessellation.valid`) are kept: a cell that winds around the
torus has no centroid. A jammed packing has none (``summary["n_wrapping_cells"]`` says), so then the arrays hold every
quadron and every cell, ``len(v) == summary["n_quadrons"]`` and the decomposition
:math:`P(v) = \\bar e^{-1}\\sum_e e\\,Q(e)P(v\\mid e)` holds exactly on them.

Analysis side plus orchestration: imports the tessellation and, in :func:`structures` only, the ensemble.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .assemblies import state_name
from .packing import Packing

__all__ = ["SystemStructure", "assembly_params", "structure_of", "structures", "pool_seeds", "pooled", "records",
           "system_list", "record_value", "record_scalar", "record_array", "record_state", "record_mu"]


@dataclass(frozen=True, eq=False)
class SystemStructure:
    """The structure of one assembly (or of the pooled seeds of one): bulk numbers and per-quadron/per-cell arrays.

    Attributes
    ----------
    mu : float
        Friction coefficient.
    initial_phi : float
        Packing fraction of the initial state.
    seed : int
        Realisation; -1 for a record pooled over seeds (:func:`pool_seeds`).
    n_grains : int
        Discs N (all; the total over seeds for a pooled record).
    summary : dict
        :meth:`quadrons.tessellation.Tessellation.summary` of the packing (for a pooled record: the mean over the
        seeds of every numeric entry).
    v : ndarray, shape (Q,)
        :math:`V_q/\\bar V_g`, :math:`\\bar V_g` = mean disc area of all grains. Dimensionless.
    u : ndarray, shape (Q,)
        :math:`V_q/\\bar V_q` (mean 1 over the system's quadrons). Dimensionless.
    cell_order : ndarray of int, shape (Q,)
        Order of each quadron's cell.
    cell : ndarray of int, shape (Q,)
        Cell id of each quadron, in ``0 .. F - 1`` (a row of ``order`` and ``aspect_ratio``).
    order : ndarray of int, shape (F,)
        Order of each cell.
    aspect_ratio : ndarray, shape (F,)
        Aspect ratio of each cell (the ellipse of the same second area moments; nan when degenerate).
    n_seeds : int
        Realisations behind the record (1 unless pooled).
    """

    mu: float
    initial_phi: float
    seed: int
    n_grains: int
    summary: dict = field(repr=False)
    v: np.ndarray = field(repr=False)
    u: np.ndarray = field(repr=False)
    cell_order: np.ndarray = field(repr=False)
    cell: np.ndarray = field(repr=False)
    order: np.ndarray = field(repr=False)
    aspect_ratio: np.ndarray = field(repr=False)
    n_seeds: int = 1

    def __post_init__(self) -> None:
        q = self.v.shape
        for name in ("u", "cell_order", "cell"):
            if getattr(self, name).shape != q:
                raise ValueError(f"{name} must have the shape of v, {q}; got {getattr(self, name).shape}")
        if self.aspect_ratio.shape != self.order.shape:
            raise ValueError(f"aspect_ratio must have the shape of order, {self.order.shape}; "
                             f"got {self.aspect_ratio.shape}")
        if self.cell.size and (self.cell.min() < 0 or self.cell.max() >= self.order.size):
            raise ValueError(f"cell ids must lie in 0..{self.order.size - 1}")
        for name in ("v", "u", "cell_order", "cell", "order", "aspect_ratio"):
            arr = np.array(getattr(self, name))  # an own, read-only copy
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def initial_state(self) -> str:
        """``"LIS"``, ``"IIS"``, ``"DIS"`` (or ``"phi0=0.800"`` for another initial packing fraction)."""
        return state_name(self.initial_phi)

    @property
    def label(self) -> str:
        """``"LIS, μ = 0.01"`` (with the seed when there are several)."""
        base = f"{self.initial_state}, μ = {self.mu:g}"
        return base if self.seed in (0, -1) else f"{base}, seed {self.seed}"

    @property
    def n_quadrons(self) -> int:
        return int(self.v.size)

    @property
    def n_cells(self) -> int:
        return int(self.order.size)

    def __getitem__(self, key: str) -> Any:
        """``s["z_mean"]``: an attribute, else a summary entry (so a record reads like a flat mapping)."""
        if key in self.__dataclass_fields__ or key in ("initial_state", "label"):
            return getattr(self, key)
        return self.summary[key]

    def record(self) -> dict[str, Any]:
        """The scalars as one flat dict (a table row): mu, initial_phi, initial_state, seed, n_grains, n_seeds and
        every summary entry."""
        row = {"initial_state": self.initial_state, "mu": self.mu, "initial_phi": self.initial_phi,
               "seed": self.seed, "n_grains": self.n_grains, "n_seeds": self.n_seeds}
        row.update({k: v for k, v in self.summary.items() if k not in row})
        return row


def assembly_params(packing: Packing, params: Any = None) -> tuple[float, float, int]:
    """Which assembly ``packing`` is: its friction coefficient, initial packing fraction and seed.

    Parameters
    ----------
    packing : Packing
    params : ProtocolParams or any object with ``mu``, ``initial_phi`` and ``seed``, optional
        Given, it names the assembly; default ``packing.metadata["params"]`` (our cached runs carry them; a
        missing seed reads 0).

    Returns
    -------
    (mu, initial_phi, seed) : (float, float, int)

    Raises
    ------
    ValueError
        ``params`` lacks one of the three, or neither it nor the metadata names the assembly.
    """
    if params is not None:
        try:
            return float(params.mu), float(params.initial_phi), int(params.seed)
        except AttributeError:
            raise ValueError("params must have mu, initial_phi and seed (a ProtocolParams)") from None
    meta = packing.metadata.get("params") if isinstance(packing.metadata, dict) else None
    if not isinstance(meta, Mapping) or not {"mu", "initial_phi"} <= set(meta):
        raise ValueError("the packing's metadata has no protocol parameters (mu, initial_phi): pass params")
    return float(meta["mu"]), float(meta["initial_phi"]), int(meta.get("seed", 0))


def structure_of(packing: Packing, params: Any = None, tessellation: Any = None) -> SystemStructure:
    """Tessellate one packing and keep what the structure analysis needs.

    Parameters
    ----------
    packing : Packing
        A static packing (its force-carrying contact list is used when it has one).
    params : ProtocolParams, optional
        Its protocol parameters (mu, initial_phi, seed); default ``packing.metadata["params"]`` (our cached runs
        carry them).
    tessellation : Tessellation, optional
        A precomputed :func:`quadrons.tessellation.tessellate` of ``packing``.

    Returns
    -------
    SystemStructure
        Arrays restricted to the quadrons and cells of non-wrapping cells (all of them for a jammed packing); cell ids
        renumbered to index the kept cells.

    Raises
    ------
    ValueError
        No protocol parameters, or a packing that cannot be tessellated (no contacts, no force-carrying network).
    """
    from .tessellation import tessellate

    mu, initial_phi, seed = assembly_params(packing, params)
    tess = tessellate(packing) if tessellation is None else tessellation
    keep_cell = ~np.asarray(tess.wraps)
    new_id = np.cumsum(keep_cell) - 1
    valid = keep_cell[tess.cell]
    area = np.asarray(tess.area)[valid]
    mean_area = area.mean() if area.size else math.nan
    return SystemStructure(
        mu=mu,
        initial_phi=initial_phi,
        seed=seed,
        n_grains=int(packing.n_grains),
        summary=dict(tess.summary()),
        v=area / tess.mean_grain_area,
        u=area / mean_area if mean_area > 0 else np.full(area.shape, math.nan),
        cell_order=np.asarray(tess.cell_order)[valid],
        cell=new_id[np.asarray(tess.cell)[valid]],
        order=np.asarray(tess.order)[keep_cell],
        aspect_ratio=np.asarray(tess.aspect_ratio)[keep_cell],
    )


def structures(specs: Sequence[Any], progress: bool = False, cache_dir: Any = None,
               executor: Any = None) -> list[SystemStructure]:
    """Structures of a list of runs: packings from the ensemble's cache (computed if missing), tessellated.

    Parameters
    ----------
    specs : sequence of ProtocolParams
        The runs, e.g. ``get_preset(name).specs(...)``.
    progress : bool
        A progress bar over runs that must be computed.
    cache_dir : path, optional
        The packing cache (default :func:`quadrons.cache.default_cache_dir`).
    executor : concurrent.futures.Executor, optional
        Where missing runs are computed (see :func:`quadrons.ensemble.run`).

    Returns
    -------
    list of SystemStructure
        In the order of ``specs``.
    """
    from . import ensemble

    specs = list(specs)
    packings = ensemble.run(specs, executor=executor, cache_dir=cache_dir, progress=progress)
    return [structure_of(p, s) for p, s in zip(packings, specs)]


def pooled(systems: Sequence[Any], name: str) -> tuple[np.ndarray, np.ndarray]:
    """One per-quadron array of several records, concatenated, with cell ids made distinct across records.

    Parameters
    ----------
    systems : sequence of SystemStructure
    name : str
        ``"v"``, ``"u"`` or ``"cell_order"`` (any per-quadron array).

    Returns
    -------
    values : ndarray, shape (sum Q,)
    groups : ndarray of int, shape (sum Q,)
        Cell id of each value, offset so that no two records share one (the bootstrap clusters).
    """
    systems = list(systems)
    if not systems:
        raise ValueError("systems is empty: nothing to pool")
    values, groups, offset = [], [], 0
    for s in systems:
        values.append(np.asarray(getattr(s, name)))
        groups.append(np.asarray(s.cell) + offset)
        offset += s.n_cells
    return np.concatenate(values), np.concatenate(groups)


def pool_seeds(systems: Sequence[SystemStructure]) -> list[SystemStructure]:
    """Merge the records of one assembly (same initial state and mu, different seeds) into one.

    The arrays are concatenated (cell ids offset; each seed's ``u`` keeps its own normalisation), ``summary`` holds
    the mean over the seeds of every numeric entry, ``n_grains`` the total, ``seed`` is -1 and ``n_seeds`` counts the
    seeds. A group of one record is returned as it is.

    Parameters
    ----------
    systems : sequence of SystemStructure

    Returns
    -------
    list of SystemStructure
        One per (initial_phi, mu), in order of first appearance.
    """
    groups: dict[tuple[float, float], list[SystemStructure]] = {}
    for s in systems:
        groups.setdefault((round(float(s.initial_phi), 9), round(float(s.mu), 12)), []).append(s)
    out = []
    for members in groups.values():
        if len(members) == 1:
            out.append(members[0])
            continue
        v, cell = pooled(members, "v")
        summary = {}
        for key in members[0].summary:
            vals = [m.summary.get(key) for m in members]
            if all(isinstance(x, (int, float, np.number)) and not isinstance(x, bool) for x in vals):
                summary[key] = float(np.mean(vals))
        out.append(SystemStructure(
            mu=members[0].mu, initial_phi=members[0].initial_phi, seed=-1,
            n_grains=int(sum(m.n_grains for m in members)), summary=summary,
            v=v, u=np.concatenate([m.u for m in members]),
            cell_order=np.concatenate([m.cell_order for m in members]), cell=cell,
            order=np.concatenate([m.order for m in members]),
            aspect_ratio=np.concatenate([m.aspect_ratio for m in members]),
            n_seeds=int(sum(m.n_seeds for m in members)),
        ))
    return out


def records(systems: Sequence[SystemStructure]) -> list[dict[str, Any]]:
    """The scalar rows of several records (:meth:`SystemStructure.record`), e.g. for ``pandas.DataFrame``.

    Parameters
    ----------
    systems : sequence of SystemStructure
        Anything with a ``record()`` method (an :class:`~quadrons.digest.AssemblyDigest` too).

    Returns
    -------
    list of dict
        One row per record, in order.
    """
    return [s.record() for s in systems]


# ------------------------------------------------------------------------------------------------ Reading a record
#
# The one way to read a system record: a SystemStructure, an AssemblyDigest (quadrons.digest) or any mapping with the
# names of the table above. A scalar is looked up on the record itself, then in its ``summary``; an array is 1-D.
# ``k``, the record's index in its list, only names the record in the error messages.


def system_list(systems: Any) -> list[Any]:
    """The system records of ``systems`` as a list, refusing a single record and an empty list.

    Parameters
    ----------
    systems : sequence of records or pandas.DataFrame
        System records (:class:`SystemStructure`, :class:`quadrons.digest.AssemblyDigest` or mappings), or a
        DataFrame of scalar rows (one record per row).

    Returns
    -------
    list
        The records in order; a DataFrame gives one dict per row.

    Raises
    ------
    ValueError
        A single record (a mapping, an object with a ``summary``, a string), an object that is not iterable, or no
        record at all.
    """
    if hasattr(systems, "to_dict") and hasattr(systems, "columns"):  # a DataFrame of scalar rows
        return list(systems.to_dict("records"))
    if isinstance(systems, Mapping) or hasattr(systems, "summary") or isinstance(systems, (str, bytes)):
        raise ValueError("systems must be a list of system records, not a single record")
    try:
        out = list(systems)
    except TypeError:
        raise ValueError(f"systems must be a list of system records; got {type(systems).__name__}") from None
    if not out:
        raise ValueError("systems is empty: nothing to plot")
    return out


def record_value(system: Any, key: str, k: int) -> Any:
    """``system.key`` or ``system[key]``, else ``system.summary[key]``; ValueError if absent.

    Parameters
    ----------
    system : SystemStructure, AssemblyDigest or mapping
        One record.
    key : str
        The name, e.g. ``"z_mean"`` (a scalar), ``"v"`` (an array) or ``"initial_state"``. A value of None counts as
        absent. On an object only its dataclass fields and public attributes are read, never ``summary`` itself.
    k : int
        The record's index in its list (for the error message).

    Returns
    -------
    object
        The value as the record holds it (a number, a string, an ndarray, ...).

    Raises
    ------
    ValueError
        Neither the record nor its ``summary`` has ``key``.
    """
    if isinstance(system, Mapping):
        if key in system and system[key] is not None:
            return system[key]
        summary = system.get("summary")
    else:
        if key in getattr(type(system), "__dataclass_fields__", {}) or (
            not key.startswith("_") and key in dir(system) and key != "summary"
        ):
            value = getattr(system, key, None)
            if value is not None:
                return value
        summary = getattr(system, "summary", None)
    if isinstance(summary, Mapping) and summary.get(key) is not None:
        return summary[key]
    raise ValueError(f"system {k} has no {key!r}")


def record_scalar(system: Any, key: str, k: int) -> float:
    """A finite number of a record (:func:`record_value`), e.g. ``z_mean``, ``phi``, ``phi_prime``, ``e_mean``.

    Parameters
    ----------
    system : SystemStructure, AssemblyDigest or mapping
        One record.
    key : str
        The scalar's name.
    k : int
        The record's index in its list (for the error message).

    Returns
    -------
    float

    Raises
    ------
    ValueError
        The record has no ``key``, or its value is not a number or not finite.
    """
    value = record_value(system, key, k)
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"system {k} has a non-numeric {key} = {value!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"system {k} has non-finite {key} = {value!r}")
    return value


def record_array(system: Any, key: str, k: int, integer: bool = False) -> np.ndarray:
    """A 1-D array of a record (:func:`record_value`): ``v``, ``u``, ``cell_order``, ``cell`` (Q,) or ``order``
    (F,) (``aspect_ratio`` (F,) may hold nan: read it with :func:`record_value`).

    Parameters
    ----------
    system : SystemStructure, AssemblyDigest or mapping
        One record.
    key : str
        The array's name.
    k : int
        The record's index in its list (for the error message).
    integer : bool
        An array of integers (``cell_order``, ``cell``, ``order``) instead of finite floats.

    Returns
    -------
    ndarray, shape (n,)
        float64 with every value finite, or int64 when ``integer`` (no copy when already of that type).

    Raises
    ------
    ValueError
        The record has no ``key``, or its value is not 1-D, not integers (``integer``) or not finite.
    """
    arr = np.asarray(record_value(system, key, k))
    if arr.ndim != 1:
        raise ValueError(f"system {k}: {key} must be 1-D; got shape {arr.shape}")
    if integer:
        if arr.size and not np.issubdtype(arr.dtype, np.integer):
            raise ValueError(f"system {k}: {key} must be integers; got {arr.dtype}")
        return arr.astype(np.int64, copy=False)
    arr = arr.astype(float, copy=False)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"system {k}: {key} has non-finite values")
    return arr


def record_state(system: Any, k: int) -> str:
    """The initial state of a record: its ``initial_state``, else the name of its ``initial_phi``
    (:func:`quadrons.assemblies.state_name`: ``"LIS"``, ``"IIS"``, ``"DIS"`` or ``"phi0=0.800"``).

    Parameters
    ----------
    system : SystemStructure, AssemblyDigest or mapping
        One record (an ``initial_state`` of nan, as a DataFrame gives for a missing label, counts as absent).
    k : int
        The record's index in its list (for the error message).

    Returns
    -------
    str

    Raises
    ------
    ValueError
        The record has neither.
    """
    try:
        state = record_value(system, "initial_state", k)
        if not (isinstance(state, float) and math.isnan(state)):
            return str(state)
    except ValueError:
        pass
    try:
        return state_name(record_scalar(system, "initial_phi", k))
    except ValueError:
        raise ValueError(f"system {k} has neither 'initial_state' nor 'initial_phi'") from None


def record_mu(system: Any, k: int) -> float:
    """The friction coefficient ``mu`` of a record (:func:`record_scalar`), checked to be >= 0.

    Parameters
    ----------
    system : SystemStructure, AssemblyDigest or mapping
        One record.
    k : int
        The record's index in its list (for the error message).

    Returns
    -------
    float

    Raises
    ------
    ValueError
        No ``mu``, or a non-finite or negative one.
    """
    mu = record_scalar(system, "mu", k)
    if mu < 0:
        raise ValueError(f"system {k} has negative mu = {mu!r}")
    return mu
