"""Fakes of the DEM for the tests of the ensemble, the cache and the command line, and a look at a pool's workers.

A fake runner returns a small synthetic packing at once (:func:`fake_packing`), so those tests do not depend on the
engine; the ``fake`` fixture of ``conftest.py`` installs :func:`fake_run_protocol` and :func:`fake_initial_state`
in :mod:`quadrons.dem.protocol` and clears the records below. The functions are module-level, so a process pool can
pickle them by name (its spawned workers find this module on the ``sys.path`` they inherit).
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np

import quadrons.dem.protocol as protocol
from quadrons.dem.protocol import ProtocolParams
from quadrons.network import contact_network
from quadrons.packing import Packing

#: (params, checkpoint, progress) of each call of :func:`fake_run_protocol` in this process, in order.
CALLS: list[tuple] = []
_LOCK = threading.Lock()


def fake_packing(params: ProtocolParams) -> Packing:
    """A triangular lattice of touching discs with one seeded rattler in a hole; metadata like the protocol's."""
    nx, ny = 6, 4
    j, i = np.mgrid[0:ny, 0:nx]
    pos = np.column_stack([(i + 0.5 * (j % 2)).ravel(), (j * np.sqrt(3) / 2).ravel()])
    box = np.array([nx, ny * np.sqrt(3) / 2])
    rng = np.random.default_rng(params.seed)
    hole = pos[0] + np.array([0.5, np.sqrt(3) / 6]) + rng.uniform(-0.01, 0.01, 2)
    positions = np.vstack([pos, hole])
    radii = np.append(np.full(nx * ny, 0.5), 0.05)
    p = Packing(positions=positions, radii=radii, box=box)
    contacts = contact_network(p, tol=1e-9).contacts
    forces = np.tile([params.mu, 1.0], (contacts.shape[0], 1))
    meta = {"params": params.to_dict(), "model_version": protocol.DEM_MODEL_VERSION, "steps": 100 + params.seed,
            "wall_s": 0.25, "convergence": {"stress_error": 1e-4}}
    return Packing(positions=positions, radii=radii, box=box, contacts=contacts, forces=forces, metadata=meta)


INITIAL: dict = {}  # the initial state each fake run was handed, by params
RELAXED: list = []  # the params of each fake relaxation


def fake_run_protocol(params, checkpoint=None, progress=True, initial_cache=None, initial=None, **_):
    """In place of :func:`quadrons.dem.protocol.run_protocol`: records the call (:data:`CALLS`, :data:`INITIAL`) and
    returns :func:`fake_packing`."""
    # **_: run()'s stop hook and keep_checkpoint, which a fake that returns at once has no use for
    with _LOCK:
        CALLS.append((params, checkpoint, progress))
        INITIAL[params] = initial
    return fake_packing(params)


_REAL_INITIAL_STATE = protocol.initial_state


def fake_initial_state(params, cache_dir=None):
    """The protocol's own initial state (hard discs grown to phi0: a fraction of a second at these sizes), counted:
    what the ensemble's growth tasks return. The cache is left to the ensemble."""
    with _LOCK:
        RELAXED.append(params)
    return _REAL_INITIAL_STATE(params)


def spec(**kw):
    """Protocol parameters: N = 200, mu = 0.5, phi0 = 0.82, seed 0, with the changes ``kw``."""
    base = dict(n_grains=200, mu=0.5, initial_phi=0.82, seed=0)
    base.update(kw)
    return ProtocolParams(**base)


def same_packing(a: Packing, b: Packing) -> bool:
    """Whether two packings have equal arrays (positions, radii, box, contacts, forces) and equal metadata."""
    return all(
        np.array_equal(getattr(a, k), getattr(b, k)) for k in ("positions", "radii", "box", "contacts", "forces")
    ) and a.metadata == b.metadata


def pool_workers(parent: int) -> list[int]:
    """Process ids of the spawned multiprocessing workers (``spawn_main`` in the command line) whose parent is
    ``parent``, read from ``/proc`` (Linux)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            cmd = (stat.parent / "cmdline").read_bytes()
        except OSError:
            continue
        if int(fields[1]) == parent and b"spawn_main" in cmd:
            out.append(int(stat.parent.name))
    return out
