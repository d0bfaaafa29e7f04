"""quadrons.atomic: the umask's permissions, errors that name the destination, a folder written as a whole."""

from __future__ import annotations

import errno
import os
import stat
import subprocess
import sys

import pytest

from quadrons import atomic
from quadrons.atomic import atomic_folder, atomic_write, current_umask


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.mark.parametrize("umask", [0o022, 0o002, 0o077])
def test_files_and_folders_get_the_umask_permissions(tmp_path, umask):
    """In a fresh process with the given umask: a written file is 0o666 & ~umask and a folder 0o777 & ~umask, as a
    plain open() / mkdir() makes them (mkstemp alone gives 0600, mkdtemp 0700, whatever the umask)."""
    script = (
        "import os, stat, sys\n"
        f"os.umask({umask})\n"
        "from quadrons.atomic import atomic_folder, atomic_write, current_umask\n"
        "d = sys.argv[1]\n"
        "with atomic_write(os.path.join(d, 'f.bin')) as fh: fh.write(b'x')\n"
        "with atomic_folder(os.path.join(d, 'out')) as t:\n"
        "    with atomic_write(t / 'g.txt', 'w') as fh: fh.write('y')\n"
        "open(os.path.join(d, 'plain'), 'w').close(); os.mkdir(os.path.join(d, 'plaindir'))\n"
        "m = lambda p: stat.S_IMODE(os.stat(os.path.join(d, p)).st_mode)\n"
        "print(current_umask(), m('f.bin'), m('out'), m('out/g.txt'), m('plain'), m('plaindir'))\n"
    )
    proc = subprocess.run([sys.executable, "-c", script, str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    seen, f, d, g, plain, plaindir = (int(x) for x in proc.stdout.split())
    assert seen == umask
    assert f == g == plain == 0o666 & ~umask
    assert d == plaindir == 0o777 & ~umask


def test_umask_is_read_without_proc(monkeypatch):
    """Where /proc/self/status is missing, the umask is read by setting it and back: same value, left unchanged."""
    expected = os.umask(0o022)
    os.umask(expected)
    monkeypatch.setattr(atomic, "_PROC_STATUS", "/nonexistent/status")
    assert current_umask() == expected
    now = os.umask(0o022)
    os.umask(now)
    assert now == expected


def test_write_errors_name_the_destination_not_the_temporary_file(tmp_path, monkeypatch):
    target = tmp_path / "a.npz"
    target.write_bytes(b"old")

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(atomic.os, "fsync", full)
    with pytest.raises(OSError) as info:
        with atomic_write(target) as fh:
            fh.write(b"new")
    assert info.value.errno == errno.ENOSPC
    assert str(info.value) == f"[Errno {errno.ENOSPC}] cannot write {target}: No space left on device"
    assert info.value.destination == str(target) and ".tmp" not in str(info.value)
    assert target.read_bytes() == b"old" and sorted(os.listdir(tmp_path)) == ["a.npz"]
    monkeypatch.undo()

    with pytest.raises(FileNotFoundError, match="cannot write .*nowhere.*x.csv: No such file"):  # errno kept
        with atomic_write(tmp_path / "nowhere" / "x.csv", "w") as fh:
            fh.write("a")
    (tmp_path / "adir").mkdir()
    with pytest.raises(OSError, match="cannot write .*adir: Is a directory") as info:
        with atomic_write(tmp_path / "adir", "w") as fh:
            fh.write("a")
    assert info.value.errno == errno.EISDIR
    assert sorted(os.listdir(tmp_path)) == ["a.npz", "adir"]


def test_an_error_about_another_file_passes_unchanged(tmp_path):
    """An OSError in the block that names a file of its own (reading another file) is not this write's error."""
    original = FileNotFoundError(errno.ENOENT, "No such file or directory", str(tmp_path / "input.txt"))
    with pytest.raises(FileNotFoundError) as info:
        with atomic_write(tmp_path / "out.txt", "w") as fh:
            fh.write("partial")
            raise original
    assert info.value is original and not (tmp_path / "out.txt").exists() and not os.listdir(tmp_path)


def _snapshot(folder):
    return {p.relative_to(folder).as_posix(): (p.read_bytes() if p.is_file() else None)
            for p in sorted(folder.rglob("*"))}


def test_atomic_folder_replaces_the_folder_as_a_whole(tmp_path):
    out = tmp_path / "out"
    with atomic_folder(out) as t:
        assert t.parent == tmp_path and t.name.startswith(".out.") and t.name.endswith(".tmp")
        (t / "a.csv").write_text("1")
        (t / "b.csv").write_text("2")
    assert _snapshot(out) == {"a.csv": b"1", "b.csv": b"2"}
    with atomic_folder(out) as t:
        (t / "a.csv").write_text("3")
    assert _snapshot(out) == {"a.csv": b"3"}  # what the new one did not write is gone: the folder is one unit
    assert sorted(os.listdir(tmp_path)) == ["out"]  # no temporary or old sibling left


@pytest.mark.parametrize("failure", ["enospc", "interrupt", "value"])
def test_a_failure_midway_leaves_the_folder_as_it_was(tmp_path, failure):
    out = tmp_path / "out"
    with atomic_folder(out) as t:
        for name in ("quadrons.csv", "cells.csv", "grains.csv"):
            (t / name).write_text("old " + name)
    before = _snapshot(out)
    exc = {"enospc": None, "interrupt": KeyboardInterrupt(), "value": ValueError("bad")}[failure]
    with pytest.raises((OSError, KeyboardInterrupt, ValueError)) as info:
        with atomic_folder(out) as t:
            with atomic_write(t / "quadrons.csv", "w") as fh:
                fh.write("new")
            if exc is not None:
                raise exc
            with atomic_write(t / "sub" / "cells.csv", "w") as fh:  # no such subfolder: ENOENT
                fh.write("new")
    if failure == "enospc":
        assert isinstance(info.value, FileNotFoundError)
        assert str(info.value).endswith(f"cannot write {out / 'sub' / 'cells.csv'}: No such file or directory")
        assert ".tmp" not in str(info.value)
    assert _snapshot(out) == before
    assert sorted(os.listdir(tmp_path)) == ["out"]


def test_a_failed_swap_puts_the_old_folder_back(tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "x").write_text("old")

    def refuse(src, dst):
        raise OSError(errno.EXDEV, os.strerror(errno.EXDEV))

    monkeypatch.setattr(atomic.os, "rename", refuse)
    with pytest.raises(OSError, match=f"cannot write {out}: ") as info:
        with atomic_folder(out) as t:
            (t / "x").write_text("new")
    assert info.value.errno == errno.EXDEV
    assert _snapshot(out) == {"x": b"old"} and sorted(os.listdir(tmp_path)) == ["out"]


def test_atomic_folder_in_a_missing_parent_names_the_folder(tmp_path):
    with pytest.raises(FileNotFoundError, match=f"cannot write {tmp_path / 'no' / 'out'}: No such file"):
        with atomic_folder(tmp_path / "no" / "out"):
            pass
