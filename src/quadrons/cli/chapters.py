"""The command that re-executes a notebook of the book: ``run``.
"""

from __future__ import annotations

from .common import check_writable


def cmd_run(args) -> int:
    from pathlib import Path

    import yaml

    from ..book import NOTEBOOK_DIR, execute, execute_file
    from ..presets import preset_names

    src, name = _run_target(args.notebook, Path(args.root))
    if src is None and args.out is not None:
        raise ValueError(f"--out is for a notebook that is not a chapter; chapter {name} is executed into "
                         f"book/_generated/{name}.ipynb")
    params: dict = {}
    for path in args.parameters_file:
        try:
            data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
        except (OSError, yaml.YAMLError) as exc:
            raise ValueError(f"cannot read parameters file {path!r}: {str(exc).splitlines()[0]}") from None
        if not isinstance(data, dict):
            raise ValueError(f"parameters file {path!r} must hold a mapping of names to values")
        params.update(data)
    for text in args.yaml:
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ValueError(f"bad YAML {text!r}: {str(exc).splitlines()[0]}") from None
        if not isinstance(data, dict):
            raise ValueError(f"-y needs a mapping such as 'mu_values: [0.1, 10]'; got {text!r}")
        params.update(data)
    for key, value in args.parameter:
        try:
            params[key] = int(value)
        except ValueError:
            try:
                params[key] = float(value)
            except ValueError:
                params[key] = value
    if args.preset is not None:
        params["preset"] = args.preset
    params.setdefault("preset", "default")
    if params["preset"] not in preset_names():
        raise ValueError(f"unknown preset {params['preset']!r}; choose one of {', '.join(preset_names())}")
    if src is None:
        out = execute(name, params, root=args.root)
        print(f"executed {NOTEBOOK_DIR / name}.ipynb with {params} -> {out}")
        print("the next `make book` (or `make html`) shows it")
        return 0
    out = Path(args.out) if args.out is not None else src.with_name(f"{name}.executed.ipynb")
    if out.suffix != ".ipynb":
        raise ValueError(f"--out {str(out)!r} must name a notebook file (.ipynb)")
    if out.resolve() == src.resolve():
        raise ValueError(f"--out {str(out)!r} is the notebook itself; name another file")
    if not out.parent.is_dir():
        raise ValueError(f"the folder of {str(out)!r} does not exist")
    check_writable(out.parent, out)
    execute_file(src, out, params, root=Path(args.root).resolve(), shown=str(args.notebook))
    print(f"executed {args.notebook} with {params} -> {out}")
    print(f"not a chapter of the book ({NOTEBOOK_DIR}/): `make book` does not show it")
    return 0


def _run_target(notebook: str, root):
    """What ``quadrons run NOTEBOOK`` executes: ``(None, NAME)`` for the chapter ``ROOT/notebooks/NAME.ipynb``, or
    ``(path, NAME)`` for any other notebook file.

    NOTEBOOK is a chapter's name (``02_phi_prime``), or a path: an absolute one, or a relative one read from the
    current folder, else from ROOT (``notebooks/NAME.ipynb`` with ``--root``). A path that is that chapter's own
    file is the chapter; any other file is run as given (never the chapter of the same name).
    """
    from pathlib import Path

    from ..book import NOTEBOOK_DIR

    given = Path(notebook)
    name = given.name.removesuffix(".ipynb")
    is_path = given.suffix == ".ipynb" or len(given.parts) > 1
    if not is_path:
        return None, name
    candidates = [given] if given.is_absolute() else [given, root / given]
    found = next((c for c in candidates if c.is_file()), None)
    if found is None:
        if given.exists():
            raise ValueError(f"{notebook!r} is not a notebook file")
        if len(given.parts) == 1 and not given.is_absolute():
            return None, name  # NAME.ipynb alone: the chapter of that name (as before)
        raise ValueError(f"no notebook {notebook!r}")
    chapter = root / NOTEBOOK_DIR / f"{name}.ipynb"
    if chapter.is_file() and chapter.resolve() == found.resolve():
        return None, name
    return found, name
