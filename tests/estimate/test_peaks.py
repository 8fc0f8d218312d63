"""PSD peaks: sweeps through a known 2-mode system, sub-bin interpolation
against analytic spectra, resonant -> natural frequency conversion, and
statistics across runs."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal as ss

import sysid
from sysid.errors import ChannelError, EstimationError, ParameterError
from sysid.estimate.peaks import (
    PEAK_KIND, PeakResult, interpolate_peak, natural_frequency_from_peak, peaks_across,
    psd_peaks, spectral_peaks,
)
from sysid.estimate.spectral import Spectrum, psd

FS = 100.0
MODES = [(3.0, 0.02), (7.5, 0.03)]
GAINS = [1.0, 0.8]


def _displacement(u: np.ndarray, fs: float, modes=MODES, gains=GAINS) -> np.ndarray:
    """Displacement of a modal model sum_r g_r / (s^2 + 2 zeta w s + w^2), exact FOH."""
    y = np.zeros_like(u)
    for (fn, z), g in zip(modes, gains):
        w = 2 * np.pi * fn
        b, a, _ = ss.cont2discrete(([1.0], [1.0, 2 * z * w, w * w]), 1 / fs, method="foh")
        y += g * w * w * ss.lfilter(np.ravel(b), a, u)
    return y


def _sweep_run(amplitude: float, seed: int, T: float = 120.0) -> sysid.Record:
    rng = np.random.default_rng(seed)
    t = np.arange(int(T * FS)) / FS
    u = amplitude * ss.chirp(t, 0.5, T, 15.0)                 # linear: flat input PSD
    y = _displacement(u, FS)
    y += 0.01 * amplitude * rng.standard_normal(y.size)
    return sysid.Record(np.c_[u, y], FS, [sysid.Channel("force", "N"),
                                           sysid.Channel("disp", "mm")],
                        kind="sweep", id=f"sweep-a{amplitude:g}")


def test_sweep_peaks_within_one_percent_of_natural_frequencies():
    rec = _sweep_run(1.0, 0)
    pk = psd_peaks(rec, "disp", count=2, fmin=1.0, fmax=12.0)
    assert isinstance(pk, PeakResult) and pk.which == PEAK_KIND == "resonant (PSD peak)"
    fn = np.array([m[0] for m in MODES])
    assert np.all(np.abs(pk.freq_hz / fn - 1) < 0.01)
    # the displacement resonant frequency, up to the sweep's own shift of the
    # response peak in the sweep direction (rate 0.12 Hz/s): within 0.5%
    fr = fn * np.sqrt(1 - 2 * np.array([m[1] for m in MODES]) ** 2)
    assert np.all(np.abs(pk.freq_hz / fr - 1) < 0.005)
    assert pk.params["psd"]["nperseg_rule"].startswith("sweep")
    assert np.all(np.diff(pk.freq_hz) > 0)
    assert pk.unit == "mm" and pk.run == "sweep-a1"


def test_count_keeps_most_prominent_sorted_by_frequency():
    rec = _sweep_run(1.0, 0)
    one = psd_peaks(rec, "disp", count=1, fmin=1.0, fmax=12.0)
    assert one.freq_hz.size == 1 and abs(one.freq_hz[0] - 3.0) < 0.03   # taller mode
    # count is a maximum: only the two modes stand out of the noise (issue 17 item 6;
    # this asserted six peaks, four of them noise, before)
    sig = psd_peaks(rec, "disp", count=6, fmin=1.0, fmax=12.0)
    np.testing.assert_allclose(sig.freq_hz, [3.0, 7.5], rtol=0.01)
    assert np.all(np.array([r["p_value"] for r in sig.to_records()]) < 0.01)
    many = psd_peaks(rec, "disp", count=6, fmin=1.0, fmax=12.0, alpha=None)
    assert many.freq_hz.size == 6 and np.all(np.diff(many.freq_hz) > 0)
    top2 = np.sort(many.freq_hz[np.argsort(many.prominence_db)[::-1][:2]])
    np.testing.assert_allclose(top2, [3.0, 7.5], rtol=0.01)


def test_sub_bin_interpolation_on_analytic_psd():
    """Exact |H|^2 of an SDOF on a coarse grid: the interpolated peak lands within 5% of a bin."""
    fn, zeta = 10.0, 0.05
    for df, offset in [(0.1, 0.0), (0.1, 0.037), (0.2, 0.091)]:
        f = np.arange(0, 50, df) + offset
        w, wn = 2 * np.pi * f, 2 * np.pi * fn
        for response, power in (("displacement", 0), ("velocity", 2), ("acceleration", 4)):
            def sdof(w):
                return w ** power / ((wn ** 2 - w ** 2) ** 2 + (2 * zeta * wn * w) ** 2)
            p = sdof(w)
            sp = Spectrum(f, p[None], ["x"], params={"fs": 100.0, "detrend": False})
            pk = psd_peaks(sp, count=1, fmin=5, fmax=15)
            expected = natural_frequency_from_peak(1.0, zeta, response) ** -1 * fn
            assert abs(pk.freq_hz[0] - expected) < 0.05 * df, (df, response)
            # and converting back gives the natural frequency
            assert pk.natural_frequencies(zeta, response)[0] == pytest.approx(fn, abs=0.05 * df)
            assert pk.psd[0] == pytest.approx(sdof(2 * np.pi * expected), rel=0.01)


def test_interpolate_peak_exact_for_gaussian():
    f = np.linspace(0, 10, 101)
    g = np.exp(-((f - 4.237) ** 2) / 0.5)
    k = int(np.argmax(g))
    fr, val = interpolate_peak(f, g, k)
    assert fr == pytest.approx(4.237, abs=1e-12) and val == pytest.approx(1.0, abs=1e-12)
    assert interpolate_peak(f, g, 0) == (0.0, g[0])


def test_natural_frequency_conversions():
    assert natural_frequency_from_peak(10.0, 0.0) == 10.0
    assert natural_frequency_from_peak(10.0 * np.sqrt(0.98), 0.1, "displacement") == pytest.approx(10.0)
    assert natural_frequency_from_peak(10.0, 0.1, "velocity") == 10.0
    assert natural_frequency_from_peak(10.0 / np.sqrt(0.98), 0.1, "acceleration") == pytest.approx(10.0)
    with pytest.raises(ParameterError, match="invalid zeta 0.8"):
        natural_frequency_from_peak(10.0, 0.8)
    with pytest.raises(ParameterError, match="invalid response 'jerk'"):
        natural_frequency_from_peak(10.0, 0.1, "jerk")


def test_peaks_across_sweeps_at_several_amplitudes():
    runs = [_sweep_run(a, seed) for seed, a in enumerate([0.5, 1.0, 2.0, 4.0])]
    st = peaks_across(runs, "disp", count=2, fmin=1.0, fmax=12.0)
    assert st.n_runs == 4 and len(st.rows) == 2
    np.testing.assert_array_equal(st.count, [4, 4])
    np.testing.assert_allclose(st.freq_hz, [3.0, 7.5], rtol=0.01)
    # a linear system: the peak does not move with amplitude (std << one bin)
    assert np.all(st.freq_std_hz < 0.1 * st.results[0].resolution_hz)
    each = [r.freq_hz for r in st.results]
    np.testing.assert_allclose(st.freq_hz, np.mean(each, axis=0), rtol=1e-12)
    np.testing.assert_allclose(st.freq_std_hz, np.std(each, axis=0, ddof=1), rtol=1e-9)
    assert st.rows[0]["runs"] == ["sweep-a0.5", "sweep-a1", "sweep-a2", "sweep-a4"]
    df = st.to_pandas()
    assert list(df["count"]) == [4, 4] and "freq_std_hz" in df


def test_peaks_across_matches_shifted_and_missing_peaks():
    def result(freqs, run):
        n = len(freqs)
        return PeakResult("y", np.array(freqs), np.ones(n), np.full(n, 10.0), np.array(freqs),
                          0.05, run=run)
    st = peaks_across([result([5.0, 7.2], "a"), result([5.1, 7.4], "b"), result([7.3], "c")],
                      rel_tol=0.05)
    assert [r["count"] for r in st.rows] == [2, 3]
    assert st.rows[0]["freq_hz"] == pytest.approx(5.05)
    assert st.rows[0]["freq_std_hz"] == pytest.approx(np.std([5.0, 5.1], ddof=1))
    assert st.rows[1]["runs"] == ["a", "b", "c"]
    single = peaks_across([result([5.0], "a")])
    assert np.isnan(single.rows[0]["freq_std_hz"])           # undefined with one run, not 0
    with pytest.raises(ParameterError, match="at least one run"):
        peaks_across([])


@pytest.mark.parametrize("seed", [0, 3])
def test_random_vibration_peak_and_its_uncertainty(seed):
    """A finely resolved noisy peak (34 lines across, 13 averages): the half-power
    fit keeps it within 0.03 Hz (a noisy-line maximum strays 0.1 Hz) and its
    reported 1-sigma covers the error."""
    rng = np.random.default_rng(seed)
    b, a = ss.iirpeak(12.5, Q=30, fs=FS)                      # peak exactly at 12.5 Hz
    y = ss.lfilter(b, a, rng.standard_normal(60_000))
    rec = sysid.Record(y[:, None], FS, ["y"], kind="random")
    pk = psd_peaks(rec, count=1)
    assert pk.params["psd"]["nperseg"] == 8192
    err = abs(pk.freq_hz[0] - 12.5)
    assert err < 0.03
    assert 0.003 < pk.freq_std_hz[0] < 0.03
    assert err < 3 * pk.freq_std_hz[0]
    assert pk.to_records()[0]["freq_std_hz"] == pytest.approx(pk.freq_std_hz[0])


def test_peak_plot_draws_stored_values():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rec = _sweep_run(1.0, 0)
    pk = psd_peaks(rec, "disp", count=2, fmin=1.0, fmax=12.0)
    out = pk.plot()
    np.testing.assert_allclose(out.artists["markers"].get_xdata(), pk.freq_hz)
    np.testing.assert_allclose(out.artists["markers"].get_ydata(), pk.psd)
    st = peaks_across([rec, _sweep_run(2.0, 1)], "disp", count=2, fmin=1.0, fmax=12.0)
    res = st.plot()
    assert len(res.artists["points"]) == 2
    plt.close("all")


# -- bad input --------------------------------------------------------------------

def test_bad_inputs():
    rec = _sweep_run(1.0, 0)
    with pytest.raises(ParameterError, match="invalid count 0"):
        psd_peaks(rec, "disp", count=0)
    with pytest.raises(ParameterError, match=r"band 1..80 Hz is outside 0..50 Hz"):
        psd_peaks(rec, "disp", fmin=1, fmax=80)
    with pytest.raises(ParameterError, match=r"record has 2 channels \(force, disp\); name one"):
        psd_peaks(rec)
    with pytest.raises(ChannelError, match="no channel 'acc'.*available: force, disp"):
        psd_peaks(rec, "acc")
    with pytest.raises(ParameterError, match="holds 1 PSD lines"):
        psd_peaks(rec, "disp", fmin=3.0, fmax=3.01)
    sp = psd(rec, "disp")
    with pytest.raises(ParameterError, match="PSD options.*nperseg"):
        psd_peaks(sp, "disp", nperseg=256)
    f = np.linspace(0, 50, 501)
    mono = Spectrum(f, (1.0 / (1 + f))[None], ["y"], params={"fs": 100.0})
    with pytest.raises(EstimationError, match="no PSD peak of channel 'y' in 1..20 Hz"):
        psd_peaks(mono, fmin=1, fmax=20)
    with pytest.raises(ParameterError, match="needs a Record or a Spectrum"):
        psd_peaks(np.ones(10))


def test_spectral_peaks_on_array():
    f = np.linspace(0, 10, 201)
    p = 1 / ((f - 3) ** 2 + 0.01) + 0.5 / ((f - 6) ** 2 + 0.02)
    out = spectral_peaks(f, p, count=5)
    np.testing.assert_allclose(out["freq_hz"], [3.0, 6.0], atol=0.01)
    assert out["n_found"] == 2
