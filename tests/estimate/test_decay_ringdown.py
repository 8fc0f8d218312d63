"""Issue 17, item 2: a long clean ring-down followed to its end with defaults, the mode
that holds the decay, the amplitude trend over all windows, and the self-checks
(decrement vs damped-sine fit vs Hilbert envelope fit)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import sysid
from sysid.estimate.decay import envelope_fit, log_decrement

FS = 2000.0
F1 = 7.9


def ring_down(*, z0=0.0025, z_top=0.011, a0=1.32, T=20.0, pre=0.3, high=(140.6, 4.0, 0.01),
              noise=1e-3, seed=0):
    """A beam plucked at t = ``pre`` ringing at 7.9 Hz for ``T`` s with a damping that
    falls with amplitude, zeta(a) = z0 + (z_top - z0) a / a0 (1.32 -> ~0.03 over 20 s),
    and on an accelerometer a higher mode with a larger initial acceleration that is
    gone in half a second; white noise. Returns the record and the true envelope."""
    c = (z_top - z0) / a0
    t = np.arange(int((pre + T) * FS)) / FS
    tau = np.clip(t - pre, 0.0, None)
    w = 2 * math.pi * F1
    e = np.exp(-z0 * w * tau)
    env = z0 * a0 * e / (z0 + c * a0 * (1 - e))          # da/dt = -zeta(a) w a
    y = np.where(t >= pre, env * np.sin(w * tau), 0.0)
    if high is not None:
        f2, a2, z2 = high
        w2 = 2 * math.pi * f2
        y = y + np.where(t >= pre, a2 * np.exp(-z2 * w2 * tau) * np.sin(w2 * tau), 0.0)
    y = y + noise * np.random.default_rng(seed).standard_normal(t.size)
    rec = sysid.Record(y, FS, [sysid.Channel("acc_root", "m/s2", "output")], kind="other")
    return rec, t, env


def whole_decay_zeta(t, env, t0, t1):
    """The decrement of the true envelope over [t0, t1]: the straight line through ln a."""
    sel = (t >= t0) & (t <= t1)
    sigma = -np.polyfit(t[sel], np.log(env[sel]), 1)[0]
    return sigma / math.hypot(sigma, 2 * math.pi * F1)


@pytest.mark.parametrize("high", [None, (140.6, 4.0, 0.01), (45.9, 2.5, 0.01)])
def test_clean_ring_down_is_followed_to_its_end(high):
    """Used: the noise floor fitted to the end of the record (still signal), peaks
    above 20x it, 0.69-~4 s, zeta +92 % (0.0068 against 0.0035 over the decay); with
    the 140.6 Hz accelerometer mode it analysed that mode (f = 140.6 Hz)."""
    rec, t, env = ring_down(high=high)
    r = log_decrement(rec, "acc_root")
    assert r.freq_hz == pytest.approx(F1, rel=0.005)
    assert r.t_end > 20.0                                  # to the end of the record
    truth = whole_decay_zeta(t, env, 0.3, t[-1])
    assert r.zeta == pytest.approx(truth, rel=0.10)
    assert r.params["noise_from"] == "spectrum away from the mode"
    # the in-band noise: 1e-3 white through the low-pass at 2.5 f0 (about 19.75 Hz)
    assert r.noise_level == pytest.approx(1e-3 * math.sqrt(19.75 / 1000.0), rel=0.3)
    # the amplitude dependence found from all windows, significant, damping falling
    ad = r.amplitude_dependence
    assert ad["one_exponential"] is False and ad["trend"] == "falls"
    assert ad["p_value"] < 1e-3 and len(ad["zeta"]) >= 5
    assert ad["zeta"][0] > 2.0 * ad["zeta"][-1]
    np.testing.assert_allclose(ad["zeta"], 0.0025 + 0.0085 / 1.32 * np.asarray(ad["amplitude"]),
                               rtol=0.15)
    assert any("not one exponential" in w for w in r.warnings)
    if high is not None:
        assert r.params["mode_passed_over_hz"], r.params
        assert any(f"passed over: {high[0]:.4g}" in n for n in r.notes), r.notes
    assert any("decay followed from" in n and "end of the record" in n for n in r.notes)


def test_constant_damping_ring_down_is_one_exponential():
    rec, t, env = ring_down(z0=0.005, z_top=0.005, high=(140.6, 4.0, 0.01))
    r = log_decrement(rec, "acc_root")
    assert r.freq_hz == pytest.approx(F1 * math.sqrt(1 - 0.005**2), rel=0.005)
    assert r.zeta == pytest.approx(0.005, rel=0.10)
    assert r.amplitude_dependence["one_exponential"] is True
    assert r.amplitude_dependence["trend"] == "none"
    assert r.warnings == []
    assert all(c["agrees"] for c in r.checks) and len(r.checks) == 3


def test_trend_comes_from_all_windows_not_the_two_ends():
    """Windows falling then a last one back up: the first-vs-last comparison said
    'rises' while the damping falls over the decay."""
    from sysid.estimate.decay import _amplitude_trend

    amp = 0.8 * 0.5 ** np.arange(6)
    z = np.array([0.0131, 0.0110, 0.0095, 0.0082, 0.0072, 0.0134])
    zs = np.array([2e-4, 2e-4, 2e-4, 2e-4, 3e-4, 2e-3])     # the last, low window: noisy
    out = _amplitude_trend(z, zs, amp)
    assert out["trend"] == "falls" and out["slope"] > 0
    assert "falls as the amplitude falls" in out["statement"]
    assert "6 amplitude windows" in out["statement"]
    flat = _amplitude_trend(np.array([0.0100, 0.0102, 0.0099, 0.0101]), np.full(4, 2e-4),
                            amp[:4])
    assert flat["trend"] == "none" and flat["one_exponential"] is True


def test_given_band_whose_settling_skips_the_decay_is_said():
    """A narrow band-pass settles for seconds: the span shrank from the start with no
    word (2.4-4.2 s on the real beam)."""
    rec, t, env = ring_down(high=None)
    r = log_decrement(rec, "acc_root", fmin=7.0, fmax=9.0)
    assert r.t_start > 2.0 and r.t_end > 15.0
    assert any("settling" in w and "band-pass 7..9 Hz" in w for w in r.warnings), r.warnings
    clean = log_decrement(rec, "acc_root")
    assert not any("settling" in w for w in clean.warnings)


def beating(a2=0.3, f2=1.6, T=30.0, seed=0):
    fs = 100.0
    t = np.arange(int(T * fs)) / fs
    y = (np.exp(-0.02 * 2 * math.pi * 1.5 * t) * np.cos(2 * math.pi * 1.5 * t)
         + a2 * np.exp(-0.005 * 2 * math.pi * f2 * t) * np.cos(2 * math.pi * f2 * t))
    y = y + 0.002 * np.random.default_rng(seed).standard_normal(t.size)
    return sysid.Record(y, fs, ["y"])


def test_two_beating_modes_are_flagged_by_the_cross_check():
    """Two modes 0.1 Hz apart inside the band: the peaks beat, the decrement (0.0076)
    is neither mode's damping (0.02 and 0.005) and the one-mode fit disagrees."""
    r = log_decrement(beating(), "y", start=0.0)
    sine = [c for c in r.checks if c["check"] == "log decrement vs damped-sine fit"
            and c["quantity"] == "zeta"][0]
    assert sine["agrees"] is False
    assert any("damped-sine fit" in w and "disagree" in w for w in r.warnings)
    assert {c["check"] for c in r.summary()["checks"]} == {
        "log decrement vs damped-sine fit", "log decrement vs envelope fit"}


def test_clean_decay_passes_every_cross_check():
    r = log_decrement(beating(a2=0.0), "y", start=0.0)
    assert len(r.checks) == 3 and all(c["agrees"] for c in r.checks)
    assert r.warnings == []
    env = [c for c in r.checks if c["check"] == "log decrement vs envelope fit"][0]
    assert env["other"] == pytest.approx(0.02, rel=0.02) and env["other_std"] > 0


def test_envelope_fit_recovers_damping_and_its_std_covers():
    t = np.arange(1600) / 200.0          # 8 s: the decay stays above the noise
    x0 = np.exp(-0.03 * 2 * math.pi * 1.5 * t) * np.cos(2 * math.pi * 1.5 * t)
    rng = np.random.default_rng(5)
    fits = [envelope_fit(t, x0 + 0.01 * rng.standard_normal(t.size), 1.5) for _ in range(30)]
    z = np.array([f.zeta for f in fits])
    assert abs(z.mean() / 0.03 - 1) < 0.03
    ratio = np.mean([f.zeta_std for f in fits]) / np.std(z, ddof=1)
    assert 0.4 < ratio < 3.0
