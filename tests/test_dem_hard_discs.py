"""Hard-disc growth: the equilibrium pressure matches the hard-disc equation of state, no overlap ever, same seed
same bits, unreachable phi0 is one clear error, and the jamming density is bracketed."""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from naive import min_relative_gap

from quadrons.dem import hard_discs as hd
from quadrons.sizes import lognormal_diameters


def _draw(n, phi0, seed, sigma=0.2):
    """As ``protocol._draw_sizes``: the generator after the radii, the radii, a square box from phi0."""
    rng = np.random.default_rng(seed)
    radii = 0.5 * lognormal_diameters(n, sigma=sigma, rng=rng)
    side = math.sqrt(math.pi * float(np.sum(radii**2)) / phi0)
    return rng, radii, np.array([side, side])


@pytest.mark.parametrize("phi", [0.3, 0.5, 0.65])
def test_equilibrium_pressure_matches_henderson(phi):
    """Monodisperse hard discs (N = 400) at fixed phi: Z from the contact value agrees with Henderson's equation
    of state within 3 block-average errors plus Henderson's own error (its distance to Liu's refit of accurate
    simulation data), and with Liu's within 3 errors plus 0.3 % (Liu's fit and the O(1/N) finite-size shift)."""
    n = 400
    r = np.full(n, 0.5)
    side = math.sqrt(math.pi * 0.25 * n / phi)
    box = np.array([side, side])
    x, r, _ = hd.grow_hard_discs(r, box, phi, 7, rate=1e-3)
    res = hd.equilibrium_pressure(x, r, box, 8, sweeps=4000, equilibration=500, blocks=20)
    z, err = res["z"], res["z_err"]
    assert 0 < err < 0.02 * z  # the estimate is informative
    z_h, z_l = hd.henderson_z(phi), hd.liu_z(phi)
    assert abs(z - z_h) < 3 * err + abs(z_h - z_l)
    assert abs(z - z_l) < 3 * err + 3e-3 * z_l
    assert hd.count_overlaps(res["positions"], r, box) == 0


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), phi0=st.floats(0.3, 0.78), n=st.integers(60, 160))
def test_grown_state_never_overlaps(seed, phi0, n):
    """Any seed, phi0 and N: the state has no pair closer than (r_i + r_j)(1 - OVERLAP_EPS) (an O(N^2) check),
    in fact keeps a positive gap, the radii are returned unchanged and the box gives phi0 exactly."""
    rng, radii, box = _draw(n, phi0, seed)
    x, r, info = hd.grow_hard_discs(radii, box, phi0, rng, rate=1e-3)
    assert r.tobytes() == radii.tobytes()
    assert math.pi * np.sum(r**2) / (box[0] * box[1]) == pytest.approx(phi0, rel=1e-12)
    assert x.shape == (n, 2) and np.all((x >= 0) & (x < box))
    gap = min_relative_gap(x, r, box)
    assert gap > -hd.OVERLAP_EPS
    assert gap >= 0.5 * hd.GAP_TOL  # kept open, not merely rounded to contact
    assert info["overlaps"] == 0 and info["min_gap"] > 0
    assert info["min_gap_relative"] == pytest.approx(gap, rel=1e-6, abs=1e-15)
    assert 0 < info["acceptance"] < 1 and info["sweeps"] > 0 and info["pressure_z"] > 1


def test_count_overlaps_and_min_gap_agree_with_brute_force():
    """The cell-list scan sees every close pair: random (overlapping) centres against the O(N^2) check."""
    rng = np.random.default_rng(3)
    n = 300
    r = 0.5 * lognormal_diameters(n, rng=rng)
    box = np.array([20.0, 17.0])
    x = rng.uniform(0, 1, (n, 2)) * box
    d = x[:, None, :] - x[None, :, :]
    d -= box * np.floor(d / box + 0.5)
    dist = np.hypot(d[..., 0], d[..., 1])
    sig = r[:, None] + r[None, :]
    iu = np.triu_indices(n, 1)
    assert hd.count_overlaps(x, r, box) == int(np.sum(dist[iu] < sig[iu] * (1 - hd.OVERLAP_EPS)))
    assert hd.count_overlaps(x, r, box, eps=0.05) == int(np.sum(dist[iu] < sig[iu] * 0.95))
    g, rel = hd.min_gap(x, r, box)
    assert g == pytest.approx(float(np.min(dist[iu] - sig[iu])), rel=1e-12)
    assert rel == pytest.approx(float(np.min(dist[iu] / sig[iu] - 1)), rel=1e-12)


def test_same_seed_same_bits():
    rng, radii, box = _draw(150, 0.75, 11)
    a = hd.grow_hard_discs(radii, box, 0.75, rng, rate=1e-3)
    rng, radii, box = _draw(150, 0.75, 11)
    b = hd.grow_hard_discs(radii, box, 0.75, rng, rate=1e-3)
    assert a[0].tobytes() == b[0].tobytes()
    strip = lambda info: {k: v for k, v in info.items() if k != "wall_s"}  # noqa: E731
    assert strip(a[2]) == strip(b[2])
    rng, radii, box = _draw(150, 0.75, 12)
    c = hd.grow_hard_discs(radii, box, 0.75, rng, rate=1e-3)
    assert c[0].tobytes() != a[0].tobytes()


_CHILD = """
import hashlib, json, math, numpy as np
from quadrons.dem import hard_discs as hd
from quadrons.sizes import lognormal_diameters
rng = np.random.default_rng(5)
r = 0.5 * lognormal_diameters(1200, rng=rng)
side = math.sqrt(math.pi * float(np.sum(r**2)) / 0.7)
x, _, info = hd.grow_hard_discs(r, np.array([side, side]), 0.7, rng, rate=2e-3)
print(json.dumps([hashlib.sha256(x.tobytes()).hexdigest(), info['sweeps']]))
"""


@pytest.mark.slow
def test_result_independent_of_thread_count():
    """The generator is serial: the same bits with NUMBA_NUM_THREADS = 1 and 2 (N above one force block)."""
    out = []
    for threads in ("1", "2"):
        env = {**os.environ, "NUMBA_NUM_THREADS": threads}
        p = subprocess.run([sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True, check=True)
        out.append(json.loads(p.stdout.strip().splitlines()[-1]))
    assert out[0] == out[1]


def test_unreachable_phi0_is_one_clear_error():
    """phi0 = 0.89 (beyond jamming for sigma = 0.2 discs, below hexagonal packing) cannot be reached."""
    rng, radii, box = _draw(100, 0.89, 2)
    with pytest.raises(ValueError, match="could not be grown to phi0 = 0.89"):
        hd.grow_hard_discs(radii, box, 0.89, rng, rate=1e-3, max_failures=20)


@pytest.mark.parametrize("kwargs, match", [
    ({"phi0": 0.95}, "phi0 must be in"),
    ({"phi0": 0.7}, "not phi0 = 0.7"),
    ({"rate": 0.0}, "growth rate"),
])
def test_bad_input(kwargs, match):
    rng, radii, box = _draw(100, 0.6, 2)
    args = {"phi0": 0.6, "rate": 1e-3, **kwargs}
    with pytest.raises(ValueError, match=match):
        hd.grow_hard_discs(radii, box, args["phi0"], rng, rate=args["rate"])


def test_box_too_small_is_one_clear_error():
    rng, radii, box = _draw(8, 0.5, 2)
    with pytest.raises(ValueError, match="too small"):
        hd.grow_hard_discs(radii, box, 0.5, rng)


def test_jamming_density_is_bracketed():
    """A grown state at 0.75 jams frictionlessly above 0.75 and in the range known for 2D polydisperse discs;
    the bracket is unjammed below (zero energy) and jammed above (energy per grain > threshold)."""
    rng, radii, box = _draw(120, 0.75, 4)
    x, r, _ = hd.grow_hard_discs(radii, box, 0.75, rng, rate=1e-3)
    phi_j, info = hd.jamming_density(x, r, box, dphi=0.01, tol=1e-3)
    assert info["phi_lo"] < phi_j < info["phi_hi"] and info["phi_hi"] - info["phi_lo"] <= 1e-3
    assert 0.80 < phi_j < 0.88
    assert info["energy_hi"] > 1e-12
    with pytest.raises(ValueError, match="already jammed"):
        hd.jamming_density(x, r * math.sqrt(0.9 / 0.75), box)


# ----------------------------------------------------------------------------- event-driven (Lubachevsky-Stillinger)
@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), phi0=st.floats(0.3, 0.8), n=st.integers(60, 160),
       frac=st.floats(0.05, 0.95))
def test_event_growth_never_overlaps(seed, phi0, n, frac):
    """Any seed, phi0 and N: the grown state has no pair closer than (r_i + r_j) (an O(N^2) check; it is stopped
    between two events, so every gap is open), the radii come back bit for bit; and a growth stopped at an
    arbitrary scale s (the instant s reaches it, not an event) has no overlap at the radii s r_i either."""
    rng, radii, box = _draw(n, phi0, seed)
    x, r, info = hd.grow_event_driven(radii, box, phi0, rng, gamma=1e-2, final_collisions_per_disc=5)
    assert r.tobytes() == radii.tobytes()
    assert math.pi * np.sum(r**2) / (box[0] * box[1]) == pytest.approx(phi0, rel=1e-12)
    assert x.shape == (n, 2) and np.all((x >= 0) & (x < box))
    gap = min_relative_gap(x, r, box)
    assert gap > 0
    assert hd.count_overlaps(x, r, box) == 0 and info["overlaps"] == 0 and info["min_gap"] > 0
    assert info["min_gap_relative"] == pytest.approx(gap, rel=1e-6, abs=1e-15)
    assert info["pressure_z"] > 1 and info["collisions_per_disc"] >= 5
    # part of a growth, stopped at s_end
    rng = np.random.default_rng(seed)
    s0 = math.sqrt(0.3 / phi0) if phi0 > 0.3 else 1.0
    s_end = s0 + frac * (1.0 - s0)
    x = _event_start(radii, box, s0, rng)
    v = hd._thermal_velocities(radii, rng)
    status, stats = hd._event_run(x, v, radii, box, s_ref=s0, gamma=1e-2, s_end=s_end, kt_target=1.0)
    assert status == hd.RUN_DONE and stats[hd.EV_SCALE] == s_end
    assert min_relative_gap(x, s_end * radii, box) > -1e-12


def _event_start(radii, box, s0, rng):
    """Random centres with the overlaps at scale s0 removed (as the generator's start)."""
    n = radii.shape[0]
    x = rng.uniform(0, 1, (n, 2)) * box
    cells = hd._Cells(x, radii, box)
    status, _ = hd._resolve(x, radii, s0, box, *cells.args(), hd._seed_state(rng), 0.05, 10_000)
    assert status == hd.RESOLVE_DONE
    return x


def test_event_same_seed_same_bits():
    rng, radii, box = _draw(150, 0.8, 11)
    a = hd.grow_event_driven(radii, box, 0.8, rng, gamma=1e-2)
    rng, radii, box = _draw(150, 0.8, 11)
    b = hd.grow_event_driven(radii, box, 0.8, rng, gamma=1e-2)
    assert a[0].tobytes() == b[0].tobytes()
    strip = lambda info: {k: v for k, v in info.items() if k != "wall_s"}  # noqa: E731
    assert strip(a[2]) == strip(b[2])
    rng, radii, box = _draw(150, 0.8, 12)
    c = hd.grow_event_driven(radii, box, 0.8, rng, gamma=1e-2)
    assert c[0].tobytes() != a[0].tobytes()


def test_event_collisions_conserve_energy_and_momentum():
    """Without growth (gamma = 0, no rescaling) the elastic collisions conserve the kinetic energy and the total
    momentum to round-off: each collision changes four velocity components with relative errors ~1e-16, which
    add up like a random walk, so after K collisions the relative drift is ~1e-16 sqrt(K); the bound 1e-13 sqrt(K)
    is that with a factor 1000 of margin (an impulse error would show at O(1)). With growth the collisions push
    the discs apart faster than they met: momentum is still conserved, the kinetic energy grows."""
    rng, radii, box = _draw(200, 0.75, 3)
    x, r, _ = hd.grow_event_driven(radii, box, 0.75, rng, gamma=1e-2)
    m = math.pi * r**2
    v = hd._thermal_velocities(r, rng)
    v[:, 0] += 0.3  # a drift, so that momentum conservation is not the trivial 0 = 0
    p0 = (m[:, None] * v).sum(axis=0)
    k0 = 0.5 * float(np.sum(m[:, None] * v * v))
    scale = float(np.sum(m * np.hypot(v[:, 0], v[:, 1])))
    status, st = hd._event_run(x, v, r, box, s_ref=1.0, gamma=0.0, collisions=50 * 200)
    assert status == hd.RUN_DONE and st[hd.EV_COLLISIONS] == 50 * 200
    bound = 1e-13 * math.sqrt(st[hd.EV_COLLISIONS])
    assert abs(0.5 * float(np.sum(m[:, None] * v * v)) / k0 - 1) < bound
    assert np.all(np.abs((m[:, None] * v).sum(axis=0) - p0) < bound * scale)
    assert hd.count_overlaps(x, r, box) == 0
    # with growth: heating, momentum kept
    s0 = math.sqrt(0.4 / 0.75)
    p0 = (m[:, None] * v).sum(axis=0)
    k0 = 0.5 * float(np.sum(m[:, None] * v * v))
    x = _event_start(r, box, s0, rng)
    status, st = hd._event_run(x, v, r, box, s_ref=s0, gamma=1e-2, s_end=1.0, kt_target=0.0)
    assert status == hd.RUN_DONE and st[hd.EV_COLLISIONS] > 1000
    assert 0.5 * float(np.sum(m[:, None] * v * v)) > k0 * (1 + 1e-6)
    assert np.all(np.abs((m[:, None] * v).sum(axis=0) - p0) < 1e-13 * math.sqrt(st[hd.EV_COLLISIONS]) * scale)


def test_event_unreachable_phi0_is_one_clear_error():
    """phi0 = 0.89 (beyond jamming for sigma = 0.2 discs, below hexagonal packing): the pressure diverges."""
    rng, radii, box = _draw(100, 0.89, 2)
    with pytest.raises(ValueError, match=r"could not be grown to phi0 = 0.89 at gamma = 0.01: stopped at phi = 0\.8"):
        hd.grow_event_driven(radii, box, 0.89, rng, gamma=1e-2)
    rng, radii, box = _draw(100, 0.80, 2)
    with pytest.raises(ValueError, match="event budget"):
        hd.grow_event_driven(radii, box, 0.80, rng, gamma=1e-2, max_events_per_disc=10)


@pytest.mark.parametrize("kwargs, match", [({"gamma": 0.0}, "growth rate gamma"), ({"gamma": 0.5}, "gamma"),
                                           ({"phi0": 0.7}, "not phi0 = 0.7"), ({"phi_start": 0.0}, "phi_start")])
def test_event_bad_input(kwargs, match):
    rng, radii, box = _draw(100, 0.6, 2)
    args = {"phi0": 0.6, **kwargs}
    phi0 = args.pop("phi0")
    with pytest.raises(ValueError, match=match):
        hd.grow_event_driven(radii, box, phi0, rng, **args)


@pytest.mark.parametrize("phi", [0.3, 0.5, 0.65])
def test_event_pressure_matches_henderson(phi):
    """Monodisperse hard discs (N = 400) at fixed phi, event-driven MD without growth: Z from the collision virial
    agrees with Henderson's equation of state within 3 block errors plus Henderson's own error (its distance to
    Liu's refit of simulation data), and with Liu's within 3 errors plus 0.3 % (the fit and O(1/N))."""
    n = 400
    r = np.full(n, 0.5)
    side = math.sqrt(math.pi * 0.25 * n / phi)
    box = np.array([side, side])
    x, r, _ = hd.grow_event_driven(r, box, phi, 7, gamma=1e-2)
    res = hd.event_pressure(x, r, box, 8, collisions_per_disc=400, blocks=20)
    z, err = res["z"], res["z_err"]
    assert 0 < err < 0.02 * z
    z_h, z_l = hd.henderson_z(phi), hd.liu_z(phi)
    assert abs(z - z_h) < 3 * err + abs(z_h - z_l)
    assert abs(z - z_l) < 3 * err + 3e-3 * z_l
    assert hd.count_overlaps(res["positions"], r, box) == 0


_CHILD_EVENT = """
import hashlib, json, math, numpy as np
from quadrons.dem import hard_discs as hd
from quadrons.sizes import lognormal_diameters
rng = np.random.default_rng(5)
r = 0.5 * lognormal_diameters(1200, rng=rng)
side = math.sqrt(math.pi * float(np.sum(r**2)) / 0.8)
x, _, info = hd.grow_event_driven(r, np.array([side, side]), 0.8, rng, gamma=3e-2)
print(json.dumps([hashlib.sha256(x.tobytes()).hexdigest(), info['events']]))
"""


@pytest.mark.slow
def test_event_result_independent_of_thread_count():
    """The event-driven generator is serial: the same bits with NUMBA_NUM_THREADS = 1 and 2."""
    out = []
    for threads in ("1", "2"):
        env = {**os.environ, "NUMBA_NUM_THREADS": threads}
        p = subprocess.run([sys.executable, "-c", _CHILD_EVENT], env=env, capture_output=True, text=True, check=True)
        out.append(json.loads(p.stdout.strip().splitlines()[-1]))
    assert out[0] == out[1]
