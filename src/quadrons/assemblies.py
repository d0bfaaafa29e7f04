"""The paper's assemblies, how they are named, and the numbers the paper prints about them.

The one home of these names and constants: every other module imports them from here. This module imports
nothing of the package (and no numba), so the lightest reader (a figure, a digest, a verdict) can use it.

The paper (Matsushima & Blumenfeld, Section II) makes three initial states, loose, intermediate and dense, at
packing fractions :math:`\\phi_0` = 0.76, 0.82 and 0.84, and from each of them one assembly per friction
coefficient :math:`\\mu \\in \\{0.01, 0.1, 0.2, 0.5, 10\\}`. An assembly is named
``"<state>-mu<mu>-s<seed>"`` (:func:`assembly_key`), e.g. ``"LIS-mu10-s0"``.

Attributes
----------
INITIAL_STATES : dict str -> float
    The named initial states and their packing fractions :math:`\\phi_0`.
MU_VALUES : tuple of float
    The paper's five friction coefficients.
PAPER_MU001 : dict str -> (float, float)
    The paper's only printed :math:`(\\bar z, \\phi)` values: its three :math:`\\mu = 0.01` assemblies (Section III).
PAPER_STATES : tuple of str
    The initial states of the paper's Figs. 6, 10 and 11 ("all the 10 systems generated from LIS and DIS").
PAPER_SIGMA_R : float
    The paper's fitted width :math:`\\sigma_r` of the :math:`Q(e)` master curve (Eq. 14).
PAPER_E_CUT : float
    The cut :math:`e'_c` of that truncated Gaussian. The paper prints :math:`e'_{min} = 0.076`; its normalisation
    is consistent only with a cut at :math:`e' = -0.076` (``NOTES.md`` item 5).
"""

from __future__ import annotations

import math

__all__ = ["INITIAL_STATES", "MU_VALUES", "PAPER_MU001", "PAPER_STATES", "PAPER_SIGMA_R", "PAPER_E_CUT",
           "state_name", "assembly_key", "assembly_label"]

#: Named initial states of the paper: loose, intermediate and dense, and their packing fractions phi0.
INITIAL_STATES = {"LIS": 0.76, "IIS": 0.82, "DIS": 0.84}

#: The paper's friction coefficients.
MU_VALUES = (0.01, 0.1, 0.2, 0.5, 10.0)

#: The paper's only printed (z_mean, phi) values: the three mu = 0.01 assemblies (Section III).
PAPER_MU001 = {"LIS": (3.941, 0.840), "IIS": (3.944, 0.842), "DIS": (3.943, 0.843)}

#: The paper's systems of Figs. 6, 10 and 11 ("all the 10 systems generated from LIS and DIS").
PAPER_STATES = ("LIS", "DIS")

#: The paper's fitted width of the Q(e) master curve (Eq. 14).
PAPER_SIGMA_R = 0.082

#: The cut of the truncated Gaussian (Eq. 14): the paper prints e'_min = 0.076; its normalisation is consistent
#: only with a cut at e' = -0.076 (``NOTES.md`` item 5).
PAPER_E_CUT = -0.076


def state_name(initial_phi: float) -> str:
    """Name of the initial state at packing fraction ``initial_phi``.

    Parameters
    ----------
    initial_phi : float
        Packing fraction of the initial state.

    Returns
    -------
    str
        ``"LIS"`` (0.76), ``"IIS"`` (0.82) or ``"DIS"`` (0.84), matched to within 1e-9; any other value is named
        by its packing fraction to three decimals, ``"phi0=0.800"``.

    Examples
    --------
    >>> state_name(0.84), state_name(0.8)
    ('DIS', 'phi0=0.800')
    """
    initial_phi = float(initial_phi)
    for name, phi0 in INITIAL_STATES.items():
        if math.isclose(initial_phi, phi0, abs_tol=1e-9):
            return name
    return f"phi0={initial_phi:.3f}"


def assembly_key(state: str, mu: float, seed: int) -> str:
    """The name of one assembly: ``"<state>-mu<mu>-s<seed>"``, mu written with ``%g``.

    Parameters
    ----------
    state : str
        Initial-state name (:func:`state_name`).
    mu : float
        Friction coefficient.
    seed : int
        Realisation.

    Examples
    --------
    >>> assembly_key("LIS", 10.0, 0)
    'LIS-mu10-s0'
    """
    return f"{state}-mu{float(mu):g}-s{int(seed)}"


def assembly_label(initial_phi: float, mu: float, seed: int) -> str:
    """:func:`assembly_key` of the assembly grown from the initial state at ``initial_phi``.

    Parameters
    ----------
    initial_phi : float
        Packing fraction of the initial state, named by :func:`state_name`.
    mu : float
        Friction coefficient.
    seed : int
        Realisation.

    Returns
    -------
    str
        ``"<state>-mu<mu>-s<seed>"``.

    Examples
    --------
    >>> assembly_label(0.76, 0.1, 2)
    'LIS-mu0.1-s2'
    """
    return assembly_key(state_name(initial_phi), mu, seed)
