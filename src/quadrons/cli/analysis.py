"""The commands that read a packing file: ``analyze`` (its quadron tessellation, one file or a batch) and ``info``
(its contact statistics).
"""

from __future__ import annotations

import sys

from .common import json_safe, output_folder


def analysis_files(packing, tessellation, source: str) -> dict[str, str]:
    """The text of ``quadrons.csv``, ``cells.csv`` and ``summary.json`` for a tessellated packing."""
    import io
    import json

    import numpy as np

    from .. import __version__

    def table(cols: dict, ints: set[str]) -> str:
        buf = io.StringIO()
        names = list(cols)
        buf.write(",".join(names) + "\n")
        arr = np.column_stack([np.asarray(cols[n], dtype=np.float64) for n in names]) if names else np.zeros((0, 0))
        fmt = ",".join("%d" if n in ints else "%.17g" for n in names)
        np.savetxt(buf, arr, fmt=fmt, delimiter=",")
        return buf.getvalue().replace("nan", "")

    t = tessellation
    by_grain = np.argsort(t.grain, kind="stable")
    q = {k: v[by_grain] for k, v in t.quadron_table().items()}
    ids = packing.metadata.get("atom_ids")
    ids = np.asarray(ids, dtype=np.int64) if ids is not None and len(ids) == packing.n_grains else np.arange(packing.n_grains)
    g = {
        "grain": np.arange(packing.n_grains),
        "file_id": ids,
        "x": packing.positions[:, 0],
        "y": packing.positions[:, 1],
        "radius": packing.radii,
        "rattler": t.network.rattlers.astype(np.int64),
        "in_network": t.in_network.astype(np.int64),
        "contacts": t.network.degree,
        "centroid_x": t.grain_centroids[:, 0],
        "centroid_y": t.grain_centroids[:, 1],
    }
    c = t.cell_table()
    c["wraps"] = c["wraps"].astype(np.int64)
    c["boundary"] = c["boundary"].astype(np.int64)
    summary = t.summary()
    if "coordinate_digits" in packing.metadata:
        summary["coordinate_digits"] = packing.metadata["coordinate_digits"]
    summary.update(
        {
            "source": source,
            "quadrons_version": __version__,
            "conventions": {
                "r": "p_a - p_b: anticlockwise around the grain (clockwise around the cell)",
                "R": "cell centroid - grain centroid",
                "area": "|V_q| = |R x r| / 2; the signed areas sum to box_area (for a bounded packing to the area "
                "inside the network's outer boundary)",
                "boundary": "box_periodic: p periodic, f bounded, per axis; a bounded packing's outer face is not a "
                "cell, and cells with a grain on it are flagged (cells.csv boundary) and left out of the *_interior "
                "statistics",
                "v": "V_q / mean_grain_area (mean disc area over all grains)",
                "cell_order": "grain visits around the cell (a grain met twice counts twice)",
                "islands": "components other than the largest are dropped and counted",
                "grain": "0-based index in the file's order (LAMMPS dumps: ascending atom id; grains.csv maps "
                "grain to file_id)",
            },
        }
    )
    return {
        "quadrons.csv": table(q, {"grain", "cell", "cell_order"}),
        "grains.csv": table(g, {"grain", "file_id", "rattler", "in_network", "contacts"}),
        "cells.csv": table(c, {"cell", "order", "distinct_grains", "wraps", "boundary"}),
        "summary.json": json.dumps(json_safe(summary), indent=2, sort_keys=False, allow_nan=False) + "\n",
    }


#: The keys of ``summary.json`` that DESIGN.md fixes, in its order: the first columns of a batch's summary.csv.
SUMMARY_KEYS = ("n_grains", "n_rattlers", "rattler_fraction", "z_mean", "phi", "phi_prime", "n_cells", "e_mean",
                "n_quadrons", "mean_grain_area", "v_mean", "sum_area", "box_area")


def _analysis_name(path: str) -> str:
    """The folder name of one packing of a batch: its file name without ``.gz`` and then one more extension."""
    from pathlib import PurePath

    name = PurePath(path).name
    if name.endswith(".gz"):
        name = name[:-3]
    stem = PurePath(name).stem
    return stem if stem and stem not in (".", "..") else name


def _analyze_packing(packing, source: str, out, args):
    """Tessellate ``packing`` and write its four files into ``out``; return the tessellation's summary."""
    from ..atomic import atomic_write
    from ..tessellation import DEFAULT_MAX_OVERLAP, tessellate

    max_overlap = DEFAULT_MAX_OVERLAP if args.max_overlap is None else args.max_overlap  # checked: in [0, 1)
    t = tessellate(packing, tol=args.tol, from_geometry=True if args.from_geometry else None, max_overlap=max_overlap)
    _check_tiling(packing, t)
    files = analysis_files(packing, t, source=source)
    out.mkdir(exist_ok=True)
    for name, text in files.items():
        with atomic_write(out / name, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
    return t.summary()


#: Relative tolerance of the signed-area sum against the box area: each quadron's area is computed to a few ulps of
#: its own size, and the areas of a tiling are positive and sum to the box, so the rounding of the sum is at most
#: about Q x 1e-16 of the box area (1e-11 for 100,000 quadrons); 1e-9 leaves a factor 100 and still sees one
#: misplaced quadron of any real size.
TILING_RTOL = 1e-9


def _check_tiling(packing, t) -> None:
    """Refuse a tessellation that is not a tiling of the periodic box (contact edges that cross: the discs overlap
    too much to be a packing, e.g. random discs with a large ``--max-overlap``): V - E + F must be 0 and the signed
    areas must sum to the box area when no cell winds around the box (a winding cell, a network that does not span
    the box, gets the warning instead). The error names the most overlapping tessellated pair."""
    import numpy as np

    from ..network import contact_geometry

    if packing.periodic != (True, True) or t.n_wrapping_cells or not t.n_cells:
        return  # a bounded packing's Euler characteristic is checked by tessellate itself
    area_sum = float(t.signed_area.sum())
    euler_ok = t.euler_characteristic == t.euler_expected
    if euler_ok and abs(area_sum - t.box_area) <= TILING_RTOL * t.box_area:
        return
    geom = contact_geometry(packing, t.contacts)
    rel = geom.overlap / (packing.radii[t.contacts[:, 0]] + packing.radii[t.contacts[:, 1]])
    k = int(np.argmax(rel))
    a, b = (int(g) for g in t.contacts[k])
    raise ValueError(
        f"the contacts cross each other, so the cells do not tile the box (V - E + F = {t.euler_characteristic}, not "
        f"{t.euler_expected}; signed areas sum to {area_sum:.6g}, not the box area {t.box_area:.6g}): not a packing "
        f"of touching discs; the most overlapping pair, grains {a} and {b}, overlaps by {100 * rel[k]:.3g}% of their "
        f"radii sum")


#: Fewer significant digits than this in a file's coordinates, with contacts from geometry, get a warning.
MIN_COORDINATE_DIGITS = 10


def _precision_warning(summary, metadata) -> str | None:
    """A warning when the file printed its coordinates too coarsely for contacts from geometry (LAMMPS' default
    dump format %g keeps 6 digits: in a box of 100 diameters that is 1e-4 D, far above the contact tolerance)."""
    digits = metadata.get("coordinate_digits")
    if digits is None or digits >= MIN_COORDINATE_DIGITS or not summary.get("contacts_from_geometry"):
        return None
    return (f"the file prints coordinates with {digits} significant digits: contacts from geometry are uncertain at "
            f"that precision; write the dump with 'dump_modify ID format float %.17g'")


def _with_boundary(packing, boundary: str | None):
    """The packing with the periodic axes of ``--boundary`` (None: as read)."""
    if boundary is None:
        return packing
    import dataclasses

    periodic = (boundary[0] == "p", boundary[1] == "p")
    if periodic == packing.periodic:
        return packing
    meta = dict(packing.metadata)
    meta["boundary"] = f"{boundary} (given with --boundary)"
    try:
        return dataclasses.replace(packing, periodic=periodic, metadata=meta)
    except ValueError as exc:
        raise ValueError(f"--boundary {boundary}: {exc}") from None


def _analyze_one(path: str, out, args):
    """Read one packing file (``--frame``) and analyse it into ``out``; return (summary, packing metadata)."""
    from ..packing import load_packing

    packing = _with_boundary(load_packing(path, args.frame), args.boundary)
    return _analyze_packing(packing, str(path), out, args), packing.metadata


def _batch_items(args, names, out):
    """(file, name, callable giving (summary, metadata) or raising ValueError) for every packing of a batch: one per
    file, or with ``--all-frames`` one per frame (named NAME_tTIMESTEP), read one at a time."""
    from ..packing import lammps_frames

    for path, name in zip(args.packing, names):
        if not args.all_frames:
            yield path, name, (lambda path=path, name=name: _analyze_one(path, out / name, args))
            continue
        frames = lammps_frames(path)
        used: set[str] = set()
        k = 0
        while True:
            try:
                packing = _with_boundary(next(frames), args.boundary)
            except StopIteration:
                break
            except ValueError as exc:
                def fail(exc=exc):
                    raise exc
                yield path, f"{name}_frame{k}", fail
                break
            ts = packing.metadata.get("timestep")
            sub = name if ts is None else f"{name}_t{ts}"
            if sub in used:
                sub = f"{sub}_{k}"
            used.add(sub)
            source = str(path) if ts is None else f"{path} (frame {k}, timestep {ts})"
            yield path, sub, (lambda p=packing, src=source, sub=sub:
                              (_analyze_packing(p, src, out / sub, args), p.metadata))
            k += 1


def cmd_analyze(args) -> int:
    from ..atomic import atomic_folder

    if args.max_overlap is not None and not 0 <= args.max_overlap < 1:
        raise ValueError(f"--max-overlap must be in [0, 1) (the largest accepted overlap / (r_i + r_j); default "
                         f"0.1); got {args.max_overlap:g}: a larger overlap means the discs are not a packing of "
                         f"touching discs, and its tessellation would be meaningless")
    out, keep = output_folder(args.out)
    if len(args.packing) > 1 or args.all_frames:
        return _analyze_many(args, out, keep)
    with atomic_folder(out, keep) as tmp:  # DIR as a whole: all four new files, or DIR as it was
        s, meta = _analyze_one(args.packing[0], tmp, args)
    lines = [
        ("n_grains", s["n_grains"]),
        ("contacts", f"{s['n_contacts']} ({'from geometry' if s['contacts_from_geometry'] else 'from the file'})"),
        ("n_rattlers", f"{s['n_rattlers']} (single pass {s['n_rattlers_single_pass']})"),
        ("z_mean", f"{s['z_mean']:.6f}"),
        ("phi", f"{s['phi']:.6f}"),
        ("phi_prime", f"{s['phi_prime']:.6f}"),
        ("n_cells", s["n_cells"]),
        ("e_mean", f"{s['e_mean']:.6f} (Euler 2z/(z-2): {s['e_mean_euler']:.6f})"),
        ("n_quadrons", s["n_quadrons"]),
        ("v_mean", f"{s['v_mean']:.6f}"),
        ("area check", f"sum of signed areas {s['signed_area_sum']:.10g} vs box {s['box_area']:.10g}"),
        ("out", str(out)),
    ]
    if s.get("box_tilt"):
        lines.insert(1, ("box tilt", f"xy = {s['box_tilt']:.10g} (a sheared periodic box)"))
    if s.get("box_periodic", "pp") != "pp":
        k = next(i for i, (key, _) in enumerate(lines) if key == "e_mean")
        lines[k] = ("e_mean", f"{s['e_mean']:.6f} (over all {s['n_cells']} cells)")
        k = next(i for i, (key, _) in enumerate(lines) if key == "area check")
        lines[k] = ("area", f"sum of signed areas {s['signed_area_sum']:.10g}: the area inside the network's outer "
                            f"boundary (the box: {s['box_area']:.10g})")
        lines.insert(1, ("boundary", f"{s['box_periodic']} (p periodic, f bounded): {s['n_outer_faces']} outer "
                                     f"face(s) dropped, {s['n_boundary_cells']} cells along them"))
        lines.insert(k + 1, ("Euler", f"V - E + F = {s['euler_characteristic']} (expected {s['euler_expected']})"))
        lines.insert(k + 2, ("interior", f"{s['n_interior_cells']} cells away from the edges: e_mean "
                                         f"{s['e_mean_interior']:.6f}, v_mean {s['v_mean_interior']:.6f}; "
                                         f"{s['n_interior_grains']} grains off the edges: z_mean "
                                         f"{s['z_mean_interior']:.6f}"))
    if s["n_islands"]:
        lines.insert(3, ("islands", f"{s['n_islands']} dropped ({s['n_island_grains']} grains)"))
    if s["n_wrapping_cells"]:
        lines.append(("warning", f"{s['n_wrapping_cells']} cells wind around the box: the network does not span it"))
    coarse = _precision_warning(s, meta)
    if coarse:
        lines.append(("warning", coarse))
    if meta.get("source") == "lammps-data" and args.boundary is None:
        lines.append(("note", "a LAMMPS data file does not record its boundary: the box was read as periodic in x "
                              "and y (a run with walls is not a periodic packing: give --boundary ff, pf or fp)"))
    for key, value in lines:
        print(f"{key:<17} {value}")
    return 0


def _analyze_many(args, out, keep=()) -> int:
    """Several packings: each into ``out/NAME/``, then ``out/summary.csv`` with one row per file (a file that
    cannot be analysed gets its row with the error and no numbers, and a line on stderr; the exit status is then 2)."""
    import csv
    import io

    from ..atomic import atomic_folder, atomic_write
    from ..progress import progress_bar

    names = [_analysis_name(p) for p in args.packing]
    seen: dict[str, str] = {}
    for path, name in zip(args.packing, names):
        if name in seen:
            raise ValueError(f"{seen[name]!r} and {path!r} would both be written to {str(out / name)!r}; "
                             f"rename one (a batch names each output folder after its file)")
        seen[name] = path
    # DIR as a whole (quadrons.atomic.atomic_folder): every NAME/ and summary.csv new, or DIR as it was
    with atomic_folder(out, keep) as tmp:
        rows, extras, failed = [], [], 0
        bar = progress_bar(total=None if args.all_frames else len(names), desc="analyze", unit="packing",
                           disable=args.no_progress)
        for path, name, analyse in _batch_items(args, names, tmp):
            try:
                s, meta = analyse()
            except ValueError as exc:
                failed += 1
                message = " ".join(str(exc).split())
                print(f"quadrons: error: {message}", file=sys.stderr)
                rows.append({"file": path, "name": name, "error": message})
            else:
                scalars = {k: v for k, v in s.items() if isinstance(v, (bool, int, float, str)) or v is None}
                extras += [k for k in scalars if k not in SUMMARY_KEYS and k not in extras]
                where = {k: meta[k] for k in ("frame", "timestep", "coordinate_digits") if k in meta}
                coarse = _precision_warning(s, meta)
                if coarse:
                    print(f"quadrons: warning: {name}: {coarse}", file=sys.stderr)
                rows.append({"file": path, "name": name, "error": "", **where, **scalars})
            bar.update(1)
        bar.close()
        columns = ["file", "name", "frame", "timestep", "error", *SUMMARY_KEYS, *extras, "coordinate_digits"]
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=columns, restval="", lineterminator="\n")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
        with atomic_write(tmp / "summary.csv", "w", encoding="utf-8", newline="") as fh:
            fh.write(buf.getvalue())
    done = len(rows) - failed
    print(f"{done} of {len(rows)} packings analysed into {out}/NAME/; one row each in {out / 'summary.csv'}"
          + (f"; {failed} could not be analysed (the 'error' column)" if failed else ""))
    return 2 if failed else 0


def cmd_info(args) -> int:
    from ..network import contact_network
    from ..packing import load_packing

    packing = _with_boundary(load_packing(args.packing, args.frame), args.boundary)
    net = contact_network(packing, tol=args.tol)
    lines = [
        ("n_grains", packing.n_grains),
        *([("frame", f"{packing.metadata['frame']} (timestep {packing.metadata['timestep']})")]
          if "frame" in packing.metadata else []),
        ("box", " ".join(f"{x:.6g}" for x in packing.box)
         + (f" (tilted: xy = {packing.tilt:.6g})" if packing.tilt != 0.0 else "")
         + ("" if packing.doubly_periodic else
            f" (bounded: {''.join('p' if f else 'f' for f in packing.periodic)}, p periodic, f bounded)")),
        ("contacts", f"{net.contacts.shape[0]} ({'from geometry' if net.from_geometry else 'from the file'})"),
        ("phi", f"{net.phi:.6f}"),
        ("phi_prime", f"{net.phi_prime:.6f}"),
        ("z_mean", f"{net.z_mean:.6f}"),
        ("n_rattlers", f"{net.n_rattlers} (single pass {net.n_rattlers_single_pass})"),
        ("rattler_fraction", f"{net.rattler_fraction:.6f}"),
    ]
    for key, value in lines:
        print(f"{key:<17} {value}")
    return 0
