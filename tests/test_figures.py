"""Tests of quadrons.figures (paper Figs. 1-17 and two beyond it) and of the stored form of notebooks/01_packing.ipynb.

Synthetic packings are built here (random discs, contacts from a brute-force minimum-image overlap search; a jittered
triangular lattice for the quadron picture) and synthetic system records (plain dicts) for the structure figures, so
these tests do not depend on the DEM engine.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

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


def test_assembly_of_twenty_thousand_discs_draws_as_collections():
    """A paper-size assembly is drawn as three collections, not an artist per disc (what keeps it fast; speed itself
    is not asserted in a test)."""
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
    fig = figures.fig_assembly(packing, rattlers)
    fig.canvas.draw()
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


# ============================================================================ structure figures (Secs. II and IV)


def synthetic_system(state, mu, seed=0, n_cells=400, lam=1.5):
    """A system record (a plain dict, as figures accept) with cell orders 3 + Poisson(lam), e quadrons per cell of
    order e, gamma-distributed quadron volumes growing with e, and cell aspect ratios >= 1."""
    rng = np.random.default_rng([seed, int(100 * mu), len(state)])
    order = 3 + rng.poisson(lam, n_cells)
    cell = np.repeat(np.arange(n_cells), order)
    cell_order = order[cell]
    v = rng.gamma(3.0, 0.05 * cell_order)
    aspect = 1.0 + rng.exponential(0.3, n_cells)
    aspect[::50] = np.nan  # some cells without an aspect ratio
    z = 3.0 + 0.9 / (1.0 + mu)
    return {"initial_state": state, "mu": mu, "seed": seed, "v": v, "u": v / v.mean(), "cell_order": cell_order,
            "cell": cell, "order": order, "aspect_ratio": aspect,
            "summary": {"z_mean": z, "phi": 0.84 - 0.02 * mu / (1 + mu), "phi_prime": 0.80 - 0.05 * mu / (1 + mu),
                        "rattler_fraction": 0.05 + 0.05 * mu / (1 + mu), "e_mean": float(order.mean()),
                        "v_mean": float(v.mean())}}


@pytest.fixture(scope="module")
def systems():
    return [synthetic_system(state, mu) for state in STATES for mu in MUS]


def curves(fig, prefix):
    return [a for a in by_gid(fig, prefix, Line2D)]


def labels_of(fig, ax=0):
    return [t.get_text() for t in fig.axes[ax].get_legend().get_texts()]


def test_pv_one_curve_per_lis_and_dis_system_normalised_log_y(systems):
    fig = figures.fig_pv(systems, bins=40)
    lines = curves(fig, "pdf:")
    assert len(lines) == 10  # the paper's ten LIS and DIS systems
    assert {line.get_gid().split(":")[1] for line in lines} == {"LIS", "DIS"}
    ax = fig.axes[0]
    assert ax.get_yscale() == "log" and "V_q" in ax.get_xlabel() and ax.get_ylabel() == "$P(v)$"
    vmax = max(s["v"].max() for s in systems if s["initial_state"] != "IIS")
    for line in lines:
        _, state, mu, k = line.get_gid().split(":")
        s = systems[int(k)]
        assert (s["initial_state"], s["mu"]) == (state, float(mu))
        assert line.get_color() == figures.mu_colour(float(mu))
        assert line.get_linestyle() == figures.STATE_LINESTYLES[state]
        width = vmax / 40
        assert np.isclose(np.nansum(line.get_ydata()) * width, 1.0)  # a density over (0, max v)
    assert len(curves(figures.fig_pv(systems, states=None), "pdf:")) == 15
    banded = figures.fig_pv(systems, n_boot=10)
    assert len(by_gid(banded, "error:")) == 10


def test_pv_bad_input(systems):
    with pytest.raises(ValueError, match="no system has an initial state"):
        figures.fig_pv(systems, states=("XIS",))
    with pytest.raises(ValueError, match="no 'v'"):
        figures.fig_pv([{"initial_state": "LIS", "mu": 0.1}])
    with pytest.raises(ValueError, match="empty"):
        figures.fig_pv([])
    with pytest.raises(ValueError, match="single record"):
        figures.fig_pv(systems[0])
    with pytest.raises(ValueError, match="n_boot"):
        figures.fig_pv(systems, n_boot=1)
    with pytest.raises(ValueError, match="non-finite"):
        figures.fig_pv([{**systems[0], "v": np.array([0.1, np.nan])}])


def test_pu_draws_the_fit_and_names_alpha(systems):
    from quadrons import statistics

    u = np.concatenate([s["u"] for s in systems])
    fit = statistics.fit_pu(u, n_boot=20)
    fig = figures.fig_pu(systems, fit)
    line = one(fig, "fit", Line2D)
    y, expected = np.asarray(line.get_ydata()), fit.density(line.get_xdata())
    assert np.allclose(y[expected > 0], expected[expected > 0]) and np.all(np.isnan(y[expected <= 0]))  # log axis
    assert any(f"\\alpha = {fit.alpha:.3f}" in t for t in labels_of(fig))
    assert len(curves(fig, "pdf:")) == 10
    assert fig.axes[0].get_yscale() == "log" and "V_q" in fig.axes[0].get_xlabel()
    assert by_gid(figures.fig_pu(systems), "fit") == []
    with pytest.raises(ValueError, match="PuFit"):
        figures.fig_pu(systems, fit=0.5)


def scalar_points(fig, prefix="data:"):
    return sorted((float(x), float(y)) for line in by_gid(fig, prefix, Line2D)
                  for x, y in zip(line.get_xdata(), line.get_ydata()))


def test_vmean_vs_z_data_and_identity(systems):
    fig = figures.fig_vmean_vs_z(systems)
    s = [x["summary"] for x in systems]
    assert scalar_points(fig) == sorted((r["z_mean"], r["v_mean"]) for r in s)
    assert scalar_points(fig, "identity:") == sorted((r["z_mean"], 1 / (r["phi_prime"] * r["z_mean"])) for r in s)
    assert len(by_gid(fig, "data:")) == 15 and len(by_gid(fig, "trend:")) == 3
    assert "\\bar z" in fig.axes[0].get_xlabel() and "\\bar v" in fig.axes[0].get_ylabel()
    assert r"$1/(\phi'\,\bar z)$" in labels_of(fig)
    assert by_gid(figures.fig_vmean_vs_z(systems, show_identity=False), "identity:") == []
    with pytest.raises(ValueError, match="phi_prime"):
        figures.fig_vmean_vs_z([{**systems[0], "summary": {**systems[0]["summary"], "phi_prime": 1.5}}])


def test_z_vs_phi_prime_and_rattlers(systems):
    s = [x["summary"] for x in systems]
    fig = figures.fig_z_vs_phi_prime(systems, show_phi=True)
    assert scalar_points(fig) == sorted((r["phi_prime"], r["z_mean"]) for r in s)
    assert "\\phi'" in fig.axes[0].get_xlabel()
    for z in (3, 4):
        assert np.allclose(one(fig, f"bound:{z}", None).get_ydata(), z)
    assert scalar_points(fig, "phi:") == sorted((r["phi"], r["z_mean"]) for r in s)
    fig = figures.fig_rattlers_vs_z(systems)
    assert scalar_points(fig) == sorted((r["z_mean"], r["rattler_fraction"]) for r in s)
    assert "eta_r" in fig.axes[0].get_ylabel()
    # a flat record (a table row) works as well as one with a summary
    flat = [{"initial_phi": 0.76, "mu": 0.1, "z_mean": 3.5, "rattler_fraction": 0.1}]
    assert scalar_points(figures.fig_rattlers_vs_z(flat)) == [(3.5, 0.1)]
    with pytest.raises(ValueError, match="outside"):
        figures.fig_rattlers_vs_z([{**flat[0], "rattler_fraction": 1.5}])


def test_euler_curve_and_points(systems):
    fig = figures.fig_euler(systems)
    assert scalar_points(fig) == sorted((x["summary"]["z_mean"], x["summary"]["e_mean"]) for x in systems)
    line = one(fig, "euler", Line2D)
    z = np.asarray(line.get_xdata())
    assert np.allclose(line.get_ydata(), 2 * z / (z - 2))
    zs = [x["summary"]["z_mean"] for x in systems]
    assert z.min() <= min(zs) and z.max() >= max(zs)
    with pytest.raises(ValueError, match="z > 2"):
        figures.fig_euler([{"initial_state": "LIS", "mu": 0.1, "z_mean": 2.0, "e_mean": 6.0}])


def test_qe_is_a_distribution_per_system(systems):
    fig = figures.fig_qe(systems, n_boot=10)
    lines = curves(fig, "qe:")
    assert len(lines) == 10
    for line in lines:
        k = int(line.get_gid().split(":")[-1])
        e, counts = np.unique(systems[k]["order"], return_counts=True)
        assert np.array_equal(line.get_xdata(), e)
        assert np.allclose(line.get_ydata(), counts / counts.sum())
    assert fig.axes[0].get_ylabel() == "$Q(e)$"
    with pytest.raises(ValueError, match="integers"):
        figures.fig_qe([{**systems[0], "order": np.array([3.5, 4.0])}])


def test_qe_collapse_points_paper_curve_and_fit(systems):
    from quadrons import statistics

    fig = figures.fig_qe_collapse(systems, 0.07)
    lines = curves(fig, "collapse:")
    assert len(lines) == 15
    for line in lines:
        order = systems[int(line.get_gid().split(":")[-1])]["order"]
        e, counts = np.unique(order, return_counts=True)
        e_mean = order.mean()
        assert np.allclose(line.get_xdata(), (e - e_mean) / e_mean**2)
        assert np.allclose(line.get_ydata(), e_mean * e * counts / counts.sum())
    paper = one(fig, "paper", Line2D)
    x = np.asarray(paper.get_xdata())
    assert np.allclose(paper.get_ydata(), statistics.truncated_gaussian(x, 0.082, -0.076))
    assert paper.get_linestyle() == "--"
    assert np.allclose(one(fig, "fit", Line2D).get_ydata(), statistics.truncated_gaussian(x, 0.07, -0.076))
    assert np.allclose(one(fig, "cut", None).get_xdata(), -0.076)
    assert "e'" in fig.axes[0].get_xlabel() and "Q(e)" in fig.axes[0].get_ylabel()
    fit = statistics.fit_sigma_r(np.concatenate([line.get_xdata() for line in lines]),
                                 np.concatenate([line.get_ydata() for line in lines]), free_cut=True)
    fig = figures.fig_qe_collapse(systems, fit, show_paper=False)
    assert by_gid(fig, "paper") == []
    assert np.allclose(one(fig, "fit", Line2D).get_ydata(),
                       statistics.truncated_gaussian(one(fig, "fit", Line2D).get_xdata(), fit.params["sigma_r"],
                                                     fit.params["e_cut"]))
    for bad in (-0.1, "wide"):
        with pytest.raises(ValueError, match="sigma"):
            figures.fig_qe_collapse(systems, bad)


def test_sigma_r_z_draws_each_assembly_with_its_error_and_the_references():
    from quadrons import evidence, statistics

    rng = np.random.default_rng(3)
    rows = []
    for state, z in (("LIS", 3.9), ("IIS", 3.6), ("DIS", 3.3)):
        rows.append(SimpleNamespace(order=rng.choice(np.arange(3, 10), 2000, p=[.1, .3, .25, .15, .1, .06, .04]),
                                    mu=0.1, initial_state=state, summary={"z_mean": z}))
    points = evidence.sigma_r_points(rows, n_boot=20)
    assert list(points["state"]) == ["LIS", "IIS", "DIS"] and (points["sigma_r_err"] > 0).all()
    fig = figures.fig_sigma_r_z(points, pooled=(0.08, 0.002))
    for r in points.itertuples():
        (line,) = by_gid(fig, f"data:{r.state}:0.1")
        assert np.allclose(line.get_xdata(), [r.z_mean]) and np.allclose(line.get_ydata(), [r.sigma_r])
        bars = by_gid(fig, f"error:{r.state}:0.1")
        assert len(bars) == 1
    assert np.allclose(one(fig, "paper", Line2D).get_ydata(), statistics.PAPER_SIGMA_R)
    assert len(by_gid(fig, "pooled")) == 1
    # an assembly without z (or whose fit failed) is left out; none at all is an error
    bad = points.assign(z_mean=np.nan)
    with pytest.raises(ValueError, match="no assembly with a finite sigma_r"):
        figures.fig_sigma_r_z(bad)


def test_conditional_pdfs_one_panel_per_order(systems):
    fig = figures.fig_conditional_pdfs(systems, (3, 4, 5), bins=20)
    assert [ax.get_title() for ax in fig.axes] == ["$e = 3$", "$e = 4$", "$e = 5$"]
    for ax, e in zip(fig.axes, (3, 4, 5)):
        lines = [a for a in ax.get_lines() if (a.get_gid() or "").startswith(f"pdf:{e}:")]
        expected = sum(np.count_nonzero(s["cell_order"] == e) >= 30 for s in systems)
        assert len(lines) == expected > 0
        for line in lines:
            x = np.asarray(line.get_xdata())
            width = x[1] - x[0]
            assert np.isclose(np.sum(line.get_ydata()) * width, 1.0)  # normalised within its order
    assert fig.axes[0].get_ylabel() == r"$P(v \mid e)$"
    # a rare order: panels with too few quadrons say so
    fig = figures.fig_conditional_pdfs(systems, (6, 12))
    assert len(by_gid(fig, "empty:12")) == 1 and len(fig.axes) == 2
    for bad, message in (((2,), "integers >= 3"), ((), "empty"), ((4, 4), "repeat"), ((4.5,), "integers")):
        with pytest.raises(ValueError, match=message):
            figures.fig_conditional_pdfs(systems, bad)


def test_vmean_by_order_with_the_rpc_bound(systems):
    from quadrons import statistics

    fig = figures.fig_vmean_by_order(systems, n_boot=10)
    rpc = one(fig, "rpc", Line2D)
    e = np.asarray(rpc.get_xdata())
    assert e[0] == 3 and np.all(np.diff(e) == 1)
    assert np.allclose(rpc.get_ydata(), 1 / (np.pi * np.tan(np.pi / e)))
    assert np.allclose(rpc.get_ydata()[:3], [0.1838, 0.3183, 0.4381], atol=5e-5)  # the paper's values
    assert rpc.get_linestyle() == "--"
    lines = curves(fig, "vbar:")
    assert len(lines) == 15
    for line in lines:
        s = systems[int(line.get_gid().split(":")[-1])]
        for order, vbar in zip(line.get_xdata(), line.get_ydata()):
            assert np.isclose(vbar, s["v"][s["cell_order"] == order].mean())
            assert np.unique(s["cell"][s["cell_order"] == order]).size >= 5
    assert e.max() == max(max(line.get_xdata()) for line in lines)
    assert len(by_gid(fig, "error:")) == 15
    assert statistics.v_rpc(3) == pytest.approx(rpc.get_ydata()[0])


def test_gamma_ratio_and_extra_curves(systems):
    from quadrons import statistics

    fcm = (np.array([3, 4, 5, 6]), np.array([0.95, 0.9, 0.88, 0.9]))
    fig = figures.fig_gamma(systems, extra_curves={"free cell model": fcm})
    for line in curves(fig, "gamma:"):
        s = systems[int(line.get_gid().split(":")[-1])]
        e = np.asarray(line.get_xdata())
        vbar = [s["v"][s["cell_order"] == order].mean() for order in e]
        assert np.allclose(line.get_ydata(), vbar / statistics.v_rpc(e))
    extra = one(fig, "extra:free cell model", Line2D)
    assert np.array_equal(extra.get_xdata(), fcm[0]) and np.array_equal(extra.get_ydata(), fcm[1])
    assert "free cell model" in labels_of(fig)
    assert np.allclose(one(fig, "unity", None).get_ydata(), 1.0)
    assert "gamma" in fig.axes[0].get_ylabel()
    with pytest.raises(ValueError, match="one length"):
        figures.fig_gamma(systems, extra_curves={"bad": ([3, 4], [0.9])})
    with pytest.raises(ValueError, match="mapping"):
        figures.fig_gamma(systems, extra_curves=[fcm])
    with pytest.raises(ValueError, match="min_cells"):
        figures.fig_gamma(systems, min_cells=0)


def test_collapse_metrics_one_point_per_collapse():
    from quadrons import statistics

    rng = np.random.default_rng(0)
    metric = statistics.collapse_metric([rng.normal(size=300), rng.normal(size=300)], n_boot=20)
    table = [{"collapse": "P(u)", "ratio": 0.8}, {"collapse": "eQ(e)", "ratio": 2.5}, {"collapse": "test",
                                                                                      "metric": metric}]
    fig = figures.fig_collapse_metrics(table)
    points = by_gid(fig, "ratio:", Line2D)
    assert [p.get_gid() for p in points] == ["ratio:P(u)", "ratio:eQ(e)", "ratio:test"]
    assert [p.get_xdata()[0] for p in points] == [0.8, 2.5, metric.ratio]
    assert points[0].get_ydata()[0] > points[1].get_ydata()[0]  # first row on top
    assert points[0].get_markerfacecolor() == figures.PALETTE["green"]
    assert points[1].get_markerfacecolor() == figures.PALETTE["vermillion"]
    assert np.allclose(one(fig, "unity", None).get_xdata(), 1.0)
    ticks = dict(zip(fig.axes[0].get_yticks(), (t.get_text() for t in fig.axes[0].get_yticklabels())))
    assert {ticks[p.get_ydata()[0]] for p in points} == {"P(u)", "eQ(e)", "test"}
    assert all(ticks[p.get_ydata()[0]] == p.get_gid()[len("ratio:"):] for p in points)
    for bad, message in (([], "empty"), ([{"ratio": 1.0}], "collapse"), ([{"collapse": "x", "ratio": -1}], "positive"),
                         ([{"collapse": "x"}], "ratio")):
        with pytest.raises(ValueError, match=message):
            figures.fig_collapse_metrics(bad)


def test_shape_gamma_points_and_correlation(systems):
    from quadrons import statistics

    fig = figures.fig_shape_gamma(systems)
    lines = curves(fig, "shape:")
    assert len(lines) == 15
    for line in lines[:3]:
        s = systems[int(line.get_gid().split(":")[-1])]
        for x, y in zip(line.get_xdata(), line.get_ydata()):
            # the order of each point is the one whose mean aspect ratio is x
            candidates = [e for e in np.unique(s["order"])
                          if np.isclose(np.nanmean(s["aspect_ratio"][s["order"] == e]), x)]
            assert len(candidates) == 1
            e = candidates[0]
            assert np.isclose(y, s["v"][s["cell_order"] == e].mean() / statistics.v_rpc(e))
    assert len(by_gid(fig, "elabel:")) >= 3
    assert "aspect ratio" in fig.axes[0].get_xlabel()
    gammas = [statistics.gamma_ratio(*statistics.conditional_means(s["v"], s["cell_order"], n_boot=0)[:2])
              for s in systems]
    corr = statistics.shape_gamma_correlation([3, 4, 5], gammas, [s["order"] for s in systems],
                                              [s["aspect_ratio"] for s in systems], n_boot=20)
    text = one(figures.fig_shape_gamma(systems, corr), "correlation", None).get_text()
    assert f"{corr.within_e:.2f}" in text and f"{corr.pooled:.2f}" in text
    with pytest.raises(ValueError, match="ShapeGammaCorrelation"):
        figures.fig_shape_gamma(systems, correlation=0.5)
    with pytest.raises(ValueError, match="one entry per cell"):
        figures.fig_shape_gamma([{**systems[0], "aspect_ratio": np.ones(3)}])


# ------------------------------------------------------------------------------------------------ Fig. 1


def jittered_triangular_packing(nx=10, ny=10, seed=0):
    """Equal discs on a jittered triangular lattice, the six lattice neighbours in contact (radii shrunk so that
    no pair overlaps); every cell is a triangle."""
    rng = np.random.default_rng(seed)
    h = np.sqrt(3.0) / 2
    rows, cols = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    pos = np.column_stack([(cols + 0.5 * (rows % 2)).ravel(), (rows * h).ravel()]) + rng.normal(0, 0.03, (nx * ny, 2))
    box = np.array([float(nx), ny * h])
    idx = lambda r, c: (r % ny) * nx + (c % nx)  # noqa: E731
    pairs = []
    for r in range(ny):
        for c in range(nx):
            odd = r % 2
            for dr, dc in ((0, 1), (1, odd - 1), (1, odd)):
                pairs.append((idx(r, c), idx(r + dr, c + dc)))
    contacts = np.unique(np.sort(np.array(pairs), axis=1), axis=0)
    d = pos[contacts[:, 1]] - pos[contacts[:, 0]]
    d -= box * np.round(d / box)
    radius = 0.49 * np.hypot(d[:, 0], d[:, 1]).min()
    return Packing(pos % box, np.full(nx * ny, radius), box, contacts)


def test_quadrons_are_the_quadrilaterals_of_the_tessellation():
    from matplotlib.collections import PolyCollection
    from matplotlib.quiver import Quiver

    from quadrons.tessellation import tessellate

    packing = jittered_triangular_packing()
    tess = tessellate(packing)
    assert np.all(tess.order == 3)
    fig = figures.fig_quadrons(tess, packing, centre=(0.2, 0.3), width=4.0)  # a window across the corner
    quads = one(fig, "quadrons", PolyCollection)
    index = quads.quadron_index
    polys = np.array([p.vertices[:4] for p in quads.get_paths()])
    assert 0 < len(index) < tess.n_quadrons and len(polys) == len(index)
    # each polygon is (G, p_a, C, p_b): its area is the quadron's, its diagonals are R and r
    x, y = polys[..., 0], polys[..., 1]
    shoelace = 0.5 * np.abs(np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1))
    assert np.allclose(shoelace, tess.area[index])
    assert np.allclose(polys[:, 1] - polys[:, 3], tess.r[index])
    assert np.allclose(polys[:, 2] - polys[:, 0], tess.R[index])
    box = packing.box
    for vertex, expected in ((0, tess.grain_centroids[tess.grain[index]]),
                             (1, tess.contact_points[tess.contact_a[index]]),
                             (3, tess.contact_points[tess.contact_b[index]])):
        d = polys[:, vertex] - expected
        assert np.allclose(d - box * np.round(d / box), 0.0, atol=1e-9)  # the same point, up to a period
    # every drawn quadron reaches into the window; images nearest the window centre
    assert np.all(polys.max(axis=1) > np.array([0.2, 0.3]) - 2.0) and np.all(polys.min(axis=1) < np.array([2.2, 2.3]))
    r, R = one(fig, "r", Quiver), one(fig, "R", Quiver)
    assert len(r.get_offsets()) == len(R.get_offsets()) == len(index)
    assert np.allclose(np.column_stack([r.U, r.V]), tess.r[index])
    assert np.allclose(np.column_stack([R.U, R.V]), tess.R[index])
    assert r.get_facecolor()[0][0] > 0.5 > R.get_facecolor()[0][0]  # r red, R blue
    grains = one(fig, "grains", EllipseCollection)
    assert 10 < len(grains.get_offsets()) < packing.n_grains
    ax = fig.axes[0]
    assert ax.get_xlim() == (-1.8, 2.2) and ax.get_ylim() == (-1.7, 2.3)


def sheared(packing, gamma):
    """The packing sheared affinely, x' = x + gamma y, into the tilted box (tilt gamma Ly); the same contacts."""
    S = np.array([[1.0, gamma], [0.0, 1.0]])
    return Packing(packing.positions @ S.T, packing.radii, packing.box, packing.contacts, packing.forces,
                   tilt=gamma * packing.box[1])


def test_assembly_in_a_tilted_box():
    """A sheared packing is drawn in its parallelogram: the frame, the limits, every disc image that reaches into
    the parallelogram, every contact's minimum-image segment."""
    from matplotlib.patches import Polygon

    base = random_packing(n=150, seed=3)
    packing = sheared(base, 0.25)
    lx, ly = packing.box
    t = packing.tilt
    assert t > 0
    fig = figures.fig_assembly(packing)
    frame = one(fig, "box", Polygon)
    np.testing.assert_allclose(frame.get_xy()[:4], [[0, 0], [lx, 0], [lx + t, ly], [t, ly]])
    ax = fig.axes[0]
    assert ax.get_xlim() == (0.0, lx + t) and ax.get_ylim() == (0.0, ly)
    centres = one(fig, "grains", EllipseCollection).get_offsets()
    # the images each disc must have: its 3 x 3 lattice images that intersect the parallelogram (centre inside, or
    # within r of an edge)
    corners = np.array([[0, 0], [lx, 0], [lx + t, ly], [t, ly]])

    def dist_to_edges(p):
        best = np.full(len(p), np.inf)
        for k in range(4):
            a, b = corners[k], corners[(k + 1) % 4]
            u = np.clip(((p - a) @ (b - a)) / ((b - a) @ (b - a)), 0, 1)
            best = np.minimum(best, np.hypot(*(p - (a + u[:, None] * (b - a))).T))
        return best

    def inside(p):
        tt = p[:, 1] / ly
        ss = (p[:, 0] - t * tt) / lx
        return (ss >= 0) & (ss < 1) & (tt >= 0) & (tt < 1)

    drawn = {tuple(np.round(c, 9)) for c in centres}
    needed = 0
    for m in (-1, 0, 1):
        for k in (-1, 0, 1):
            img = packing.positions + m * packing.lattice[0] + k * packing.lattice[1]
            hit = inside(img) | (dist_to_edges(img) < packing.radii)
            needed += int(hit.sum())
            assert all(tuple(np.round(c, 9)) in drawn for c in img[hit])
    assert packing.n_grains < needed <= len(centres)
    segments = one(fig, "contacts", LineCollection).get_segments()
    c = packing.contacts
    a = packing.positions[c[:, 0]]
    b = a + packing.minimum_image(packing.positions[c[:, 1]] - a)
    ends = {tuple(np.round(np.concatenate(s_), 9)) for s_ in segments}
    assert all(tuple(np.round(np.concatenate([u, v]), 9)) in ends for u, v in zip(a, b))
    assert len(segments) > len(c)  # images of the contacts across the edges


@pytest.mark.parametrize("periodic", [(False, False), (True, False)])
def test_assembly_in_a_bounded_box(periodic):
    """Along a bounded axis there are no periodic images: of discs or of contacts."""
    base = random_packing(n=150, seed=3)
    keep = base.contacts
    d = base.positions[keep[:, 1]] - base.positions[keep[:, 0]]
    direct = np.all([np.abs(d[:, a]) < base.box[a] / 2 for a in (0, 1) if not periodic[a]], axis=0)
    packing = Packing(base.positions, base.radii, base.box, keep[direct], base.forces[direct], periodic=periodic)
    fig = figures.fig_assembly(packing)
    centres = one(fig, "grains", EllipseCollection).get_offsets()
    x, y = packing.positions.T
    r = packing.radii
    lx, ly = packing.box
    nx = 1 + ((x - r < 0).astype(int) + (x + r > lx) if periodic[0] else np.zeros(len(r), int))
    ny = 1 + ((y - r < 0).astype(int) + (y + r > ly) if periodic[1] else np.zeros(len(r), int))
    assert len(centres) == int(np.sum(nx * ny)) < expected_disc_count(packing, np.ones(len(r), bool))
    segments = one(fig, "contacts", LineCollection).get_segments()
    lengths = np.array([np.hypot(*(s_[1] - s_[0])) for s_ in segments])
    assert lengths.max() < 0.5 * min(lx, ly)  # no segment drawn across the box


def test_quadrons_in_a_tilted_box():
    from matplotlib.collections import PolyCollection

    from quadrons.tessellation import tessellate

    packing = sheared(jittered_triangular_packing(), 0.3)
    tess = tessellate(packing)
    assert tess.euler_characteristic == 0 and np.all(tess.order == 3)
    fig = figures.fig_quadrons(tess, packing, centre=(0.2, 0.3), width=4.0)  # across the corner
    quads = one(fig, "quadrons", PolyCollection)
    index = quads.quadron_index
    polys = np.array([p.vertices[:4] for p in quads.get_paths()])
    assert 0 < len(index) < tess.n_quadrons
    x, y = polys[..., 0], polys[..., 1]
    shoelace = 0.5 * np.abs(np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1))
    assert np.allclose(shoelace, tess.area[index])
    for vertex, expected in ((0, tess.grain_centroids[tess.grain[index]]),
                             (1, tess.contact_points[tess.contact_a[index]])):
        assert np.allclose(packing.minimum_image(polys[:, vertex] - expected), 0.0, atol=1e-9)
    # the drawn quadrons are the images nearest the window: each reaches into it
    assert np.all(polys.max(axis=1) > np.array([0.2, 0.3]) - 2.0) and np.all(polys.min(axis=1) < np.array([2.2, 2.3]))


def test_quadrons_bad_input():
    from quadrons.tessellation import tessellate

    packing = jittered_triangular_packing()
    tess = tessellate(packing)
    other = jittered_triangular_packing(nx=8, ny=8)
    for kwargs, message in (({"width": 0.0}, "width"), ({"width": 100.0}, "width"),
                            ({"centre": (1.0, np.nan)}, "centre"), ({"centre": (1.0,)}, "centre")):
        with pytest.raises(ValueError, match=message):
            figures.fig_quadrons(tess, packing, **kwargs)
    with pytest.raises(ValueError, match="not a tessellation of this packing"):
        figures.fig_quadrons(tess, other)
    with pytest.raises(ValueError, match="Tessellation"):
        figures.fig_quadrons(packing, packing)


def test_structure_figures_do_not_use_pyplot():
    code = (
        "import sys, numpy as np; from quadrons import figures;"
        "s = [{'initial_state': 'LIS', 'mu': 0.1, 'v': np.ones(3), 'u': np.ones(3), 'cell_order': np.full(3, 3),"
        " 'cell': np.zeros(3, int), 'order': np.array([3]), 'aspect_ratio': np.ones(1), 'z_mean': 3.5,"
        " 'e_mean': 3.0, 'v_mean': 1.0, 'phi_prime': 0.8, 'rattler_fraction': 0.1}];"
        "[f(s) for f in (figures.fig_pv, figures.fig_qe, figures.fig_vmean_vs_z, figures.fig_euler,"
        " figures.fig_gamma, figures.fig_vmean_by_order, figures.fig_qe_collapse)];"
        "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# ============================================================================ the free cell model (Sec. V, VI)


@pytest.fixture(scope="module")
def hexagons():
    from quadrons.freecell import free_cells

    return free_cells(6, 40, seed=2)


def test_fcm_construction_draws_the_cell_its_angles_and_its_quadrons(hexagons):
    from matplotlib.collections import PolyCollection
    from matplotlib.text import Text

    from quadrons.freecell import cell_geometry

    r, theta = hexagons.radii[3], hexagons.angles[3]
    g = cell_geometry(r, theta)
    fig = figures.fig_fcm_construction(r, theta)
    discs = one(fig, "discs", EllipseCollection)
    assert np.allclose(discs.get_offsets(), g["centres"]) and np.allclose(discs._widths, r)  # half-widths
    ring = one(fig, "centre_polygon", Line2D).get_xydata()
    assert np.allclose(ring[:-1], g["centres"]) and np.allclose(ring[-1], ring[0])  # closed
    assert np.allclose(one(fig, "contact_points", Line2D).get_xydata(), g["contact_points"])
    assert np.allclose(one(fig, "centroid", Line2D).get_xydata()[0], g["contact_points"].mean(axis=0))
    quads = one(fig, "quadrons", PolyCollection)
    polys = np.array([p.vertices[:4] for p in quads.get_paths()])
    x, y = polys[..., 0], polys[..., 1]
    shoelace = 0.5 * np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1)
    assert np.allclose(shoelace, g["area_centre"], rtol=1e-12)  # quadron j, with its sign
    assert np.isclose(shoelace.sum(), 0.5 * np.sum(ring[:-1, 0] * np.roll(ring[:-1, 1], -1)
                                                   - np.roll(ring[:-1, 0], -1) * ring[:-1, 1]))
    labels = [one(fig, f"theta:{j}", Text).get_text() for j in range(1, 7)]
    assert labels == [f"$\\theta_{{{j}}}$" for j in range(1, 7)]
    for j in range(6):  # each arc sweeps theta_j about centre j, from the incoming side's direction
        arc = one(fig, f"arc:{j + 1}", Line2D).get_xydata() - g["centres"][j]
        sweep = np.unwrap(np.arctan2(arc[:, 1], arc[:, 0]))
        assert np.isclose(sweep[-1] - sweep[0], theta[j])
        ext = one(fig, f"extension:{j + 1}", Line2D).get_xydata()
        incoming = g["centres"][j] - g["centres"][j - 1]
        step = ext[1] - ext[0]
        assert np.isclose(step[0] * incoming[1] - step[1] * incoming[0], 0.0, atol=1e-12)  # parallel ...
        assert np.dot(step, incoming) > 0  # ... and pointing on


def test_fcm_construction_rejects_a_cell_that_does_not_close():
    with pytest.raises(ValueError, match="not a valid free cell"):
        figures.fig_fcm_construction(np.full(6, 0.5), np.full(6, 1.0))
    with pytest.raises(ValueError, match="one length"):
        figures.fig_fcm_construction(np.full(6, 0.5), np.full(5, 2 * np.pi / 5))
    regular = figures.fig_fcm_construction(np.full(5, 0.5), np.full(5, 2 * np.pi / 5))  # any order
    assert len(by_gid(regular, "theta:")) == 5


def test_fcm_examples_one_panel_per_cell_on_one_scale(hexagons):
    fig = figures.fig_fcm_examples(hexagons, n=5, ncols=3)
    drawn = [ax for ax in fig.axes if ax.axison]
    assert len(fig.axes) == 6 and len(drawn) == 5  # a 2 x 3 grid, the last cell empty
    widths = {round(np.diff(ax.get_xlim())[0], 12) for ax in drawn}
    assert len(widths) == 1  # one length scale
    for k in range(5):
        ring = one(fig, f"centre_polygon:{k}", Line2D).get_xydata()[:-1]
        assert np.allclose(ring, hexagons.centres(k))
        ax = drawn[k]
        gamma = np.abs(hexagons.area_centre[k]).mean() / hexagons.mean_grain_area / hexagons.v_rpc
        assert f"$\\gamma = {gamma:.2f}$" in ax.get_title()
        # the whole cell lies in its window
        lo, hi = np.array([ax.get_xlim()[0], ax.get_ylim()[0]]), np.array([ax.get_xlim()[1], ax.get_ylim()[1]])
        assert np.all(ring - hexagons.radii[k][:, None] >= lo) and np.all(ring + hexagons.radii[k][:, None] <= hi)
    for kwargs, message in (({"n": 0}, "n must be"), ({"n": 41}, "n must be"), ({"ncols": 0}, "ncols")):
        with pytest.raises(ValueError, match=message):
            figures.fig_fcm_examples(hexagons, **kwargs)
    with pytest.raises(ValueError, match="FreeCells"):
        figures.fig_fcm_examples(np.ones((6, 6)))


def test_fcm_vs_dem_draws_the_mu10_systems_and_the_fcm_per_order(systems):
    rng = np.random.default_rng(5)
    fcm = {e: rng.gamma(4.0, 0.04 * e, 5000) for e in (3, 4, 5, 6)}
    fig = figures.fig_fcm_vs_dem(systems, fcm, orders=(3, 4, 5, 6), ncols=2)
    assert [ax.get_title() for ax in fig.axes] == ["$e = 3$", "$e = 4$", "$e = 5$", "$e = 6$"]
    dem = curves(fig, "dem:")
    assert dem and all(line.get_gid().split(":")[3] == "10" for line in dem)  # mu = 10 only
    for e in (3, 4, 5, 6):
        line = one(fig, f"fcm:{e}", Line2D)
        x, y = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
        inside = np.mean((fcm[e] >= x[0] - (x[1] - x[0]) / 2) & (fcm[e] <= x[-1] + (x[1] - x[0]) / 2))
        assert np.isclose(np.sum(y) * (x[1] - x[0]), inside)  # normalised by the whole sample
        assert np.allclose(one(fig, f"mean_fcm:{e}", Line2D).get_xdata(), fcm[e].mean())
        drawn = [systems[int(l.get_gid().split(":")[-1])] for l in dem if l.get_gid().startswith(f"dem:{e}:")]
        pooled = np.concatenate([s["v"][s["cell_order"] == e] for s in drawn])
        assert np.allclose(one(fig, f"mean_dem:{e}", Line2D).get_xdata(), pooled.mean())
    assert "free cell model" in [t.get_text() for t in fig.legends[0].get_texts()]
    everything = figures.fig_fcm_vs_dem(systems, fcm, orders=(3,), mu=None)
    assert len(curves(everything, "dem:3:")) == 15
    with pytest.raises(ValueError, match="no free cells of order 7"):
        figures.fig_fcm_vs_dem(systems, fcm, orders=(3, 7))
    with pytest.raises(ValueError, match="no DEM system has mu = 3"):
        figures.fig_fcm_vs_dem(systems, fcm, orders=(3,), mu=3.0)
    with pytest.raises(ValueError, match="order 4, not 3"):
        from quadrons.freecell import free_cells
        figures.fig_fcm_vs_dem(systems, {3: free_cells(4, 5)}, orders=(3,))


def test_vbar_prediction_uses_each_systems_own_q(systems):
    from quadrons import statistics

    own = statistics.conditional_means(systems[0]["v"], systems[0]["cell_order"], n_boot=0)
    fcm = {int(e): 0.8 * m for e, m in zip(own.e, own.mean)}  # below the first system at every order
    fig = figures.fig_vbar_prediction(systems, fcm)
    dem, pred = curves(fig, "dem:"), curves(fig, "pred:")
    assert len(dem) == len(pred) == 15
    for d, p in zip(dem, pred):
        k = int(d.get_gid().split(":")[-1])
        s = systems[k]
        assert d.get_xdata()[0] == p.get_xdata()[0] == s["summary"]["z_mean"]
        assert np.isclose(d.get_ydata()[0], s["v"].mean())
        assert np.isclose(p.get_ydata()[0], statistics.vbar_prediction(s["order"], fcm).vbar)
        assert p.get_markerfacecolor() == "white"
    first = [p for p in pred if p.get_gid().endswith(":0")][0]
    assert np.isclose(first.get_ydata()[0], 0.8 * systems[0]["v"].mean())  # own Q(e): the decomposition
    assert len(by_gid(fig, "gap:")) == 15
    with pytest.raises(ValueError, match="mapping"):
        figures.fig_vbar_prediction(systems, [0.3])
    with pytest.raises(ValueError, match="extrapolate"):
        figures.fig_vbar_prediction(systems, {3: 0.2}, extrapolate=False)


def test_divergences_points_intervals_and_the_noise_null():
    from quadrons.uniform_measure import divergence

    rng = np.random.default_rng(0)
    table = []
    for mu in (0.01, 10.0):
        for e in (3, 4, 5):
            dem = rng.normal(0.1 * e + (0.02 if mu == 10.0 else 0.0), 0.05, 300)
            table.append({"e": e, "mu": mu, "variable": "v",
                          "divergence": divergence(dem, rng.normal(0.1 * e, 0.05, 3000), n_boot=20)})
            table.append({"e": e, "mu": mu, "variable": "aspect_ratio", "js": 0.05 * e, "ci_low": 0.04 * e,
                          "ci_high": 0.06 * e, "null_q95": 0.01})
    fig = figures.fig_divergences(table)
    assert [ax.get_title() for ax in fig.axes] == [r"quadron volume $v$", "cell aspect ratio"]
    for mu in (0.01, 10.0):
        rows = [r for r in table if r["mu"] == mu and r["variable"] == "v"]
        js = one(fig, f"js:v:{mu:g}", Line2D)
        null = one(fig, f"null:v:{mu:g}", Line2D)
        assert np.allclose(js.get_ydata(), [r["divergence"].js for r in rows])
        assert np.allclose(null.get_ydata(), [r["divergence"].null_q95 for r in rows])
        assert np.allclose(np.round(js.get_xdata()), [3, 4, 5]) and np.array_equal(js.get_xdata(), null.get_xdata())
        assert np.allclose(one(fig, f"js:aspect_ratio:{mu:g}", Line2D).get_ydata(), [0.15, 0.2, 0.25])
    # the two frictions sit side by side, not on top of each other
    assert np.all(one(fig, "js:v:0.01", Line2D).get_xdata() < one(fig, "js:v:10", Line2D).get_xdata())
    assert fig.axes[0].get_yscale() == "log"
    for bad, message in (([], "empty"), ([{"mu": 1.0, "js": 0.1}], "'e'"), ([{"e": 3, "mu": 1.0}], "numeric 'js'"),
                         ([{"e": 2, "mu": 1.0, "js": 0.1, "ci_low": 0, "ci_high": 1, "null_q95": 0}], "integer >= 3"),
                         ([{"e": 3, "mu": 1.0, "js": -0.1, "ci_low": 0, "ci_high": 1, "null_q95": 0}], ">= 0")):
        with pytest.raises(ValueError, match=message):
            figures.fig_divergences(bad)


def test_equal_volume_mean_shape_by_volume_bin_and_p_values():
    from quadrons.uniform_measure import equal_volume_test

    rng = np.random.default_rng(1)
    tests = []
    for e in (4, 5):
        fv = rng.gamma(3.0, 0.2 * e, 4000)
        fs = 1.0 + rng.exponential(0.3, 4000) / (1.0 + fv)  # elongated cells are small
        pick = rng.choice(4000, 300)
        for mu in (0.1, 10.0):
            tests.append({"e": e, "mu": mu, "test": equal_volume_test(fv[pick], fs[pick], fv, fs, n_boot=30)})
    fig = figures.fig_equal_volume(tests)
    assert [ax.get_title() for ax in fig.axes if ax.axison] == ["$e = 4$", "$e = 5$"]
    for row in tests:
        e, mu, t = row["e"], row["mu"], row["test"]
        dem = one(fig, f"dem:{e}:{mu:g}", Line2D)
        fcm = one(fig, f"fcm:{e}:{mu:g}", Line2D)
        m = t.dem_shape_by_volume.size
        assert np.allclose(dem.get_xdata(), (np.arange(m) + 0.5) / m)
        assert np.allclose(dem.get_ydata(), t.dem_shape_by_volume)
        assert np.allclose(fcm.get_ydata(), t.fcm_shape_by_volume, equal_nan=True)
        assert f"$p = {t.p_value:.2g}$" in dem.get_label()
    for bad, message in (([], "empty"), ([{"e": 3, "mu": 1.0}], "'test'"),
                         ([{"e": 3, "mu": 1.0, "test": {"p_value": 0.5}}], "dem_shape_by_volume")):
        with pytest.raises(ValueError, match=message):
            figures.fig_equal_volume(bad)


def test_fcm_figures_do_not_use_pyplot():
    code = (
        "import sys, numpy as np; from quadrons import figures; from quadrons.freecell import free_cells;"
        "fc = free_cells(6, 3); figures.fig_fcm_construction(fc.radii[0], fc.angles[0]);"
        "figures.fig_fcm_examples(fc, 2);"
        "figures.fig_divergences([{'e': 3, 'mu': 1.0, 'js': 0.1, 'ci_low': 0.05, 'ci_high': 0.2, 'null_q95': 0.02}]);"
        "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
