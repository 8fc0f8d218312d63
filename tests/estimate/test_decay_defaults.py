"""Free decay with default settings (issue 10, item 3): the dominant mode, doubts
said in ``warnings``, and damping by amplitude window."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

import sysid
from sysid.estimate.decay import _decay_warnings, amplitude_dependence, log_decrement

FS = 200.0


def record(y):
    return sysid.Record(np.asarray(y)[:, None], FS, ["y"], kind="other")


def falling_damping_decay(z0=0.01, c=0.03, fn=2.0, T=60.0, noise=1e-4, seed=0):
    """Envelope da/dt = -(z0 + c a) w a (damping falls with amplitude), a(0) = 1
    at t = 1 s; zeta(a) = z0 + c a."""
    t = np.arange(int(T * FS)) / FS
    tau = np.clip(t - 1.0, 0.0, None)
    w = 2 * math.pi * fn
    e = np.exp(-z0 * w * tau)
    a = z0 * e / (z0 + c * (1 - e))
    y = np.where(t >= 1.0, a * np.cos(w * tau), 0.0)
    return y + noise * np.random.default_rng(seed).standard_normal(t.size)


def test_amplitude_dependence_of_damping_that_falls_with_amplitude():
    res = log_decrement(record(falling_damping_decay()), "y")
    ad = res.amplitude_dependence
    amp, z = np.array(ad["amplitude"]), np.array(ad["zeta"])
    assert amp.size >= 3 and np.all(np.diff(amp) < 0)            # largest amplitude first
    assert np.all(np.diff(z) < 0)                                  # damping falls with it
    np.testing.assert_allclose(z, 0.01 + 0.03 * amp, rtol=0.15)    # zeta(a) = z0 + c a
    np.testing.assert_allclose(ad["freq_hz"], 2.0, rtol=0.01)
    assert ad["one_exponential"] is False and "not one exponential" in ad["statement"]
    js = res.summary()
    assert set(js["amplitude_dependence"]) >= {"amplitude", "zeta", "freq_hz"}
    assert any("not one exponential" in w for w in js["warnings"])


def test_one_exponential_says_so_and_warns_nothing():
    res = log_decrement(record(falling_damping_decay(z0=0.02, c=0.0)), "y")
    ad = res.amplitude_dependence
    assert ad["one_exponential"] is True and ad["statement"].startswith("one exponential")
    np.testing.assert_allclose(ad["zeta"], 0.02, rtol=0.05)
    assert res.warnings == [] and res.summary()["warnings"] == []


def test_few_peaks_give_no_windows():
    ad = amplitude_dependence(np.arange(5.0), [1, -0.9, 0.8, -0.7, 0.6], 1.0)
    assert ad["amplitude"] == [] and "too few" in ad["statement"]


def test_negative_or_disagreeing_estimates_are_flagged():
    assert "negative damping" in _decay_warnings(-0.002, 1e-4, None, {})[0]
    fit = SimpleNamespace(zeta=0.03, zeta_std=1e-4)
    assert "disagree" in _decay_warnings(0.02, 1e-4, fit, {})[0]
    assert _decay_warnings(0.02, 1e-4, SimpleNamespace(zeta=0.0201, zeta_std=1e-4), {}) == []


def test_dominant_mode_not_the_tallest_peak():
    """A root accelerometer: the 2 Hz mode (5 %) dominates the decay, a 12 Hz mode
    at 0.3 of its amplitude but 0.2 % damping stands taller in the periodogram
    (A / sigma) and used to be picked."""
    t = np.arange(int(40 * FS)) / FS
    tau = np.clip(t - 1.0, 0.0, None)
    y = np.where(t >= 1.0, np.exp(-0.05 * 2 * math.pi * 2.0 * tau) * np.cos(2 * math.pi * 2.0 * tau)
                 + 0.3 * np.exp(-0.002 * 2 * math.pi * 12.0 * tau)
                 * np.cos(2 * math.pi * 12.0 * tau), 0.0)
    y = y + 1e-4 * np.random.default_rng(1).standard_normal(t.size)
    res = log_decrement(record(y), "y")
    assert res.freq_hz == pytest.approx(2.0 * math.sqrt(1 - 0.05**2), rel=0.01)
    assert res.zeta == pytest.approx(0.05, rel=0.05)
