"""What the evidence modules share: the initial states in order, and the assemblies the paper's figures show.

Records are read through :mod:`quadrons.structure` (``record_scalar``, ``record_state``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..assemblies import INITIAL_STATES, PAPER_STATES

__all__ = ["STATES", "paper_subset"]


#: The initial states, in the paper's order (LIS, IIS, DIS).
STATES = tuple(INITIAL_STATES)


def paper_subset(assemblies: Sequence[Any]) -> list:
    """The assemblies of the paper's figures (its states LIS and DIS, :data:`~quadrons.assemblies.PAPER_STATES`)
    where any is present, else all of them."""
    present = {s.initial_state for s in assemblies}
    states = [s for s in PAPER_STATES if s in present]
    return [s for s in assemblies if not states or s.initial_state in states]
