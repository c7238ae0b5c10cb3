"""estimator.expm_cache: scipy.linalg.expm's result, kept on disk by the matrix's bytes, so that a
warm run need not import scipy.linalg. The reference is scipy's own expm, called here."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm as scipy_expm

from estimator import expm_cache, numba_cache


@pytest.fixture
def cache_root(tmp_path, monkeypatch):
    monkeypatch.setattr(numba_cache, "CACHE_ROOT", tmp_path)
    return tmp_path / numba_cache.EXPM_DIRECTORY


def test_a_kept_exponential_is_scipys_bit_for_bit_computed_and_loaded(cache_root):
    rng = np.random.default_rng(3)
    for n in (1, 2, 5, 9):
        m = rng.normal(size=(n, n)) * 0.01
        first = expm_cache.expm(m)
        assert first.tobytes() == scipy_expm(m).tobytes()
        kept = expm_cache.expm(m.copy())  # the same bytes: loaded from the file
        assert kept.tobytes() == first.tobytes()
    assert len(list(cache_root.glob("*.npy"))) == 4


def test_another_matrix_is_another_file_and_a_damaged_file_is_computed_again(cache_root):
    a = np.array([[0.0, 1.0], [0.0, 0.0]]) * 1e-3
    b = a.copy()
    b[0, 1] = np.nextafter(b[0, 1], 1.0)  # one ulp apart
    expm_cache.expm(a), expm_cache.expm(b)
    files = sorted(cache_root.glob("*.npy"))
    assert len(files) == 2
    for f in files:
        f.write_bytes(b"not a numpy file")
    assert expm_cache.expm(a).tobytes() == scipy_expm(a).tobytes()
    assert expm_cache.expm(b).tobytes() == scipy_expm(b).tobytes()


def test_a_directory_that_cannot_be_written_only_means_no_cache(tmp_path, monkeypatch):
    blocked = tmp_path / "file"
    blocked.write_text("a file where the cache's directory would be")
    monkeypatch.setattr(numba_cache, "CACHE_ROOT", blocked)
    m = np.array([[0.1, 0.2], [0.3, 0.4]])
    assert expm_cache.expm(m).tobytes() == scipy_expm(m).tobytes()
