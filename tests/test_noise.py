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


# --- the shipped models against the real logs they were fitted from ---------------------------------
import tomllib  # noqa: E402

from sim.sensors.fit_noise import FLIGHT_LOGS_DIR, fit_log, phase_noise, read_log  # noqa: E402
from sim.sensors.suite import NOISE_MODELS_DIR  # noqa: E402


def shipped(name):
    with (NOISE_MODELS_DIR / f"{name}.toml").open("rb") as handle:
        return tomllib.load(handle)


@pytest.mark.parametrize("name", ["hedy_2025", "juno3_2023"])
def test_shipped_models_are_reproduced_from_the_shipped_logs(name):
    doc = shipped(name)
    fitted = fit_log(read_log(FLIGHT_LOGS_DIR / doc["log_dir"], doc["log_format"]))
    assert {(f.channel, f.phase) for f in fitted} == {(c, p) for c, v in doc.items() if isinstance(v, dict) for p in v}
    for f in fitted:
        entry = doc[f.channel][f.phase]
        assert np.allclose(f.model.a, entry["a"], atol=1e-7)
        assert f.model.innovation_variance == pytest.approx(entry["innovation_variance"], rel=1e-6)


def test_hedy_models_regenerate_the_spectrum_of_their_source_noise():
    """Welch PSD (64-sample segments) of noise regenerated from each shipped model against the PSD of
    the log's own noise record. The source estimate is noisy itself (802-2427 samples: 24-75
    segments, ~1 dB per bin), so the bar is the band average: within 1 dB in coast (stationary)
    and 2.5 dB in boost (vibration changes as the engine burns), total power within 1.5 dB."""
    doc = shipped("hedy_2025")
    log = read_log(FLIGHT_LOGS_DIR / doc["log_dir"], doc["log_format"])
    rng = np.random.default_rng(11)
    white_fails = cases = 0
    for channel, phases in ((c, v) for c, v in doc.items() if isinstance(v, dict)):
        for phase, entry in phases.items():
            source, rate = phase_noise(log, channel, phase)
            model = ARModel(tuple(entry["a"]), entry["innovation_variance"], entry["sample_rate_hz"])
            _, p_src = welch(source, rate, nperseg=64)
            _, p_gen = welch(model.generate(200_000, rng), rate, nperseg=64)
            db = 10 * np.log10(p_gen[1:] / p_src[1:])
            assert np.mean(np.abs(db)) < (1.0 if phase == "coast" else 2.5), (channel, phase)
            assert abs(10 * np.log10(p_gen[1:].sum() / p_src[1:].sum())) < 1.5, (channel, phase)
            # white noise of the same variance is further off: the models carry the colour
            _, p_white = welch(rng.normal(0, np.std(source), 200_000), rate, nperseg=64)
            white_db = np.mean(np.abs(10 * np.log10(p_white[1:] / p_src[1:])))
            assert np.mean(np.abs(db)) < white_db, (channel, phase)
            white_fails += white_db > 1.0
            cases += 1
    assert white_fails > cases / 2


@pytest.mark.parametrize("order", [0, 1, 2, 12])
def test_the_noise_filter_is_scipys_lfilter_bit_for_bit(order):
    """sim.sensors.ar_filter replaces scipy.signal.lfilter (1.9 s of import) in the noise's
    regeneration: the same output to the last bit, for stable models of several orders."""
    from scipy.signal import lfilter

    from sim.sensors.ar_filter import all_pole_filter

    rng = np.random.default_rng(order)
    poles = rng.uniform(-0.9, 0.9, order)  # a stable model from its poles
    a = np.poly(poles)[1:] if order else np.zeros(0)
    x = rng.normal(size=20000)
    assert np.array_equal(all_pole_filter(a, x), lfilter([1.0], np.concatenate([[1.0], a]), x))
