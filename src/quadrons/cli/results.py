"""The commands on an ensemble's results: ``digest`` (the cached packings into a digest) and ``verdicts`` (the
paper's claims judged on a digest's evidence).
"""

from __future__ import annotations

import os

from .common import check_writable, nearest_existing


def cmd_digest(args) -> int:
    from ..digest import digest_ensemble
    from ..presets import get_preset

    preset = get_preset(args.preset)
    if args.n_boot < 0:
        raise ValueError(f"--n-boot must be >= 0; got {args.n_boot}")
    if os.path.exists(args.out) and not os.path.isdir(args.out):
        raise ValueError(f"--out {args.out!r} exists and is not a folder")
    check_writable(nearest_existing(args.out), args.out)  # before ten minutes of tessellation
    d = digest_ensemble(preset.specs(), cache_dir=args.cache, preset=preset.name, n_boot=args.n_boot,
                        allow_missing=args.partial, progress=not args.no_progress,
                        with_evidence=not args.no_evidence, fcm_cells=args.fcm_cells)
    d.save(args.out)
    damaged = d.provenance.get("damaged") or {}
    absent = [k for k in d.provenance["missing"] if k not in damaged]
    print(f"{len(d)} assemblies of preset {preset.name!r} digested into {args.out}"
          + (f"; {len(absent)} not in the cache yet: {', '.join(absent)}" if absent else "")
          + (f"; {len(damaged)} damaged in the cache, listed as missing: "
             + "; ".join(f"{k} ({v})" for k, v in damaged.items()) if damaged else ""))
    return 0


def cmd_verdicts(args) -> int:
    from ..digest import load
    from ..evidence import digest_evidence
    from ..verdicts import RULES, as_json, assess, calibration, count, judge

    d = load(args.digest)
    if not d.evidence:
        raise ValueError(f"{args.digest} has no evidence.json (digest it again without --no-evidence)")
    numbers = digest_evidence(d)  # with the numbers its order counts decide, where it predates them
    if args.json:
        import json

        print(json.dumps(as_json(numbers, calibration(numbers)), indent=1))
        return 0
    out = judge(numbers)
    full = assess(numbers)
    width = max(len(r.claim) for r in RULES)
    for r in RULES:
        v = full[r.key]
        said = out[r.key] or "not judged (no numbers of this chapter in the digest)"
        if v is not None and v.effect is not None and v.threshold is not None:
            err = f" ± {v.error:.3g}" if v.error is not None else ""
            said += f" ({v.effect:.4g}{err} against {v.threshold:.4g}{'; borderline' if v.borderline else ''})"
        beside = r.shown(numbers)
        if beside:
            said += "; shown beside it: " + ", ".join(
                f"{k.split('/')[-1]} = {'not in this digest' if x is None else x}" for k, x in beside.items())
        print(f"{r.key:<18} {r.claim:<{width}}  {r.chapter:<20} {said}")
    n = count(out)
    missing = d.provenance.get("missing") or []
    print(f"{n['reproduced']} reproduced, {n['partly']} partly, of {n['applied']} rules judged on {len(d)} assemblies"
          + (f" ({len(missing)} of the preset not digested)" if missing else ""))
    return 0
