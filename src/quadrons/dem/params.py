"""What names one assembly: :class:`ProtocolParams`, the packing protocol's parameters, and the engine's version.

Together they are the cache key of a packing (:func:`quadrons.cache.cache_key`). This module imports no numba, so
the analysis side (the cache, digests, presets) can name runs without the engine. The protocol itself, and what
each field means and why, is :mod:`quadrons.dem.protocol`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

__all__ = ["DEM_MODEL_VERSION", "MIN_GRAINS", "ProtocolParams", "OFF_UNLESS", "ONLY_WITH"]

#: Bumped whenever a change of the engine or protocol changes the packings it makes (part of the cache key).
DEM_MODEL_VERSION = "dem-5"  # dem-5: initial states grown as hard discs (event-driven), not quenched by FIRE
# (dem-4: forces summed per grain block, thread-count independent; dem-5 keeps its force arithmetic)


#: Fewest grains accepted (a periodic box must exceed four of the largest radii; sizes vary, so a floor is simpler).
MIN_GRAINS = 16

def _finite(name, value, lo=None, hi=None, lo_open=False, hi_open=False):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number; got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite; got {value!r}")
    if lo is not None and (value < lo or (lo_open and value == lo)):
        raise ValueError(f"{name} must be {'>' if lo_open else '>='} {lo}; got {value!r}")
    if hi is not None and (value > hi or (hi_open and value == hi)):
        raise ValueError(f"{name} must be {'<' if hi_open else '<='} {hi}; got {value!r}")


@dataclass(frozen=True)
class ProtocolParams:
    """Every parameter of one assembly. Units: D0 = 1 (median diameter), kn = 1, disc mass = D^2.

    The fields are the cache key (with :data:`DEM_MODEL_VERSION`): anything that changes the packing is here.
    :mod:`quadrons.dem.protocol`'s docstring says what each choice means and why. Every value is checked on
    construction (ValueError naming the field).

    Parameters
    ----------
    n_grains : int
        Number of discs N (>= :data:`MIN_GRAINS`).
    mu : float
        Coulomb friction coefficient of every contact (>= 0).
    initial_phi : float
        Packing fraction :math:`\\phi_0` of the initial state, in (0, 0.9).
    seed : int
        Seed of the size draw and the initial state (>= 0).
    size_sigma : float
        Width of the log-normal diameters, ln D ~ N(0, size_sigma^2) (>= 0; the paper's 0.2).
    sigma_c : float
        Target isotropic stress, force per length in units of kn (> 0).
    kt_ratio : float
        Tangential to normal stiffness, ks / kn (>= 0; the paper's 1/4).
    tol_position : float
        Convergence: largest per-step non-affine displacement of any grain over a window, over the mean diameter
        (> 0).
    tol_force : float
        Convergence: largest per-step change of any contact force over a window, over that step's mean contact
        force (> 0).
    tol_stress : float
        Convergence: :math:`\\max_a |\\sigma_{aa}/\\sigma_c - 1|` (> 0).
    max_steps : int
        Step budget of the run (>= 1).
    inertial_number : float
        Largest inertial number of the compression at the target stress; it sets the servo's largest strain rate
        (> 0).
    servo_gain : float
        Relative gain of the stress servo (> 0).
    gamma_n : float
        Normal contact dashpot, 1/time (force gamma_n m_eff v_n; >= 0).
    gamma_global : float
        Global viscous drag on the peculiar velocities and spins, 1/time (>= 0).
    fire : bool
        FIRE velocity control (instead of, or with, the drag); excludes ``relax_damping``.
    dt_factor : float
        Time step dt = dt_factor sqrt(m_min / kn), m_min the lightest disc's mass (in (0, 0.5]).
    skin : float
        Verlet skin, length units (D0 = 1; > 0).
    check_every : int
        Steps per convergence window (>= 1).
    relax_damping : float
        Cundall local damping alpha in [0, 1) of the contact-carrying grains once the compaction is over; 0: off
        (then left out of :meth:`to_dict`, with ``relax_stress``).
    relax_stress : float
        The compaction is over once :math:`\\max_a |\\sigma_{aa}/\\sigma_c - 1|` is below this (> 0); used only with
        ``relax_damping``.
    servo_gain_dev : float
        Gain of the servo on the stress anisotropy (>= 0); 0: each length follows its own normal stress (then left
        out of :meth:`to_dict`).
    """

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
    inertial_number: float = 1e-3  # largest inertial number of the compression
    servo_gain: float = 1.0        # relative gain of the stress servo
    gamma_n: float = 0.5           # normal dashpot, 1/time
    gamma_global: float = 0.005    # global drag on peculiar velocities, 1/time
    fire: bool = False             # FIRE velocity control (instead of, or with, the drag)
    dt_factor: float = 0.2         # dt = dt_factor sqrt(m_min / kn); 0.1 up to issue 17 (protocol.py, item 5)
    skin: float = 0.3              # Verlet skin / D0
    check_every: int = 1000        # steps per convergence window
    # Protocol candidates of issue 17 (off by default; left out of to_dict, so of the cache key, when off):
    relax_damping: float = 0.0     # Cundall local damping of contact-carrying grains after the compaction (0: off)
    relax_stress: float = 0.01     # the compaction is over once max_a |sigma_aa / sigma_c - 1| < this
    servo_gain_dev: float = 0.0    # gain of the servo on the stress anisotropy (0: per-axis servo)

    def __post_init__(self):
        if isinstance(self.n_grains, bool) or int(self.n_grains) != self.n_grains:
            raise ValueError(f"n_grains must be an integer; got {self.n_grains!r}")
        if self.n_grains < MIN_GRAINS:
            raise ValueError(f"n_grains must be >= {MIN_GRAINS} (too small for a periodic box); got {self.n_grains}")
        _finite("mu", self.mu, lo=0.0)
        _finite("initial_phi", self.initial_phi, lo=0.0, hi=0.9, lo_open=True, hi_open=True)
        if isinstance(self.seed, bool) or int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer; got {self.seed!r}")
        _finite("size_sigma", self.size_sigma, lo=0.0)
        _finite("sigma_c", self.sigma_c, lo=0.0, lo_open=True)
        _finite("kt_ratio", self.kt_ratio, lo=0.0)
        for name in ("tol_position", "tol_force", "tol_stress", "inertial_number", "dt_factor", "skin", "servo_gain"):
            _finite(name, getattr(self, name), lo=0.0, lo_open=True)
        _finite("gamma_n", self.gamma_n, lo=0.0)
        _finite("relax_damping", self.relax_damping, lo=0.0, hi=1.0, hi_open=True)
        _finite("relax_stress", self.relax_stress, lo=0.0, lo_open=True)
        _finite("servo_gain_dev", self.servo_gain_dev, lo=0.0)
        if self.relax_damping > 0 and self.fire:
            raise ValueError("relax_damping and fire exclude each other (both control the relaxation); got both")
        _finite("gamma_global", self.gamma_global, lo=0.0)
        if self.dt_factor > 0.5:
            raise ValueError(f"dt_factor must be <= 0.5 (stability of the contact springs); got {self.dt_factor}")
        for name in ("max_steps", "check_every"):
            val = getattr(self, name)
            if isinstance(val, bool) or int(val) != val or val < 1:
                raise ValueError(f"{name} must be a positive integer; got {val!r}")

    def to_dict(self) -> dict:
        """Canonical plain-type dict (the cache key's input)."""
        d = asdict(self)
        for f in fields(self):
            if f.type in ("int",) or isinstance(d[f.name], (np.integer,)):
                d[f.name] = int(d[f.name])
        d["n_grains"] = int(d["n_grains"])
        d["seed"] = int(d["seed"])
        d["max_steps"] = int(d["max_steps"])
        d["check_every"] = int(d["check_every"])
        d["fire"] = bool(d["fire"])
        for k in ("mu", "initial_phi", "size_sigma", "sigma_c", "kt_ratio", "tol_position", "tol_force",
                  "tol_stress", "inertial_number", "servo_gain", "gamma_n", "gamma_global", "dt_factor", "skin",
                  "relax_damping", "relax_stress", "servo_gain_dev"):
            d[k] = float(d[k])
        # fields added after packings were cached: absent when they change nothing, so every earlier key holds
        for k, off in OFF_UNLESS.items():
            if d[k] == off:
                for name in ONLY_WITH.get(k, ()) + (k,):
                    d.pop(name, None)
        return d


#: Fields left out of :meth:`ProtocolParams.to_dict` (so of the cache key) at the value that switches them off.
OFF_UNLESS = {"relax_damping": 0.0, "servo_gain_dev": 0.0}
#: Fields that mean something only with another: left out with it.
ONLY_WITH = {"relax_damping": ("relax_stress",)}
