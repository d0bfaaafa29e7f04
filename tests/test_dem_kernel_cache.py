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
