"""Where each run of an ensemble stands in the cache: done, checkpointed (with its step and convergence figures),
damaged, or not started (:func:`status`; ``quadrons status`` prints it). Reads the cache; computes nothing, moves
nothing.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any, Iterable

from .assemblies import assembly_label
from .cache import Cache, DamagedEntry, check_cached_packing

__all__ = ["RunStatus", "status"]


@dataclasses.dataclass(frozen=True)
class RunStatus:
    """Where one assembly of an ensemble stands in the cache (:func:`status`).

    Attributes
    ----------
    params : ProtocolParams
    state : str
        ``"done"`` (its packing is cached), ``"checkpointed"`` (a run has started and left a checkpoint: it runs
        now, or resumes from there next time), ``"damaged"`` (its cached packing, or its checkpoint, cannot be
        used: unreadable, or another run's; ``problem`` says why; the next ensemble moves it aside and recomputes)
        or ``"not started"``.
    steps : int or None
        Steps run (at the last checkpoint, for a checkpointed run).
    wall_s, cpu_s : float or None
        Wall-clock and CPU seconds so far (summed over resumes; see
        :func:`quadrons.dem.protocol.run_protocol`).
    converged : bool or None
        For a finished run: whether it met the tolerances (else it stopped at ``max_steps``).
    convergence : dict or None
        The last window's ``position_fluctuation``, ``force_fluctuation``, ``stress_error`` (the three figures
        the protocol compares with ``tol_position``, ``tol_force``, ``tol_stress``).
    updated : float or None
        When the packing or checkpoint was written (seconds since the epoch).
    problem : str or None
        For a damaged entry: which file (``packing`` or ``checkpoint``) and what is wrong with it.
    path : pathlib.Path or None
        The packing or checkpoint file reported on (None when not started).
    initial : dict or None
        The initial state's check and record (:func:`quadrons.dem.protocol.initial_summary`: ``initial_min_gap``
        in D0, ``initial_contact_pressure``, ``initial_sweeps``, ``initial_pressure_z``), from the packing, the
        checkpoint, or, for a run not started, the cached initial state when there is one; None if unknown.
    """

    params: Any
    state: str
    steps: int | None = None
    wall_s: float | None = None
    cpu_s: float | None = None
    converged: bool | None = None
    convergence: dict | None = None
    updated: float | None = None
    problem: str | None = None
    path: Path | None = None
    initial: dict | None = None

    @property
    def label(self) -> str:
        """``"LIS-mu0.01-s0"``: initial state, friction and seed."""
        return assembly_label(self.params.initial_phi, self.params.mu, self.params.seed)

    def ratios(self) -> dict[str, float]:
        """Each convergence figure over its tolerance (all below 1: converged); empty without figures."""
        c = self.convergence or {}
        p = self.params
        out = {}
        for name, tol in (("position_fluctuation", p.tol_position), ("force_fluctuation", p.tol_force),
                          ("stress_error", p.tol_stress)):
            if isinstance(c.get(name), (int, float)):
                out[name] = float(c[name]) / float(tol)
        return out


def status(specs: Iterable[Any], cache_dir: str | os.PathLike | None = None) -> list[RunStatus]:
    """Where each run of ``specs`` stands: done, checkpointed (with its step and convergence figures), damaged, or
    not started. Reads the cache; computes nothing, moves nothing.

    What is reported as done is checked: the packing is opened as :func:`quadrons.ensemble.run` would use it
    (:func:`check_cached_packing`: a readable ``.npz`` with a packing's arrays, every member's checksum, and metadata
    whose parameters and model version give its key; no tessellation). A checkpoint is read whole and checked
    against the run's parameters likewise (:func:`quadrons.dem.protocol.usable_checkpoint` would accept it). An
    entry that fails is ``"damaged"``, with the reason in ``problem``.

    Parameters
    ----------
    specs : iterable of ProtocolParams
    cache_dir : path, optional
        The cache (default :func:`~quadrons.cache.default_cache_dir`).

    Returns
    -------
    list of RunStatus
        In the order of ``specs``.
    """
    from .dem.protocol import ProtocolParams, initial_summary, read_checkpoint, read_initial_state

    cache = Cache(cache_dir)

    def cached_initial(spec):
        path = cache.initial_state(spec)
        if not path.is_file():
            return None
        try:
            return initial_summary({"initial_state": read_initial_state(path)[3]})
        except ValueError:  # damaged: the next run moves it aside and grows the state again
            return None

    out = []
    for spec in specs:
        if not isinstance(spec, ProtocolParams):
            raise TypeError(f"specs must be ProtocolParams; got {type(spec).__name__}")
        done, ckpt = cache.packing(spec), cache.checkpoint(spec)
        if done.is_file():
            updated = done.stat().st_mtime
            try:
                meta = check_cached_packing(done, spec).metadata
            except DamagedEntry as exc:
                out.append(RunStatus(spec, "damaged", updated=updated, problem=f"packing: {exc}", path=done))
                continue
            out.append(RunStatus(spec, "done", steps=meta.get("steps"), wall_s=meta.get("wall_s"),
                                 cpu_s=meta.get("cpu_s"), converged=meta.get("converged"),
                                 convergence=meta.get("convergence"), updated=updated, path=done,
                                 initial=initial_summary(meta)))
        elif ckpt.is_file():
            updated = ckpt.stat().st_mtime
            try:
                sim, meta = read_checkpoint(ckpt, spec)
            except ValueError as exc:
                reason = str(exc)
                reason = reason[3:] if reason.startswith("is ") else reason
                out.append(RunStatus(spec, "damaged", updated=updated, problem=f"checkpoint: {reason}", path=ckpt))
                continue
            out.append(RunStatus(spec, "checkpointed", steps=int(sim.step), wall_s=meta.get("wall_s"),
                                 cpu_s=meta.get("cpu_s"), convergence=meta.get("convergence"),
                                 updated=updated, path=ckpt, initial=initial_summary(meta)))
        else:
            out.append(RunStatus(spec, "not started", initial=cached_initial(spec)))
    return out
