"""A DEM simulation of discs in a doubly periodic box: the state and the handle that advances it.

Units: length D0 = 1 (median diameter), stiffness kn = 1, mass of a disc m = D^2 (so the areal density is
4/pi); time is in units of sqrt(m/kn) for a unit disc. Moment of inertia of a disc I = m r^2 / 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .box import STRESS_SIZE, STRESS_XX, STRESS_YY, wrap_positions
from .forces import contact_forces, use_threads
from .integrate import FIRE, PRM, STAT, run_chunk
from .neighbours import HISTORY_FX, HISTORY_FY, HISTORY_SX, HISTORY_SY, HISTORY_WIDTH, build_pairs

__all__ = ["Simulation", "ChunkStats", "AREAL_DENSITY", "disc_masses"]

#: Mass per unit area (disc mass = D^2).
AREAL_DENSITY = 4.0 / math.pi


def disc_masses(radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Masses m = D^2 = 4 r^2 and moments of inertia I = m r^2 / 2 of discs with radii ``radii`` (N,).

    Parameters
    ----------
    radii : (N,) float array
        Disc radii (length units, D0 = 1).

    Returns
    -------
    m : (N,) float array
        The masses, :data:`AREAL_DENSITY` times the disc areas.
    inertia : (N,) float array
        The moments of inertia about the centres, m r^2 / 2.
    """
    m = AREAL_DENSITY * math.pi * radii**2
    return m, 0.5 * m * radii**2


@dataclass(frozen=True)
class ChunkStats:
    """What happened during one call of :meth:`Simulation.run` (maxima over its steps, the rest at its end).

    Attributes
    ----------
    max_step_displacement : float
        Largest per-step non-affine displacement of any grain, over the steps (length units).
    max_force_change : float
        Largest per-step change of any contact-force vector, over the steps (force units; a contact that forms or
        breaks counts with its whole force).
    max_force_change_relative : float
        The same, each step's change divided by that step's mean contact force, the largest over the steps.
    rebuilds : int
        Verlet-list rebuilds during the call.
    n_contacts : int
        Touching pairs at the last step.
    mean_force : float
        Mean contact-force magnitude at the last step (force units; 0 without contacts).
    elastic_energy : float
        Spring energy of the contacts at the last step, normal plus tangential.
    kinetic_energy : float
        Translational plus rotational kinetic energy at the end.
    max_overlap : float
        Largest overlap at the last step (length units).
    n_sliding : int
        Contacts at the Coulomb limit at the last step.
    """

    max_step_displacement: float  # largest per-step non-affine displacement of any grain (length units)
    max_force_change: float  # largest per-step change of any contact-force vector (force units)
    max_force_change_relative: float  # the same, each step divided by that step's mean contact force
    rebuilds: int
    n_contacts: int
    mean_force: float
    elastic_energy: float
    kinetic_energy: float
    max_overlap: float
    n_sliding: int


class Simulation:
    """Discs with translation and rotation, linear spring-dashpot contacts with Coulomb friction.

    Parameters
    ----------
    positions : ndarray (N, 2)
        Centres (wrapped into the box on entry).
    radii : ndarray (N,)
        Radii (length units).
    box : ndarray (2,)
        Periodic lengths (Lx, Ly).
    mu : float
        Coulomb friction coefficient (>= 0).
    kn : float
        Normal stiffness (force / length).
    kt_ratio : float
        ks / kn (the paper: 1/4).
    gamma_n : float
        Normal dashpot, 1/time (force = gamma_n m_eff v_n).
    dt : float or None
        Time step; default 0.1 sqrt(m_min / kn).
    skin : float
        Verlet skin (length units).
    gamma_global : float
        Global viscous drag on peculiar velocities, 1/time.
    fire : bool
        FIRE velocity control (see :mod:`quadrons.dem.integrate`).
    sigma_c, edot_max, servo_gain : float
        Servo target stress (force/length), largest box strain rate (1/time) and relative gain (see
        :func:`quadrons.dem.box.servo_strain_rate`); the servo is on only if ``edot_max > 0``.
    servo_gain_dev : float
        Gain of the servo on the stress anisotropy; 0 (default): each length follows its own normal stress (see
        :func:`quadrons.dem.box.servo_strain_rates`).
    relax_damping : float
        Cundall's local damping coefficient alpha in [0, 1) of the relaxation stage on contact-carrying grains, in
        place of the drag (see :mod:`quadrons.dem.integrate`); 0 (default): off. The protocol switches it on with
        :meth:`set` once the compaction is over.
    velocities, spins : ndarray or None
        Initial (N, 2) and (N,) velocities and angular velocities (default zero).
    fire_alpha0 : float
        FIRE's starting (and reset) mixing coefficient alpha_0.
    fire_falpha : float
        FIRE's factor f_alpha by which alpha shrinks on each positive-power step after ``fire_nmin`` of them.
    fire_nmin : int
        FIRE's N_min: positive-power steps before alpha starts to shrink.
    """

    def __init__(self, positions, radii, box, *, mu, kn=1.0, kt_ratio=0.25, gamma_n=0.5, dt=None, skin=0.3,
                 gamma_global=0.0, fire=False, sigma_c=1e-5, edot_max=0.0, velocities=None, spins=None,
                 fire_alpha0=0.1, fire_falpha=0.99, fire_nmin=5, servo_gain=1.0, servo_gain_dev=0.0,
                 relax_damping=0.0):
        self.r = np.ascontiguousarray(radii, dtype=np.float64).copy()
        n = self.r.shape[0]
        self.x = np.ascontiguousarray(positions, dtype=np.float64).reshape(n, 2).copy()
        self.box = np.asarray(box, dtype=np.float64).reshape(2).copy()
        wrap_positions(self.x, self.box)
        self.m, self.inertia = disc_masses(self.r)
        if dt is None:
            dt = 0.1 * math.sqrt(self.m.min() / kn)
        self.v = np.zeros((n, 2)) if velocities is None else np.array(velocities, dtype=np.float64).reshape(n, 2)
        self.w = np.zeros(n) if spins is None else np.array(spins, dtype=np.float64).reshape(n)
        self.prm = np.zeros(PRM.SIZE)
        self.prm[PRM.KN] = kn
        self.prm[PRM.KT] = kn * kt_ratio
        self.prm[PRM.MU] = mu
        self.prm[PRM.GAMMA_N] = gamma_n
        self.prm[PRM.DT] = dt
        self.prm[PRM.SKIN] = skin
        self.prm[PRM.SIGMA_C] = sigma_c
        self.prm[PRM.EDOT_MAX] = edot_max
        self.prm[PRM.GAMMA_G] = gamma_global
        self.prm[PRM.FIRE_ON] = 1.0 if fire else 0.0
        self.prm[PRM.SERVO_ON] = 1.0 if edot_max > 0 else 0.0
        self.prm[PRM.FIRE_ALPHA0] = fire_alpha0
        self.prm[PRM.FIRE_FALPHA] = fire_falpha
        self.prm[PRM.FIRE_NMIN] = fire_nmin
        self.prm[PRM.SERVO_GAIN] = servo_gain
        self.prm[PRM.SERVO_GAIN_DEV] = servo_gain_dev
        self.prm[PRM.RELAX] = relax_damping
        self.fire = np.zeros(FIRE.SIZE)
        self.fire[FIRE.ALPHA] = fire_alpha0
        self.edot = np.zeros(2)
        self.step = 0
        self.pi, self.pj = build_pairs(self.x, self.r, self.box, skin)
        self.hist = np.zeros((self.pi.shape[0], HISTORY_WIDTH))
        self.box_ref = self.box.copy()
        self.dsp = np.zeros((n, 2))
        self.f = np.zeros((n, 2))
        self.tq = np.zeros(n)
        self.stress = np.zeros(STRESS_SIZE)
        self._evaluate_forces()

    # ------------------------------------------------------------------ state
    def _evaluate_forces(self) -> None:
        # the tangential increments v_t dt are zero only if velocities are: evaluate with a zero time step
        contact_forces(self.x, self.v, self.w, self.r, self.m, self.box, self.edot, self.pi, self.pj, self.hist,
                       self.prm[PRM.KN], self.prm[PRM.KT], self.prm[PRM.MU], self.prm[PRM.GAMMA_N], 0.0,
                       self.f, self.tq, self.stress)

    @property
    def n(self) -> int:
        """Number of grains N."""
        return int(self.r.shape[0])

    @property
    def dt(self) -> float:
        """The time step (time units)."""
        return float(self.prm[PRM.DT])

    def set(self, **kw) -> None:
        """Change control parameters between runs: mu, gamma_n, gamma_global, fire, sigma_c, edot_max, dt,
        servo_gain, servo_gain_dev, relax_damping.

        Parameters
        ----------
        **kw : float or bool
            The parameters to change, by name, in the units of the constructor's; ``fire`` (bool) switches FIRE on
            or off and restarts its alpha and positive-step count, ``edot_max > 0`` switches the servo on,
            ``relax_damping`` must lie in [0, 1).

        Raises
        ------
        ValueError
            An unknown name, or ``relax_damping`` outside [0, 1).
        """
        keys = {"mu": PRM.MU, "gamma_n": PRM.GAMMA_N, "gamma_global": PRM.GAMMA_G, "sigma_c": PRM.SIGMA_C,
                "edot_max": PRM.EDOT_MAX, "dt": PRM.DT, "servo_gain": PRM.SERVO_GAIN,
                "servo_gain_dev": PRM.SERVO_GAIN_DEV, "relax_damping": PRM.RELAX}
        for k, val in kw.items():
            if k == "fire":
                self.prm[PRM.FIRE_ON] = 1.0 if val else 0.0
                self.fire[FIRE.ALPHA] = self.prm[PRM.FIRE_ALPHA0]  # a fresh start; the resets count on
                self.fire[FIRE.NPOS] = 0.0
            elif k in keys:
                if k == "relax_damping" and not 0.0 <= float(val) < 1.0:
                    raise ValueError(f"relax_damping must lie in [0, 1); got {val!r}")
                self.prm[keys[k]] = float(val)
                if k == "edot_max":
                    self.prm[PRM.SERVO_ON] = 1.0 if val > 0 else 0.0
            else:
                raise ValueError(f"unknown simulation parameter {k!r}")

    _STATE_ARRAYS = ("x", "v", "w", "r", "box", "box_ref", "pi", "pj", "hist", "f", "tq", "stress", "dsp",
                     "edot", "prm", "fire")

    def state(self) -> dict[str, np.ndarray]:
        """Every array that determines the future (copies), plus the step counter: enough to resume exactly.

        Returns
        -------
        dict of str to ndarray
            ``x``, ``v``, ``w``, ``r``, ``box``, ``box_ref``, ``pi``, ``pj``, ``hist``, ``f``, ``tq``, ``stress``,
            ``dsp``, ``edot``, ``prm``, ``fire`` and ``step`` (a 0-d int64 array): :meth:`from_state`'s input.
        """
        d = {k: np.array(getattr(self, k), copy=True) for k in self._STATE_ARRAYS}
        d["step"] = np.array(self.step, dtype=np.int64)
        return d

    @classmethod
    def from_state(cls, d: dict[str, np.ndarray]) -> "Simulation":
        """Rebuild a simulation from :meth:`state` exactly (no force re-evaluation).

        Parameters
        ----------
        d : dict of str to ndarray
            The arrays of :meth:`state` (``x``, ``v``, ``w``, ``r``, ``box``, ``box_ref``, ``pi``, ``pj``, ``hist``,
            ``f``, ``tq``, ``stress``, ``dsp``, ``edot``, ``prm``, ``fire``) and ``step``; a ``prm`` saved before
            later slots existed is extended with :attr:`PRM.LATER_DEFAULTS`.

        Returns
        -------
        Simulation
            The simulation in that state (copies of the arrays; masses and inertia recomputed from the radii).
        """
        sim = cls.__new__(cls)
        for k in cls._STATE_ARRAYS:
            setattr(sim, k, np.array(d[k], copy=True))
        if sim.prm.shape[0] < PRM.SIZE:  # a state saved before the later slots existed: they stay off
            prm = np.zeros(PRM.SIZE)
            prm[:sim.prm.shape[0]] = sim.prm
            for slot, value in PRM.LATER_DEFAULTS.items():
                if slot >= sim.prm.shape[0]:
                    prm[slot] = value
            sim.prm = prm
        sim.pi = sim.pi.astype(np.int64)
        sim.pj = sim.pj.astype(np.int64)
        sim.m, sim.inertia = disc_masses(sim.r)
        sim.step = int(d["step"])
        return sim

    # ---------------------------------------------------------------- running
    def run(self, n_steps: int) -> ChunkStats:
        """Advance ``n_steps`` steps (compiled loop, on ``numba.get_num_threads()`` threads if the system has more
        than one force block, see :func:`quadrons.dem.forces.use_threads`); return the chunk's statistics. The
        trajectory is the same, bit for bit, for any number of threads.

        Parameters
        ----------
        n_steps : int
            Number of time steps (>= 0).

        Returns
        -------
        ChunkStats
            What happened during these steps.

        Raises
        ------
        ValueError
            ``n_steps < 0``.
        """
        n_steps = int(n_steps)
        if n_steps < 0:
            raise ValueError(f"n_steps must be >= 0; got {n_steps}")
        self.pi, self.pj, self.hist, st = run_chunk(
            self.x, self.v, self.w, self.r, self.m, self.inertia, self.box, self.box_ref, self.pi, self.pj,
            self.hist, self.f, self.tq, self.stress, self.dsp, self.edot, self.prm, self.fire, n_steps,
            use_threads(self.r.shape[0]))
        self.step += n_steps
        nc = int(st[STAT.N_CONTACTS])
        return ChunkStats(
            max_step_displacement=float(st[STAT.MAX_STEP_DISP]),
            max_force_change=float(st[STAT.MAX_DFORCE]),
            max_force_change_relative=float(st[STAT.MAX_DFORCE_REL]),
            rebuilds=int(st[STAT.REBUILDS]),
            n_contacts=nc,
            mean_force=float(st[STAT.SUM_FORCE] / nc) if nc else 0.0,
            elastic_energy=float(st[STAT.ENERGY]),
            kinetic_energy=float(st[STAT.KINETIC]),
            max_overlap=float(st[STAT.MAX_OVERLAP]),
            n_sliding=int(st[STAT.N_SLIDING]),
        )

    # ------------------------------------------------------------ diagnostics
    def contacts(self) -> tuple[np.ndarray, np.ndarray]:
        """Touching pairs (M, 2) with i < j and the force on i from j (M, 2) at the last force evaluation.

        Returns
        -------
        pairs : (M, 2) int64 array
            The listed pairs closer than r_i + r_j (minimum image), i < j.
        forces : (M, 2) float array
            The force on i from j of each (force units; a copy).
        """
        dx = self.x[self.pj] - self.x[self.pi]
        dx -= self.box * np.floor(dx / self.box + 0.5)
        touching = np.hypot(dx[:, 0], dx[:, 1]) < self.r[self.pi] + self.r[self.pj]
        pairs = np.stack([self.pi[touching], self.pj[touching]], axis=1).astype(np.int64)
        return pairs, self.hist[touching, HISTORY_FX:HISTORY_FY + 1].copy()

    def overlaps(self) -> np.ndarray:
        """Overlaps of the touching pairs, aligned with :meth:`contacts`.

        Returns
        -------
        (M,) float array
            r_i + r_j - d_ij of each touching pair (length units, > 0).
        """
        dx = self.x[self.pj] - self.x[self.pi]
        dx -= self.box * np.floor(dx / self.box + 0.5)
        d = self.r[self.pi] + self.r[self.pj] - np.hypot(dx[:, 0], dx[:, 1])
        return d[d > 0]

    def kinetic_energy(self) -> float:
        """Translational plus rotational kinetic energy of the peculiar velocities and spins.

        Returns
        -------
        float
            :math:`\\sum_i \\tfrac12 m_i |v_i|^2 + \\tfrac12 I_i \\omega_i^2`.
        """
        return float(0.5 * np.sum(self.m * np.sum(self.v**2, axis=1)) + 0.5 * np.sum(self.inertia * self.w**2))

    def elastic_energy(self) -> float:
        """Normal plus tangential spring energy of the current contacts.

        Returns
        -------
        float
            :math:`\\sum \\tfrac12 k_n\\delta^2 + \\tfrac12 k_s |s|^2` over the touching pairs.
        """
        kn, kt = self.prm[PRM.KN], self.prm[PRM.KT]
        dlt = self.overlaps()
        pairs, _ = self.contacts()
        dx = self.x[self.pj] - self.x[self.pi]
        dx -= self.box * np.floor(dx / self.box + 0.5)
        touching = np.hypot(dx[:, 0], dx[:, 1]) < self.r[self.pi] + self.r[self.pj]
        s2 = np.sum(self.hist[touching, HISTORY_SX:HISTORY_SY + 1] ** 2, axis=1)
        return float(0.5 * kn * np.sum(dlt**2) + 0.5 * kt * np.sum(s2))

    def momentum(self) -> np.ndarray:
        """Total momentum of the peculiar velocities.

        Returns
        -------
        (2,) float array
            :math:`\\sum_i m_i v_i`.
        """
        return (self.m[:, None] * self.v).sum(axis=0)

    def mean_stress(self) -> float:
        """Isotropic contact stress (sigma_xx + sigma_yy) / 2 (force/length, compressive positive).

        Returns
        -------
        float
            The mean of the two normal stresses of the last force evaluation.
        """
        return float(0.5 * (self.stress[STRESS_XX] + self.stress[STRESS_YY]))
