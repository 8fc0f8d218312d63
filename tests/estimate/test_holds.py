"""Safeguards that once were broken on purpose without a test noticing (issue 10)."""

import numpy as np
import pytest
import scipy.signal as ss

import sysid
from sysid.estimate.decay import log_decrement
from sysid.estimate.peaks import psd_peaks


def free_decay(fn=2.0, zeta=0.01, fs=200.0, T=40.0, offset=0.0, noise=1e-3, seed=0):
    """A free decay from t = 2 s whose offset is gone in the last 10 % of the run,
    where the offset subtracted is measured: ``offset`` is left in the decay."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(T * fs)) / fs
    w = 2 * np.pi * fn
    wd = w * np.sqrt(1 - zeta**2)
    y = np.where(t >= 2.0, np.exp(-zeta * w * (t - 2.0)) * np.cos(wd * (t - 2.0)), 0.0)
    y = y + offset * (t < 0.9 * T) + noise * rng.standard_normal(t.size)
    return sysid.Record(y[:, None], fs, ["y"], kind="other")


@pytest.mark.parametrize("offset", [0.0, 0.03, 0.1, -0.1])
def test_log_decrement_ignores_a_residual_offset(offset):
    """A residual offset of 10% of the first peak lifts one sign of peaks and
    lowers the other: the parity term of the peak regression keeps the bias
    under 1.2% (without it -2.9%), inside the 90% interval of the σ, which the
    offset's residuals widen (8.5e-6 clean, 2.1e-4 at 10%)."""
    res = log_decrement(free_decay(offset=offset), "y")
    assert res.zeta == pytest.approx(0.01, rel=0.012)
    assert abs(res.zeta - 0.01) <= 1.645 * res.summary()["zeta_std"]


def test_noisy_peak_top_fit_is_unbiased_on_an_asymmetric_peak():
    """An SDOF displacement PSD under random excitation is asymmetric about its
    peak (the skirt falls faster above it); the half-power least-squares top
    keeps the bias of the peak frequency below its own freq_std_hz."""
    fn, zeta, fs = 10.0, 0.02, 200.0
    w = 2 * np.pi * fn
    b, a, _ = ss.cont2discrete(([w * w], [1.0, 2 * zeta * w, w * w]), 1 / fs, method="foh")
    f_res = fn * np.sqrt(1 - 2 * zeta**2)
    err, std = [], []
    for seed in range(12):
        u = np.random.default_rng(seed).standard_normal(int(600 * fs))
        y = ss.lfilter(np.ravel(b), a, u)
        pk = psd_peaks(sysid.Record(y[:, None], fs, ["y"], kind="random"), "y", count=1)
        assert np.isfinite(pk.freq_std_hz[0])
        err.append(pk.freq_hz[0] - f_res)
        std.append(pk.freq_std_hz[0])
    assert abs(np.mean(err)) < np.mean(std)
    # and the stated std is honest: the scatter over seeds is of its size
    assert 0.4 < np.std(err, ddof=1) / np.mean(std) < 2.5


def test_unresolved_random_peak_claims_no_false_precision():
    """A lightly damped mode whose half-power band is narrower than a line (the demo's
    gust runs: 1.4 Hz at zeta 0.027, 0.1 Hz lines): the peak is interpolated from its
    highest lines, within one line of the resonance, and no small freq_std_hz is claimed."""
    fn, zeta, fs = 1.4, 0.027, 200.0
    w = 2 * np.pi * fn
    b, a, _ = ss.cont2discrete(([w * w], [1.0, 2 * zeta * w, w * w]), 1 / fs, method="foh")
    f_res = fn * np.sqrt(1 - 2 * zeta**2)
    err = []
    for seed in range(8):
        u = np.random.default_rng(seed).standard_normal(int(60 * fs))
        y = ss.lfilter(np.ravel(b), a, u)
        pk = psd_peaks(sysid.Record(y[:, None], fs, ["y"], kind="gust"), "y", count=1)
        e, s = pk.freq_hz[0] - f_res, pk.freq_std_hz[0]
        assert abs(e) < pk.resolution_hz
        assert not np.isfinite(s) or abs(e) < 3 * s      # a stated std must be honest
        err.append(e)
    # the half-power fit over smoothed skirts read -0.015 Hz on average (-1.1%), at 4 sigma
    assert abs(np.mean(err)) < 0.006
