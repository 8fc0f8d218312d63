"""PSD peaks that stand out of the noise, and the PSD-peak vs FRF-peak check (issue 17 item 6)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal as ss

import sysid
from sysid.estimate.peaks import psd_peaks
from sysid.io.lvm import read_spectrum


def _modal_response(fs, n, modes, rng, noise=0.0):
    """Displacement of uncoupled modes under white force, plus white sensor noise."""
    u = rng.standard_normal(n)
    y = np.zeros(n)
    for fn, zeta, gain in modes:
        wn = 2 * np.pi * fn
        sysd = ss.cont2discrete(([gain * wn ** 2], [1, 2 * zeta * wn, wn ** 2]), 1 / fs,
                                method="bilinear")
        y += ss.dlsim((sysd[0], sysd[1], 1 / fs), u)[1][:, 0]
    return u, y + noise * np.std(y) * rng.standard_normal(n)


def test_gust_like_run_finds_the_damped_mode_not_noise():
    """A 1.8 Hz mode at zeta 1.5 % and a heavily damped 0.6 Hz (zeta 25 %) pitch mode,
    sensor noise 40 dB below: count = 3 lists both modes and no noise peak (the most
    prominent-first rule listed ripples of the floor and missed the pitch mode)."""
    rng = np.random.default_rng(2)
    fs, n = 20.0, 20 * 1200
    _, y = _modal_response(fs, n, [(0.6, 0.25, 5.0), (1.8, 0.015, 1.0)], rng, noise=0.01)
    rec = sysid.Record(y[:, None], fs, ["pitch"], kind="gust")
    pk = psd_peaks(rec, "pitch", count=3)
    assert pk.freq_hz.size == 2
    np.testing.assert_allclose(pk.freq_hz, [0.6 * np.sqrt(1 - 2 * 0.25 ** 2), 1.8], rtol=0.05)
    rows = pk.summary()["peaks"]
    assert all(r["p_value"] < 0.01 and r["significance_db"] > 3 for r in rows)
    assert pk.summary()["warnings"] == []
    old = psd_peaks(rec, "pitch", count=3, alpha=None)        # the old rule
    assert old.freq_hz.size == 3 and np.max(old.summary()["peaks"][2]["p_value"]) > 0.5


def test_pure_noise_gives_no_peak_and_says_so():
    rng = np.random.default_rng(5)
    rec = sysid.Record(rng.standard_normal((40000, 1)), 100.0, ["y"], kind="random")
    pk = psd_peaks(rec, "y")
    assert len(pk) == 0
    assert "stands out" in pk.summary()["warnings"][0]


def test_cantilever_spectrum_default_peaks_are_its_modes(shared_data):
    """The LabVIEW spectrum of the steel cantilever: the default peaks hold the published
    6.62 / 41.4 / 117.5 Hz modes (1 %); the other two are its 4th and 5th bending modes
    (Euler-Bernoulli: 34.39 and 56.85 times the first, within 3 %). The old default
    listed 230, 380, 569, 4541, 5107 Hz."""
    sp = read_spectrum(shared_data / "cantilever-ds4-fft" / "FFT_data.lvm")
    pk = psd_peaks(sp)
    f = pk.freq_hz
    assert f.size == 5
    for ref in (6.6, 41.4, 117.9):
        assert np.min(np.abs(f - ref)) / ref < 0.01
    for ratio in (34.39, 56.85):
        assert np.min(np.abs(f / (ratio * f[0]) - 1)) < 0.03
    assert all(r["p_value"] < 1e-6 for r in pk.summary()["peaks"])


def test_cli_peaks_reads_the_lvm_spectrum(shared_data):
    import json
    import subprocess
    import sys

    path = shared_data / "cantilever-ds4-fft" / "FFT_data.lvm"
    r = subprocess.run([sys.executable, "-m", "sysid", "peaks", str(path), "--channel", "Acceleration (FFT - (RMS))", "--count", "3",
                "--fmax", "200", "--json"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    np.testing.assert_allclose([p["freq_hz"] for p in d["peaks"]], [6.6, 41.4, 117.9],
                               rtol=0.01)
    assert "warnings" in d and "notes" in d


def test_psd_peak_vs_frf_peak_check():
    """Force that dips at the mode (a shaker on a light structure): the response PSD peak
    sits above the FRF peak; the check says so. A flat random force: no warning."""
    rng = np.random.default_rng(3)
    fs, n = 100.0, 100 * 1200
    fn, zeta = 5.0, 0.05
    wn = 2 * np.pi * fn
    A, B, C, D, _ = ss.cont2discrete(ss.tf2ss([wn ** 2], [1, 2 * zeta * wn, wn ** 2]),
                                     1 / fs, method="bilinear")
    u = rng.standard_normal(n)
    y = ss.dlsim((A, B, C, D, 1 / fs), u)[1][:, 0]
    rec = sysid.Record(np.c_[u, y], fs, [sysid.Channel("f", role="input"), "y"], kind="random")
    ok = psd_peaks(rec, "y", count=1)
    assert ok.summary()["checks"] and all(c["agrees"] for c in ok.summary()["checks"])
    assert ok.summary()["warnings"] == []
    # the force spectrum falls 24 dB/octave through the mode: the PSD peak moves down
    b, a = ss.butter(4, 3.5, fs=fs)
    uf = ss.lfilter(b, a, u)
    yf = ss.dlsim((A, B, C, D, 1 / fs), uf)[1][:, 0]
    rec2 = sysid.Record(np.c_[uf, yf], fs, [sysid.Channel("f", role="input"), "y"],
                        kind="random")
    bad = psd_peaks(rec2, "y", count=1)
    c = bad.summary()["checks"][0]
    f_digital = fs / np.pi * np.arctan(np.pi * fn / fs)      # the bilinear map's warping
    assert not c["agrees"] and c["other"] == pytest.approx(
        f_digital * np.sqrt(1 - 2 * zeta ** 2), rel=0.005)
    assert c["value"] < 0.99 * c["other"]
    assert "response peaks, not resonances" in bad.summary()["warnings"][0]
