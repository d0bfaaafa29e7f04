"""The guard that keeps numba's on-disk cache of the DEM kernels in step with their sources."""

from quadrons.dem import _kernel_cache


def _fake_package(tmp_path, monkeypatch):
    pkg = tmp_path / "dem"
    cache = pkg / "__pycache__"
    cache.mkdir(parents=True)
    (pkg / "forces.py").write_text("A = 1\n")
    (pkg / "integrate.py").write_text("B = 2\n")
    monkeypatch.setattr(_kernel_cache, "_HERE", pkg)
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    return pkg, cache


def test_an_edit_in_one_module_clears_every_cached_kernel(tmp_path, monkeypatch):
    pkg, cache = _fake_package(tmp_path, monkeypatch)
    _kernel_cache.check()  # first check: stamps the sources
    for name in ("integrate.run_chunk-1.py311.nbi", "integrate.run_chunk-1.py311.1.nbc", "forces.f-3.py311.nbi"):
        (cache / name).write_bytes(b"x")
    (cache / "other.pyc").write_bytes(b"y")
    _kernel_cache.check()  # sources unchanged: the cache stays
    assert len(list(cache.glob("*.nb?"))) == 3
    (pkg / "forces.py").write_text("A = 3\n")  # an edit in forces.py must reach integrate's cached kernel too
    _kernel_cache.check()
    assert list(cache.glob("*.nb?")) == []
    assert (cache / "other.pyc").exists()
    assert (cache / _kernel_cache._STAMP).read_text() == _kernel_cache.sources_hash()


def test_numba_cache_dir_is_cleared_too(tmp_path, monkeypatch):
    pkg, cache = _fake_package(tmp_path, monkeypatch)
    root = tmp_path / "numba-cache"
    mirror = root / str(pkg).lstrip("/")
    mirror.mkdir(parents=True)
    (mirror / "forces.f-3.py311.nbi").write_bytes(b"x")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(root))
    _kernel_cache.check()
    assert list(mirror.glob("*.nb?")) == []


def test_a_missing_cache_folder_is_not_an_error(tmp_path, monkeypatch):
    pkg, cache = _fake_package(tmp_path, monkeypatch)
    cache.rmdir()
    _kernel_cache.check()
    assert not cache.exists()


def _cached_call(folder, cpu_name):
    """Run a ``cache=True`` kernel in a fresh interpreter (numba compiling for ``cpu_name``, None: the host) and
    return (cache hits, cache misses, the codegen's CPU name)."""
    import json
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_CPU")}
    env.pop("NUMBA_CACHE_DIR", None)
    if cpu_name is not None:
        env["NUMBA_CPU_NAME"] = cpu_name
    code = ("import json, sys; sys.path.insert(0, sys.argv[1]); import kern; kern.f(1.0); "
            "from numba.core.registry import cpu_target; "
            "print(json.dumps([sum(kern.f.stats.cache_hits.values()), sum(kern.f.stats.cache_misses.values()), "
            "cpu_target.target_context.codegen().magic_tuple()[1]]))")
    out = subprocess.run([sys.executable, "-c", code, str(folder)], env=env, capture_output=True, text=True,
                         check=True)
    return tuple(json.loads(out.stdout.strip().splitlines()[-1]))


def test_numba_cache_is_keyed_by_the_cpu_it_compiled_for(tmp_path):
    """``make test-portable`` compiles with NUMBA_CPU_NAME=generic into the same on-disk cache as ``make test``:
    numba keys each cached overload by (signature, (LLVM triple, CPU name, CPU features), bytecode hash), and
    NUMBA_CPU_NAME=generic sets the features to "" too, so a kernel compiled for the generic x86-64 is never served
    to a host run, nor the host's to a generic run; both stay side by side in one index. (The guard above keys its
    stamp by the sources only and removes files only when they change, so it never removes one CPU's kernels for
    the other's.)"""
    (tmp_path / "kern.py").write_text("from numba import njit\n\n\n@njit(cache=True)\ndef f(x):\n    return x + 1.0\n")
    host = _cached_call(tmp_path, None)
    assert host[:2] == (0, 1) and host[2] != "generic"  # compiled for the host, saved
    assert _cached_call(tmp_path, "generic") == (0, 1, "generic")  # not served the host's: compiled again
    assert _cached_call(tmp_path, None)[:2] == (1, 0)  # the host's kernel is still there, beside the generic one
