"""Yule-Walker AR fitting and regeneration against a synthetic process with known coefficients."""

import numpy as np
import pytest
from scipy.signal import lfilter, welch

from sim.sensors.noise import ARModel, fit_ar, fit_ar_aic

TRUE_A = (-1.2, 0.6, -0.15)  # y[n] = w[n] + 1.2 y[n-1] - 0.6 y[n-2] + 0.15 y[n-3]
TRUE_VAR = 0.25


def synthetic(n=100_000, seed=3):
    rng = np.random.default_rng(seed)
    w = rng.normal(0.0, np.sqrt(TRUE_VAR), n + 1000)
    return lfilter([1.0], [1.0, *TRUE_A], w)[1000:]


def test_yule_walker_recovers_ar3():
    model = fit_ar(synthetic(), 3, 100.0)
    assert np.allclose(model.a, TRUE_A, atol=0.02)
    assert model.innovation_variance == pytest.approx(TRUE_VAR, rel=0.05)


def test_aic_picks_order_three_or_close():
    model = fit_ar_aic(synthetic(), 100.0, max_order=12)
    assert 3 <= model.order <= 5
    assert np.allclose(model.a[:3], TRUE_A, atol=0.05)


def test_regenerated_psd_matches_source_within_2_db():
    y = synthetic()
    model = fit_ar(y, 3, 100.0)
    regenerated = model.generate(len(y), np.random.default_rng(11))
    f, p_src = welch(y, fs=100.0, nperseg=1024)
    _, p_gen = welch(regenerated, fs=100.0, nperseg=1024)
    band = (f > 0.5) & (f < 49.5)
    assert np.max(np.abs(10 * np.log10(p_gen[band] / p_src[band]))) < 2.0


def test_stationary_variance_is_the_closed_form_of_ar1():
    # AR(1) y[n] = w[n] + 0.9 y[n-1]: var y = sigma_w^2 / (1 - 0.81)
    model = ARModel((-0.9,), 1.0, 100.0)
    assert model.stationary_variance == pytest.approx(1.0 / 0.19, rel=1e-6)
    assert model.scaled_to_std(2.0).stationary_variance == pytest.approx(4.0, rel=1e-6)
