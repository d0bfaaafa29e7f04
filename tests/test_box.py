"""The periodic box (:mod:`quadrons.box`): the value object and the array functions agree, the minimum image is the
shortest lattice image, wrapping lands in the cell and leaves points inside it untouched."""

from __future__ import annotations

import numpy as np
import pytest
from naive import shortest_image

from quadrons.box import Box, lattice_images, minimum_image_vectors, wrap_into_box
from quadrons.packing import Packing


@pytest.mark.parametrize("tilt", [0.0, 0.7, -1.9])
def test_minimum_image_is_the_shortest_image_of_short_separations(tilt):
    box = Box(5.0, 4.0, tilt)
    rng = np.random.default_rng(3)
    # separations of contacts: shorter than min(Lx, Ly)/2 once reduced, then shifted by random lattice vectors
    short = rng.uniform(-1.0, 1.0, (500, 2)) * 1.5
    k = rng.integers(-3, 4, (500, 2))
    raw = short + k[:, :1] * box.lattice[0] + k[:, 1:] * box.lattice[1]
    got = box.minimum_image(raw)
    assert np.allclose(got, shortest_image(raw, box), atol=1e-12)
    assert np.array_equal(got, minimum_image_vectors(raw, box.lengths, box.tilt, box.periodic))


@pytest.mark.parametrize("tilt", [0.0, 1.3])
def test_wrap_lands_in_the_cell_and_keeps_points_inside_bit_for_bit(tilt):
    box = Box(3.0, 2.0, tilt)
    rng = np.random.default_rng(0)
    p = rng.uniform(-10, 10, (2000, 2))
    w = box.wrap(p)
    t = w[:, 1] / box.ly
    s = (w[:, 0] - box.tilt * t) / box.lx
    assert np.all((t >= 0) & (t < 1)) and np.all((s >= -1e-15) & (s < 1 + 1e-15))
    # each point moved by a lattice vector
    k = np.linalg.solve(box.lattice.T, (w - p).T).T
    assert np.allclose(k, np.round(k), atol=1e-9)
    assert np.array_equal(box.wrap(w), w)  # already inside: untouched
    assert np.array_equal(w, wrap_into_box(p, box.lengths, box.tilt, box.periodic))


def test_a_bounded_axis_is_left_alone():
    box = Box(3.0, 2.0, periodic=(True, False))
    d = np.array([[2.9, 1.9], [-2.9, -1.9]])
    assert np.allclose(box.minimum_image(d), [[-0.1, 1.9], [0.1, -1.9]], rtol=0, atol=1e-14)
    assert not box.doubly_periodic
    assert box.wrap([[4.0, 5.0]]).tolist() == [[1.0, 5.0]]
    with pytest.raises(ValueError, match="doubly periodic"):
        box.images(np.zeros((1, 2)), 0.5)


def test_images_are_the_lattice_images_within_the_margin():
    box = Box(4.0, 3.0, 1.0)
    pts = box.wrap(np.random.default_rng(1).uniform(0, 4, (50, 2)))
    images, owner = box.images(pts, 0.4)
    ref_images, ref_owner = lattice_images(pts, box.lengths, box.tilt, 0.4)
    assert np.array_equal(images, ref_images) and np.array_equal(owner, ref_owner)
    assert np.array_equal(images[:50], pts) and np.array_equal(owner[:50], np.arange(50))
    k = np.linalg.solve(box.lattice.T, (images - pts[owner]).T).T  # every row is its owner plus a lattice vector
    assert np.allclose(k, np.round(k), atol=1e-9)


def test_packing_and_tessellation_carry_the_same_box():
    rng = np.random.default_rng(2)
    p = Packing(positions=rng.uniform(0, 6, (30, 2)), radii=np.full(30, 0.3), box=np.array([6.0, 6.0]), tilt=7.0)
    b = p.periodic_box
    assert b == Box(6.0, 6.0, p.tilt) and p.tilt == 1.0  # the tilt reduced into [-Lx/2, Lx/2): the same lattice
    assert b.area == p.box_area == 36.0 and np.array_equal(b.lattice, p.lattice)
    assert Box.of(p) == b
    d = rng.uniform(-9, 9, (20, 2))
    assert np.array_equal(p.minimum_image(d), b.minimum_image(d))


@pytest.mark.parametrize("kwargs, match", [
    (dict(lx=0.0, ly=1.0), "lx must be finite and > 0"),
    (dict(lx=1.0, ly=float("nan")), "ly must be finite and > 0"),
    (dict(lx=1.0, ly=1.0, tilt=float("inf")), "tilt must be a finite number"),
    (dict(lx=1.0, ly=1.0, periodic=(True,)), "periodic must be two booleans"),
    (dict(lx=1.0, ly=1.0, periodic=(1, 0)), "periodic must be two booleans"),
])
def test_a_bad_box_names_the_problem(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Box(**kwargs)
