"""Presets: all 15 assemblies, one box size per preset, overrides, unknown names."""

from __future__ import annotations

import dataclasses

import pytest

from quadrons.assemblies import INITIAL_STATES
from quadrons.dem.protocol import ProtocolParams
from quadrons.ensemble import cache_key, check_protocol_params
from quadrons.presets import MU_VALUES, PRESETS, get_preset, n_grains_for


@pytest.mark.parametrize("name", ["smoke", "default", "paper"])
def test_every_preset_has_the_15_assemblies(name):
    preset = get_preset(name)
    specs = preset.specs()
    assert all(isinstance(s, ProtocolParams) for s in specs)
    assert len(specs) == 15 * len(preset.seeds)
    grid = {(s.initial_phi, s.mu) for s in specs}
    assert grid == {(phi, mu) for phi in INITIAL_STATES.values() for mu in (0.01, 0.1, 0.2, 0.5, 10)}
    assert len({cache_key(s) for s in specs}) == len(specs)
    for s in specs:
        check_protocol_params(s)


@pytest.mark.parametrize("name", ["smoke", "default", "paper"])
def test_one_box_size_per_preset(name):
    preset = get_preset(name)
    by_phi = {s.initial_phi: s.n_grains for s in preset.specs()}
    assert by_phi[INITIAL_STATES["IIS"]] == preset.n_ref
    for phi0, n in by_phi.items():
        # N / phi0 is the same box (up to rounding to whole grains)
        assert abs(n - preset.n_ref * phi0 / 0.82) <= 0.5
    assert by_phi[0.76] < by_phi[0.82] < by_phi[0.84]


def test_scales():
    assert 100 <= get_preset("smoke").n_ref <= 500
    assert 1000 <= get_preset("default").n_ref <= 5000
    paper = get_preset("paper")
    assert paper.n_ref == 21400
    # NOTES.md item 2: about 19,800 / 21,400 / 21,900 discs in one square box of side about 149 D0
    by_phi = {s.initial_phi: s.n_grains for s in paper.specs()}
    assert abs(by_phi[0.76] - 19800) < 100 and abs(by_phi[0.84] - 21900) < 100


def test_overrides():
    preset = get_preset("smoke")
    specs = preset.specs(mu_values=[0.3], initial_phis=[0.8, 0.82], seeds=[1, 2], n_grains=500)
    assert [(s.initial_phi, s.mu, s.seed, s.n_grains) for s in specs] == [
        (0.8, 0.3, 1, n_grains_for(500, 0.8)),
        (0.8, 0.3, 2, n_grains_for(500, 0.8)),
        (0.82, 0.3, 1, 500),
        (0.82, 0.3, 2, 500),
    ]
    with pytest.raises(ValueError, match="n_grains must be a positive integer"):
        preset.specs(n_grains=-3)
    with pytest.raises(ValueError, match="seeds must be integers"):
        preset.specs(seeds=[0.5])


def test_params_overrides_reach_protocol_params():
    p = get_preset("smoke").with_(name="tiny", params_overrides=(("max_steps", 1000),))
    assert {s.max_steps for s in p.specs()} == {1000}


def test_rounding_half_up():
    assert n_grains_for(41, 0.82) == 41
    assert n_grains_for(82, 0.41) == 41
    assert n_grains_for(1, 0.41) == 1  # 0.5 rounds up


def test_unknown_preset_lists_valid_names():
    with pytest.raises(ValueError, match=r"unknown preset 'huge'; valid presets: smoke, default, paper"):
        get_preset("huge")


def test_presets_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        PRESETS["smoke"].n_ref = 3
    assert PRESETS["paper"].mu_values == MU_VALUES


def test_free_cells_per_order_grow_with_the_preset():
    assert [get_preset(name).fcm_cells for name in ("smoke", "default", "paper")] == [20_000, 200_000, 1_000_000]
