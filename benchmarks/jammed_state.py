"""A near-jammed benchmark state: polydisperse discs at phi ~ 0.84 in a fixed periodic square box.

Only for ``benchmarks/``: the package's own initial states come from ``quadrons.dem.protocol``.
The state is built with numpy + scipy alone so that the benchmark does not depend on the engine it times:

1. ``n`` diameters from ``quadrons.sizes.lognormal_diameters`` (median 1, sigma 0.2), a square box of side
   ``L = sqrt(sum(pi D^2 / 4) / phi)``, uniform random centres (all from one seeded PCG64 generator);
2. FIRE minimisation (Bitzek et al., PRL 97, 170201, 2006) of the frictionless harmonic overlap energy
   ``E = sum_c kn delta_c^2 / 2`` (kn = 1, unit masses; only the minimiser's path depends on the masses),
   stopped when the largest residual force is below ``ftol`` (force units, kn = 1, lengths in D0 = 1) or
   after ``max_iter`` iterations. At phi = 0.84 with sigma = 0.2 a fast quench sits at the frictionless
   jamming point, so the result is a contact network with about 4 contacts per disc and small overlaps.

The state is cached (atomically) as ``benchmarks/out/jammed_N{n}_phi{phi}_seed{seed}.npz``.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from quadrons.sizes import lognormal_diameters

OUT_DIR = Path(__file__).resolve().parent / "out"

__all__ = ["JammedState", "make_jammed_state", "load_or_make", "contact_stats"]


class JammedState:
    """Positions (N, 2) in [0, L)^2, radii (N,), box (2,) and the generation metadata (dict)."""

    def __init__(self, positions: np.ndarray, radii: np.ndarray, box: np.ndarray, metadata: dict):
        self.positions = np.ascontiguousarray(positions, dtype=np.float64)
        self.radii = np.ascontiguousarray(radii, dtype=np.float64)
        self.box = np.ascontiguousarray(box, dtype=np.float64)
        self.metadata = dict(metadata)

    @property
    def n_grains(self) -> int:
        return int(self.radii.size)

    @property
    def phi(self) -> float:
        return float(np.pi * np.sum(self.radii**2) / (self.box[0] * self.box[1]))


def _candidate_pairs(pos: np.ndarray, radii: np.ndarray, L: float, skin: float) -> np.ndarray:
    """Pairs (i < j) whose surface gap is below ``skin`` (minimum image), shape (P, 2) int64."""
    tree = cKDTree(pos, boxsize=L)
    pairs = tree.query_pairs(r=2.0 * radii.max() + skin, output_type="ndarray")
    d = pos[pairs[:, 1]] - pos[pairs[:, 0]]
    d -= L * np.round(d / L)
    dist = np.sqrt(np.einsum("ij,ij->i", d, d))
    keep = dist < radii[pairs[:, 0]] + radii[pairs[:, 1]] + skin
    return pairs[keep]


def _forces(pos: np.ndarray, radii: np.ndarray, L: float, pairs: np.ndarray):
    """Harmonic overlap forces (N, 2), energy and the overlap array of the candidate pairs."""
    i, j = pairs[:, 0], pairs[:, 1]
    d = pos[j] - pos[i]
    d -= L * np.round(d / L)
    dist = np.sqrt(np.einsum("ij,ij->i", d, d))
    overlap = radii[i] + radii[j] - dist
    on = overlap > 0
    fmag = np.where(on, overlap, 0.0) / np.where(dist > 0, dist, 1.0)  # kn = 1; force on j along +d
    fij = d * fmag[:, None]
    n = pos.shape[0]
    f = np.empty_like(pos)
    for k in range(2):
        f[:, k] = np.bincount(j, weights=fij[:, k], minlength=n) - np.bincount(i, weights=fij[:, k], minlength=n)
    energy = 0.5 * float(np.sum(np.where(on, overlap, 0.0) ** 2))
    return f, energy, overlap


def contact_stats(positions: np.ndarray, radii: np.ndarray, box: np.ndarray) -> dict:
    """Contacts (overlap > 0) per disc, mean and max overlap (length units) of a state."""
    L = float(box[0])
    pairs = _candidate_pairs(positions, radii, L, 0.0)
    _, energy, overlap = _forces(positions, radii, L, pairs)
    ov = overlap[overlap > 0]
    return {
        "contacts_per_disc": 2.0 * ov.size / radii.size,
        "mean_overlap": float(ov.mean()) if ov.size else 0.0,
        "max_overlap": float(ov.max()) if ov.size else 0.0,
        "energy_per_disc": energy / radii.size,
    }


def make_jammed_state(
    n: int, phi: float = 0.845, seed: int = 0, sigma: float = 0.2, ftol: float = 1e-5, max_iter: int = 200_000
) -> JammedState:
    """Random discs at packing fraction ``phi`` relaxed by FIRE on the frictionless harmonic overlap energy.

    Parameters
    ----------
    n : int
        Number of discs.
    phi : float
        Packing fraction (disc area / box area), in (0, 0.9).
    seed : int
        Seed of the PCG64 generator that draws sizes and then positions.
    sigma : float
        Log-normal width of the diameters (median 1).
    ftol : float
        Stop when max_i |F_i| < ftol (force units, kn = 1).
    max_iter : int
        Iteration cap of FIRE.
    """
    if int(n) != n or n < 2:
        raise ValueError(f"number of grains must be an integer >= 2; got {n!r}")
    if not 0 < phi < 0.9:
        raise ValueError(f"packing fraction must be in (0, 0.9); got {phi!r}")
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    radii = 0.5 * lognormal_diameters(int(n), sigma=sigma, rng=rng)
    L = float(np.sqrt(np.pi * np.sum(radii**2) / phi))
    pos = rng.uniform(0.0, L, size=(int(n), 2))

    # FIRE with the standard parameters of Bitzek et al. (2006); unit masses.
    dt, dt_max, alpha0, f_inc, f_dec, f_alpha, n_min = 0.05, 0.5, 0.1, 1.1, 0.5, 0.99, 5
    alpha, since_neg = alpha0, 0
    skin = 0.3
    v = np.zeros_like(pos)
    pairs = _candidate_pairs(pos, radii, L, skin)
    ref = pos.copy()
    f, energy, _ = _forces(pos, radii, L, pairs)
    it = 0
    for it in range(1, max_iter + 1):
        # velocity Verlet step
        v += 0.5 * dt * f
        pos += dt * v
        disp = pos - ref
        if np.max(np.einsum("ij,ij->i", disp, disp)) > (0.5 * skin) ** 2:
            pos %= L
            pairs = _candidate_pairs(pos, radii, L, skin)
            ref = pos.copy()
        f, energy, _ = _forces(pos, radii, L, pairs)
        v += 0.5 * dt * f
        fmax = float(np.sqrt(np.max(np.einsum("ij,ij->i", f, f))))
        if fmax < ftol or (it % 100 == 0 and energy / n < 1e-20):
            break
        # FIRE velocity mixing
        power = float(np.sum(f * v))
        if power > 0:
            vnorm = np.sqrt(np.sum(v * v))
            fnorm = np.sqrt(np.sum(f * f))
            v = (1 - alpha) * v + alpha * (vnorm / fnorm) * f
            since_neg += 1
            if since_neg > n_min:
                dt = min(dt * f_inc, dt_max)
                alpha *= f_alpha
        else:
            since_neg = 0
            dt *= f_dec
            alpha = alpha0
            v[:] = 0.0
    pos %= L
    box = np.array([L, L])
    stats = contact_stats(pos, radii, box)
    metadata = {
        "generator": "benchmarks/jammed_state.py FIRE, harmonic kn=1, unit masses",
        "n_grains": int(n),
        "phi": float(np.pi * np.sum(radii**2) / L**2),
        "seed": int(seed),
        "sigma": float(sigma),
        "ftol": float(ftol),
        "fire_iterations": int(it),
        "final_fmax": fmax,
        "wall_s": time.perf_counter() - t0,
        **stats,
    }
    return JammedState(pos, radii, box, metadata)


def _atomic_save_npz(path: Path, **arrays) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def load_or_make(n: int, phi: float = 0.845, seed: int = 0, out_dir: Path = OUT_DIR, verbose: bool = True) -> JammedState:
    """The cached state for (n, phi, seed), generated and cached on first use."""
    path = Path(out_dir) / f"jammed_N{int(n)}_phi{phi:.4f}_seed{int(seed)}.npz"
    if path.exists():
        with np.load(path) as z:
            return JammedState(z["positions"], z["radii"], z["box"], json.loads(str(z["metadata"])))
    if verbose:
        print(f"generating jammed state N={n} phi={phi} seed={seed} (cached in {path}) ...", flush=True)
    state = make_jammed_state(n, phi=phi, seed=seed)
    _atomic_save_npz(
        path, positions=state.positions, radii=state.radii, box=state.box, metadata=np.array(json.dumps(state.metadata))
    )
    if verbose:
        m = state.metadata
        print(
            f"  FIRE {m['fire_iterations']} iterations, {m['wall_s']:.1f} s: z = {m['contacts_per_disc']:.3f}, "
            f"mean overlap {m['mean_overlap']:.2e}, max overlap {m['max_overlap']:.2e}",
            flush=True,
        )
    return state
