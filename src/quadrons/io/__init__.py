"""Reading packing files: our ``.npz`` and LAMMPS' dump and data files; the format is told by the content.

The readers check the file and return the arguments of a :class:`~quadrons.packing.Packing` (:class:`Read`), which
:meth:`Packing.load <quadrons.packing.Packing.load>` and :func:`~quadrons.packing.lammps_frames` then build and check;
this package imports nothing of :mod:`quadrons.packing`.

File formats (stable; DESIGN.md "File formats")
-----------------------------------------------
Our ``.npz``:
    ``positions`` (N, 2) float64 in [0, Lx) x [0, Ly); ``radii`` (N,); ``box`` (2,) = (Lx, Ly); optional ``tilt``
    (a 0-d float, the xy tilt of a sheared box: the lattice is spanned by (Lx, 0) and (tilt, Ly); written only when
    non-zero, absent = 0; positions then lie in that parallelogram); optional ``periodic`` (2,) bool, the periodic
    axes (written only for a bounded box, absent = both periodic; positions along a bounded axis lie in [0, L]);
    ``contacts`` (M, 2) int64 with i < j, force-carrying; ``forces`` (M, 2), the force on grain i from grain j;
    ``metadata`` a JSON string (a 0-d unicode array). ``contacts`` and ``forces`` may be absent: a file without
    ``contacts`` gets them from geometry (overlap > -tol, :func:`quadrons.network.contacts_from_geometry`).
A 2D LAMMPS ``dump custom`` text file, plain or gzip-compressed:
    ``ITEM: TIMESTEP`` / ``ITEM: NUMBER OF ATOMS`` / ``ITEM: BOX BOUNDS pp pp pp`` (orthogonal, periodic in x and
    y) or ``ITEM: BOX BOUNDS xy xz yz pp pp pp`` (triclinic: a sheared, Lees-Edwards box; its bounds lines are the
    bounding box and the tilts, and only ``xy`` may be non-zero, as in any 2D LAMMPS run) / ``ITEM: ATOMS id ...
    x y ... radius`` (or ``diameter``; coordinates ``x y``, ``xu yu``, scaled ``xs ys`` or ``xsu ysu``). The file is
    streamed frame by frame: the last frame is used unless another is asked for (:meth:`Packing.load`'s
    ``frame``; :func:`lammps_frames` yields each); a non-periodic axis (``ff``, ``fs``, ``sm``, ...: walls or a
    shrink-wrapped box) is read as bounded (:attr:`Packing.periodic`); positions are shifted to the box origin and
    wrapped along the periodic axes; grains are
    ordered by atom id. A ``z`` column (or ``zu``, ``zs``, ``zsu``) must be constant (a 2D run). A LAMMPS dump
    carries no contacts.
A LAMMPS data file (``write_data``; plain or gzip) of ``atom_style sphere``:
    a title line, a header with ``N atoms`` and the ``xlo xhi`` / ``ylo yhi`` bounds (an ``xy xz yz`` line may
    give an xy tilt; xz and yz must be zero), and an ``Atoms`` section ``id type diameter density x y z
    [ix iy iz]`` (other sections are skipped). A data file does not record the boundary conditions: the box is
    read as periodic in x and y (``quadrons analyze --boundary`` says otherwise).

Every problem with a file or with the arrays raises a one-line :class:`ValueError` naming it.

"""

from __future__ import annotations

import gzip
import os
import zlib
from pathlib import Path
from typing import Iterator

import numpy as np

from ..checks import one_line
from ._read import Read
from .lammps import lammps_chunks, looks_like_lammps_data, parse_lammps_frame, read_lammps_data, read_lammps_dump
from .npz import read_npz

__all__ = ["Read", "file_kind", "read", "frames"]


def file_kind(path: Path) -> str:
    """"npz", "lammps" or "lammps-data" (plain or gzip) from the first bytes of ``path``; a one-line ValueError
    otherwise.

    Parameters
    ----------
    path : Path
        The file.

    Returns
    -------
    str
        ``"npz"`` (a zip archive), ``"lammps"`` (a dump: it starts with ``ITEM``) or ``"lammps-data"`` (a data
        file: a header line ``N atoms`` after the title).

    Raises
    ------
    ValueError
        The file is missing, a directory, unreadable, empty, a corrupt gzip file, or of none of these kinds.
    """
    try:
        with open(path, "rb") as fh:
            head = fh.read(4)
        if head.startswith(b"\x1f\x8b"):  # gzip (LAMMPS writes dump.gz compressed): a compressed dump
            try:
                with gzip.open(path, "rb") as fh:
                    inner = fh.read(4)
            except (OSError, EOFError, zlib.error) as exc:
                raise ValueError(f"gzip file {str(path)!r} is truncated or corrupt: {one_line(exc)}") from None
            if inner.startswith(b"ITEM"):
                return "lammps"
            if looks_like_lammps_data(path, gzip.open):
                return "lammps-data"
            raise ValueError(f"gzip file {str(path)!r} holds neither a LAMMPS dump (which starts with 'ITEM:') nor "
                             f"a LAMMPS data file")
    except FileNotFoundError:
        raise ValueError(f"packing file {str(path)!r} does not exist") from None
    except IsADirectoryError:
        raise ValueError(f"packing file {str(path)!r} is a directory") from None
    except OSError as exc:
        raise ValueError(f"cannot read packing file {str(path)!r}: {one_line(exc)}") from None
    if head.startswith(b"PK"):
        return "npz"
    if head.startswith(b"ITEM"):
        return "lammps"
    if not head:
        raise ValueError(f"packing file {str(path)!r} is empty")
    if looks_like_lammps_data(path, open):
        return "lammps-data"
    raise ValueError(
        f"packing file {str(path)!r} is neither a .npz archive, nor a LAMMPS dump (which starts with 'ITEM:'), nor a "
        f"LAMMPS data file (a title line, then a header with 'N atoms')"
    )


def read(path: str | os.PathLike, frame: int | None = None) -> Read:
    """The packing in the file at ``path``, frame ``frame`` of a LAMMPS dump (0-based, negative from the end;
    default the last; an ``.npz`` or data file holds one: frame 0 or -1), as :class:`Read`; a one-line ValueError
    naming what is wrong with the file (see :meth:`quadrons.packing.Packing.load`).

    Parameters
    ----------
    path : path-like
        The packing file; its kind is told by its content (:func:`file_kind`).
    frame : int, optional
        The frame of a LAMMPS dump; for an ``.npz`` or data file only None, 0 or -1.

    Returns
    -------
    Read
        The arguments of the packing, not yet checked.
    """
    if frame is not None and (isinstance(frame, bool) or not isinstance(frame, (int, np.integer))):
        raise ValueError(f"frame must be an integer; got {frame!r}")
    path = Path(path)
    kind = file_kind(path)
    if kind in ("npz", "lammps-data"):
        if frame not in (None, 0, -1):
            what = "an .npz" if kind == "npz" else "a LAMMPS data file"
            raise ValueError(f"packing file {str(path)!r} is {what}, which holds one packing: frame {frame} "
                             f"does not exist")
        return read_npz(path) if kind == "npz" else read_lammps_data(path)
    return read_lammps_dump(path, frame)


def frames(path: str | os.PathLike) -> Iterator[Read]:
    """Every frame of a LAMMPS dump (plain or gzip), in file order, streamed; an ``.npz`` or data file yields its
    one packing. A bad frame raises its one-line ValueError when it is reached.

    Parameters
    ----------
    path : path-like
        The packing file.

    Yields
    ------
    Read
        Each frame's packing arguments, not yet checked.
    """
    path = Path(path)
    kind = file_kind(path)
    if kind in ("npz", "lammps-data"):
        yield read_npz(path) if kind == "npz" else read_lammps_data(path)
        return
    where = f"LAMMPS dump {str(path)!r}"
    for index, (first, lines) in enumerate(lammps_chunks(path, where)):
        yield parse_lammps_frame(path, where, lines, first, index, f"frame {index}")
