"""The packing protocol of the paper's Section III (stub being implemented; API fixed)."""

from __future__ import annotations

from dataclasses import dataclass, asdict
from pathlib import Path

#: Bumped whenever a change of the engine or protocol changes the packings it makes (part of the cache key).
DEM_MODEL_VERSION = "dem-1"

#: Named initial states of the paper: loose, intermediate and dense.
INITIAL_STATES = {"LIS": 0.76, "IIS": 0.82, "DIS": 0.84}


@dataclass(frozen=True)
class ProtocolParams:
    """Every parameter of one assembly. Units: D0 = 1 (median diameter), kn = 1, disc mass = D^2."""

    n_grains: int
    mu: float
    initial_phi: float
    seed: int = 0
    size_sigma: float = 0.2
    sigma_c: float = 1e-5          # target isotropic stress / kn
    kt_ratio: float = 0.25         # ks / kn
    tol_position: float = 1e-9     # max per-step non-affine displacement / mean diameter
    tol_force: float = 1e-6        # max per-step contact-force change / mean contact force
    tol_stress: float = 1e-3       # |sigma_aa / sigma_c - 1| for both axes
    max_steps: int = 20_000_000

    def to_dict(self) -> dict:
        return asdict(self)


def run_protocol(params: ProtocolParams, checkpoint: str | Path | None = None, progress: bool = True):
    """Make one assembly: initial state at ``initial_phi``, then compression to ``sigma_c`` until static.

    Returns a :class:`quadrons.packing.Packing`. With ``checkpoint`` set, the full state is written there
    atomically every so many steps and a run finding a checkpoint resumes from it bit-identically.
    """
    raise NotImplementedError
