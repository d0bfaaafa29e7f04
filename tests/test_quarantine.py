"""quadrons.quarantine: damaged cache entries moved aside (never deleted) with one warning line.

The readers of the cache (packings, checkpoints, initial states, jamming densities) are tested with their own
modules (test_cache_integrity, test_dem_protocol); here the pattern they share.
"""

from __future__ import annotations

import json
import warnings

import pytest

from quadrons import quarantine


def _read_json(path):
    data = json.loads(path.read_text())  # json.JSONDecodeError is a ValueError
    if "phi" not in data:
        raise ValueError("no phi")
    return data


def test_an_absent_entry_reads_as_none_without_a_warning(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert quarantine.read_or_set_aside(tmp_path / "none.json", _read_json, "entry none.json", "computing") is None


def test_a_good_entry_is_read_and_stays(tmp_path):
    path = tmp_path / "good.json"
    path.write_text('{"phi": 0.84}')
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert quarantine.read_or_set_aside(path, _read_json, "entry good.json", "computing") == {"phi": 0.84}
    assert path.exists() and not list(tmp_path.glob("*.bad-*"))


@pytest.mark.parametrize("content, reason", [("{not json", "Expecting property name"), ('{"z": 4}', "no phi")])
def test_a_damaged_entry_is_moved_aside_with_one_warning_naming_it_the_fault_and_what_follows(tmp_path, content,
                                                                                             reason):
    path = tmp_path / "bad.json"
    path.write_text(content)
    with pytest.warns(RuntimeWarning, match=rf"^ignoring entry bad.json: {reason}.*; moved aside to "
                                            r"bad\.json\.bad-\d{8}T\d{6}Z; computing$") as rec:
        assert quarantine.read_or_set_aside(path, _read_json, "entry bad.json", "computing") is None
    assert len(rec) == 1 and rec[0].filename == __file__  # the warning names the caller's line
    assert not path.exists()
    (kept,) = tmp_path.glob("bad.json.bad-*")
    assert kept.read_text() == content  # kept for inspection, byte for byte


def test_the_reason_can_be_phrased_and_only_the_named_errors_are_caught(tmp_path):
    path = tmp_path / "c.ckpt"
    path.write_text("x")

    def read(p):
        raise ValueError("is truncated")

    with pytest.warns(RuntimeWarning, match=r"^ignoring checkpoint c.ckpt: it is truncated; moved aside"):
        quarantine.read_or_set_aside(path, read, "checkpoint c.ckpt", "the run starts afresh",
                                     reason=lambda exc: f"it {exc}")
    path.write_text("y")

    def broken(p):
        raise KeyError("a bug, not a damaged file")

    with pytest.raises(KeyError):
        quarantine.read_or_set_aside(path, broken, "checkpoint c.ckpt", "the run starts afresh")
    assert path.read_text() == "y"  # a bug in the reader moves nothing


@pytest.fixture
def replaced(tmp_path):
    """An entry seen damaged (its ``stat`` kept), then replaced by a good one: (path, the stat seen)."""
    path = tmp_path / "x.npz"
    path.write_bytes(b"bad")
    seen = path.stat()
    path.unlink()
    path.write_bytes(b"a good, new one")
    return path, seen


def test_set_aside_says_nothing_moved_when_the_entry_was_replaced_meanwhile(replaced):
    path, seen = replaced
    with pytest.warns(RuntimeWarning, match=r"^ignoring entry x.npz: damaged; recomputing$"):
        assert quarantine.set_aside(path, seen, "entry x.npz", "damaged", "recomputing") is None
    assert path.read_bytes() == b"a good, new one"


def test_move_aside_leaves_a_file_that_was_replaced_meanwhile(replaced):
    """A concurrent ensemble may have written the entry afresh between our read and the rename: left alone."""
    path, seen = replaced
    assert quarantine.move_aside(path, seen) is None and path.read_bytes() == b"a good, new one"
    moved = quarantine.move_aside(path, path.stat())
    assert moved.name.startswith("x.npz.bad-") and not path.exists()
    path.write_bytes(b"again")
    second = quarantine.move_aside(path)  # the same second: a free name, nothing overwritten
    assert second != moved and moved.read_bytes() == b"a good, new one" and second.read_bytes() == b"again"
