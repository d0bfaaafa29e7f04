"""Tests of quadrons.figures (paper Figs. 2-5) and of the stored form of notebooks/01_packing.ipynb.

Synthetic packings are built here (random discs, contacts from a brute-force minimum-image overlap search), so these
tests do not depend on the DEM engine.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.figure import Figure

from quadrons import figures
from quadrons.packing import Packing

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "01_packing.ipynb"
STATES = ("LIS", "IIS", "DIS")
MUS = (0.01, 0.1, 0.2, 0.5, 10.0)


# ------------------------------------------------------------------------------------------------------- helpers


def geometric_contacts(positions, radii, box, tol=0.0):
    """All pairs i < j whose discs overlap by more than -tol (minimum image), by brute force."""
    d = positions[None, :, :] - positions[:, None, :]
    d -= box * np.round(d / box)
    gap = np.hypot(d[..., 0], d[..., 1]) - (radii[:, None] + radii[None, :])
    i, j = np.nonzero(np.triu(gap < tol, k=1))
    return np.stack([i, j], axis=1).astype(np.int64)


def random_packing(n=120, phi=0.7, seed=0, margin=None):
    """Random discs (log-normal diameters) at area fraction ``phi``; ``margin`` keeps centres that far from the
    edges (then no disc or contact crosses the boundary)."""
    rng = np.random.default_rng(seed)
    radii = 0.5 * np.exp(rng.normal(0.0, 0.2, n))
    side = np.sqrt(np.pi * np.sum(radii**2) / phi)
    box = np.array([side, 1.3 * side])
    lo = 0.0 if margin is None else margin
    positions = rng.uniform(lo, box - lo, (n, 2))
    contacts = geometric_contacts(positions, radii, box, tol=0.05)
    forces = rng.exponential(1.0, (len(contacts), 2)) * rng.choice([-1.0, 1.0], (len(contacts), 2))
    return Packing(positions, radii, box, contacts, forces)


def by_gid(fig, prefix, kind=None):
    out = []
    for ax in fig.axes:
        for artist in ax.get_children():
            gid = artist.get_gid()
            if gid and gid.startswith(prefix) and (kind is None or isinstance(artist, kind)):
                out.append(artist)
    return out


def one(fig, gid, kind):
    found = by_gid(fig, gid, kind)
    found = [a for a in found if a.get_gid() == gid]
    assert len(found) == 1, f"expected one {gid!r} artist, found {len(found)}"
    return found[0]


def synthetic_table(seeds=(0,), rng=None):
    rng = np.random.default_rng(1) if rng is None else rng
    rows = []
    for s, state in enumerate(STATES):
        for k, mu in enumerate(MUS):
            for seed in seeds:
                rows.append({"initial_state": state, "mu": mu, "seed": seed,
                             "phi": 0.80 + 0.008 * (4 - k) + 0.002 * s + 0.001 * rng.random(),
                             "z_mean": 3.1 + 0.2 * (4 - k) + 0.01 * rng.random()})
    return rows


# ----------------------------------------------------------------------------------------- Fig. 2: z_mean vs phi


def test_z_vs_phi_one_point_per_row_with_state_markers_and_mu_colours():
    rows = synthetic_table()
    fig = figures.fig_z_vs_phi(rows)
    assert isinstance(fig, Figure)
    data = by_gid(fig, "data:")
    assert sum(len(line.get_xdata()) for line in data) == len(rows) == 15
    plotted = sorted((float(x), float(y)) for line in data for x, y in zip(line.get_xdata(), line.get_ydata()))
    assert plotted == sorted((r["phi"], r["z_mean"]) for r in rows)
    for line in data:
        _, state, mu = line.get_gid().split(":")
        assert line.get_marker() == figures.STATE_MARKERS[state]
        assert line.get_markerfacecolor() == figures.mu_colour(float(mu))
    # the five mu values and three states are told apart
    assert len({figures.mu_colour(mu) for mu in MUS}) == 5
    assert len(set(figures.STATE_MARKERS.values())) == 3


def test_z_vs_phi_isostatic_bounds_and_paper_points():
    fig = figures.fig_z_vs_phi(synthetic_table())
    for z in (3, 4):
        bound = one(fig, f"bound:{z}", None)
        assert np.allclose(bound.get_ydata(), z)
        assert bound.get_linestyle() == "--"
    paper = by_gid(fig, "paper:")
    assert len(paper) == 3
    for line in paper:
        z, phi = figures.PAPER_MU001[line.get_gid().split(":")[1]]
        assert (line.get_xdata()[0], line.get_ydata()[0]) == (phi, z)
        assert line.get_markerfacecolor() == "none"  # open markers
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert r"paper, $\mu = 0.01$" in labels
    assert sum("mu =" in t for t in labels) == 5 + 1
    lo, hi = fig.axes[0].get_ylim()
    assert lo < 3 and hi > 4
    assert by_gid(figures.fig_z_vs_phi(synthetic_table(), show_paper=False), "paper:") == []


def test_z_vs_phi_takes_a_dataframe_with_initial_phi_and_several_seeds():
    pd = pytest.importorskip("pandas")
    rows = synthetic_table(seeds=(0, 1))
    phi0 = {"LIS": 0.76, "IIS": 0.82, "DIS": 0.84}
    table = pd.DataFrame([{**{k: v for k, v in r.items() if k != "initial_state"}, "initial_phi": phi0[r["initial_state"]]}
                          for r in rows])
    fig = figures.fig_z_vs_phi(table)
    data = by_gid(fig, "data:")
    assert sum(len(line.get_xdata()) for line in data) == 30
    assert {line.get_gid().split(":")[1] for line in data} == set(STATES)
    assert len(data) == 15  # one artist per (state, mu); both seeds in it


@pytest.mark.parametrize(
    "rows, message",
    [
        ([], "empty"),
        ([{"initial_state": "LIS", "mu": 0.1, "phi": 0.8}], "z_mean"),
        ([{"mu": 0.1, "phi": 0.8, "z_mean": 3.5}], "initial_state"),
        ([{"initial_state": "LIS", "mu": 0.1, "phi": float("nan"), "z_mean": 3.5}], "non-finite phi"),
        ([{"initial_state": "LIS", "mu": -1.0, "phi": 0.8, "z_mean": 3.5}], "negative mu"),
    ],
)
def test_z_vs_phi_bad_table(rows, message):
    with pytest.raises(ValueError, match=message):
        figures.fig_z_vs_phi(rows)


def test_initial_state_names():
    assert [figures.initial_state_name(p) for p in (0.76, 0.82, 0.84)] == ["LIS", "IIS", "DIS"]
    assert figures.initial_state_name(0.8) == "phi0=0.800"


# ------------------------------------------------------------------------------------- Figs. 3-5: pictures


def expected_disc_count(packing, mask):
    """Discs plus periodic images that reach into the box, counted per disc: (1 + crossings in x)(1 + in y)."""
    x, y = packing.positions[mask].T
    r = packing.radii[mask]
    lx, ly = packing.box
    nx = 1 + (x - r < 0) + (x + r > lx)
    ny = 1 + (y - r < 0) + (y + r > ly)
    return int(np.sum(nx * ny))


def test_assembly_draws_every_disc_and_its_periodic_images():
    packing = random_packing(n=150, seed=3)
    rattlers = np.zeros(packing.n_grains, dtype=bool)
    rattlers[::7] = True
    fig = figures.fig_assembly(packing, rattlers, title="synthetic")
    assert isinstance(fig, Figure)
    grains = one(fig, "grains", EllipseCollection)
    ratt = one(fig, "rattlers", EllipseCollection)
    n_grains, n_ratt = len(grains.get_offsets()), len(ratt.get_offsets())
    assert n_grains == expected_disc_count(packing, ~rattlers)
    assert n_ratt == expected_disc_count(packing, rattlers)
    assert n_grains + n_ratt > packing.n_grains  # some discs do cross the boundary here
    # discs to scale: diameters are 2r, in data units
    k = int(rattlers.sum())  # the originals come first, in grain order, at their positions, with diameter 2r
    assert np.allclose(ratt.get_offsets()[:k], packing.positions[rattlers])
    assert np.allclose(ratt.get_widths()[:k], 2 * packing.radii[rattlers])
    assert np.allclose(grains.get_widths()[: packing.n_grains - k], 2 * packing.radii[~rattlers])
    assert not np.allclose(grains.get_facecolor()[0], ratt.get_facecolor()[0])  # rattlers stand out
    ax = fig.axes[0]
    assert ax.get_xlim() == (0.0, packing.box[0]) and ax.get_ylim() == (0.0, packing.box[1])
    assert ax.get_title() == "synthetic"
    for discs in (grains, ratt):  # images clipped to the box (a rectangle clip path becomes a clip box)
        corners = ax.transData.inverted().transform(discs.get_clip_box().get_points())
        assert np.allclose(corners, [[0.0, 0.0], packing.box])


def test_assembly_one_line_per_non_rattler_contact_width_proportional_to_force():
    packing = random_packing(n=150, phi=0.75, seed=4, margin=2.0)  # nothing crosses the boundary
    assert len(packing.contacts) > 30
    rattlers = np.zeros(packing.n_grains, dtype=bool)
    rattlers[packing.contacts[::5, 0]] = True
    fig = figures.fig_assembly(packing, rattlers)
    lines = one(fig, "contacts", LineCollection)
    keep = ~(rattlers[packing.contacts[:, 0]] | rattlers[packing.contacts[:, 1]])
    segments = lines.get_segments()
    assert 0 < keep.sum() < len(packing.contacts)
    assert len(segments) == keep.sum()
    # each segment joins the centres of its contact
    ends = np.array([np.concatenate([s[0], s[1]]) for s in segments])
    c = packing.contacts[keep]
    assert np.allclose(ends[:, :2], packing.positions[c[:, 0]]) and np.allclose(ends[:, 2:], packing.positions[c[:, 1]])
    widths = np.asarray(lines.get_linewidths())
    magnitude = np.hypot(*packing.forces[keep].T)
    ratio = widths / magnitude
    assert np.allclose(ratio, ratio[0], rtol=1e-12)
    # normalised by the mean: a mean-force contact is force_width mean diameters wide, whatever the force unit
    scaled = figures.fig_assembly(Packing(packing.positions, packing.radii, packing.box, packing.contacts,
                                           1e3 * packing.forces), rattlers)
    assert np.allclose(one(scaled, "contacts", LineCollection).get_linewidths(), widths)
    wider = figures.fig_assembly(packing, rattlers, force_width=0.2)
    assert np.allclose(one(wider, "contacts", LineCollection).get_linewidths(), 2 * widths)


def two_disc_packing(a, b, ra=0.5, rb=0.5, box=(10.0, 10.0), force=(1.0, 0.0)):
    positions = np.array([a, b], dtype=float)
    radii = np.array([ra, rb])
    box = np.array(box)
    contacts = geometric_contacts(positions, radii, box)
    assert contacts.tolist() == [[0, 1]]
    return Packing(positions, radii, box, contacts, np.array([force], dtype=float))


def piece_lengths(segments):
    return np.array([np.hypot(*(s[1] - s[0])) for s in segments])


def test_contact_across_the_boundary_is_two_pieces_one_each_side():
    packing = two_disc_packing((0.3, 5.0), (9.5, 5.2))
    segments = one(figures.fig_assembly(packing), "contacts", LineCollection).get_segments()
    assert len(segments) == 2
    xs = sorted(np.concatenate([s[:, 0] for s in segments]))
    assert np.isclose(xs[0], 0.0) and np.isclose(xs[-1], 10.0)  # one piece ends on each edge
    assert np.isclose(piece_lengths(segments).sum(), np.hypot(0.8, 0.2))
    for s in segments:
        assert np.all((s >= -1e-12) & (s <= 10.0 + 1e-12))
    widths = one(figures.fig_assembly(packing), "contacts", LineCollection).get_linewidths()
    assert len(widths) == 2 and np.isclose(widths[0], widths[1])  # both halves carry the same force


def test_contact_across_a_corner_is_cut_into_pieces_that_add_up():
    packing = two_disc_packing((0.2, 0.3), (9.7, 9.6), ra=0.5, rb=0.45)
    segments = one(figures.fig_assembly(packing), "contacts", LineCollection).get_segments()
    assert len(segments) == 3  # the line of centres passes through three copies of the box
    assert np.isclose(piece_lengths(segments).sum(), np.hypot(0.5, 0.7))
    assert all(np.all((s >= -1e-12) & (s <= 10.0 + 1e-12)) for s in segments)


def test_rattler_contacts_are_not_drawn():
    packing = two_disc_packing((5.0, 5.0), (5.9, 5.0))
    fig = figures.fig_assembly(packing, np.array([False, True]))
    assert len(one(fig, "contacts", LineCollection).get_segments()) == 0
    assert len(one(fig, "rattlers", EllipseCollection).get_offsets()) == 1


def test_assembly_accepts_explicit_contacts_and_no_forces():
    packing = random_packing(n=80, seed=5, margin=2.0)
    contacts = packing.contacts[:10]
    fig = figures.fig_assembly(packing, None, contacts, None)
    widths = np.asarray(one(fig, "contacts", LineCollection).get_linewidths())
    assert len(widths) == 10 and np.allclose(widths, widths[0])


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"rattlers": np.zeros(3, dtype=bool)}, "rattlers"),
        ({"rattlers": np.zeros(80, dtype=int)}, "boolean"),
        ({"contacts": np.array([[0, 80]]), "forces": np.ones((1, 2))}, "outside"),
        ({"contacts": np.array([0, 1])}, "shape"),
        ({"contacts": np.array([[0, 1]]), "forces": np.ones((2, 2))}, "forces has 2 rows"),
        ({"contacts": np.array([[0, 1]]), "forces": np.array([[np.inf, 0.0]])}, "not finite"),
        ({"force_width": 0.0}, "force_width"),
    ],
)
def test_assembly_bad_input(kwargs, message):
    packing = random_packing(n=80, seed=6)
    with pytest.raises(ValueError, match=message):
        figures.fig_assembly(packing, **kwargs)


def test_assembly_of_twenty_thousand_discs_is_fast():
    rng = np.random.default_rng(7)
    n, side = 20_000, 149.0
    positions = rng.uniform(0.0, side, (n, 2))
    radii = 0.5 * np.exp(rng.normal(0.0, 0.2, n))
    # a contact list of realistic size (~2 per disc), some across the boundary
    i = rng.integers(0, n, 40_000)
    j = (i + 1 + rng.integers(0, n - 1, 40_000)) % n
    contacts = np.unique(np.sort(np.stack([i, j], axis=1), axis=1), axis=0)
    forces = rng.normal(size=(len(contacts), 2))
    packing = Packing(positions, radii, np.array([side, side]), contacts, forces)
    rattlers = rng.random(n) < 0.08
    start = time.perf_counter()
    fig = figures.fig_assembly(packing, rattlers)
    fig.canvas.draw()
    elapsed = time.perf_counter() - start
    assert elapsed < 15.0, f"building and drawing 20,000 discs took {elapsed:.1f} s"
    collections = [a for a in fig.axes[0].get_children() if isinstance(a, (EllipseCollection, LineCollection))]
    assert len(collections) == 3  # no per-disc artists


def test_assemblies_one_panel_each():
    panels = [{"packing": random_packing(n=60, seed=s), "title": t} for s, t in enumerate(("a", "b", "c"))]
    fig = figures.fig_assemblies(panels)
    assert len(fig.axes) == 3
    assert [ax.get_title() for ax in fig.axes] == ["a", "b", "c"]
    for ax, panel in zip(fig.axes, panels):
        grains = [a for a in ax.get_children() if a.get_gid() == "grains"]
        assert len(grains) == 1
        assert len(grains[0].get_offsets()) == expected_disc_count(panel["packing"], np.ones(60, dtype=bool))
    with pytest.raises(ValueError, match="no 'packing'"):
        figures.fig_assemblies([{"title": "x"}])
    with pytest.raises(ValueError, match="empty"):
        figures.fig_assemblies([])


# ------------------------------------------------------------------------------------------------------- style


def test_style_is_serif_and_scoped():
    import matplotlib

    before = matplotlib.rcParams["font.family"]
    with figures.style():
        assert matplotlib.rcParams["font.family"] == ["serif"]
    assert matplotlib.rcParams["font.family"] == before
    fig = figures.fig_z_vs_phi(synthetic_table())
    assert fig.axes[0].xaxis.label.get_fontfamily() == ["serif"]


def test_figures_do_not_use_pyplot():
    code = (
        "import sys, numpy as np; from quadrons import figures; from quadrons.packing import Packing;"
        "figures.fig_assembly(Packing(np.array([[1.0, 1.0]]), np.array([0.5]), np.array([4.0, 4.0])));"
        "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# ---------------------------------------------------------------------------------------------------- notebook


def load_notebook():
    nbformat = pytest.importorskip("nbformat")
    with open(NOTEBOOK, encoding="utf-8") as fh:
        raw = json.load(fh)  # valid JSON
    nb = nbformat.reads(json.dumps(raw), as_version=4)
    nbformat.validate(nb)
    return nb


def test_notebook_is_stored_without_outputs():
    nb = load_notebook()
    assert nb.metadata["kernelspec"]["name"] == "python3"
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code
    for cell in code:
        assert cell.outputs == [] and cell.execution_count is None


def test_notebook_parameters_cell():
    nb = load_notebook()
    tagged = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    assert len(tagged) == 1 and tagged[0].cell_type == "code"
    tree = ast.parse(tagged[0].source)
    names = {t.id for node in tree.body if isinstance(node, ast.Assign) for t in node.targets}
    assert {"preset", "mu_values", "initial_phis", "seeds", "n_grains", "cache_dir"} <= names
    values = {node.targets[0].id: ast.literal_eval(node.value) for node in tree.body if isinstance(node, ast.Assign)}
    assert values["preset"] == "default"
    # papermill reads one "=" per line; a second (e.g. in a comment) breaks its parameter inspection
    assert all(line.count("=") <= 1 for line in tagged[0].source.splitlines())
    # the parameters cell comes before any code that uses them
    assert nb.cells.index(tagged[0]) == min(i for i, c in enumerate(nb.cells) if c.cell_type == "code")


def test_notebook_code_parses_and_uses_the_library():
    nb = load_notebook()
    source = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
    python = "\n".join(line for line in source.splitlines() if not line.lstrip().startswith("%"))
    ast.parse(python)
    for call in ("get_preset(preset).specs(", "ensemble.run(specs, cache_dir=cache_dir)", "contact_network(",
                 "figures.fig_z_vs_phi(", "figures.fig_assembly(", "glue("):
        assert call in python, call
    markdown = "\n".join(c.source for c in nb.cells if c.cell_type == "markdown")
    for key in ("fig_z_phi", "fig_lis_mu10", "fig_lis_mu001", "fig_dis_mu10"):
        assert f"{{glue:figure}} {key}" in markdown
        assert f'"{key}"' in python
    for paper_value in ("3.941", "3.944", "3.943"):
        assert paper_value in markdown
