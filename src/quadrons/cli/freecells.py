"""The command of the free cell model: ``fcm``.
"""

from __future__ import annotations

from .common import FCM_FILES, json_safe, output_folder


def cmd_fcm(args) -> int:
    import io
    import json

    import numpy as np

    from .. import __version__
    from ..atomic import atomic_folder, atomic_write
    from ..freecell import free_cells

    out, keep = output_folder(args.out, FCM_FILES, batches=False)
    fc = free_cells(args.order, args.cells, seed=args.seed, sigma=args.sigma, angles=args.angles,
                    solved=args.solved, vertex=args.vertex, progress=not args.no_progress)
    n, e = fc.radii.shape
    area = fc.area
    buf = io.StringIO()
    buf.write("cell,disc,area,v\n")
    table = np.column_stack([np.repeat(np.arange(n), e), np.tile(np.arange(e), n), area.ravel(), fc.v])
    np.savetxt(buf, table, fmt="%d,%d,%.17g,%.17g")
    summary = json_safe({**fc.summary(), "quadrons_version": __version__})
    with atomic_folder(out, keep) as tmp:  # DIR as a whole: both new files, or DIR as it was
        with atomic_write(tmp / "quadrons.csv", "w", encoding="utf-8", newline="") as fh:
            fh.write(buf.getvalue())
        with atomic_write(tmp / "summary.json", "w", encoding="utf-8") as fh:
            fh.write(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    for key in ("order", "n_cells", "n_attempts", "acceptance_rate", "n_no_root", "n_newton_failures", "v_mean",
                "v_rpc", "gamma"):
        value = summary[key]
        print(f"{key:<17} {value:.6g}" if isinstance(value, float) else f"{key:<17} {value}")
    print(f"{'out':<17} {out}")
    return 0
