"""LAMMPS files: ``dump custom`` text files (plain or gzip, streamed frame by frame) and ``write_data`` files of
``atom_style sphere`` (:mod:`quadrons.io` describes both).
"""

from __future__ import annotations

import collections
import gzip
import math
import re
import zlib
from pathlib import Path
from typing import Iterator

import numpy as np

from ..checks import first_bad_row, one_line
from ._read import Read

__all__ = ["looks_like_lammps_data", "read_lammps_data", "lammps_chunks", "read_lammps_dump", "parse_lammps_frame"]


def looks_like_lammps_data(path: Path, opener) -> bool:
    """Whether the start of ``path`` reads as a LAMMPS data file: after the title line, a header line 'N atoms'.

    Parameters
    ----------
    path : Path
        The file.
    opener : callable
        ``open`` or ``gzip.open``; called as ``opener(path, "rb")``.

    Returns
    -------
    bool
        True if one of lines 2-60 of its first 8192 bytes is ``N atoms`` (comments stripped); False also when the
        file cannot be read.
    """
    try:
        with opener(path, "rb") as fh:
            head = fh.read(8192)
    except (OSError, EOFError, zlib.error):
        return False
    lines = head.decode("utf-8", errors="replace").splitlines()[1:60]
    return any(_DATA_ATOMS.match(line.split("#", 1)[0].strip()) for line in lines)


def _by_atom_id(table: np.ndarray, id_col: int, where: str) -> tuple[np.ndarray, np.ndarray]:
    """The rows of ``table`` in ascending atom id, and the sorted ids; repeated ids are an error."""
    order = np.argsort(table[:, id_col], kind="stable")
    table = table[order]
    ids = table[:, id_col]
    if np.any(ids[1:] == ids[:-1]):
        raise ValueError(f"{where}: atom ids repeat")
    return table, ids


def _require_2d(z: np.ndarray, name: str, tol: float, ids: np.ndarray, where: str) -> None:
    """A 2D LAMMPS run keeps every z at one value: a spread above ``tol`` means a 3D system."""
    if not np.all(np.isfinite(z)):
        raise ValueError(f"{where}: the '{name}' column has non-finite values (atom id "
                         f"{int(ids[first_bad_row(~np.isfinite(z))])})")
    spread = float(np.max(z) - np.min(z))
    if spread > tol:
        raise ValueError(f"{where}: the '{name}' column varies (spread {spread!r}): this is not a 2D packing")

_DATA_ATOMS = re.compile(r"^(\d+)\s+atoms$")

_DATA_BOUNDS = {"xlo xhi": 0, "ylo yhi": 1, "zlo zhi": 2}


def read_lammps_data(path: Path) -> Read:
    """A LAMMPS data file (``write_data``, or one written for ``read_data``) of ``atom_style sphere``: the header's
    atom count and box, the ``Atoms`` section ``id type diameter density x y z [ix iy iz]``. A data file does not
    record the boundary conditions (the input script does): the box is read as periodic in x and y.

    Parameters
    ----------
    path : Path
        The data file, plain or gzip.

    Returns
    -------
    Read
        Positions relative to the box origin (xlo, ylo), radii (half the diameters), box (xhi - xlo, yhi - ylo),
        the xy tilt, grains in ascending atom id; metadata ``source``, ``file``, ``box_origin``, ``boundary``,
        ``coordinate_digits``, ``atom_ids`` (and ``box_tilt_xy`` when tilted).

    Raises
    ------
    ValueError
        One line naming the problem (bad header, no ``Atoms`` section, another atom style, a truncated section,
        repeated ids, a z that varies, an xz or yz tilt, ...).
    """
    where = f"LAMMPS data file {str(path)!r}"
    opener = gzip.open if _is_gzip(path) else open
    try:
        with opener(path, "rt", encoding="utf-8", errors="strict") as fh:
            lines = fh.read().splitlines()
    except (EOFError, zlib.error, gzip.BadGzipFile) as exc:
        raise ValueError(f"{where} is truncated or corrupt: {one_line(exc)}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read {where}: {one_line(exc)}") from None

    def content(line: str) -> str:
        return line.split("#", 1)[0].strip()

    def numeric(text: str) -> bool:
        try:
            float(text.split()[0])
        except (ValueError, IndexError):
            return False
        return True

    n = None
    bounds: dict[int, tuple[float, float]] = {}
    tilts = (0.0, 0.0, 0.0)
    k = 1  # line 0 is the title
    while k < len(lines):
        text = content(lines[k])
        if text and not numeric(text):
            break  # the first section
        if text:
            parts = text.split()
            key = " ".join(p for p in parts if not numeric(p))
            vals = [p for p in parts if numeric(p)]
            try:
                if key == "atoms":
                    n = int(vals[0])
                elif key in _DATA_BOUNDS:
                    lo, hi = float(vals[0]), float(vals[1])
                    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
                        raise ValueError
                    bounds[_DATA_BOUNDS[key]] = (lo, hi)
                elif key == "xy xz yz":
                    tilts = tuple(float(v) for v in vals[:3])
            except (ValueError, IndexError):
                raise ValueError(f"{where}: bad header line {k + 1}: {lines[k].strip()!r}") from None
        k += 1
    if n is None:
        raise ValueError(f"{where} has no 'N atoms' line in its header")
    if n < 1:
        raise ValueError(f"{where} has {n} atoms")
    for a, name in enumerate(("xlo xhi", "ylo yhi")):
        if a not in bounds:
            raise ValueError(f"{where} has no '{name}' line in its header")
    if len(tilts) != 3 or not all(math.isfinite(t) for t in tilts):
        raise ValueError(f"{where}: bad 'xy xz yz' line (three finite tilts needed); got {tilts!r}")
    if tilts[1] != 0.0 or tilts[2] != 0.0:
        raise ValueError(f"{where}: the box is tilted out of the xy plane (xy xz yz = "
                         f"{' '.join(repr(t) for t in tilts)}); a 2D box can only have an xy tilt")
    xy = float(tilts[0])

    # sections: a title line (not a number), then its numeric lines
    atoms_at, style = None, None
    while k < len(lines):
        text = content(lines[k])
        if text and not numeric(text):
            if text == "Atoms":
                atoms_at = k
                comment = lines[k].split("#", 1)[1].strip() if "#" in lines[k] else ""
                style = comment.split()[0] if comment else None
                break
        k += 1
    if atoms_at is None:
        raise ValueError(f"{where} has no 'Atoms' section")
    if style is not None and style != "sphere":
        raise ValueError(f"{where}: its Atoms section is of atom style {style!r}; only 'sphere' (id type diameter "
                         f"density x y z) carries the radii this reader needs")
    rows: list[list[str]] = []
    k = atoms_at + 1
    while k < len(lines) and len(rows) < n:
        text = content(lines[k])
        if text:
            if not numeric(text):
                break
            rows.append(text.split())
        k += 1
    if len(rows) < n:
        raise ValueError(f"{where} is truncated: its Atoms section lists {len(rows)} of {n} atoms")
    ncol = {len(r) for r in rows}
    if ncol - {7, 10}:
        bad = next(i for i, r in enumerate(rows) if len(r) not in (7, 10))
        raise ValueError(f"{where}: Atoms line {bad + 1} has {len(rows[bad])} values; atom style sphere has 7 (id type "
                         f"diameter density x y z) or 10 (with image flags)")
    try:
        table = np.array([r[:7] for r in rows], dtype=np.float64)
    except ValueError as exc:
        raise ValueError(f"{where}: non-numeric atom data ({one_line(exc)})") from None
    table, ids = _by_atom_id(table, 0, where)
    (xlo, xhi), (ylo, yhi) = bounds[0], bounds[1]
    _require_2d(table[:, 6], "z", 1e-9 * max(xhi - xlo, yhi - ylo), ids, where)
    metadata = {
        "source": "lammps-data",
        "file": str(path),
        "box_origin": [xlo, ylo],
        "boundary": "read as periodic in x and y (a data file does not record the boundary)",
        "coordinate_digits": _significant_digits([r[c] for r in rows[:2000] for c in (4, 5)]),
        "atom_ids": ids.astype(np.int64).tolist(),
    }
    if xy != 0.0:
        metadata["box_tilt_xy"] = xy
    return Read(dict(positions=np.column_stack([table[:, 4] - xlo, table[:, 5] - ylo]), radii=0.5 * table[:, 2],
                     box=np.array([xhi - xlo, yhi - ylo]), metadata=metadata, tilt=xy), where)


def _significant_digits(texts: list[str]) -> int:
    """The most significant digits any of ``texts`` (numbers as printed) carries: the precision of the format that
    wrote them (LAMMPS' default dump format ``%g`` prints 6)."""
    best = 0
    for t in texts:
        mant = t.lstrip("+-").split("e")[0].split("E")[0].replace(".", "").lstrip("0")
        best = max(best, len(mant.rstrip("0")) if "." not in t.split("e")[0].split("E")[0] else len(mant))
    return best

#: Coordinate columns of a LAMMPS dump, in order of preference: (x name, y name, scaled?).
_LAMMPS_COORDS = (("x", "y", False), ("xu", "yu", False), ("xs", "ys", True), ("xsu", "ysu", True))

_FRAME_ITEMS = ("ITEM: UNITS", "ITEM: TIME", "ITEM: TIMESTEP")


def lammps_chunks(path: Path, where: str) -> Iterator[tuple[int, list[str]]]:
    """The frames of a dump as (index of its first line in the file, its lines), streamed. A frame begins at its
    first header item (``ITEM: UNITS`` and ``ITEM: TIME`` of dump_modify, or ``ITEM: TIMESTEP``) once the frame
    before has had its ``ITEM: TIMESTEP``.

    Parameters
    ----------
    path : Path
        The dump, plain or gzip.
    where : str
        How messages name the file.

    Yields
    ------
    first : int
        The 0-based index in the file of the frame's first line.
    lines : list of str
        The frame's lines, without their line ends.

    Raises
    ------
    ValueError
        The file is truncated, corrupt, not UTF-8 or unreadable.
    """
    opener = gzip.open if _is_gzip(path) else open
    current: list[str] = []
    first = 0
    has_timestep = False
    try:
        with opener(path, "rt", encoding="utf-8", errors="strict", newline=None) as fh:
            for number, line in enumerate(fh):
                line = line.rstrip("\n")
                item = line.strip()
                if has_timestep and item in _FRAME_ITEMS:
                    yield first, current
                    current, first, has_timestep = [], number, False
                current.append(line)
                if item == "ITEM: TIMESTEP":
                    has_timestep = True
    except (EOFError, zlib.error, gzip.BadGzipFile) as exc:
        raise ValueError(f"{where} is truncated or corrupt: {one_line(exc)}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read {where}: {one_line(exc)}") from None
    if current:
        yield first, current


def _is_gzip(path: Path) -> bool:
    with open(path, "rb") as fh:
        return fh.read(2) == b"\x1f\x8b"


def read_lammps_dump(path: Path, frame: int | None = None) -> Read:
    """Frame ``frame`` (0-based, negative from the end; None: the last) of the LAMMPS dump at ``path``.

    Parameters
    ----------
    path : Path
        The dump, plain or gzip (streamed: only the frames needed are kept).
    frame : int, optional
        The frame; default the last.

    Returns
    -------
    Read
        As :func:`parse_lammps_frame` makes it.

    Raises
    ------
    ValueError
        No such frame, or a bad one.
    """
    where = f"LAMMPS dump {str(path)!r}"
    chunks = lammps_chunks(path, where)
    if frame is not None and frame >= 0:
        count = 0
        for first, lines in chunks:
            if count == frame:
                return parse_lammps_frame(path, where, lines, first, count, f"frame {count}")
            count += 1
        raise ValueError(f"{where} has {count} frames; frame {frame} does not exist")
    keep = 1 if frame is None else -frame
    last: collections.deque = collections.deque(maxlen=keep)
    count = 0
    for chunk in chunks:
        last.append(chunk)
        count += 1
    if len(last) < keep:
        raise ValueError(f"{where} has {count} frames; frame {frame} does not exist")
    first, lines = last[0]
    index = count - keep
    return parse_lammps_frame(path, where, lines, first, index, "the last frame" if keep == 1 else f"frame {index}")


def parse_lammps_frame(path: Path, where: str, lines: list[str], first: int, index: int, label: str) -> Read:
    """One frame's lines (from its first header item to the next frame's) as the arguments of a Packing; ``first``
    is the index of its first line in the file (for messages), ``label`` how messages name it ("the last frame",
    "frame 3").

    Parameters
    ----------
    path : Path
        The dump (recorded in the metadata).
    where : str
        How messages name the file, e.g. ``"LAMMPS dump 'run.dump'"``.
    lines : list of str
        The frame's lines (:func:`lammps_chunks`); its last ``ITEM: TIMESTEP`` starts the header read.
    first : int
        The 0-based index in the file of ``lines[0]``.
    index : int
        The frame's 0-based index in the file (the metadata's ``frame``).
    label : str
        How messages name the frame.

    Returns
    -------
    Read
        Positions relative to the box origin (scaled coordinates unscaled), radii (from ``radius`` or half of
        ``diameter``), box, xy tilt (a triclinic box's bounding box undone), periodic axes (``pp`` per axis),
        grains in ascending atom id; metadata ``source``, ``file``, ``timestep``, ``frame``,
        ``coordinate_digits``, ``box_origin``, ``atom_ids`` (and ``box_tilt_xy``, ``boundary`` where they apply).

    Raises
    ------
    ValueError
        One line naming what is wrong with the frame.
    """
    starts = [k for k, line in enumerate(lines) if line.strip() == "ITEM: TIMESTEP"]
    if not starts:
        raise ValueError(f"{where} has no 'ITEM: TIMESTEP' line")
    k = starts[-1]
    end = len(lines)

    def need(idx: int, what: str) -> str:
        if idx >= end:
            raise ValueError(f"{where} is truncated: {label} ends before {what}")
        return lines[idx]

    def at(idx: int) -> int:  # 1-based line number in the file
        return first + idx + 1

    try:
        timestep = int(need(k + 1, "its timestep").split()[0])
    except (ValueError, IndexError):
        if k + 1 >= end:
            raise
        raise ValueError(f"{where}: bad timestep line {lines[k + 1]!r}") from None
    if not need(k + 2, "'ITEM: NUMBER OF ATOMS'").startswith("ITEM: NUMBER OF ATOMS"):
        raise ValueError(f"{where}: expected 'ITEM: NUMBER OF ATOMS' at line {at(k + 2)}, got {lines[k + 2]!r}")
    try:
        n = int(need(k + 3, "the number of atoms").split()[0])
    except (ValueError, IndexError):
        if k + 3 >= end:
            raise
        raise ValueError(f"{where}: bad number of atoms {lines[k + 3]!r}") from None
    if n < 1:
        raise ValueError(f"{where}: {label} has {n} atoms")

    bounds_line = need(k + 4, "'ITEM: BOX BOUNDS'")
    if not bounds_line.startswith("ITEM: BOX BOUNDS"):
        raise ValueError(f"{where}: expected 'ITEM: BOX BOUNDS' at line {at(k + 4)}, got {bounds_line!r}")
    flags = bounds_line[len("ITEM: BOX BOUNDS"):].split()
    # a triclinic box ("xy xz yz pp pp pp", each bounds line "lo_bound hi_bound tilt")
    triclinic = flags[:3] == ["xy", "xz", "yz"]
    if flags[:2] == ["abc", "origin"]:
        raise ValueError(f"{where}: a general triclinic box ('abc origin', dump_modify triclinic/general yes) is not "
                         f"read; write the dump without triclinic/general (LAMMPS' restricted form, 'xy xz yz')")
    if triclinic:
        flags = flags[3:]
    elif any(f in ("xy", "xz", "yz") for f in flags):
        raise ValueError(f"{where}: unreadable box header {bounds_line.strip()!r}")
    known = {a + b for a in "fsm" for b in "fsm"} | {"pp"}
    for f in flags[:2]:
        if f not in known:
            raise ValueError(f"{where}: unknown boundary {f!r} in {bounds_line.strip()!r} (LAMMPS writes pp, or two of "
                             f"f s m, per axis)")
    periodic = tuple(f == "pp" for f in flags[:2]) if len(flags) >= 2 else (True, True)
    lo_hi = []
    tilts = []
    for a in range(3 if triclinic else 2):
        line = need(k + 5 + a, "the box bounds")
        parts = line.split()
        try:
            lo, hi = float(parts[0]), float(parts[1])
            if triclinic:
                tilts.append(float(parts[2]))
        except (ValueError, IndexError):
            what = " (a triclinic box needs 'lo hi tilt')" if triclinic else ""
            raise ValueError(f"{where}: bad box bounds line {line!r}{what}") from None
        if len(parts) > (3 if triclinic else 2):
            raise ValueError(f"{where}: bad box bounds line {line!r} (too many values)")
        if a == 2:
            break  # the z line of a triclinic box: only its tilt (yz) matters
        if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
            raise ValueError(f"{where}: box bounds must be finite with hi > lo; got {line.strip()!r}")
        lo_hi.append((lo, hi))
    xy = 0.0
    if triclinic:
        xy, xz, yz = tilts
        if xz != 0.0 or yz != 0.0 or not math.isfinite(xy):
            raise ValueError(f"{where}: the box is tilted out of the xy plane (xy, xz, yz = "
                             f"{', '.join(repr(t) for t in tilts)}); a 2D box can only have an xy tilt")
        # a triclinic dump gives the bounding box of the tilted cell (LAMMPS "Triclinic (non-orthogonal)
        # simulation boxes"): xlo = xlo_bound - min(0, xy), xhi = xhi_bound - max(0, xy)
        (blo, bhi) = lo_hi[0]
        lo_hi[0] = (blo - min(0.0, xy), bhi - max(0.0, xy))
        if not lo_hi[0][1] > lo_hi[0][0]:
            raise ValueError(f"{where}: box bounds {blo!r} {bhi!r} leave no room for the tilt xy = {xy!r}")
    atoms_idx = k + 5 + 3
    atoms_line = need(atoms_idx, "'ITEM: ATOMS'")
    if not atoms_line.startswith("ITEM: ATOMS"):
        raise ValueError(f"{where}: expected 'ITEM: ATOMS' at line {at(atoms_idx)}, got {atoms_line!r}")
    columns = atoms_line[len("ITEM: ATOMS"):].split()
    col = {name: c for c, name in enumerate(columns)}
    if "id" not in col:
        raise ValueError(f"{where} has no 'id' column")
    coord = next(((cx, cy, s) for cx, cy, s in _LAMMPS_COORDS if cx in col and cy in col), None)
    if coord is None:
        raise ValueError(f"{where} has no coordinate columns (x y, xu yu, xs ys or xsu ysu)")
    if "radius" in col:
        size_col, size_factor = col["radius"], 1.0
    elif "diameter" in col:
        size_col, size_factor = col["diameter"], 0.5
    else:
        raise ValueError(f"{where} has neither a 'radius' nor a 'diameter' column")

    body = lines[atoms_idx + 1: atoms_idx + 1 + n]
    if len(body) < n:
        raise ValueError(f"{where} is truncated: {label} lists {len(body)} of {n} atoms")
    trailing = [line for line in lines[atoms_idx + 1 + n:] if line.strip()]
    if trailing:
        raise ValueError(f"{where}: {len(trailing)} unexpected lines after the {n} atoms of {label}")
    rows = [line.split() for line in body]
    ncol = len(columns)
    for r, row in enumerate(rows):
        if len(row) != ncol:
            raise ValueError(
                f"{where}: atom line {at(atoms_idx + 1 + r)} has {len(row)} values for {ncol} columns (truncated or "
                f"garbled)"
            )
    try:
        table = np.array(rows, dtype=np.float64)
    except ValueError as exc:
        raise ValueError(f"{where}: non-numeric atom data ({one_line(exc)})") from None

    table, ids = _by_atom_id(table, col["id"], f"{where} ({label})")
    (xlo, xhi), (ylo, yhi) = lo_hi
    box = np.array([xhi - xlo, yhi - ylo])
    cx, cy, scaled = coord
    x = table[:, col[cx]]
    y = table[:, col[cy]]
    if scaled:  # x = xlo + xs Lx + ys xy, y = ylo + ys Ly
        positions = np.column_stack([x * box[0] + y * xy, y * box[1]])
    else:
        positions = np.column_stack([x - xlo, y - ylo])
    radii = table[:, size_col] * size_factor
    zname = next((c for c in ("z", "zu", "zs", "zsu") if c in col), None)
    if zname is not None:
        tol = 1e-9 if zname.startswith("zs") else 1e-9 * float(max(box))  # scaled: a fraction of the z length
        _require_2d(table[:, col[zname]], zname, tol, ids, where)
    metadata = {
        "source": "lammps-dump",
        "file": str(path),
        "timestep": timestep,
        "frame": index,
        "coordinate_digits": _significant_digits([row[col[c]] for row in rows[:2000] for c in (cx, cy)]),
        "box_origin": [xlo, ylo],
        "atom_ids": ids.astype(np.int64).tolist(),
    }
    if xy != 0.0:
        metadata["box_tilt_xy"] = xy
    if periodic != (True, True):
        metadata["boundary"] = " ".join(flags[:2])
    which = "" if label == "the last frame" else f" ({label})"
    return Read(dict(positions=positions, radii=radii, box=box, metadata=metadata, tilt=xy, periodic=periodic),
                f"{where}{which}")
