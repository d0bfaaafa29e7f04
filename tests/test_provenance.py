"""Provenance records, the figure manifest, stale-notebook detection (quadrons.book) and `quadrons run`."""

from __future__ import annotations

import json
import os
from pathlib import Path

import nbformat
import numpy as np
import pytest

from quadrons import book
from quadrons.cli import main
from quadrons.provenance import Provenance, canonical_json, notebook_fingerprint, param_hash, write_manifest


def _make_root(tmp_path: Path, raise_in_cell: bool = False) -> Path:
    root = tmp_path / "repo"
    (root / "notebooks").mkdir(parents=True)
    (root / "src" / "quadrons").mkdir(parents=True)
    (root / "src" / "quadrons" / "lib.py").write_text("X = 1\n")
    (root / "environment.lock").write_text("numpy==1\n")
    nb = nbformat.v4.new_notebook()
    params = nbformat.v4.new_code_cell('preset = "default"\nmu_values = None')
    params.metadata["tags"] = ["parameters"]
    body = "import json\nopen('out.json', 'w').write(json.dumps({'preset': preset, 'mu_values': mu_values}))"
    if raise_in_cell:
        body += "\nraise RuntimeError('boom in the cell')"
    nb.cells = [params, nbformat.v4.new_code_cell(body)]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(nb, str(root / "notebooks" / "ch.ipynb"))
    return root


def test_param_hash_is_canonical():
    assert param_hash({"a": 1, "b": [0.1, 10]}) == param_hash({"b": [0.1, 10], "a": 1})
    assert param_hash({"a": 1}) != param_hash({"a": 2})
    assert canonical_json({"x": np.float64(0.5), "n": np.int64(3)}) == '{"n":3,"x":0.5}'


def test_stale_detection_and_custom_runs_kept(tmp_path):
    root = _make_root(tmp_path)
    assert book.is_stale("ch", "smoke", root) == (True, "never executed")
    book.execute("ch", {"preset": "smoke"}, root, progress=False)
    assert book.is_stale("ch", "smoke", root)[0] is False
    assert book.is_stale("ch", "default", root)[0] is True  # another preset
    # a custom run at the same preset is kept by the next build (how `quadrons run` shows in the book)
    book.execute("ch", {"preset": "smoke", "mu_values": [0.1, 10]}, root, progress=False)
    assert book.is_stale("ch", "smoke", root)[0] is False
    assert json.loads((root / "out.json").read_text()) == {"preset": "smoke", "mu_values": [0.1, 10]}
    # the library changed: stale
    (root / "src" / "quadrons" / "lib.py").write_text("X = 2\n")
    assert book.is_stale("ch", "smoke", root) == (True, "the notebook, the library or the lock changed")
    assert book.execute_stale("smoke", root) == ["ch"]
    assert book.execute_stale("smoke", root) == []


def test_fingerprint_covers_sources_not_outputs(tmp_path):
    root = _make_root(tmp_path)
    nbpath = root / "notebooks" / "ch.ipynb"
    f0 = notebook_fingerprint(nbpath, root)
    nb = nbformat.read(str(nbpath), 4)
    nb.cells[1].outputs = [nbformat.v4.new_output("stream", text="hello")]
    nb.cells[1].execution_count = 7
    nbformat.write(nb, str(nbpath))
    assert notebook_fingerprint(nbpath, root) == f0
    nb.cells[1].source += "\n# a comment"
    nbformat.write(nb, str(nbpath))
    assert notebook_fingerprint(nbpath, root) != f0
    (root / "environment.lock").write_text("numpy==2\n")
    assert notebook_fingerprint(nbpath, root) != f0


def test_fingerprint_covers_the_data_a_notebook_declares(tmp_path):
    """A notebook whose metadata lists ``quadrons.reads_data`` goes stale when a file there changes, appears or
    goes; other notebooks do not see those files. Provenance.data records them with their sha256."""
    root = _make_root(tmp_path)
    nbpath = root / "notebooks" / "ch.ipynb"
    plain = notebook_fingerprint(nbpath, root)
    nb = nbformat.read(str(nbpath), 4)
    nb.metadata["quadrons"] = {"reads_data": ["book/data/paper"]}
    nbformat.write(nb, str(nbpath))
    f0 = notebook_fingerprint(nbpath, root)  # the folder does not exist yet: no files
    data = root / "book" / "data" / "paper"
    data.mkdir(parents=True)
    (data / "summary.csv").write_text("a,b\n1,2\n")
    f1 = notebook_fingerprint(nbpath, root)
    assert f1 != f0
    (data / "summary.csv").write_text("a,b\n1,3\n")
    f2 = notebook_fingerprint(nbpath, root)
    assert f2 != f1
    (data / "extra.csv").write_text("x\n")
    assert notebook_fingerprint(nbpath, root) != f2
    nb.metadata["quadrons"] = {}
    nbformat.write(nb, str(nbpath))
    assert notebook_fingerprint(nbpath, root) == plain
    prov = Provenance("ch", {"preset": "smoke"}, root=root)
    files = prov.data("book/data/paper")
    assert sorted(files) == ["book/data/paper/extra.csv", "book/data/paper/summary.csv"]
    assert prov.record()["data_files"] == files


def test_failed_execution_keeps_the_previous_copy(tmp_path):
    root = _make_root(tmp_path)
    book.execute("ch", {"preset": "smoke"}, root, progress=False)
    out = root / "book/_generated/ch.ipynb"
    before = out.read_bytes()
    stamp = (root / "book/_generated/ch.stamp.json").read_bytes()
    bad = _make_root(tmp_path / "b", raise_in_cell=True)
    (root / "notebooks" / "ch.ipynb").write_bytes((bad / "notebooks" / "ch.ipynb").read_bytes())
    import papermill

    with pytest.raises(papermill.PapermillExecutionError):
        book.execute("ch", {"preset": "smoke"}, root, progress=False)
    assert out.read_bytes() == before
    assert (root / "book/_generated/ch.stamp.json").read_bytes() == stamp
    assert not list((root / "book/_generated").glob(".*partial*"))


def test_quadrons_run_passes_yaml_parameters(tmp_path, capsys):
    root = _make_root(tmp_path)
    cwd = os.getcwd()
    assert main(["run", "notebooks/ch.ipynb", "--root", str(root), "--preset", "smoke", "-y", "mu_values: [0.1, 10]"]) == 0
    os.chdir(cwd)
    assert json.loads((root / "out.json").read_text()) == {"preset": "smoke", "mu_values": [0.1, 10]}
    assert "the next `make book`" in capsys.readouterr().out
    bad = _make_root(tmp_path / "b", raise_in_cell=True)
    code = main(["run", "ch", "--root", str(bad), "--preset", "smoke"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err[-1].startswith("quadrons: error: notebooks/ch.ipynb: cell [")
    assert "raised RuntimeError: boom in the cell; the previous executed copy is unchanged" in err[-1]
    assert not any("Traceback" in line for line in err)


def test_quadrons_run_bad_input(tmp_path, capsys):
    root = _make_root(tmp_path)
    for argv, pattern in [
        (["run", "nope", "--root", str(root)], "no notebook"),
        (["run", "ch", "--root", str(root), "-y", "[1, 2]"], "-y needs a mapping"),
        (["run", "ch", "--root", str(root), "-y", "a: [1"], "bad YAML"),
        (["run", "ch", "--root", str(root), "--preset", "huge"], "unknown preset"),
    ]:
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and pattern in err[0], (argv, err)


def test_quadrons_run_executes_the_given_file_not_the_chapter_of_its_name(tmp_path, capsys):
    """`quadrons run /some/dir/NAME.ipynb` runs that file (into --out, default beside it), not notebooks/NAME.ipynb;
    the chapter's own path, absolute or relative, is still the chapter (into book/_generated/, with its stamp)."""
    root = _make_root(tmp_path)
    elsewhere = tmp_path / "elsewhere"
    other = _make_root(elsewhere)
    nb = nbformat.read(str(other / "notebooks" / "ch.ipynb"), 4)
    nb.cells[1].source = nb.cells[1].source.replace("'out.json'", "'other.json'")
    mine = elsewhere / "ch.ipynb"
    nbformat.write(nb, str(mine))
    cwd = os.getcwd()
    assert main(["run", str(mine), "--root", str(root), "--preset", "smoke", "-p", "mu_values", "7"]) == 0
    os.chdir(cwd)
    assert json.loads((root / "other.json").read_text()) == {"preset": "smoke", "mu_values": 7}  # cwd: the root
    assert not (root / "out.json").exists() and not (root / "book/_generated/ch.ipynb").exists()
    assert (elsewhere / "ch.executed.ipynb").is_file() and "not a chapter" in capsys.readouterr().out
    assert main(["run", str(mine), "--root", str(root), "--preset", "smoke", "--out", str(tmp_path / "x.ipynb")]) == 0
    os.chdir(cwd)
    assert (tmp_path / "x.ipynb").is_file()
    assert main(["run", str(root / "notebooks" / "ch.ipynb"), "--root", str(root), "--preset", "smoke"]) == 0
    os.chdir(cwd)
    assert (root / "out.json").is_file() and (root / "book/_generated/ch.stamp.json").is_file()
    capsys.readouterr()
    for argv, pattern in [
        (["run", str(tmp_path / "no" / "ch.ipynb"), "--root", str(root)], "no notebook"),
        (["run", str(mine), "--root", str(root), "--out", str(mine)], "is the notebook itself"),
        (["run", "ch", "--root", str(root), "--out", str(tmp_path / "y.ipynb")], "--out is for a notebook that is not"),
    ]:
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and pattern in err[0], (argv, err)


def test_a_failing_cell_exits_2_with_one_line_naming_the_notebook(tmp_path, capsys):
    """A cell that raises (as a bad parameter makes a chapter do) is bad input: exit 2 and one line with the
    notebook, the cell and its error, from `quadrons run` (a chapter or another file) and `python -m quadrons.book`."""
    bad = _make_root(tmp_path / "b", raise_in_cell=True)
    cwd = os.getcwd()
    code = main(["run", str(bad / "notebooks" / "ch.ipynb"), "--root", str(tmp_path), "--preset", "smoke"])
    os.chdir(cwd)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and [line for line in err if "error" in line] == err[-1:], err  # above it: the progress bar
    assert err[-1].startswith(f"quadrons: error: {bad / 'notebooks' / 'ch.ipynb'}: cell [")
    assert "raised RuntimeError: boom in the cell" in err[-1]
    assert book.main(["--root", str(bad), "--preset", "smoke"]) == 2
    os.chdir(cwd)
    err = capsys.readouterr().err.strip().splitlines()
    assert [line for line in err if "error" in line] == err[-1:], err
    assert err[-1].startswith("quadrons.book: error: notebooks/ch.ipynb: cell [")
    assert "RuntimeError: boom in the cell" in err[-1]


def test_figures_are_deterministic_and_the_manifest_checks_them(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    monkeypatch.setenv("QUADRONS_GENERATED", str(tmp_path / "book/_generated"))

    def draw():
        fig = Figure(figsize=(3, 2))
        ax = fig.add_subplot()
        ax.plot([0, 1, 2], [1, 0, 2])
        return fig

    prov = Provenance("99_test", {"preset": "smoke", "mu_values": [0.1]}, root=tmp_path)
    p1 = prov.figure("fig_a", draw())
    h1 = prov.figures["fig_a"]["sha256"]
    prov.figure("fig_a", draw())
    assert prov.figures["fig_a"]["sha256"] == h1  # same figure, same bytes
    assert "quadrons run notebooks/99_test.ipynb --preset smoke" in prov.caption()
    assert prov.hash in prov.caption()
    prov.write()
    man = write_manifest(tmp_path, ["99_test"])
    assert man["figures"][0]["file"] == "book/_generated/figures/99_test/fig_a.png"
    assert (tmp_path / "book/_build/manifest.json").is_file()
    p1.write_bytes(p1.read_bytes() + b"x")
    with pytest.raises(ValueError, match="changed after it was recorded"):
        write_manifest(tmp_path, ["99_test"])
    with pytest.raises(ValueError, match="was not executed"):
        write_manifest(tmp_path, ["98_missing"])


def test_a_chapter_reading_the_others_is_stale_when_they_rerun(tmp_path):
    root = _make_root(tmp_path)
    nb = nbformat.read(str(root / "notebooks" / "ch.ipynb"), 4)
    nb.metadata["quadrons"] = {"reads_chapters": True}
    nbformat.write(nb, str(root / "notebooks" / "zz.ipynb"))  # runs after "ch" (name order)
    assert book.execute_stale("smoke", root) == ["ch", "zz"]
    assert book.is_stale("zz", "smoke", root)[0] is False
    book.execute("ch", {"preset": "smoke", "mu_values": [1.0]}, root, progress=False)
    assert book.is_stale("zz", "smoke", root) == (True, "a chapter it reads was re-executed")
    assert book.is_stale("ch", "smoke", root)[0] is False


@pytest.fixture
def glued(monkeypatch):
    """myst_nb.glue replaced by a recorder: (name, value, display) of every call, in order."""
    import myst_nb

    calls = []
    monkeypatch.setattr(myst_nb, "glue", lambda name, value, display=True: calls.append((name, value, display)))
    return calls


def test_glue_records_the_numbers_and_not_the_figures(tmp_path, monkeypatch, glued):
    """Numbers and strings are glued and recorded (numpy scalars as plain Python, nan kept); Markdown and figures
    are glued only; the record and chapter_numbers give the numbers back."""
    from IPython.display import Markdown
    from matplotlib.figure import Figure

    from quadrons.provenance import chapter_numbers, json_scalar

    monkeypatch.setenv("QUADRONS_GENERATED", str(tmp_path / "gen"))
    prov = Provenance("99_test", {"preset": "smoke"}, root=tmp_path)
    x = np.float64(0.25)
    assert prov.glue("x", x) is None  # a cell ending with it shows nothing
    prov.glue("n", np.int64(74))
    prov.glue("flag", np.True_)
    prov.glue("missing", float("nan"))
    prov.glue("big", -np.inf)
    prov.glue("word", "reproduced")
    prov.glue("none", None)
    md = Markdown("*text*")
    prov.glue("caption", md)
    assert prov.glue_numbers({"a": 1, "b": np.float32(0.5)}) is None
    prov.glue_numbers([("c", "three")])
    fig = Figure(figsize=(2, 2))
    fig.add_subplot().plot([0, 1])
    assert prov.show("fig_a", fig) is fig
    # glued as given (the book formats the value's own repr), never displayed
    assert [(name, value) for name, value, _ in glued][:2] == [("x", x), ("n", np.int64(74))]
    assert all(display is False for _, _, display in glued) and ("caption", md, False) in glued
    assert glued[-1] == ("fig_a", fig, False) and (tmp_path / "gen/figures/99_test/fig_a.png").is_file()
    assert set(prov.numbers) == {"x", "n", "flag", "missing", "big", "word", "none", "a", "b", "c"}
    assert type(prov.numbers["x"]) is float and type(prov.numbers["n"]) is int and prov.numbers["flag"] is True
    assert "fig_a" in prov.figures and "fig_a" not in prov.numbers and "caption" not in prov.numbers
    prov.write()
    back = chapter_numbers("99_test", tmp_path)
    assert back.keys() == prov.numbers.keys()
    assert back["x"] == 0.25 and back["n"] == 74 and back["flag"] is True and back["word"] == "reproduced"
    assert np.isnan(back["missing"]) and back["big"] == -np.inf and back["none"] is None and back["b"] == 0.5
    assert json.loads((tmp_path / "gen/99_test.provenance.json").read_text())["numbers"]["c"] == "three"
    assert json_scalar(np.str_("s")) == (True, "s") and json_scalar([1, 2]) == (False, None)
    assert json_scalar(md) == (False, None) and json_scalar(True) == (True, True)


def test_a_name_glued_twice_with_another_value_is_an_error(tmp_path, glued):
    prov = Provenance("99_test", {"preset": "smoke"}, root=tmp_path)
    prov.glue("x", 0.5)
    prov.glue("x", np.float64(0.5))  # the same value again: fine
    prov.glue("gap", float("nan"))
    prov.glue("gap", np.nan)  # nan is nan
    with pytest.raises(ValueError, match="'x' is glued twice with different values: 0.5 and 0.6"):
        prov.glue("x", 0.6)
    with pytest.raises(ValueError, match="'x' is glued twice"):
        prov.glue_numbers({"y": 1, "x": 1})
    assert prov.numbers["x"] == 0.5 and prov.numbers["y"] == 1
    with pytest.raises(ValueError, match="'gap' is glued twice"):
        prov.glue("gap", 1.0)
    with pytest.raises(ValueError, match="'y' is glued twice"):
        prov.glue("y", "1")  # a number is not its text
    from matplotlib.figure import Figure

    with pytest.raises(ValueError, match="'x' is glued twice: first with the number 0.5"):
        prov.show("x", Figure())
    prov.glue("note", object())
    with pytest.raises(ValueError, match="'note' is glued twice: first with a figure or Markdown"):
        prov.glue("note", 3)
    for bad in ("", None):
        with pytest.raises(ValueError, match="non-empty string"):
            prov.glue(bad, 1)
    with pytest.raises(ValueError, match="plain identifier"):
        prov.show("a b", Figure())


def test_chapter_numbers_names_a_missing_or_old_record(tmp_path, monkeypatch):
    from quadrons.provenance import chapter_numbers

    monkeypatch.delenv("QUADRONS_GENERATED", raising=False)
    with pytest.raises(ValueError, match=r"book/_generated/98_none\.provenance\.json is missing"):
        chapter_numbers("98_none", tmp_path)
    gen = tmp_path / "book/_generated"
    gen.mkdir(parents=True)
    (gen / "97_old.provenance.json").write_text(json.dumps({"notebook": "97_old", "figures": {}}))
    with pytest.raises(ValueError, match="97_old.provenance.json records no numbers"):
        chapter_numbers("97_old", tmp_path)
    (gen / "96_bad.provenance.json").write_text("{not json")
    with pytest.raises(ValueError, match="is not a provenance record"):
        chapter_numbers("96_bad", tmp_path)


def test_provenance_imports_without_myst_nb():
    """The module (the build's face side) needs myst-nb only when a chapter glues."""
    import subprocess
    import sys

    code = ("import sys; sys.modules['myst_nb'] = None; import quadrons.provenance as p; "
            "print(p.Provenance('01_x', {}).record()['numbers'])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "{}"


def test_the_book_says_what_it_will_execute_and_the_time_left(tmp_path, capsys):
    from quadrons.cache import Cache
    from quadrons.packing import Packing
    from quadrons.presets import get_preset

    root = _make_root(tmp_path)
    cache = tmp_path / "cache"
    p = book.plan("smoke", root, cache_dir=cache)
    assert p.to_execute == ["ch"] and p.steps == [("ch", True, "never executed", None)]
    n = len(get_preset("smoke").specs())
    assert (p.packings_total, p.packings_missing, p.packing_wall_s) == (n, n, None)
    assert p.seconds_left() is None and "estimated time: unknown" in p.describe()
    # one packing of the preset in the cache, with its DEM wall time: the others are estimated by it
    spec = get_preset("smoke").specs()[0]
    (cache / "packings").mkdir(parents=True)
    Packing(positions=np.array([[0.5, 0.5]]), radii=np.array([0.5]), box=np.array([4.0, 4.0]),
            metadata={"wall_s": 40.0}).save(Cache(cache).packing(spec))
    assert book.packings_missing("smoke", cache) == (n, n - 1, 40.0)
    # an executed chapter keeps its duration in its stamp; the next plan uses it
    assert book.execute_stale("smoke", root) == ["ch"]
    out = capsys.readouterr().out
    assert "book at preset 'smoke': 1 of 1 chapters to execute (ch)" in out and "[1/1] execute ch" in out
    wall = json.loads((root / "book/_generated/ch.stamp.json").read_text())["wall_s"]
    assert wall > 0
    (root / "src" / "quadrons" / "lib.py").write_text("X = 3\n")
    p = book.plan("smoke", root, cache_dir=cache)
    assert p.steps == [("ch", True, "the notebook, the library or the lock changed", wall)]
    workers = min(n - 1, os.cpu_count() or 1)
    assert p.seconds_left() == pytest.approx(wall + (n - 1) * 40.0 / workers)
    assert p.seconds_left(done=["ch"]) == 0.0  # the packings are computed by the first chapter
    assert f"packings: {n - 1} of {n} not in the cache" in p.describe()
    assert book.plan("smoke", root, force=True, cache_dir=cache).to_execute == ["ch"]


def test_executed_chapters_are_tagged_for_reading(tmp_path):
    """After execution: cells that show nothing are removed from the page (their glue kept), cells that show a table
    or a figure keep it with the code folded, plain reprs and prints are dropped, show-input is respected."""
    root = _make_root(tmp_path)
    nb = nbformat.read(str(root / "notebooks" / "ch.ipynb"), 4)
    cells = {
        "glue": "from myst_nb import glue\nglue('n', 3, display=False)\n['a' * 64, 'b' * 64]",
        "table": "import pandas as pd\nfrom IPython.display import Markdown, display\nprint('chatter')\n"
                 "display(Markdown('| a |\\n|---|\\n| 1 |'))\npd.DataFrame({'x': [1]})",
        "figure": "%matplotlib inline\nfrom matplotlib.figure import Figure\nfig = Figure()\n"
                  "fig.add_subplot().plot([0, 1])\nglue('fig', fig, display=False)\nfig",
        "shown": "x = 2\nx",
        "twice": "glue('fig2', fig, display=False)\nfig",
        "redrawn": "fig3 = Figure()\nfig3.add_subplot().plot([1, 0])\nglue('fig3', fig3, display=False)\n"
                   "fig3.axes[0].set_title('drawn again: other bytes')\nfig3",
        "html": "from IPython.display import HTML\nHTML('<b>kept</b>')",
    }
    for name, src in cells.items():
        c = nbformat.v4.new_code_cell(src)
        c.metadata["name"] = name
        nb.cells.append(c)
    by = {c.metadata.get("name"): c for c in nb.cells}
    by["figure"].metadata["tags"] = ["remove-output"]
    by["html"].metadata["tags"] = ["show-input"]
    nbformat.write(nb, str(root / "notebooks" / "ch.ipynb"))
    out = book.execute("ch", {"preset": "smoke"}, root, progress=False)
    done = nbformat.read(str(out), 4)
    got = {c.metadata.get("name", "?"): c for c in done.cells}
    tags = {k: c.metadata.get("tags", []) for k, c in got.items()}
    assert "remove-cell" in tags["glue"] and "remove-cell" in tags["figure"] and "remove-cell" in tags["?"]
    assert "hide-input" in tags["table"] and "remove-cell" not in tags["table"]
    assert "remove-cell" in tags["shown"]  # a bare repr (text/plain) is not part of the article
    assert tags["html"] == ["show-input"]
    # the figures are images (the inline backend, as in the chapters)
    assert any("image/png" in k for o in got["figure"].outputs for k in o.data)
    # a figure also glued is not shown again as the cell's output: the cell goes, its glue stays
    assert "remove-cell" in tags["twice"] and [o.metadata["scrapbook"]["name"] for o in got["twice"].outputs] == ["fig2"]
    # the same when the second drawing differs in its bytes: a cell that glues a figure shows no image of its own
    assert "remove-cell" in tags["redrawn"] and len(got["redrawn"].outputs) == 1
    # the glued values survive in the removed cells (the text reads them)
    assert any(o.get("metadata", {}).get("scrapbook", {}).get("name") == "n" for o in got["glue"].outputs)
    assert any(o.get("metadata", {}).get("scrapbook", {}).get("name") == "fig" for o in got["figure"].outputs)
    # what a kept cell shows: the Markdown table and the DataFrame's HTML, no print, no plain repr
    kinds = [o.output_type for o in got["table"].outputs]
    assert "stream" not in kinds and all("text/html" in o.data or "text/markdown" in o.data for o in got["table"].outputs)
    assert len(got["table"].outputs) == 2


def test_the_reproduction_appendix_lists_each_chapter_and_its_command(tmp_path):
    from quadrons.provenance import reproduction_markdown, write_reproduction

    gen = tmp_path / "gen"
    gen.mkdir()
    assert "No chapter has been executed" in reproduction_markdown(gen)
    rec = {"notebook": "02_phi_prime", "source": "notebooks/02_phi_prime.ipynb", "preset": "default",
           "quadrons_version": "0.1.0", "parameters_hash": "abc", "parameters": {"preset": "default", "bins": 50,
                                                                               "mu_values": None},
           "cache_keys": ["f" * 64] * 3, "data_files": {}, "figures": {"a": {}, "b": {}},
           "reproduce": "quadrons run notebooks/02_phi_prime.ipynb --preset default -y '{bins: 50}'"}
    (gen / "02_phi_prime.provenance.json").write_text(json.dumps(rec))
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_markdown_cell("# Quadron volumes\n\ntext")]
    nbformat.write(nb, str(gen / "02_phi_prime.ipynb"))
    md = write_reproduction(gen).read_text()
    assert md.startswith("## Quadron volumes\n")
    assert "$ quadrons run notebooks/02_phi_prime.ipynb --preset default -y '{bins: 50}'" in md
    assert "Parameters: `bins` = `50`." in md and "Left unset (the preset's values; the default cache): `mu_values`." in md
    assert "It read 3 packings" in md and "2 figures" in md and "f" * 64 not in md  # no cache keys on the page
