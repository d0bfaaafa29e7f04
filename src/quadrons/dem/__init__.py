"""The 2D discrete-element engine: polydisperse frictional discs in a doubly periodic box.

Modules: ``neighbours`` (cell + Verlet lists, tangential history carried across rebuilds), ``forces``
(Cundall-Strack linear contact law), ``integrate`` (velocity Verlet), ``box`` (minimum image, stress, servo),
``protocol`` (initial states, compression, convergence, checkpoints). Knows nothing of quadrons.
"""

from . import _kernel_cache

_kernel_cache.check()  # before any kernel module is imported: numba's cache does not see edits across modules
