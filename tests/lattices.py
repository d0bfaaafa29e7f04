"""Lattice packings the tests build: exact contact networks, coordination and packing fractions known in closed form.

The builders keep the numbers of the test modules they came from (grain order, shifts, jitter): tests compare
against them bit for bit.
"""

from __future__ import annotations

import numpy as np

from quadrons.packing import Packing


def triangular_lattice(nx: int = 8, ny: int = 6, d: float = 1.0, *, shift=(0.0, 0.0), jitter: float = 0.0,
                       seed: int = 0) -> Packing:
    """Equal discs of diameter ``d`` on a triangular lattice filling a periodic box, touching their six neighbours.

    Row j (of ``ny``, even for the lattice to close across the box) holds ``nx`` grains at x = (i + (j mod 2)/2) d,
    y = j d sqrt(3)/2; grain i + j nx. No contact list: contacts come from the geometry (each pair at contact to
    rounding, so a tolerance decides them).

    Parameters
    ----------
    nx, ny : int
        Grains per row, rows.
    d : float
        Diameter = lattice spacing (length units).
    shift : (float, float)
        Added to every position (then wrapped into the box).
    jitter : float
        Standard deviation of a Gaussian displacement of each coordinate (length units), drawn from
        ``np.random.default_rng(seed)``; 0 for the perfect lattice.
    seed : int
        Seed of the jitter.

    Returns
    -------
    Packing
        N = nx ny grains, radii d/2, box (nx d, ny d sqrt(3)/2): packing fraction pi / (2 sqrt 3).
    """
    j, i = np.mgrid[0:ny, 0:nx]
    x = (i + 0.5 * (j % 2)) * d
    y = j * d * np.sqrt(3) / 2
    box = np.array([nx * d, ny * d * np.sqrt(3) / 2])
    pos = np.column_stack([x.ravel(), y.ravel()])
    if jitter:
        pos = pos + jitter * np.random.default_rng(seed).standard_normal(pos.shape)
    pos = pos + np.asarray(shift)
    return Packing(positions=pos, radii=np.full(nx * ny, d / 2), box=box)


def square_lattice(n: int = 7, d: float = 1.0, shift=(0.0, 0.0)) -> Packing:
    """Equal discs of diameter ``d`` on an n x n square lattice filling a periodic box, touching their four
    neighbours.

    Parameters
    ----------
    n : int
        Grains per row and rows; grain i + j n sits at ((i, j) d + ``shift``).
    d : float
        Diameter = lattice spacing (length units).
    shift : (float, float)
        Added to every position (then wrapped into the box).

    Returns
    -------
    Packing
        N = n^2 grains, radii d/2, box (n d, n d), no contact list: packing fraction pi / 4.
    """
    j, i = np.mgrid[0:n, 0:n]
    pos = np.column_stack([i.ravel(), j.ravel()]) * d + np.asarray(shift)
    return Packing(positions=pos, radii=np.full(n * n, d / 2), box=np.array([n * d, n * d]))


def square_grid(nx: int, ny: int, d: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions and the nearest-neighbour contact list of a periodic nx x ny square lattice (a graph, no radii).

    Parameters
    ----------
    nx, ny : int
        Columns and rows; grain index = row nx + col.
    d : float
        Lattice spacing (length units).

    Returns
    -------
    positions : ndarray, shape (nx ny, 2)
        (col d, row d), floats.
    contacts : ndarray, shape (2 nx ny, 2)
        Each grain with its right then (after all of those) its upper neighbour, across the box where it wraps;
        pairs as built, not sorted (i > j where the neighbour wraps).
    box : ndarray, shape (2,)
        (nx d, ny d).
    """
    rows, cols = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    pos = np.column_stack([cols.ravel() * d, rows.ravel() * d]).astype(float)
    idx = rows * nx + cols
    right = np.column_stack([idx.ravel(), (rows * nx + (cols + 1) % nx).ravel()])
    up = np.column_stack([idx.ravel(), (((rows + 1) % ny) * nx + cols).ravel()])
    return pos, np.vstack([right, up]), np.array([nx * d, ny * d])


def compressed_triangular_lattice(nx: int = 8, ny: int = 8,
                                  spacing: float = 0.99) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit discs (r = 0.5) on a triangular lattice with nearest-neighbour distance ``spacing``: every grain has six
    contacts with overlap 1 - spacing, and the forces balance exactly.

    Grain order and offset are not :func:`triangular_lattice`'s: grain j + i ny (column by column), every position
    shifted by (0.25, 0.25).

    Parameters
    ----------
    nx, ny : int
        Grains per row, rows (ny even).
    spacing : float
        Nearest-neighbour distance (length units), below the diameter 1.

    Returns
    -------
    x : ndarray, shape (nx ny, 2)
        Positions.
    r : ndarray, shape (nx ny,)
        Radii, all 0.5.
    box : ndarray, shape (2,)
        (nx spacing, ny spacing sqrt(3)/2).
    """
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    x = np.stack([(i + 0.5 * (j % 2)) * spacing, j * spacing * np.sqrt(3) / 2], axis=-1).reshape(-1, 2)
    box = np.array([nx * spacing, ny * spacing * np.sqrt(3) / 2])
    return x + 0.25, np.full(nx * ny, 0.5), box
