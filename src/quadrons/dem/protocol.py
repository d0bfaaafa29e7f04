"""The packing protocol of the paper's Section III ("Numerical experiments"), with every choice it leaves open.

One assembly (:func:`run_protocol`):

1. **Sizes.** N diameters, ln D ~ N(0, sigma^2) (median D0 = 1, sigma = 0.2), seeded PCG64
   (``numpy.random.default_rng(seed)``); radii r = D/2. Disc mass m = D^2, moment of inertia m r^2/2.
2. **Initial state "on the verge of jamming"** at packing fraction phi0: a square periodic box of side
   L = sqrt(sum(pi r^2) / phi0); hard (non-overlapping) discs grown to phi0 by Lubachevsky-Stillinger event-driven
   growth (:func:`quadrons.dem.hard_discs.grow_event_driven`: random centres at phi = 0.4 with their overlaps
   removed, then molecular dynamics of elastic hard discs whose radii grow at the rate ``EVENT_GROWTH_RATE`` until
   they are the drawn radii exactly, then 20 collisions per disc without growth). The rate sets how close to
   jamming the state is: at phi0 = 0.84 its own frictionless jamming density lies just above phi0 (0.8429 and
   0.8438 for two seeds at N = 2000), the paper's "on the verge". The state is then checked
   (:func:`check_initial_state`: the smallest gap of any pair positive, in D0; zero contact force and zero pressure
   under the DEM's contact law; phi equal to phi0 to rounding) and the check is recorded in the metadata
   (``initial_state``: ``min_gap``, ``contact_pressure``, ``max_contact_force``, ``phi``, beside the generator's
   ``events_per_disc``, ``collisions_per_disc``, ``pressure_z``, ...); a state that fails it is an error, never
   used. A phi0 the growth cannot reach (the discs jam first) is one ValueError naming the phi reached. The grains
   are then numbered cell by cell (:func:`quadrons.dem.neighbours.spatial_order`), for memory locality. (Up to
   dem-4 the start was random centres quenched by frictionless FIRE: the same inherent structure whatever phi0,
   and already jammed at 0.84.)
3. **Compression.** All grains get friction mu; the stress servo of :mod:`quadrons.dem.box` drives both periodic
   lengths so that sigma_xx and sigma_yy reach sigma_c = 1e-5 kn. Its largest strain rate is set by the inertial
   number ``inertial_number`` at the target stress, I = edot_max D_mean sqrt(rho / sigma_c) (rho = 4/pi, the mass per
   area), 1e-3 by default (quasi-static); the rate falls linearly to zero as the stress reaches the target.
4. **Damping** (the paper gives none): a normal contact dashpot gamma_n = 0.5 / time (force gamma_n m_eff v_n, as
   LAMMPS' gran/hooke/history; restitution about 0.6-0.8), no tangential dashpot, and a weak global viscous drag
   gamma_g = 0.005 / time on the peculiar velocities and spins. That is about critical damping of the slowest
   mode the target stress sets, 2 sqrt(sigma_c / rho) / D_mean = 0.0055: the soft modes that ring for a long time
   at the low target stress are damped in a few periods, while the compression is not slowed. Measured at N = 400
   and the time step 0.1 then in force, from LIS (steps to the static state, mu = 0.01 / 0.1 / 0.2 / 0.5 / 10):
   gamma_g = 0.005 needs 924k / 440k / 582k / 798k / 259k; FIRE velocity control instead (``fire=True``,
   gamma_g = 0) 572k / 510k / 625k / 628k / 877k and stops the mu = 0.01 compaction early (phi 0.832 against
   0.840); at mu = 10, gamma_g = 0.002 / 0.02 need 419k / 554k and 0.05 (overdamped) does not converge in 3M
   steps. FIRE (:mod:`quadrons.dem.integrate`) stays available as an option.
5. **Time step** dt = 0.2 sqrt(m_min / kn) (m_min the lightest disc). The shortest contact, two of the lightest
   discs (m_eff = m_min / 2), lasts pi sqrt(m_min / (2 kn)) = 2.2 sqrt(m_min / kn), some 11 steps; velocity Verlet's
   two-body stability limit, 2 sqrt(m_min / (2 kn)) = 1.41 sqrt(m_min / kn), is seven times the step. Up to issue 17
   the step was 0.1; 0.2 was adopted after ``benchmarks/protocol_candidates.py`` found it neutral by rule B (the
   default preset, seeds 3-5, which no rule had seen: largest mean |dphi| 0.00052, |dz| 0.0099, no shift beyond
   three standard errors at any mu; 1.82 times fewer steps in all) and by rule C (the full-size check, LIS
   mu = 0.2, seed 0, 19,834 discs: dphi +6e-5, dz -0.0042, 1.185 M steps against 1.694 M). Verlet skin 0.3 D0.
6. **Convergence**, checked every ``check_every`` steps over that window of steps (the paper's criteria, made precise):

   - position fluctuation: the largest per-step non-affine displacement |v_i| dt of any grain over the window,
     divided by the mean diameter, < ``tol_position`` = 1e-9;
   - force fluctuation: over the window, the largest per-step change |F_c(t) - F_c(t - dt)| of any contact-force
     vector, divided by that step's mean contact-force magnitude, < ``tol_force`` = 1e-6 (a contact that forms or
     breaks counts with its whole force);
   - stress: max_a |sigma_aa / sigma_c - 1| < ``tol_stress`` = 1e-3.

   The figures reached, the steps and the wall time are recorded in the packing's metadata.
7. **Candidates for fewer steps** (issue 17; off by default, and then absent from the cache key, so every packing
   made before keeps its key): ``relax_damping`` = alpha > 0 switches on, at the end of the first window whose
   stress is within ``relax_stress`` (1 %) of the target, Cundall's local damping on the grains that carry contacts
   in place of the drag (:mod:`quadrons.dem.integrate`); the step of the switch is recorded
   (``protocol.damping.relax_step``). ``servo_gain_dev`` > 0 drives the stress anisotropy with its own gain, the
   volumetric gain kept (:func:`quadrons.dem.box.servo_strain_rates`). Whether they leave the final state unchanged
   is measured by ``benchmarks/protocol_candidates.py`` before either is adopted.

Checkpoints: with ``checkpoint=PATH`` the whole state (positions, velocities, spins, pair list with tangential springs
and last forces, box, servo and FIRE state, step, and the generator state) is written there atomically every
``checkpoint_every`` windows; a run that finds the file resumes and ends bit-identical to an uninterrupted run. A
checkpoint that cannot be read, or belongs to other parameters or another model version, is moved aside
(``<name>.bad-<time>``) with a one-line warning and the run starts afresh (:func:`usable_checkpoint`); so is a
damaged cached initial state, which is then grown again.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Callable

import numpy as np

from ..atomic import atomic_write
from ..cache import initial_state_path
from ..packing import Packing
from ..quarantine import read_or_set_aside
from ..sizes import lognormal_diameters
from .box import STRESS_XX, STRESS_YY, max_strain_rate
from .hard_discs import EVENT_GROWTH_RATE, grow_event_driven, jamming_density, min_gap
from .integrate import FIRE, PRM
from .interrupts import DeferredSignals, RunInterrupted
from .neighbours import spatial_order
from .params import DEM_MODEL_VERSION, ProtocolParams  # re-exported: the parameters of a run
from .simulation import AREAL_DENSITY, Simulation

__all__ = ["DEM_MODEL_VERSION", "ProtocolParams", "run_protocol", "initial_state", "initial_packing",
           "initial_summary", "INITIAL_SUMMARY", "cached_initial_state", "store_initial_state", "check_initial_state",
           "read_initial_state", "read_checkpoint", "usable_checkpoint", "initial_jamming_density",
           "initial_jamming_path", "JAMMING_SETTINGS", "VERGE_MARGIN",
           "ProtocolError", "InitialStateError"]

# The initial state's growth (module docstring, item 2). Not fields of ProtocolParams (they would change every cache
# key); they are covered by the golden test instead (tests/test_golden.py recomputes a seeded initial state and
# protocol run against tests/golden/<DEM_MODEL_VERSION>.json): changing one changes the packings, so it needs a
# DEM_MODEL_VERSION bump and a new golden entry.
#: Growth rate ds/dt of the hard-disc radii (D0 per unit time at kT = 1): see hard_discs.EVENT_GROWTH_RATE.
INITIAL_GROWTH_RATE = EVENT_GROWTH_RATE
#: Packing fraction of the random start of the growth (its overlaps removed first).
INITIAL_PHI_START = 0.4
#: Collisions per disc without growth at phi0, after the growth.
INITIAL_EQUILIBRATION = 20.0
#: Event budget of the growth, per disc (about 300 are needed from 0.4 to 0.84).
INITIAL_MAX_EVENTS = 2e5


class InitialStateError(ValueError):
    """An initial state that fails its check (:func:`check_initial_state`): an overlap, a contact force or a wrong
    packing fraction. Never used."""


class ProtocolError(RuntimeError):
    """A run that cannot go on (e.g. a checkpoint of different parameters)."""


# ----------------------------------------------------------------------------- initial state
def _draw_sizes(params: ProtocolParams) -> tuple[np.random.Generator, np.ndarray, float]:
    """The seed's generator after drawing the radii (length units, shape (N,)), the radii, and the box side."""
    rng = np.random.default_rng(int(params.seed))
    radii = 0.5 * lognormal_diameters(params.n_grains, sigma=params.size_sigma, rng=rng)
    side = math.sqrt(math.pi * float(np.sum(radii**2)) / params.initial_phi)
    return rng, radii, side


def _matching_state(state, params: ProtocolParams, fresh: np.ndarray, side: float):
    """``state`` as a tuple of arrays if it is the initial state of ``params``, else None: N positions, the radii the
    seed gives (``fresh``, in drawing order) up to a permutation, bit for bit, the box ``side`` and phi0."""
    try:
        x, radii, box, info = state
        x, radii, box = (np.asarray(a, dtype=np.float64) for a in (x, radii, box))
    except (TypeError, ValueError):
        return None
    if (x.shape != (params.n_grains, 2) or radii.shape != fresh.shape
            or np.sort(radii).tobytes() != np.sort(fresh).tobytes() or box.shape != (2,)
            or box.tobytes() != np.array([side, side]).tobytes() or not isinstance(info, dict)
            or info.get("phi0") != float(params.initial_phi) or not np.all(np.isfinite(x))):
        return None
    return x, radii, box, json.loads(json.dumps(info))  # a copy, as a file would give it back


def _unreadable(path: Path, exc: BaseException) -> str:
    """Why the .npz at ``path`` could not be read (``exc``, what reading it raised), in a few words."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(4)
    except OSError as err:
        return f"unreadable ({err.strerror or err})"
    if not head:
        return "empty"
    if not head.startswith(b"PK"):
        return "not an .npz archive (foreign or random bytes)"
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    if isinstance(exc, KeyError):
        return f"incomplete (no member {text})"
    return f"truncated or corrupt ({exc.__class__.__name__}: {text})"


def read_initial_state(path: Path):
    """The arrays and info of a cached initial state; ValueError naming why it cannot be read.

    Parameters
    ----------
    path : pathlib.Path
        The ``.npz`` file, as :func:`store_initial_state` writes it.

    Returns
    -------
    positions : (N, 2) float array
        The disc centres, in [0, L) x [0, L) (length units, D0 = 1).
    radii : (N,) float array
        The radii (length units).
    box : (2,) float array
        The periodic lengths (L, L).
    info : dict
        The generator's record, the check of :func:`check_initial_state`, ``phi0``, ``box``, ``wall_s`` and the
        generator state (``rng_state``).

    Raises
    ------
    ValueError
        The file cannot be read (empty, not an .npz archive, incomplete, truncated or corrupt), saying which.
    """
    try:
        with np.load(path, allow_pickle=False) as z:
            return z["positions"], z["radii"], z["box"], json.loads(str(z["info"]))
    except Exception as exc:  # written atomically: a foreign or damaged file
        raise ValueError(_unreadable(path, exc)) from None


def cached_initial_state(params: ProtocolParams, cache_dir: str | Path
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict] | None:
    """The initial state of ``params`` kept in ``cache_dir`` (see :func:`initial_state`), or None if there
    is none, or the file is unreadable or not this state: then it is moved aside (renamed ``<key>.npz.bad-<time>``,
    :func:`quadrons.quarantine.move_aside`) with a one-line RuntimeWarning, and :func:`initial_state` recomputes it.

    Parameters
    ----------
    params : ProtocolParams
        The assembly's parameters (its ``n_grains``, ``initial_phi``, ``seed`` and ``size_sigma`` name the state).
    cache_dir : str or pathlib.Path
        The folder of initial states.

    Returns
    -------
    tuple or None
        ``(positions, radii, box, info)`` as :func:`initial_state` returns them, once read and checked; None when
        there is no usable file.
    """
    path = initial_state_path(params, cache_dir)

    def read(path: Path):
        _, radii, side = _draw_sizes(params)
        state = _matching_state(read_initial_state(path), params, radii, side)
        if state is None:
            raise ValueError(f"not the initial state of N = {params.n_grains}, phi0 = {params.initial_phi}, "
                             f"seed = {params.seed} (other radii, box or positions)")
        check_initial_state(state[0], state[1], state[2], params.initial_phi)  # InitialStateError: a ValueError
        return state

    return read_or_set_aside(path, read, f"cached initial state {path.parent.name}/{path.name}", "growing it again",
                             stacklevel=2)


def store_initial_state(params: ProtocolParams, state, cache_dir: str | Path) -> Path:
    """Write ``state`` (as :func:`initial_state` returns it) to ``cache_dir`` atomically, as :func:`initial_state`
    keeps it; return the file. ValueError if it is not the initial state of ``params``.

    Parameters
    ----------
    params : ProtocolParams
        The assembly's parameters (they name the file, :func:`quadrons.cache.initial_state_path`).
    state : tuple
        ``(positions, radii, box, info)``, the initial state of ``params``.
    cache_dir : str or pathlib.Path
        The folder of initial states.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ValueError
        ``state`` is not the initial state of ``params`` (other radii, box or positions), or it fails
        :func:`check_initial_state` (:class:`InitialStateError`).
    """
    path = initial_state_path(params, cache_dir)
    _write_initial_state(path, _require_state(state, params, "state"))
    return path


def _require_state(state, params: ProtocolParams, name: str):
    _, fresh, side = _draw_sizes(params)
    checked = _matching_state(state, params, fresh, side)
    if checked is None:
        raise ValueError(f"{name} is not the initial state of these parameters (N = {params.n_grains}, "
                         f"phi0 = {params.initial_phi}, seed = {params.seed}): other radii, box or positions")
    check_initial_state(checked[0], checked[1], checked[2], params.initial_phi)
    return checked


def _write_initial_state(path: Path, state) -> None:
    x, radii, box, info = state
    _atomic_savez(path, {"positions": x, "radii": radii, "box": box, "info": np.array(json.dumps(info))})


#: Largest relative difference between the state's packing fraction and phi0 (the box side is a square root of
#: phi0's area: a few ulps).
PHI_ROUNDING = 1e-12


def check_initial_state(positions, radii, box, phi0: float) -> dict:
    """Check a hard-disc initial state and return the figures of the check; :class:`InitialStateError` if it fails.

    The state must have no overlap at all (the smallest surface gap of any pair strictly positive), carry no
    force under the DEM's contact law (the linear spring-dashpot of :mod:`quadrons.dem.forces`, evaluated on the
    state at rest, kn = 1: every net force and the contact stress exactly zero), and fill the box at phi0
    (|phi / phi0 - 1| <= ``PHI_ROUNDING``).

    Parameters
    ----------
    positions : ndarray (N, 2)
        The disc centres (length units, D0 = 1).
    radii : ndarray (N,)
        Length units (D0 = 1).
    box : ndarray (2,)
        Periodic lengths.
    phi0 : float
        The packing fraction the state is meant to have.

    Returns
    -------
    dict
        ``min_gap`` (smallest surface gap, D0), ``min_gap_relative`` (over r_i + r_j), ``contact_pressure``
        (isotropic contact stress (sigma_xx + sigma_yy)/2, kn per length; 0), ``max_contact_force`` (largest net
        contact force on a grain, kn D0; 0), ``contacts`` (touching pairs; 0), ``phi`` (the state's packing
        fraction).
    """
    x = np.ascontiguousarray(positions, dtype=np.float64)
    r = np.ascontiguousarray(radii, dtype=np.float64)
    b = np.ascontiguousarray(box, dtype=np.float64)
    phi = math.pi * float(np.sum(r * r)) / float(b[0] * b[1])
    gap, gap_rel = min_gap(x, r, b)
    sim = Simulation(x, r, b, mu=0.0, kn=1.0)  # forces at rest: the contact law alone
    pairs, _ = sim.contacts()
    figures = {"min_gap": float(gap), "min_gap_relative": float(gap_rel),
               "contact_pressure": sim.mean_stress(),
               "max_contact_force": float(np.max(np.hypot(sim.f[:, 0], sim.f[:, 1]))) if r.size else 0.0,
               "contacts": int(pairs.shape[0]), "phi": phi}
    problems = []
    if not gap > 0.0:
        problems.append(f"discs overlap or touch (smallest gap {gap:.3g} D0)")
    if figures["contacts"] or figures["contact_pressure"] != 0.0 or figures["max_contact_force"] != 0.0:
        problems.append(f"{figures['contacts']} contacts carry force (pressure {figures['contact_pressure']:.3g}, "
                        f"largest net force {figures['max_contact_force']:.3g})")
    if not abs(phi / float(phi0) - 1.0) <= PHI_ROUNDING:
        problems.append(f"phi = {phi!r}, not phi0 = {float(phi0)!r}")
    if problems:
        raise InitialStateError("the initial state fails its check: " + "; ".join(problems))
    return figures


def initial_state(params: ProtocolParams, cache_dir: str | Path | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """Sizes, box and the hard-disc initial positions of an assembly, grown to phi0 and checked (module docstring,
    item 2).

    Parameters
    ----------
    params : ProtocolParams
        The assembly's parameters (the state depends on ``n_grains``, ``initial_phi``, ``seed``, ``size_sigma``).
    cache_dir : path, optional
        Keep the state in this folder (``<key>.npz``, :func:`quadrons.cache.initial_state_key`, written atomically)
        and take it from there when present: the assemblies of one initial state at several frictions (the paper's
        five) grow it once. A file is used only if its radii are those the seed gives, bit for bit; else the state
        is recomputed.

    Returns
    -------
    positions : (N, 2) float array
        The disc centres, in [0, L) x [0, L) (length units, D0 = 1).
    radii : (N,) float array
        The radii (length units).
    box : (2,) float array
        The periodic lengths (L, L).
    info : dict
        The generator's record, the check of :func:`check_initial_state`, ``phi0``, ``box``, ``wall_s`` and the
        generator state (``rng_state``).

    Raises
    ------
    ValueError
        phi0 beyond what the growth reaches (the discs jam before it), naming the phi reached; nothing is written.
    InitialStateError
        A grown state that fails its check (an internal error: never used).
    """
    if cache_dir is not None:
        cached = cached_initial_state(params, cache_dir)
        if cached is not None:
            return cached
    rng, radii, side = _draw_sizes(params)
    if side <= 4 * radii.max():
        raise ValueError(
            f"n_grains = {params.n_grains} is too small for the box: side {side:.3g} <= 4 x largest radius "
            f"{radii.max():.3g}")
    box = np.array([side, side])
    t0 = time.perf_counter()
    try:
        x, radii, grown = grow_event_driven(radii, box, params.initial_phi, rng, gamma=INITIAL_GROWTH_RATE,
                                            phi_start=INITIAL_PHI_START,
                                            final_collisions_per_disc=INITIAL_EQUILIBRATION,
                                            max_events_per_disc=INITIAL_MAX_EVENTS)
    except ValueError as exc:
        raise ValueError(f"no initial state at N = {params.n_grains}, phi0 = {params.initial_phi}, seed = "
                         f"{params.seed}: {exc}") from None
    # number the grains cell by cell, for memory locality in the pair loop (labels are arbitrary)
    order = spatial_order(x, box, float(np.mean(2 * radii)))
    x, radii = x[order], radii[order]
    check = check_initial_state(x, radii, box, params.initial_phi)
    info = {k: v for k, v in grown.items() if k not in ("min_gap", "min_gap_relative", "wall_s")}
    info.update(check)
    info["wall_s"] = time.perf_counter() - t0
    info["phi0"] = float(params.initial_phi)
    info["box"] = [float(side), float(side)]
    info["rng_state"] = rng.bit_generator.state
    if cache_dir is not None:
        _write_initial_state(initial_state_path(params, cache_dir), (x, radii, box, info))
    return x, radii, box, info


#: The initial-state columns of the summaries (``quadrons ensemble --out``, the digest's summary.csv), with what
#: they are read from in the metadata's ``initial_state``.
INITIAL_SUMMARY = {"initial_min_gap": "min_gap", "initial_contact_pressure": "contact_pressure",
                   "initial_sweeps": "events_per_disc", "initial_pressure_z": "pressure_z"}


def initial_summary(metadata) -> dict:
    """The initial state's check and record, as summary columns (None where a packing does not have them).

    ``initial_min_gap``: smallest surface gap (D0); ``initial_contact_pressure``: the DEM contact law's stress on
    the state (kn / length; zero); ``initial_sweeps``: the generator's work per disc (events per disc of the
    event-driven growth, its analogue of Monte Carlo sweeps); ``initial_pressure_z``: the generator's reduced
    pressure Z = PA/(N kT) at phi0 (collision virial).

    Parameters
    ----------
    metadata : dict or None
        A packing's metadata; its ``initial_state`` entry is read (none: every column None).

    Returns
    -------
    dict
        The columns of :data:`INITIAL_SUMMARY`, each a float or None.
    """
    info = (metadata or {}).get("initial_state") or {}
    out = {}
    for column, key in INITIAL_SUMMARY.items():
        value = info.get(key)
        out[column] = float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None
    return out


#: The bracket of :func:`initial_jamming_density` (arguments of :func:`quadrons.dem.hard_discs.jamming_density`):
#: compressions in steps of 1e-3 in phi, each relaxed by FIRE; jammed once the relaxed energy per disc exceeds
#: 1e-12 kn D0^2; then bisection to a bracket 2e-5 wide. Stored with each result, which is recomputed if they differ.
JAMMING_SETTINGS = {"dphi": 1e-3, "tol": 2e-5, "energy_tol": 1e-12}

#: The verge of jamming (issue 17): the dense initial state (phi0 = 0.84) is on the verge when its own frictionless
#: jamming density lies in (phi0, phi0 + VERGE_MARGIN].
VERGE_MARGIN = 0.005


def initial_jamming_path(params: ProtocolParams, cache_dir: str | Path) -> Path:
    """The file of :func:`initial_jamming_density`'s result for ``params``: ``<key>.jamming.json`` beside the
    initial state (``<cache>/initial/<key>.npz``, :func:`quadrons.cache.initial_state_path`).

    Parameters
    ----------
    params : ProtocolParams
        The assembly's parameters (its initial state's ``n_grains``, ``initial_phi``, ``seed``, ``size_sigma``).
    cache_dir : str or pathlib.Path
        The folder of initial states.

    Returns
    -------
    pathlib.Path
    """
    path = initial_state_path(params, cache_dir)
    return path.with_name(path.stem + ".jamming.json")


def initial_jamming_density(params: ProtocolParams, cache_dir: str | Path | None = None) -> dict:
    """The frictionless jamming density phi_J of the initial state of ``params`` (issue 17: the state is "on the
    verge of jamming" when phi_J lies just above phi0; the methods chapter shows it for every initial state).

    The initial state (:func:`initial_state`, from ``cache_dir`` when it is there) is compressed without friction
    by :func:`quadrons.dem.hard_discs.jamming_density` with :data:`JAMMING_SETTINGS`: affine steps of the radii,
    each relaxed by FIRE, then bisection. With ``cache_dir`` the result is kept beside the state
    (:func:`initial_jamming_path`, JSON, written atomically); a kept result made with other settings or another
    model version, or unreadable, is moved aside (``.bad-<time>``) with a RuntimeWarning and computed again.

    Parameters
    ----------
    params : ProtocolParams
        The assembly's parameters (only what its initial state depends on is read).
    cache_dir : str or pathlib.Path, optional
        The folder of initial states (``<cache>/initial``); None computes without keeping anything.

    Returns
    -------
    dict
        ``phi_j`` (the midpoint of the bracket), ``phi_lo`` (unjammed), ``phi_hi`` (jammed), ``phi0``,
        ``relaxations``, ``fire_iterations``, ``wall_s`` (of the computation, not of a read), ``settings``
        (:data:`JAMMING_SETTINGS`), ``model_version``.

    Raises
    ------
    ValueError
        The initial state is already jammed at phi0 (cannot happen to one that passed its check: no contact).

    Cost: about 14 minutes on one core for the dense state of the default preset (2,049 discs; 12 relaxations,
    1.5 million FIRE iterations), most of it in the relaxations next to jamming.
    """
    path = initial_jamming_path(params, cache_dir) if cache_dir is not None else None

    def read(path: Path) -> dict:
        kept = json.loads(path.read_text())
        if kept.get("settings") != JAMMING_SETTINGS or kept.get("model_version") != DEM_MODEL_VERSION:
            raise ValueError("made with other settings or another model version")
        if not all(isinstance(kept.get(k), float) for k in ("phi_j", "phi_lo", "phi_hi")):
            raise ValueError("no phi_j bracket")
        return kept

    if path is not None:
        kept = read_or_set_aside(path, read, f"kept jamming density {path.parent.name}/{path.name}",
                                 "computing it again", errors=(ValueError, OSError, AttributeError), stacklevel=2)
        if kept is not None:
            return kept
    x, radii, box, _ = initial_state(params, cache_dir=cache_dir)
    phi_j, info = jamming_density(x, radii, box, **JAMMING_SETTINGS)
    out = {"phi_j": float(phi_j), "phi_lo": float(info["phi_lo"]), "phi_hi": float(info["phi_hi"]),
           "phi0": float(params.initial_phi), "relaxations": int(info["relaxations"]),
           "fire_iterations": int(info["fire_iterations"]), "wall_s": float(info["wall_s"]),
           "settings": dict(JAMMING_SETTINGS), "model_version": DEM_MODEL_VERSION}
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_write(path, "w") as fh:
            json.dump(out, fh, indent=1)
    return out


def initial_packing(params: ProtocolParams, cache_dir: str | Path | None = None) -> Packing:
    """The initial state of ``params`` (:func:`initial_state`) as a :class:`~quadrons.packing.Packing` with no
    contacts, for inspection (``quadrons initial``): the very state :func:`run_protocol` starts from.

    The metadata hold ``model_version``, ``initial_state`` (the generator's record and the check's figures) and
    ``params`` (what the state depends on: ``n_grains``, ``initial_phi``, ``seed``, ``size_sigma``).

    Parameters
    ----------
    params : ProtocolParams
        The assembly's parameters.
    cache_dir : str or pathlib.Path, optional
        Folder of initial states, as :func:`initial_state`'s.

    Returns
    -------
    Packing
        The initial positions, radii and box, no contacts (``contacts`` (0, 2), ``forces`` (0, 2)), and the
        metadata above.
    """
    x, radii, box, info = initial_state(params, cache_dir=cache_dir)
    info = {k: v for k, v in info.items() if k != "rng_state"}
    ident = {"n_grains": int(params.n_grains), "initial_phi": float(params.initial_phi), "seed": int(params.seed),
             "size_sigma": float(params.size_sigma)}
    return Packing(positions=x, radii=radii, box=box, contacts=np.zeros((0, 2), dtype=np.int64),
                   forces=np.zeros((0, 2)), metadata={"model_version": DEM_MODEL_VERSION, "params": ident,
                                                      "initial_state": info})


def _make_simulation(params: ProtocolParams, x, radii, box) -> Simulation:
    m_min = AREAL_DENSITY * math.pi * float(radii.min()) ** 2
    dt = params.dt_factor * math.sqrt(m_min)  # kn = 1
    dmean = float(np.mean(2 * radii))
    edot_max = max_strain_rate(params.inertial_number, dmean, AREAL_DENSITY, params.sigma_c)
    return Simulation(x, radii, box, mu=params.mu, kn=1.0, kt_ratio=params.kt_ratio, gamma_n=params.gamma_n,
                      dt=dt, skin=params.skin, gamma_global=params.gamma_global, fire=params.fire,
                      sigma_c=params.sigma_c, edot_max=edot_max, servo_gain=params.servo_gain,
                      servo_gain_dev=params.servo_gain_dev)


# ----------------------------------------------------------------------------- checkpoints
def _atomic_savez(path: Path, arrays: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path, "wb") as fh:
        np.savez(fh, **arrays)


def _save_checkpoint(path: Path, sim: Simulation, meta: dict) -> None:
    arrays = sim.state()
    arrays["meta"] = np.array(json.dumps(meta))
    _atomic_savez(path, arrays)


def _differences(stored: dict, wanted: dict) -> str:
    """``"mu=0.1, seed=2, not mu=0.5, seed=0"``: the fields where ``stored`` and ``wanted`` differ."""
    names = [k for k in sorted(set(stored) | set(wanted)) if stored.get(k, "?") != wanted.get(k, "?")]
    show = lambda d: ", ".join(f"{k}={d[k]!r}" if k in d else f"no {k}" for k in names)  # noqa: E731
    return f"{show(stored)}, not {show(wanted)}"


def read_checkpoint(path: Path, params: ProtocolParams) -> tuple[Simulation, dict]:
    """The simulation and metadata of the checkpoint at ``path``; ValueError saying what is wrong with it
    (unreadable, or the checkpoint of other parameters or another model version), without the path.

    Parameters
    ----------
    path : pathlib.Path
        The checkpoint file (``.npz``, as :func:`run_protocol` writes it).
    params : ProtocolParams
        The run's parameters: the checkpoint's must be these (``to_dict`` equal) and its model version
        :data:`DEM_MODEL_VERSION`.

    Returns
    -------
    sim : Simulation
        The simulation in the checkpoint's state.
    meta : dict
        The checkpoint's metadata (``params``, ``model_version``, ``wall_s``, ...).

    Raises
    ------
    ValueError
        The checkpoint is unreadable, or another model version's or other parameters'.
    """
    try:
        with np.load(path, allow_pickle=False) as z:
            d = {k: z[k] for k in z.files}  # reads every member: a truncated or altered file fails its CRC here
        meta = json.loads(str(d.pop("meta")))
        if not isinstance(meta, dict):
            raise ValueError("its 'meta' is not a JSON object")
        sim = Simulation.from_state(d)
    except Exception as exc:  # a checkpoint is written atomically, so this is a foreign or damaged file
        raise ValueError(f"is {_unreadable(path, exc)}") from None
    stored = meta.get("params") if isinstance(meta.get("params"), dict) else {}
    if meta.get("model_version") != DEM_MODEL_VERSION:
        raise ValueError(f"belongs to another model version ({meta.get('model_version')!r}, not "
                         f"{DEM_MODEL_VERSION!r})")
    if stored != params.to_dict():
        raise ValueError(f"belongs to other parameters ({_differences(stored, params.to_dict())})")
    return sim, meta


def _load_checkpoint(path: Path, params: ProtocolParams) -> tuple[Simulation, dict]:
    """The simulation and metadata of a checkpoint; ProtocolError (one line, naming the file) if it is unreadable
    or another run's."""
    try:
        return read_checkpoint(path, params)
    except ValueError as exc:
        raise ProtocolError(f"checkpoint {path} {exc}") from None


def usable_checkpoint(path: str | Path, params: ProtocolParams) -> tuple[Simulation, dict] | None:
    """The checkpoint at ``path`` if there is one of this run, else None.

    A file that is unreadable (truncated, random bytes) or belongs to other parameters or another model version is
    moved aside (renamed ``<name>.bad-<time>``, :func:`quadrons.quarantine.move_aside`, kept for inspection) with
    a one-line RuntimeWarning naming it and what is wrong, so the run starts afresh from its initial state instead
    of failing on every attempt; a fresh run ends bit-identical to any other.

    Parameters
    ----------
    path : str or pathlib.Path
        The checkpoint file.
    params : ProtocolParams
        The run's parameters.

    Returns
    -------
    tuple of (Simulation, dict) or None
        The simulation and metadata (:func:`read_checkpoint`), or None when there is no file or it was moved
        aside.
    """
    path = Path(path)
    return read_or_set_aside(path, lambda p: read_checkpoint(p, params), f"checkpoint {path}",
                             "the run starts afresh", reason=lambda exc: f"it {exc}", stacklevel=2)


# ----------------------------------------------------------------------------- the run
def _convergence(sim: Simulation, st, params: ProtocolParams, dmean: float) -> dict:
    s = sim.stress
    err = max(abs(s[STRESS_XX] / params.sigma_c - 1.0), abs(s[STRESS_YY] / params.sigma_c - 1.0))
    return {
        "position_fluctuation": st.max_step_displacement / dmean,
        "force_fluctuation": st.max_force_change_relative,
        "stress_error": float(err),
        "stress": [float(v) for v in s],
        "n_contacts": st.n_contacts,
        "mean_force": st.mean_force,
        "kinetic_energy": st.kinetic_energy,
        "elastic_energy": st.elastic_energy,
        "max_overlap": st.max_overlap,
        "n_sliding": st.n_sliding,
    }


def _converged(c: dict, params: ProtocolParams) -> bool:
    return (c["position_fluctuation"] < params.tol_position and c["force_fluctuation"] < params.tol_force
            and c["stress_error"] < params.tol_stress and c["n_contacts"] > 0)


def _set_threads(count: int | None) -> None:
    if count is not None:
        import numba

        want = max(1, min(int(count), numba.config.NUMBA_NUM_THREADS))
        if want != numba.get_num_threads():
            numba.set_num_threads(want)


def run_protocol(params: ProtocolParams, checkpoint: str | Path | None = None, progress: bool = True,
                 checkpoint_every: int = 100, initial_cache: str | Path | None = None,
                 initial: tuple | None = None, threads: Callable[[], int | None] | None = None,
                 stop: Callable[[], object] | None = None, keep_checkpoint: bool = False) -> Packing:
    """Make one assembly: initial state at ``initial_phi``, then compression to ``sigma_c`` until static.

    Parameters
    ----------
    params : ProtocolParams
        The assembly's parameters (the cache key of the packing, with :data:`DEM_MODEL_VERSION`).
    checkpoint : path or None
        Where to keep the resumable state (written atomically every ``checkpoint_every`` windows of
        ``params.check_every`` steps, and removed when the run ends). A run that finds it resumes from it (one
        that is unreadable or another run's is moved aside with a warning, and the run starts afresh). In a
        process's main thread, SIGINT (Ctrl-C) and SIGTERM stop the run at the end of the current window, after
        writing the checkpoint; then the signal acts (:class:`~quadrons.dem.interrupts.RunInterrupted`, a
        KeyboardInterrupt, or the previous SIGTERM handler: by default the process ends; a handler that only notes
        the signal, such as an ensemble's, gets RunInterrupted after it). So an interrupted run loses nothing; see
        :mod:`quadrons.dem.interrupts`.
    progress : bool
        Show a tqdm bar (steps, with the current fluctuation figures).
    checkpoint_every : int
        Windows between checkpoints.
    initial_cache : path or None
        Folder of initial states shared by runs that differ only in the compression (see
        :func:`initial_state`).
    initial : tuple or None
        The initial state itself, ``(positions, radii, box, info)`` as :func:`initial_state` returns it
        for ``params`` (an ensemble grows each shared state once and hands it to its runs): used instead of
        growing it, and ignored by a run that resumes from its checkpoint. ValueError if it is not this state (the
        radii the seed gives, the box, phi0) or fails :func:`check_initial_state`.
    threads : callable or None
        Called before each window: the numba threads for it (capped at ``NUMBA_NUM_THREADS``; None leaves the
        count as it is). An ensemble's pool hands its last runs the cores the finished ones left. The packing is
        the same bits for any number of threads.
    stop : callable or None
        Called before each window (after the run's checkpoint of its starting state is written): a true value
        (the signal number, if any) stops the run there as a signal would: the checkpoint is saved and
        :class:`~quadrons.dem.interrupts.RunInterrupted` raised (``signum`` the value, where it is an int). How
        an ensemble's process pool stops its workers: the parent's Ctrl-C need not reach them.
    keep_checkpoint : bool
        Leave the checkpoint in place when the run ends, holding its final state (resumed, it returns this packing
        at once, stepping nothing), instead of removing it; the caller removes it once it has kept the packing.
        :func:`quadrons.ensemble.run` does that, so a run that ends while the process that waits for it is gone
        (killed) is not lost.

    Returns
    -------
    Packing
        Positions, radii, box, the force-carrying contacts (touching pairs, i < j) with the force on i from j, and
        metadata: ``params``, ``model_version``, ``steps``, ``wall_s`` (wall-clock seconds of the protocol, summed
        over resumes), ``cpu_s`` (CPU seconds of the process over the same spans, all threads; unlike ``wall_s`` it
        does not count time the process stood paused or waited for a shared core; None for a run resumed from a
        checkpoint that did not record it), ``converged``, ``convergence`` (figures
        reached), ``initial_state``, ``protocol`` (derived values: dt, edot_max, ...). A run that hits ``max_steps``
        returns its last state with ``converged = False``.
    """
    if not isinstance(params, ProtocolParams):
        raise TypeError("params must be a ProtocolParams")
    ckpt = Path(checkpoint) if checkpoint is not None else None
    t_start = time.perf_counter()
    c_start = time.process_time()
    resumed = usable_checkpoint(ckpt, params) if ckpt is not None else None  # a damaged one: moved aside
    if resumed is not None:
        sim, meta = resumed
    else:
        if initial is not None:
            x, radii, box, info = _require_state(initial, params, "initial")
        else:
            x, radii, box, info = initial_state(params, cache_dir=initial_cache)
        sim = _make_simulation(params, x, radii, box)
        meta = {"params": params.to_dict(), "model_version": DEM_MODEL_VERSION, "initial_state": info,
                "wall_s": 0.0, "cpu_s": 0.0, "converged": False, "convergence": None}
        if ckpt is not None:
            _save_checkpoint(ckpt, sim, meta)
    wall_before = float(meta["wall_s"])
    cpu_before = meta.get("cpu_s")  # absent in checkpoints written before it was recorded: unknown then

    def _cpu():
        return None if cpu_before is None else float(cpu_before) + time.process_time() - c_start

    dmean = float(np.mean(2 * sim.r))
    from ..progress import progress_bar  # light; tqdm

    bar = progress_bar(total=params.max_steps, initial=sim.step, disable=not progress,
                       desc=f"mu={params.mu:g} phi0={params.initial_phi:g} N={params.n_grains}", unit="step")
    windows = 0
    conv = meta.get("convergence")
    converged = bool(meta.get("converged"))

    def save_checkpoint(**more) -> None:
        meta.update(wall_s=wall_before + time.perf_counter() - t_start, cpu_s=_cpu(), convergence=conv, **more)
        _save_checkpoint(ckpt, sim, meta)

    stopped = None  # what stop() returned, when it asked for a stop
    with DeferredSignals() as interrupts:  # Ctrl-C / SIGTERM: stop at the end of the window, checkpoint saved
        try:
            while not converged and sim.step < params.max_steps and not interrupts.pending:
                if stop is not None:
                    stopped = stop()
                    if stopped:
                        break
                n = min(params.check_every, params.max_steps - sim.step)
                if threads is not None:
                    _set_threads(threads())
                st = sim.run(n)
                conv = _convergence(sim, st, params, dmean)
                converged = _converged(conv, params)
                if (params.relax_damping > 0 and sim.prm[PRM.RELAX] == 0.0 and not converged
                        and conv["stress_error"] < params.relax_stress):
                    sim.set(relax_damping=params.relax_damping)  # the compaction is over: the relaxation stage
                    meta["relax_step"] = int(sim.step)
                windows += 1
                bar.update(n)
                bar.set_postfix(dx=f"{conv['position_fluctuation']:.1e}", df=f"{conv['force_fluctuation']:.1e}",
                                ds=f"{conv['stress_error']:.1e}", refresh=False)
                if ckpt is not None and (windows % checkpoint_every == 0) and not converged:
                    save_checkpoint()
        finally:
            bar.close()
        if interrupts.pending or stopped:
            # the state after the last whole window (a finished run's too: resumed, it returns at once)
            where = "no checkpoint kept"
            if ckpt is not None:
                save_checkpoint(converged=converged)
                where = f"checkpoint {ckpt}"
            message = f"run interrupted at step {sim.step:,}; {where}"
            if interrupts.pending:
                interrupts.deliver(message)
            signum = stopped if isinstance(stopped, int) and not isinstance(stopped, bool) else None
            raise RunInterrupted(message, signum)
    wall = wall_before + time.perf_counter() - t_start
    pairs, forces = sim.contacts()
    carrying = np.any(forces != 0.0, axis=1)
    meta.update(
        steps=int(sim.step),
        wall_s=float(wall),
        cpu_s=_cpu(),
        converged=bool(converged),
        convergence=conv,
        protocol={
            "dt": sim.dt,
            "edot_max": float(sim.prm[PRM.EDOT_MAX]),
            "inertial_number_max": float(params.inertial_number),
            "mean_diameter": dmean,
            "areal_density": AREAL_DENSITY,
            "mean_overlap_per_mean_diameter": float(np.mean(sim.overlaps()) / dmean) if pairs.size else 0.0,
            "fire_resets": int(sim.fire[FIRE.RESETS]),
            "damping": {"gamma_n": params.gamma_n, "gamma_t": 0.0, "gamma_global": params.gamma_global,
                        "fire": params.fire, **({"relax_damping": params.relax_damping,
                                                 "relax_stress": params.relax_stress,
                                                 "relax_step": meta.get("relax_step")}
                                                if params.relax_damping > 0 else {})},
        },
    )
    packing = Packing(positions=sim.x.copy(), radii=sim.r.copy(), box=sim.box.copy(),
                      contacts=pairs[carrying], forces=forces[carrying], metadata=meta)
    if ckpt is not None and keep_checkpoint:
        _save_checkpoint(ckpt, sim, {**meta, "converged": bool(converged)})  # the final state, for the caller
    elif ckpt is not None:
        try:
            ckpt.unlink()
        except FileNotFoundError:
            pass
    return packing
