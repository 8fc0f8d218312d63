"""Swept-sine runs with default settings (issue 10): the sweep is recognised
from the data, PSD peaks land on the resonance, the FRF uses every sample
over the excited band, and a sweep too short for its band says so."""

import numpy as np
import pytest
import scipy.signal as ss

import sysid
from sysid.errors import EstimationError
from sysid.estimate.peaks import psd_peaks, spectral_peaks
from sysid.estimate.spectral import detect_sweep, excited_band, frf, psd, record_kind


def sdof(u, fs, fn, zeta, gain=None):
    """Displacement-like (receptance) response of an SDOF mode, unit static gain."""
    w = 2 * np.pi * fn
    b, a, _ = ss.cont2discrete(([w * w], [1.0, 2 * zeta * w, w * w]), 1 / fs, method="foh")
    return ss.lfilter(np.ravel(b), a, u)


def sweep_run(fn, zeta, T, fs, f0, f1, amp=1.0, kind="other"):
    t = np.arange(int(T * fs)) / fs
    u = amp * ss.chirp(t, f0, T, f1)
    return sysid.Record(np.c_[u, sdof(u, fs, fn, zeta)], fs, ["force", "disp"], kind=kind)


# -- recognising a sweep ----------------------------------------------------------

def test_sweep_detected_from_data_and_reported():
    rec = sweep_run(1.4, 0.02, 60.0, 100.0, 0.2, 5.0)
    kind, found = record_kind(rec, ["force"])
    assert kind == "sweep" and found["channel"] == "force" and found["direction"] == "up"
    assert 0.1 < found["fmin"] < 1.0 and 4.0 < found["fmax"] < 5.5
    down = detect_sweep(ss.chirp(np.arange(6000) / 100.0, 5.0, 60.0, 0.2), 100.0)
    assert down["direction"] == "down"
    pk = psd_peaks(rec, "disp")
    assert pk.summary()["kind_detected"] == "sweep"
    assert pk.params["psd"]["nperseg_rule"].startswith("other, detected as a sweep")
    h = frf(rec, "force", "disp")
    assert h.summary()["params"]["kind_detected"] == "sweep"


def test_random_multisine_and_dwell_are_not_sweeps(shared_data):
    rng = np.random.default_rng(0)
    assert detect_sweep(rng.standard_normal(20000), 100.0) is None
    t = np.arange(20000) / 100.0
    assert detect_sweep(np.sin(2 * np.pi * 3 * t) + 0.01 * rng.standard_normal(t.size),
                        100.0) is None
    rec = sysid.read(shared_data / "f16-gvt" / "F16Data_FullMSine_Level1.mat")
    assert record_kind(rec, ["Force"]) == ("other", None)
    pk = psd_peaks(rec, "Acceleration_2")
    assert pk.summary()["kind_detected"] is None


def test_random_data_called_a_sweep_keeps_welch():
    rng = np.random.default_rng(1)
    u = rng.standard_normal(30000)
    rec = sysid.Record(np.c_[u, sdof(u, 100.0, 5.0, 0.03)], 100.0, ["u", "y"], kind="sweep")
    h = frf(rec, "u", "y")
    assert h.params["n_averages"] >= 3 and h.params["kind_detected"] is None
    assert np.all(np.isfinite(h.coherence))


# -- PSD peak of a sweep ------------------------------------------------------------

@pytest.mark.parametrize("zeta", [0.01, 0.03, 0.06])
@pytest.mark.parametrize("fn, T, fs, f0, f1", [
    (1.4, 60.0, 100.0, 0.2, 5.0),        # slow tunnel sweep
    (7.0, 60.0, 400.0, 2.0, 15.0),       # GVT shaker sweep
    (5.2, 271.0, 400.0, 15.0, 2.0),      # F-16-like, downwards
    (2.25, 10.0, 1000.0, 0.5, 20.0),     # short servo sweep
])
@pytest.mark.parametrize("amp", [0.01, 100.0])
def test_sweep_psd_peak_within_half_percent(zeta, fn, T, fs, f0, f1, amp):
    """No kind, no nperseg: the PSD peak of a displacement-like response is its
    resonant frequency within 0.5% (the Hann/50% Welch PSD gave -1.4%, the
    half-power top fit of an unrecognised sweep -2.1%)."""
    rec = sweep_run(fn, zeta, T, fs, f0, f1, amp)
    pk = psd_peaks(rec, "disp", count=1)
    f_res = fn * np.sqrt(1 - 2 * zeta**2)
    assert abs(pk.freq_hz[0] / f_res - 1) < 0.005


# -- FRF of a sweep -------------------------------------------------------------------

def test_sweep_frf_uses_every_sample_over_the_excited_band():
    fs, T = 100.0, 60.0
    rec = sweep_run(1.4, 0.02, T, fs, 0.5, 5.0)
    h = frf(rec, "force", "disp")
    p = h.params
    assert p["nperseg"] == rec.n_samples and p["spectrum"] == "full record"
    # 40 dB down, the splatter of a sweep cut at full amplitude reaches past 5 Hz,
    # where |U| is weak and Y / U is the transient's: the default band is the swept
    # 0.5..5 Hz (issue 17 item 1; this asserted the splatter-wide band before)
    assert h.freq[0] < 0.65 and 4.85 < h.freq[-1] <= 5.05
    assert "swept band" in p["band_rule"] and "excited band" in p["band_rule"]
    assert not any("edge" in w for w in h.summary()["warnings"])
    assert any("no sigma of |H|" in w for w in h.summary()["warnings"])   # null, and said
    # one segment: no coherence of 1.000 pretending to mean something
    js = h.summary()
    assert all(c is None or np.isnan(c) for c in js["outputs"]["disp"]["coherence"])
    assert "coherence is undefined" in p["notes"][0]
    mag = np.abs(h.pair("disp"))
    f_res = 1.4 * np.sqrt(1 - 2 * 0.02**2)
    assert abs(h.freq[np.argmax(mag)] / f_res - 1) < 0.005
    s = 2j * np.pi * h.freq
    w = 2 * np.pi * 1.4
    true = w * w / (s * s + 2 * 0.02 * w * s + w * w)
    mid = (h.freq > 1.0) & (h.freq < 4.0)
    assert np.median(np.abs(h.pair("disp")[mid] / true[mid] - 1)) < 0.03
    # nperseg given: Welch as asked, with coherence
    hw = frf(rec, "force", "disp", nperseg=1024)
    assert hw.params["n_averages"] > 1 and np.all(np.isfinite(hw.coherence))


def test_single_welch_segment_reports_no_coherence():
    rng = np.random.default_rng(2)
    u = rng.standard_normal(4096)
    rec = sysid.Record(np.c_[u, sdof(u, 100.0, 5.0, 0.03)], 100.0, ["u", "y"], kind="random")
    h = frf(rec, "u", "y", nperseg=4096)
    assert h.params["n_averages"] == 1 and np.isnan(h.coherence).all()
    assert "coherence is undefined" in h.params["notes"][0]


def test_short_servo_sweep_resolves_its_band():
    """10 s servo sweep: 0.1 Hz bins (the old default gave 1.95 Hz bins and put
    a 2.25 Hz peak at 7.81 Hz)."""
    fs, T = 1000.0, 10.0
    rec = sweep_run(2.25, 0.05, T, fs, 0.5, 20.0)
    h = frf(rec, "force", "disp")
    assert h.params["resolution_hz"] == pytest.approx(0.1)
    k = int(np.argmax(np.abs(h.pair("disp"))))
    f_res = 2.25 * np.sqrt(1 - 2 * 0.05**2)
    assert abs(h.freq[k] - f_res) <= 0.1
    pk = psd_peaks(rec, "disp", count=1)
    assert abs(pk.freq_hz[0] / f_res - 1) < 0.005


def test_sweep_too_short_for_its_band_is_an_error():
    rec = sweep_run(3.0, 0.05, 4.0, 200.0, 1.0, 4.0)      # 0.25 Hz bins over 3 Hz
    with pytest.raises(EstimationError, match=r"too short to resolve its band: 4 s gives "
                       r"a resolution of 0\.25 Hz, so the swept .* holds \d+ lines"):
        frf(rec, "force", "disp")


def test_excited_band_ignores_lines_far_outside():
    f = np.linspace(0, 100, 1001)
    g = np.where((f > 2) & (f < 15), 1.0, 1e-7)
    g[500] = 1e-2                                          # a mains line at 50 Hz
    lo, hi = excited_band(f, g)
    assert 1.5 < lo <= 2.2 and 14.8 <= hi < 15.5


# -- real data: F-16 GVT Level 1 sweep ------------------------------------------------

def test_f16_level1_sweep_defaults(shared_data):
    """Force -> Acceleration_2/3 with no kind and default settings: wing bending
    5.20 Hz and torsion 7.32 Hz (the acceleration PSD peaks at 7.36: the force
    dips at the torsion mode, so the PSD peak sits above the FRF's)."""
    rec = sysid.read(shared_data / "f16-gvt" / "F16Data_SineSw_Level1.mat")
    assert rec.kind == "other"
    for ch in ("Acceleration_2", "Acceleration_3"):
        pk = psd_peaks(rec, ch)
        assert pk.summary()["kind_detected"] == "sweep"
        # the sweep runs 15 -> 2 Hz: no default band below its start (issue 17 item 1;
        # this asserted the leakage-wide 1..2 / 15..16 Hz edges before)
        assert 1.95 <= pk.params["fmin"] < 2.1 and 14.9 < pk.params["fmax"] <= 15.1
        for ref in (5.20, 7.32):
            assert np.min(np.abs(pk.freq_hz - ref)) < 0.05
    h = frf(rec, "Force", ["Acceleration_2", "Acceleration_3"])
    assert h.params["nperseg"] == rec.n_samples
    assert 1.95 <= h.freq[0] < 2.1 and 14.9 < h.freq[-1] <= 15.1
    assert not any("edge" in w for w in h.summary()["warnings"])   # peaks inside the band
    assert any("chosen by default" in n for n in h.summary()["notes"])
    for ch in ("Acceleration_2", "Acceleration_3"):
        mag = np.abs(h.pair(ch))
        assert abs(h.freq[np.argmax(mag)] - 7.32) < 0.02      # peak |H| is the torsion mode
        pk = spectral_peaks(h.freq, mag**2, count=5)
        for ref in (5.20, 7.32):
            assert np.min(np.abs(pk["freq_hz"] - ref)) < 0.02
    sp = psd(rec, "Acceleration_2")
    assert sp.params["kind_detected"] == "sweep" and sp.params["window"] == "cosine"


# -- the full-record FRF's transient term (local rational method) ------------------

def _ringing_sweep(start_ringing: bool = False):
    """A 2-8 Hz sweep on a 7.3 Hz mode (zeta 0.005) cut 3 s after the resonance, so the
    record ends ringing at about half its amplitude; optionally starting from a free
    vibration too (a record that does not start from rest)."""
    import scipy.signal as ss

    fs, T = 200.0, 30.0
    n = int(T * fs)
    t = np.arange(n) / fs
    k = np.log(8.0 / 2.0) / T
    u = np.sin(2 * np.pi * 2.0 * (np.exp(k * t) - 1) / k)
    wn, z = 2 * np.pi * 7.3, 0.005
    sysd = ss.lti([wn ** 2], [1, 2 * z * wn, wn ** 2]).to_discrete(1 / fs, method="bilinear")
    A, B, C, D, _ = ss.cont2discrete(ss.tf2ss([wn ** 2], [1, 2 * z * wn, wn ** 2]),
                                     1 / fs, method="bilinear")
    y = ss.dlsim((A, B, C, D, 1 / fs), u)[1][:, 0]
    if start_ringing:   # a free vibration at the start, as large as the resonance itself
        free = ss.dlsim((A, B, C, D, 1 / fs), 0 * u, x0=np.array([1.0, 0.0]))[1][:, 0]
        y = y + free * (np.abs(y).max() / np.abs(free).max())
    rng = np.random.default_rng(0)
    y = y + 0.01 * np.std(y) * rng.standard_normal(n)
    rec = sysid.Record(np.column_stack([u, y]), fs, channels=["u", "y"], kind="sweep")
    zf = lambda f: np.exp(2j * np.pi * f / fs)
    truth = lambda f: np.polyval(np.ravel(sysd.num), zf(f)) / np.polyval(sysd.den, zf(f))
    return rec, truth


@pytest.mark.parametrize("start_ringing", [False, True])
def test_sweep_frf_removes_the_transient(start_ringing):
    """Y/U is 40-50% off across the band when the record ends (or starts) ringing; with
    the local rational transient term the median error is below 1% and the resonance
    within 5%."""
    rec, truth = _ringing_sweep(start_ringing)
    h = frf(rec, "u", "y", fmin=2.5, fmax=7.6)
    assert h.params["spectrum"] == "full record"
    assert h.params["transient"]["lines_estimated"] > 0.9 * h.freq.size
    e = np.abs(h.pair("y") - truth(h.freq)) / np.abs(truth(h.freq))
    assert np.median(e) < 0.01
    near = (h.freq > 7.0) & (h.freq < 7.6)
    assert np.median(e[near]) < 0.05
    # the plain ratio of spectra, for comparison
    U = np.fft.rfft(rec["u"] - rec["u"].mean())
    Y = np.fft.rfft(rec["y"] - rec["y"].mean())
    f = np.fft.rfftfreq(rec.n_samples, 1 / rec.fs)
    band = (f >= 2.5) & (f <= 7.6)
    e0 = np.abs(Y[band] / U[band] - truth(f[band])) / np.abs(truth(f[band]))
    assert np.median(e0) > 0.2


@pytest.mark.parametrize("f0, f1, fs, law", [(0.1, 10.0, 1000.0, "log"),
                                             (0.2, 12.0, 200.0, "log"),
                                             (1.0, 20.0, 200.0, "linear")])
def test_swept_band_of_a_slow_start_follows_the_sweep_law(f0, f1, fs, law):
    """A sweep that starts at a few tenths of a hertz (the servo bench's 0.1-10 Hz log
    sweep): the short windows cannot follow its start, the analytic signal's frequency
    is followed instead, and the band comes from the sweep's law fitted where that
    frequency is reliable, extrapolated to where the signal starts and stops (before:
    0..8.52 Hz for 0.1..10, the default band then ended 15 % short)."""
    from sysid.demo.simulation import log_sweep
    from sysid.estimate.spectral import detect_sweep

    t = np.arange(int(60.0 * fs)) / fs
    if law == "log":
        x = log_sweep(f0, f1, 0.5, 59.5, 10.0)(t)
    else:
        tau = np.clip(t - 0.5, 0.0, 59.0)
        x = 10.0 * np.sin(2 * np.pi * (f0 * tau + 0.5 * (f1 - f0) / 59.0 * tau ** 2))
        x[(t < 0.5) | (t > 59.5)] = 0.0
    x = x + 0.01 * np.random.default_rng(3).standard_normal(t.size)
    sw = detect_sweep(x, fs)
    assert sw is not None and sw["direction"] == "up"
    assert sw["swept_fmin"] == pytest.approx(f0, rel=0.1)
    assert sw["swept_fmax"] == pytest.approx(f1, rel=0.05)
