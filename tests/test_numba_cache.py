"""The compiled kernels' cache is keyed by all kernel sources (estimator.numba_cache): numba itself
checks only the file defining a function, and reuses a caller compiled with an old callee."""

from __future__ import annotations

from estimator import numba_cache


def test_every_kernel_file_is_hashed_and_any_edit_changes_the_cache_directory(tmp_path, monkeypatch):
    files = {p.relative_to(numba_cache.ROOT).as_posix() for p in numba_cache.kernel_files()}
    for name in (
        "sim/sensor_feed.py",
        "estimator/c_calls.py",
        "airbrake/c_calls.py",
        "sim/sensors/bank.py",
        "sim/truth.py",
        "estimator/c/ts_estimator.h",
        "airbrake/c/ts_predict.h",
    ):
        assert name in files
    for package in numba_cache.PACKAGES:
        (tmp_path / package).mkdir()
    callee = tmp_path / "estimator" / "callee.py"
    callee.write_text("from numba import njit\nK = 1\n")
    (tmp_path / "sim" / "caller.py").write_text("from numba import njit\n")
    (tmp_path / "sim" / "plain.py").write_text("x = 1\n")
    monkeypatch.setattr(numba_cache, "ROOT", tmp_path)
    before = numba_cache.source_digest()
    (tmp_path / "sim" / "plain.py").write_text("x = 2\n")  # no kernel in it: same cache
    assert numba_cache.source_digest() == before
    callee.write_text("from numba import njit\nK = 2\n")
    assert numba_cache.source_digest() != before


def test_numba_uses_the_directory_of_this_source():
    import numba.core.config

    directory = numba_cache.configure()
    assert numba.core.config.CACHE_DIR == directory
    assert directory.endswith(numba_cache.source_digest())


def test_each_precision_keeps_its_own_kernels_and_only_those(tmp_path, monkeypatch):
    """Configuring the double build removes an older double directory and strays, not the float
    build's kernels (they are compiled for float32 arrays; flying float again would recompile)."""
    import numba.core.config

    for name in ("double-0ld", "float-0ther", "single-bad", "0123456789abcdef"):
        (tmp_path / name).mkdir()
    monkeypatch.setattr(numba_cache, "CACHE_ROOT", tmp_path)
    monkeypatch.setattr(numba_cache, "_configured", None)
    monkeypatch.setattr(numba.core.config, "CACHE_DIR", numba.core.config.CACHE_DIR)
    monkeypatch.delenv("TELLSIM_FLIGHT_REAL", raising=False)
    monkeypatch.setenv("NUMBA_CACHE_DIR", "")
    monkeypatch.setenv("TELLSIM_NUMBA_CACHE_SET", "1")
    directory = numba_cache.configure()
    assert directory == str(tmp_path / f"double-{numba_cache.source_digest()}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["float-0ther"]
