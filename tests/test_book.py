"""The book builds: every chapter notebook executed by papermill at the ``smoke`` preset, then Jupyter Book
with warnings as errors (``-W -n --keep-going``), exactly as ``make book PRESET=smoke`` does.

The build runs in a temporary copy of the book's sources (``_config.yml``, ``_toc.yml``, ``book/``), so
it neither reads nor overwrites the developer's ``book/_generated/`` and ``_build/``. The notebooks run
with the repository root as working directory, like ``make book``, so they share the packing cache.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from quadrons import book

REPO = Path(__file__).resolve().parents[1]
GENERATED = "book/_generated/"
MATHJAX = Path("book/_static/mathjax/tex-mml-chtml.js")
BUILD_TIMEOUT_S = 600


def _toc_files(node) -> list[str]:
    """Every ``file:`` entry of a ``_toc.yml`` tree, in order."""
    found = []
    if isinstance(node, dict):
        if "file" in node:
            found.append(str(node["file"]))
        if "root" in node:
            found.append(str(node["root"]))
        for value in node.values():
            if isinstance(value, (dict, list)):
                found.extend(_toc_files(value))
    elif isinstance(node, list):
        for item in node:
            found.extend(_toc_files(item))
    return found


def notebook_chapters() -> list[str]:
    """Names (``01_packing``, ...) of the toc's chapters that papermill generates from ``notebooks/``."""
    toc = yaml.safe_load((REPO / "_toc.yml").read_text(encoding="utf8"))
    return [f[len(GENERATED):].removesuffix(".ipynb") for f in _toc_files(toc) if f.startswith(GENERATED)]


def test_toc_has_the_packing_chapter():
    assert "01_packing" in notebook_chapters()


def test_every_notebook_chapter_has_its_notebook():
    missing = [name for name in notebook_chapters() if not (REPO / "notebooks" / f"{name}.ipynb").is_file()]
    assert not missing, f"_toc.yml names chapters with no notebook in notebooks/: {missing}"


@pytest.fixture(scope="module")
def built_book(tmp_path_factory):
    """Execute the chapters at the smoke preset into a copy of the book tree and build its HTML."""
    assert (REPO / MATHJAX).is_file(), f"{MATHJAX} is missing: run `make mathjax` (make test does it)"
    site = tmp_path_factory.mktemp("book")
    for name in ("_config.yml", "_toc.yml"):
        shutil.copy2(REPO / name, site / name)
    shutil.copytree(
        REPO / "book",
        site / "book",
        ignore=shutil.ignore_patterns("_generated", "_build", ".ipynb_checkpoints", "__pycache__"),
    )
    (site / GENERATED).mkdir(parents=True)
    # the chapters' provenance records and saved figures go to the copy, not to the developer's book/_generated
    old = os.environ.get("QUADRONS_GENERATED")
    os.environ["QUADRONS_GENERATED"] = str(site / GENERATED)
    try:
        for name in notebook_chapters():
            source = REPO / "notebooks" / f"{name}.ipynb"
            assert source.is_file(), f"notebooks/{name}.ipynb is missing: the book's chapter {name} cannot be built"
            # as make book executes a chapter: papermill, then tagged for reading (quadrons.book.article_view)
            book.execute_file(source, site / GENERATED / f"{name}.ipynb", {"preset": "smoke"}, root=REPO,
                              progress=False)
        from quadrons.provenance import write_reproduction

        write_reproduction(site / GENERATED)  # the appendix, as make book writes it
    finally:
        if old is None:
            os.environ.pop("QUADRONS_GENERATED", None)
        else:
            os.environ["QUADRONS_GENERATED"] = old
    jupyter_book = Path(sys.executable).with_name("jupyter-book")
    proc = subprocess.run(
        [str(jupyter_book), "build", str(site), "-W", "-n", "--keep-going"],
        capture_output=True,
        text=True,
        timeout=BUILD_TIMEOUT_S,
    )
    return site, proc


def test_book_builds_without_warnings(built_book):
    site, proc = built_book
    log = re.sub(r"\x1b\[[0-9;]*m", "", proc.stdout + proc.stderr)[-6000:]
    assert proc.returncode == 0, f"jupyter-book build -W -n failed:\n{log}"
    assert (site / "_build/html/index.html").is_file()


def test_packing_chapter_is_in_the_book_with_a_figure(built_book):
    site, _ = built_book
    page = site / "_build/html/book/_generated/01_packing.html"
    assert page.is_file(), "the packing chapter was not rendered"
    html = page.read_text(encoding="utf8")
    images = re.findall(r'<img[^>]*\bsrc="([^"]+)"', html)
    assert images, "the packing chapter has no figure"
    for src in images:
        assert (page.parent / src).resolve().is_file(), f"figure {src} of the packing chapter is not in the build"


def test_mathjax_is_served_from_the_book(built_book):
    site, _ = built_book
    html_root = site / "_build/html"
    pages = sorted(html_root.rglob("*.html"))
    assert pages
    for page in pages:
        html = page.read_text(encoding="utf8")
        assert "cdn.jsdelivr.net" not in html and "mathjax@" not in html, f"{page.name} loads MathJax from a CDN"
        scripts = re.findall(r'<script[^>]*\bsrc="([^"?]*mathjax[^"?]*)', html, flags=re.IGNORECASE)
        if page.name in {"methods.html", "intro.html", "01_packing.html"}:
            assert scripts, f"{page.name} has maths but loads no MathJax"
        for src in scripts:
            assert "://" not in src, f"{page.name} loads MathJax from {src}"
            assert (page.parent / src).resolve().is_file(), f"{page.name} refers to {src}, absent from the build"
    fonts = list((html_root / "_static/mathjax/output/chtml/fonts/woff-v2").glob("*.woff"))
    assert fonts, "MathJax's CHTML fonts are not in the build"


def test_references_list_the_whole_bibliography(built_book):
    site, _ = built_book
    bib = (REPO / "book/references.bib").read_text(encoding="utf8")
    n_entries = len(re.findall(r"^@\w+\{", bib, flags=re.MULTILINE))
    html = (site / "_build/html/book/references.html").read_text(encoding="utf8")
    assert html.count('role="doc-biblioentry"') == n_entries == 47


def test_every_figure_has_provenance_and_is_in_the_manifest(built_book):
    """Each chapter records its figures (file, sha256, parameters, cache keys); each caption says how to remake it."""
    from quadrons.provenance import write_manifest

    site, _ = built_book
    chapters = notebook_chapters()
    manifest = write_manifest(site, chapters, out=site / "book/_build/manifest.json")
    assert sorted(manifest["notebooks"]) == sorted(chapters)
    by_chapter = {}
    for fig in manifest["figures"]:
        by_chapter.setdefault(fig["notebook"], []).append(fig)
        assert (site / fig["file"]).stat().st_size > 1000
        assert fig["parameters"]["preset"] == "smoke" and len(fig["sha256"]) == 64
    for name in chapters:
        html = (site / f"_build/html/book/_generated/{name}.html").read_text(encoding="utf8")
        n_captions = html.count("<figcaption")
        assert n_captions == len(by_chapter.get(name, [])), name  # every captioned figure is in the manifest
        if n_captions == 0:  # a chapter without figures (the verdicts)
            continue
        assert html.count("Reproduce:") >= n_captions, f"{name}: a caption lacks its provenance line"
        text = re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", html))
        assert f"quadrons run notebooks/{name}.ipynb --preset smoke" in text
    assert all(fig["cache_keys"] for fig in by_chapter["01_packing"])
    assert all(len(by_chapter.get(n, [])) > 0 for n in chapters if not n.startswith("07_"))


TEX = shutil.which("latexmk") and shutil.which("pdflatex")


def _build_all(site: Path, env: dict) -> None:
    jupyter_book = Path(sys.executable).with_name("jupyter-book")
    for extra in ([], ["--builder", "pdflatex", "--config", str(book.pdf_config(site))]):
        proc = subprocess.run([str(jupyter_book), "build", str(site), "-W", "-n", "--keep-going", *extra],
                              capture_output=True, text=True, timeout=BUILD_TIMEOUT_S, env=env)
        log = re.sub(r"\x1b\[[0-9;]*m", "", proc.stdout + proc.stderr)[-4000:]
        assert proc.returncode == 0, f"jupyter-book build {' '.join(extra)} failed:\n{log}"


def _tree(root: Path) -> dict[str, bytes]:
    skip = (".doctrees", ".fdb_latexmk", ".fls", ".buildinfo")
    return {
        str(p.relative_to(root)): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file() and not any(s in str(p) for s in skip)
    }


@pytest.mark.skipif(not TEX, reason="TeX (latexmk, pdflatex) is not installed; .ci/run installs it")
def test_pdf_has_every_chapter_and_builds_are_byte_identical(built_book):
    """With SOURCE_DATE_EPOCH fixed, two builds of the same inputs give the same HTML and PDF, byte for byte."""
    site, _ = built_book
    env = dict(os.environ, SOURCE_DATE_EPOCH="1700000000", FORCE_SOURCE_DATE="1")
    shutil.rmtree(site / "_build")
    _build_all(site, env)
    first = _tree(site / "_build")
    pdf = site / "_build/latex/quadrons.pdf"
    assert pdf.is_file() and pdf.stat().st_size > 100_000
    assert pdf.read_bytes().startswith(b"%PDF")
    toc = (site / "_build/latex/quadrons.toc").read_text(encoding="utf8", errors="replace")
    titles = []
    for name in ["book/methods", *[f"book/_generated/{n}" for n in notebook_chapters()], "book/references"]:
        html = (site / "_build/html" / f"{name}.html").read_text(encoding="utf8")
        m = re.search(r"<h1>(.*?)<a class=\"headerlink\"", html, flags=re.S)
        assert m, f"no title in {name}.html"
        titles.append(re.sub(r"<[^>]+>", "", m.group(1)).strip())
    n_chapters = toc.count("\\contentsline {section}")  # the howto class: a chapter is a top-level section
    assert n_chapters >= len(titles) - 1, (n_chapters, titles)  # the bibliography may be unnumbered
    shutil.rmtree(site / "_build")
    _build_all(site, env)
    second = _tree(site / "_build")
    assert sorted(first) == sorted(second)
    differ = [k for k in first if first[k] != second[k]]
    assert not differ, f"files that differ between two builds: {differ[:10]}"


UNSHARE = shutil.which("unshare") and shutil.which("ip")


def _can_unshare() -> bool:
    if not UNSHARE:
        return False
    proc = subprocess.run(["unshare", "-n", "true"], capture_output=True)
    return proc.returncode == 0


@pytest.mark.skipif(not _can_unshare(), reason="needs unshare -n (root or user namespaces) and ip")
def test_book_builds_with_no_network(tmp_path):
    """Execute a chapter and build the HTML (and the PDF with TeX) in a network namespace with only loopback."""
    site = tmp_path / "site"
    site.mkdir()
    for name in ("_config.yml", "_toc.yml"):
        shutil.copy2(REPO / name, site / name)
    shutil.copytree(REPO / "book", site / "book",
                    ignore=shutil.ignore_patterns("_generated", "_build", ".ipynb_checkpoints", "__pycache__"))
    # a one-chapter book: the packing chapter (its smoke packings come from the shared cache)
    toc = yaml.safe_load((site / "_toc.yml").read_text())
    toc["chapters"] = [c for c in toc["chapters"]
                       if c.get("file") in ("book/methods", f"{GENERATED}01_packing", "book/references")]
    (site / "_toc.yml").write_text(yaml.safe_dump(toc))
    script = f"""
import os, subprocess, sys, urllib.request
try:
    urllib.request.urlopen("https://pypi.org", timeout=5)
    sys.exit("the network is reachable: not an offline test")
except OSError:
    pass
from quadrons import book

os.makedirs("{site}/{GENERATED}", exist_ok=True)
os.environ["QUADRONS_GENERATED"] = "{site}/{GENERATED}"
book.execute_file("{REPO}/notebooks/01_packing.ipynb", "{site}/{GENERATED}01_packing.ipynb", {{"preset": "smoke"}},
                  root="{REPO}", progress=False)
jb = os.path.join(os.path.dirname(sys.executable), "jupyter-book")
pdf = ["--builder", "pdflatex", "--config", str(book.pdf_config("{site}"))]
for extra in ([], pdf) if {bool(TEX)!r} else ([],):
    # no -W here: the one-chapter toc leaves the intro's links to other chapters dangling (the full book is
    # built with warnings as errors by test_book_builds_without_warnings)
    p = subprocess.run([jb, "build", "{site}", "--keep-going", *extra], capture_output=True, text=True)
    if p.returncode:
        sys.exit("build failed: " + (p.stdout + p.stderr)[-3000:])
print("offline build ok")
"""
    proc = subprocess.run(["unshare", "-n", "sh", "-c", f'ip link set lo up && "{sys.executable}" -c "$0"', script],
                          capture_output=True, text=True, timeout=BUILD_TIMEOUT_S)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-4000:]
    assert "offline build ok" in proc.stdout
    html = (site / "_build/html/book/_generated/01_packing.html").read_text(encoding="utf8")
    assert "<img" in html
    if TEX:
        assert (site / "_build/latex/quadrons.pdf").stat().st_size > 50_000


def _visible_text(html: str) -> str:
    """What a reader sees of a page: no scripts, styles or navigation, nothing inside a collapsed toggle."""
    from bs4 import BeautifulSoup

    soup = BeautifulSoup(html, "html.parser")
    main = soup.find("main") or soup
    for tag in main.find_all(["script", "style", "details", "nav"]):
        tag.decompose()
    return re.sub(r"\s+", " ", main.get_text(" "))


def _thumbnail(path: Path):
    """A 48 x 32 grey thumbnail with values in [0, 1] (its aspect ratio class kept in the shape)."""
    from PIL import Image

    with Image.open(path) as im:
        w, h = im.size
        return np.asarray(im.convert("L").resize((48, max(8, round(48 * h / w)))), dtype=float) / 255.0


def test_chapters_read_as_an_article(built_book):
    """Every chapter page as a reader sees it: code only behind a collapsed toggle, each image once, no cache keys,
    no nan or placeholder in the text, and every table without an index column of row numbers."""
    import hashlib

    from bs4 import BeautifulSoup

    site, _ = built_book
    for name in notebook_chapters():
        page = site / f"_build/html/book/_generated/{name}.html"
        html = page.read_text(encoding="utf8")
        soup = BeautifulSoup(html, "html.parser")
        inputs = soup.select("div.cell_input")
        loose = [i for i in inputs if i.find_parent("details") is None]
        assert not loose, f"{name}: {len(loose)} code cells shown outside a collapsed toggle"
        seen: dict[str, str] = {}
        thumbs: list[tuple[str, Any]] = []
        for img in soup.find_all("img"):
            src = img.get("src", "")
            if src.startswith("data:"):
                continue
            digest = hashlib.sha256((page.parent / src).resolve().read_bytes()).hexdigest()
            assert digest not in seen, f"{name}: the same image twice ({seen.get(digest)} and {src})"
            seen[digest] = src
            # the same figure drawn twice need not give the same bytes: compare small grey thumbnails too
            thumb = _thumbnail(page.parent / src)
            for other, t in thumbs:
                assert t.shape != thumb.shape or float(np.abs(t - thumb).mean()) > 0.01, \
                    f"{name}: the same figure twice ({other} and {src})"
            thumbs.append((src, thumb))
        text = _visible_text(html)
        assert not re.search(r"\b[0-9a-f]{64}\b", text), f"{name}: a 64-hex string (a cache key?) in the text"
        for bad in (r"\bnan\b", r"\bNaN\b", "not run yet"):
            m = re.search(bad, text)
            assert not m, f"{name}: {bad!r} in the text: ...{text[max(0, m.start() - 80):m.end() + 40]}..."
        for table in soup.select("main table"):
            head = [th.get_text(strip=True) for th in table.select("thead th")]
            assert head and head[0] != "", f"{name}: a table with an unnamed index column"


def _pdf_pages(pdf: Path) -> int:
    info = subprocess.run(["pdfinfo", str(pdf)], capture_output=True, text=True, check=True).stdout
    return int(re.search(r"^Pages:\s+(\d+)", info, flags=re.MULTILINE).group(1))


PDF_PAGE_BUDGET = 60  # pages at the default preset (issue 19); the smoke book has the same chapters and figures


def test_the_pdf_carries_no_code(built_book):
    """Read with pdftotext: no line of Python source, no cache key, the title page with the commit, the appendix."""
    if not TEX or not shutil.which("pdftotext") or not shutil.which("pdfinfo"):
        pytest.skip("needs TeX and poppler-utils (pdftotext, pdfinfo); .ci/run installs them")
    site, _ = built_book
    pdf = site / "_build/latex/quadrons.pdf"
    if not pdf.is_file():
        _build_all(site, dict(os.environ))
    text = subprocess.run(["pdftotext", "-layout", str(pdf), "-"], capture_output=True, text=True,
                          check=True).stdout
    python = re.compile(r"^\s*(import \w|from \w[\w.]* import |def \w+\(|glue\(|prov\.\w+\(|display\(|for \w+ in .*:$)",
                        flags=re.MULTILINE)
    hits = python.findall(text)
    assert not hits, f"Python source in the PDF: {hits[:5]}"
    assert "Commit" in text and "Reproducing this book" in text
    assert not re.search(r"\b[0-9a-f]{64}\b", text), "a 64-hex string (a cache key?) in the PDF"
    pages = _pdf_pages(pdf)
    assert pages > 20, f"the PDF has only {pages} pages"


def test_the_pdf_keeps_to_its_page_budget(built_book):
    """The article in at most 60 pages (issue 19; measured: 57 at the smoke preset, 60 at the default one)."""
    if not TEX or not shutil.which("pdfinfo"):
        pytest.skip("needs TeX and poppler-utils (pdfinfo)")
    site, _ = built_book
    pdf = site / "_build/latex/quadrons.pdf"
    if not pdf.is_file():
        _build_all(site, dict(os.environ))
    pages = _pdf_pages(pdf)
    assert pages <= PDF_PAGE_BUDGET, f"the PDF has {pages} pages (budget {PDF_PAGE_BUDGET})"


def test_every_figure_is_legible_at_print_size(built_book):
    """No text of a figure prints below 7 pt and no figure overflows the text column: the PDF prints a figure at
    PRINT_SCALE of its size, so that must fit PRINT_WIDTH, and its smallest font (the style's, and none set smaller
    in a figure function) times the scale must stay >= 7."""
    from PIL import Image

    from quadrons.figures import PRINT_SCALE, PRINT_WIDTH, STYLE

    site, _ = built_book
    smallest = min(float(STYLE[k]) for k in ("font.size", "axes.labelsize", "axes.titlesize", "xtick.labelsize",
                                             "ytick.labelsize", "legend.fontsize"))
    code = "\n".join(p.read_text(encoding="utf8") for p in sorted((REPO / "src/quadrons/figures").glob("*.py")))
    explicit = [float(x) for x in re.findall(r"fontsize=([0-9.]+)", code)]
    smallest = min([smallest, *explicit])
    pngs = sorted((site / GENERATED / "figures").rglob("*.png"))
    assert len(pngs) >= 20
    for png in pngs:
        with Image.open(png) as im:
            width_in = im.size[0] / float(im.info["dpi"][0])
        assert width_in * PRINT_SCALE <= PRINT_WIDTH + 0.05, f"{png.name}: {width_in:.2f} in wide overflows the page"
        printed = smallest * min(PRINT_SCALE, PRINT_WIDTH / width_in)
        assert printed >= 7.0, f"{png.name}: {width_in:.2f} in wide, its {smallest:g} pt text prints at {printed:.1f} pt"


def test_every_figure_is_numbered_named_against_the_paper_and_referenced(built_book):
    """Each captioned figure has a number, says which of the paper's figures it is (or that it is not one of
    them), and is referred to from the text of some page."""
    from bs4 import BeautifulSoup

    site, _ = built_book
    pages = sorted((site / "_build/html").rglob("*.html"))
    links = " ".join(link for p in pages for link in re.findall(r'href="[^"]*(#fig-[\w-]+)"', p.read_text(encoding="utf8")))
    n = 0
    for name in notebook_chapters():
        soup = BeautifulSoup((site / f"_build/html/book/_generated/{name}.html").read_text(encoding="utf8"),
                             "html.parser")
        for fig in soup.select("figure"):
            caption = fig.find("figcaption")
            assert caption is not None, f"{name}: a figure without a caption"
            text = re.sub(r"\s+", " ", caption.get_text(" "))
            assert re.search(r"Fig(ure)?\.? ?\d+", text), f"{name}: an unnumbered figure: {text[:80]}"
            assert re.search(r"paper[’']s Figs?\. \d+|[Nn]ot in the paper", text), \
                f"{name}: a caption that does not name the paper's figure: {text[:120]}"
            ids = [i for i in [fig.get("id"), *(s.get("id") for s in fig.find_all(id=True))] if i]
            ids += [s.get("id") for s in fig.find_previous_siblings("span", id=True)[:1]]
            assert any(f"#{i}" in links for i in ids if i), f"{name}: figure {ids} is not referred to from the text"
            n += 1
    assert n >= 30
