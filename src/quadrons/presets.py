"""Named scales of the paper's ensemble: ``smoke`` (CI), ``default`` (the book on a laptop), ``paper``.

Every preset holds all 15 assemblies of the paper's Section III: the three initial states
(LIS, IIS, DIS at phi0 = 0.76, 0.82, 0.84) x the five friction coefficients mu in {0.01, 0.1, 0.2, 0.5, 10}, for each
of its seeds. The three initial states share **one box size**, so the grain count varies with phi0: a preset names a
reference count ``n_ref`` at IIS (phi0 = 0.82) and

.. math:: N(\\phi_0) = \\mathrm{round}(n_\\mathrm{ref}\\,\\phi_0 / 0.82)

(half up). At paper scale, n_ref = 21,400 gives N = 19,834, 21,400 and 21,922 (the paper's "about 21,400 +- 1,000").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Iterable

from .assemblies import INITIAL_STATES, MU_VALUES
from .dem.params import ProtocolParams

__all__ = ["MU_VALUES", "REFERENCE_PHI", "Preset", "PRESETS", "get_preset", "n_grains_for", "preset_names"]

#: phi0 at which a preset's ``n_ref`` applies (the intermediate initial state, IIS).
REFERENCE_PHI = INITIAL_STATES["IIS"]


def n_grains_for(n_ref: int, initial_phi: float) -> int:
    """Grain count at ``initial_phi`` in the box that holds ``n_ref`` grains at phi0 = 0.82 (rounded half up).

    Parameters
    ----------
    n_ref : int
        Grain count at :data:`REFERENCE_PHI` (IIS, phi0 = 0.82).
    initial_phi : float
        Packing fraction :math:`\\phi_0` of the initial state.

    Returns
    -------
    int
        :math:`\\lfloor n_\\mathrm{ref}\\,\\phi_0 / 0.82 + 1/2 \\rfloor` (the module docstring's N(phi0)).

    Examples
    --------
    >>> n_grains_for(21400, 0.76), n_grains_for(21400, 0.84)
    (19834, 21922)
    """
    return int(math.floor(n_ref * float(initial_phi) / REFERENCE_PHI + 0.5))


@dataclass(frozen=True)
class Preset:
    """One scale of the ensemble.

    Attributes
    ----------
    name : str
    n_ref : int
        Grain count at phi0 = 0.82 (IIS); other initial states scale as :func:`n_grains_for`.
    mu_values : tuple of float
        Friction coefficients.
    initial_states : tuple of str
        Keys of :data:`quadrons.assemblies.INITIAL_STATES` ("LIS", "IIS", "DIS").
    seeds : tuple of int
        Realisations per assembly.
    params_overrides : tuple of (str, value)
        Extra :class:`ProtocolParams` fields fixed by the preset (e.g. ``max_steps``); empty = the defaults.
    description : str
    fcm_cells : int
        Accepted free cells per cell order for the free cell model's chapters (:mod:`quadrons.freecell`).
    """

    name: str
    n_ref: int
    mu_values: tuple[float, ...] = MU_VALUES
    initial_states: tuple[str, ...] = tuple(INITIAL_STATES)
    seeds: tuple[int, ...] = (0,)
    params_overrides: tuple[tuple[str, Any], ...] = ()
    description: str = ""
    fcm_cells: int = 200_000

    @property
    def initial_phis(self) -> tuple[float, ...]:
        """phi0 of each initial state, in ``initial_states`` order."""
        return tuple(INITIAL_STATES[s] for s in self.initial_states)

    def n_grains(self, initial_phi: float, n_ref: int | None = None) -> int:
        """Grain count at ``initial_phi`` (see :func:`n_grains_for`).

        Parameters
        ----------
        initial_phi : float
            Packing fraction :math:`\\phi_0` of the initial state.
        n_ref : int, optional
            Grain count at phi0 = 0.82; default the preset's ``n_ref``.

        Returns
        -------
        int
        """
        return n_grains_for(self.n_ref if n_ref is None else n_ref, initial_phi)

    def specs(
        self,
        mu_values: Iterable[float] | None = None,
        initial_phis: Iterable[float] | None = None,
        seeds: Iterable[int] | None = None,
        n_grains: int | None = None,
    ) -> list[ProtocolParams]:
        """The grid of runs: initial state (outer) x mu x seed (inner).

        Parameters
        ----------
        mu_values, initial_phis, seeds : iterables, optional
            Replace the preset's values (a notebook's parameters). ``initial_phis`` are packing fractions, not names.
        n_grains : int, optional
            Replaces ``n_ref``, the grain count at phi0 = 0.82; the other initial states still scale with phi0 so
            all runs share one box size.

        Returns
        -------
        list of ProtocolParams
        """
        mus = tuple(float(m) for m in (self.mu_values if mu_values is None else mu_values))
        phis = tuple(float(p) for p in (self.initial_phis if initial_phis is None else initial_phis))
        seeds_ = tuple(self.seeds if seeds is None else seeds)
        for s in seeds_:
            if isinstance(s, bool) or int(s) != s:
                raise ValueError(f"seeds must be integers; got {s!r}")
        n_ref = self.n_ref if n_grains is None else n_grains
        if isinstance(n_ref, bool) or int(n_ref) != n_ref or n_ref < 1:
            raise ValueError(f"n_grains must be a positive integer; got {n_ref!r}")
        overrides = dict(self.params_overrides)
        out = []
        for phi0 in phis:
            for mu in mus:
                for seed in seeds_:
                    out.append(
                        ProtocolParams(
                            n_grains=n_grains_for(int(n_ref), phi0), mu=mu, initial_phi=phi0, seed=int(seed), **overrides
                        )
                    )
        return out

    def with_(self, **changes: Any) -> "Preset":
        """A copy with some fields changed.

        Parameters
        ----------
        **changes
            New values of :class:`Preset` fields, by name (``dataclasses.replace``: TypeError for an unknown one).

        Returns
        -------
        Preset
        """
        return replace(self, **changes)


#: The named presets. ``smoke`` must run its 15 assemblies in a couple of minutes on CI's 2 cores (the lead tunes
#: n_ref); ``default`` builds the book on a laptop in minutes; ``paper`` is the paper's size.
PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset("smoke", n_ref=200, description="CI: a few hundred discs per assembly", fcm_cells=20_000),
        Preset("default", n_ref=2000, description="the book on a laptop: a few thousand discs per assembly",
               fcm_cells=200_000),
        Preset("paper", n_ref=21400, description="the paper's size: about 21,400 +- 1,000 discs per assembly",
               fcm_cells=1_000_000),
    )
}


def preset_names() -> list[str]:
    """The names of :data:`PRESETS`, in their order (``smoke``, ``default``, ``paper``).

    Returns
    -------
    list of str
    """
    return list(PRESETS)


def get_preset(name: str) -> Preset:
    """The preset called ``name`` (``smoke``, ``default`` or ``paper``).

    Parameters
    ----------
    name : str
        A key of :data:`PRESETS`.

    Returns
    -------
    Preset

    Raises
    ------
    ValueError
        For an unknown name, listing the valid ones.
    """
    try:
        return PRESETS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown preset {name!r}; valid presets: {', '.join(PRESETS)}") from None
