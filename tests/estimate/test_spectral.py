"""Spectral engine: equality with scipy, FRF accuracy against analytic
systems, H1/H2/Hv noise bias as theory predicts, default segment rule,
export round trips, plots and bad input."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal as ss

import sysid
from sysid.errors import ChannelError, DataError, EstimationError, ParameterError
from sysid.estimate.spectral import (
    Spectrum, choose_nperseg, cross_spectral_matrix, frf, frf_arrays, frf_from_spectra,
    multiple_coherence, psd,
)

# -- analytic systems ---------------------------------------------------------
# Modal model: x_o = sum_r g_r(o, i) / (w_r^2 - w^2 + 2j zeta_r w_r w) f_i.
# Simulated exactly mode by mode with a first-order (triangle) hold, whose
# sampled response is H(f) * sinc^2(f / fs): that known hold factor is part
# of the truth below, so the comparison tests the estimator, not the simulation.


def _mode_filter(fn: float, zeta: float, fs: float):
    w = 2 * np.pi * fn
    b, a, _ = ss.cont2discrete(([1.0], [1.0, 2 * zeta * w, w * w]), 1 / fs, method="foh")
    return np.ravel(b), a


def simulate(u: np.ndarray, fs: float, modes, gains) -> np.ndarray:
    """Response of sum_r gains[r] / (s^2 + 2 zeta_r w_r s + w_r^2) to ``u``."""
    y = np.zeros_like(u)
    for (fn, z), g in zip(modes, gains):
        b, a = _mode_filter(fn, z, fs)
        y += g * ss.lfilter(b, a, u)
    return y


def truth(f: np.ndarray, fs: float, modes, gains) -> np.ndarray:
    om = 2 * np.pi * f
    h = sum(g / ((2 * np.pi * fn) ** 2 - om ** 2 + 2j * z * 2 * np.pi * fn * om)
            for (fn, z), g in zip(modes, gains))
    return h * np.sinc(f / fs) ** 2


FS = 200.0
TWO_DOF = [(3.0, 0.02), (8.0, 0.03)]
GAINS_11 = [1.0, 0.6]      # mode shapes phi_1 = [1, 1], phi_2 = [1, -0.6] (unit masses)
GAINS_21 = [1.0, -0.6]
GAINS_22 = [1.0, 0.36]


@pytest.fixture(scope="module")
def two_dof_run():
    rng = np.random.default_rng(42)
    n = 120_000                                  # 600 s at 200 Hz
    u = rng.standard_normal(n)
    y1 = simulate(u, FS, TWO_DOF, GAINS_11)
    y2 = simulate(u, FS, TWO_DOF, GAINS_21)
    return u, y1, y2


# -- equality with scipy -------------------------------------------------------

@pytest.mark.parametrize("window", ["hann", "hamming", "boxcar", "blackman", ("tukey", 0.3)])
@pytest.mark.parametrize("nperseg", [256, 255])
@pytest.mark.parametrize("overlap", [0.0, 0.5, 0.75])
@pytest.mark.parametrize("detrend", ["constant", "linear", False])
def test_cross_spectral_matrix_equals_scipy(window, nperseg, overlap, detrend):
    rng = np.random.default_rng(7)
    x = rng.standard_normal((3, 4000)) + np.linspace(0, 3, 4000)  # a trend to remove
    x[1] += 0.7 * x[0]
    f, G, n = cross_spectral_matrix(x, 50.0, window=window, nperseg=nperseg,
                                    overlap=overlap, detrend=detrend)
    nov = int(np.floor(overlap * nperseg))
    assert n == (4000 - nperseg) // (nperseg - nov) + 1
    for i in range(3):
        fw, pw = ss.welch(x[i], 50.0, window=window, nperseg=nperseg, noverlap=nov,
                          detrend=detrend)
        np.testing.assert_allclose(f, fw, rtol=0, atol=1e-12)
        np.testing.assert_allclose(G[i, i].real, pw, rtol=1e-10, atol=1e-10 * pw.max())
        for j in range(3):
            _, pc = ss.csd(x[i], x[j], 50.0, window=window, nperseg=nperseg,
                           noverlap=nov, detrend=detrend)
            assert np.max(np.abs(G[i, j] - pc)) <= 1e-10 * np.max(np.abs(pc))


def test_frf_and_coherence_equal_scipy():
    rng = np.random.default_rng(3)
    u = rng.standard_normal(30_000)
    y = ss.lfilter([0.2, 0.1], [1.0, -0.8], u) + 0.3 * rng.standard_normal(u.size)
    rec = sysid.Record(np.c_[u, y], fs=100.0, channels=["u", "y"])
    for window, nperseg in [("hann", 1024), ("hamming", 999)]:
        h = frf(rec, "u", "y", nperseg=nperseg, window=window)
        nov = int(np.floor(0.5 * nperseg))
        _, pxy = ss.csd(u, y, 100.0, window=window, nperseg=nperseg, noverlap=nov)
        _, pxx = ss.welch(u, 100.0, window=window, nperseg=nperseg, noverlap=nov)
        _, coh = ss.coherence(u, y, 100.0, window=window, nperseg=nperseg, noverlap=nov)
        ref = (pxy / pxx)[1:]                                   # DC dropped after detrend
        assert np.max(np.abs(h.pair("y") - ref) / np.abs(ref)) < 1e-10
        np.testing.assert_allclose(h.coherence_of("y"), coh[1:], rtol=1e-10)
        # H2 = Gyy / Gxy with scipy's spectra
        h2 = frf(rec, "u", "y", nperseg=nperseg, window=window, estimator="H2")
        _, pyy = ss.welch(y, 100.0, window=window, nperseg=nperseg, noverlap=nov)
        ref2 = (pyy / np.conj(pxy))[1:]
        assert np.max(np.abs(h2.pair("y") - ref2) / np.abs(ref2)) < 1e-10


@pytest.mark.parametrize("n_in, n_out", [(1, 20), (2, 11), (0, 19)])
@pytest.mark.parametrize("window, detrend", [("hann", "constant"), (("kaiser", 8.0), "constant"),
                                             ("hamming", "linear"), ("boxcar", False)])
def test_grouped_engine_equals_scipy_and_one_thread(monkeypatch, n_in, n_out, window, detrend):
    """Many outputs: channel groups in threads; the same numbers as one thread, bit for
    bit, and as scipy to 1e-10, references first or no references (a PSD)."""
    from sysid.estimate import spectral

    rng = np.random.default_rng(11)
    x = rng.standard_normal((n_in + n_out, 6000)) + 4.0        # an offset to remove
    x[n_in:] += 0.5 * x[:1] if n_in else 0.0
    s = spectral._setup(6000, 100.0, spectral.WelchOptions(nperseg=512, window=window,
                                                           detrend=detrend), kind="random")
    cols = range(n_in) if n_in else None
    monkeypatch.setenv("SYSID_THREADS", "1")
    one = spectral._welch_engine(x, s, cols)
    monkeypatch.setenv("SYSID_THREADS", "2")
    monkeypatch.setattr(spectral, "_engine_threads", lambda: 2)   # even on one core
    two = spectral._welch_engine(x, s, cols)
    whole = spectral._welch_block_loop(x, s, cols)      # all channels at once, no groups
    for a, b, c in zip(one, two, whole):
        if a is not None:
            assert np.array_equal(a, b) and np.array_equal(a, c)
    f, auto, cross = two
    nov = 256
    for c in (0, n_in, n_in + n_out - 1):
        _, pw = ss.welch(x[c], 100.0, window=window, nperseg=512, noverlap=nov, detrend=detrend)
        np.testing.assert_allclose(auto[c][1:], pw[1:], rtol=1e-10)
        for r in range(n_in):
            _, pc = ss.csd(x[c], x[r], 100.0, window=window, nperseg=512, noverlap=nov,
                           detrend=detrend)
            assert np.max(np.abs(cross[c, r][1:] - pc[1:])) <= 1e-10 * np.max(np.abs(pc))


def test_psd_equals_welch_and_parseval():
    rng = np.random.default_rng(0)
    x = 2.0 * rng.standard_normal((50_000, 2))
    rec = sysid.Record(x, fs=500.0, channels=[sysid.Channel("a", "m/s^2"), "b"])
    sp = psd(rec, nperseg=1000, window="hamming", overlap=0.6)
    _, pw = ss.welch(x[:, 0], 500.0, window="hamming", nperseg=1000, noverlap=600)
    np.testing.assert_allclose(sp.of("a"), pw, rtol=1e-10)
    assert sp.units == ["m/s^2", ""]
    assert sp.rms("b") == pytest.approx(2.0, rel=0.02)           # white noise std 2
    df = sp.to_pandas()
    assert list(df.columns) == ["a", "b"] and df.index.name == "freq_hz"


@pytest.mark.parametrize("window,overlap", [("hann", 0.5), ("hann", 0.75), ("boxcar", 0.0)])
def test_psd_random_error_matches_scatter_of_white_noise(window, overlap):
    """Line-to-line scatter of a white-noise PSD is 1/sqrt(n_d), n_d from Welch's overlap formula."""
    rng = np.random.default_rng(9)
    rec = sysid.Record(rng.standard_normal((200_000, 1)), 100.0, ["w"])
    sp = psd(rec, nperseg=512, window=window, overlap=overlap)
    p = sp.of("w")[2:-2]
    scatter = np.std(p) / np.mean(p)
    # (the scatter itself is measured from ~250 lines: about 5% sampling error)
    assert scatter == pytest.approx(sp.random_error(), rel=0.1)
    n = sp.params["n_averages"]
    if overlap == 0.0:
        assert sp.params["n_averages_effective"] == n          # no overlap: independent
    else:
        assert sp.params["n_averages_effective"] < n


# -- FRF accuracy against analytic systems -------------------------------------

def test_h1_sdof_matches_analytic_frf():
    rng = np.random.default_rng(1)
    modes, gains = [(5.0, 0.05)], [1.0]
    u = rng.standard_normal(80_000)                             # 400 s
    y = simulate(u, FS, modes, gains)
    rec = sysid.Record(np.c_[u, y], FS, ["f", "x"])
    h = frf(rec, "f", "x", nperseg=4096, fmin=0.5, fmax=40.0)   # df 0.049 Hz << 2 zeta fn = 0.5 Hz
    ht = truth(h.freq, FS, modes, gains)
    # outside the resonance-bias region (one half-power bandwidth, 2 zeta fn)
    ok = (h.coherence_of("x") > 0.95) & (np.abs(h.freq - 5.0) >= 2 * 0.05 * 5.0)
    assert ok.mean() > 0.9
    mag_err = np.abs(np.abs(h.pair("x")[ok]) / np.abs(ht[ok]) - 1)
    ph_err = np.degrees(np.abs(np.angle(h.pair("x")[ok] / ht[ok])))
    assert mag_err.max() < 0.015
    assert ph_err.max() < 1.0
    # At resonance H1 is biased low by leakage (the response decays over
    # tau = 1/(zeta w_n) = 0.64 s, spilling out of each segment): the bias
    # shrinks with the segment length, below 1% with 41 s segments.
    bias = {}
    for nperseg in (2048, 8192):
        hn = frf(rec, "f", "x", nperseg=nperseg, fmin=4.0, fmax=6.0)
        k = np.argmin(np.abs(hn.freq - 5.0))
        bias[nperseg] = abs(hn.pair("x")[k]) / abs(truth(hn.freq, FS, modes, gains)[k]) - 1
    assert bias[2048] < -0.02
    assert abs(bias[8192]) < 0.01


def test_h1_two_dof_matches_analytic_frf(two_dof_run):
    u, y1, y2 = two_dof_run
    rec = sysid.Record(np.c_[u, y1, y2], FS, ["f", "x1", "x2"], kind="random")
    h = frf(rec, "f", ["x1", "x2"], nperseg=8192, fmax=20.0)
    for name, gains in [("x1", GAINS_11), ("x2", GAINS_21)]:
        ht = truth(h.freq, FS, TWO_DOF, gains)
        hm = h.pair(name)
        coh = h.coherence_of(name)
        # resonance-bias regions: within one half-power bandwidth of a mode
        near = np.zeros(h.freq.size, bool)
        for fn, z in TWO_DOF:
            near |= np.abs(h.freq - fn) < 2 * z * fn
        ok = (coh > 0.95) & ~near
        assert ok.mean() > 0.8, name
        assert np.max(np.abs(np.abs(hm[ok]) / np.abs(ht[ok]) - 1)) < 0.03, name
        assert np.max(np.degrees(np.abs(np.angle(hm[ok] / ht[ok])))) < 3.0, name
        # inside them: unbiased on average, scatter as the random error says
        rel = np.abs(hm[near]) / np.abs(ht[near]) - 1
        assert abs(np.median(rel)) < 0.02, name
        assert np.all(np.abs(rel) < 0.02 + 4 * h.random_error()[h.outputs.index(name), 0, near])
    # the random error the FRF reports is small where coherence is high
    err = h.random_error()
    assert err.shape == h.data.shape
    assert np.median(err[h.coherence > 0.99]) < 0.01


def test_random_error_predicts_scatter():
    """Bendat & Piersol's sqrt(1-g2)/(|g| sqrt(2 n_d)) against Monte Carlo scatter."""
    modes, gains = [(5.0, 0.05)], [1.0]
    mags, preds = [], []
    for seed in range(24):
        rng = np.random.default_rng(100 + seed)
        u = rng.standard_normal(16_384)
        y = simulate(u, FS, modes, gains)
        y += 0.7 * np.std(y) * rng.standard_normal(u.size)
        h = frf_arrays(u, y, FS, nperseg=1024, fmin=2.0, fmax=12.0)
        mags.append(np.abs(h.data[0, 0]))
        preds.append(h.random_error()[0, 0])
    mags = np.array(mags)
    observed = np.std(mags, axis=0, ddof=1) / np.mean(mags, axis=0)
    predicted = np.mean(preds, axis=0)
    ratio = np.median(observed / predicted)
    assert 0.8 < ratio < 1.25


def test_multiple_references_matrix_h1_and_multiple_coherence():
    rng = np.random.default_rng(5)
    n = 60_000
    f1 = rng.standard_normal(n)
    f2 = 0.5 * f1 + rng.standard_normal(n)                     # correlated references
    x1 = simulate(f1, FS, TWO_DOF, GAINS_11) + simulate(f2, FS, TWO_DOF, GAINS_21)
    rec = sysid.Record(np.c_[f1, f2, x1], FS, ["f1", "f2", "x1"])
    h = frf(rec, ["f1", "f2"], "x1", nperseg=8192, fmax=20.0)
    assert h.data.shape[:2] == (1, 2)
    for inp, gains in [("f1", GAINS_11), ("f2", GAINS_21)]:
        ht = truth(h.freq, FS, TWO_DOF, gains)
        ok = h.multiple_coherence[0] > 0.95
        hm = h.pair("x1", inp)
        rel = np.abs(hm[ok] - ht[ok]) / np.abs(ht[ok])
        assert np.median(rel) < 0.01 and np.percentile(rel, 95) < 0.05, inp
    # Hv (total least squares over both references) agrees where noise is absent
    hv = frf(rec, ["f1", "f2"], "x1", nperseg=8192, fmax=20.0, estimator="Hv")
    ok = h.multiple_coherence[0] > 0.95
    rel = np.abs(hv.data[0, :, ok] - h.data[0, :, ok]) / np.abs(h.data[0, :, ok])
    assert np.median(rel) < 0.005
    # both references explain the output: multiple coherence ~1, ordinary ones not
    good = (h.freq > 1) & (h.freq < 15)
    assert np.median(h.multiple_coherence[0, good]) > 0.99
    assert np.median(h.coherence_of("x1", "f2")[good]) < 0.9
    # matches the closed form for one reference
    one = frf(rec, "f1", "x1", nperseg=8192, fmax=20.0)
    f, G, _ = cross_spectral_matrix(np.vstack([f1, x1]), FS, nperseg=8192)
    S = G.transpose(1, 0, 2)
    mc = multiple_coherence(S[:1, :1], S[1:, 1:], S[1:, :1])
    np.testing.assert_allclose(mc[0, 1:one.freq.size + 1], one.coherence_of("x1"), rtol=1e-9)


def _noisy_run(input_noise: float, output_noise: float, seed: int = 11):
    rng = np.random.default_rng(seed)
    n = 200_000
    u = rng.standard_normal(n)
    y = simulate(u, FS, TWO_DOF, GAINS_11)
    um = u + input_noise * rng.standard_normal(n)
    ym = y + output_noise * rng.standard_normal(n)
    rec = sysid.Record(np.c_[um, ym], FS, ["u", "y"])
    return rec, y


def test_output_noise_h1_unbiased_h2_biased_high():
    rec, y = _noisy_run(0.0, 0.0)
    sigma_n = 0.5 * np.std(y)
    rec, _ = _noisy_run(0.0, sigma_n)
    kw = dict(nperseg=4096, fmin=0.5, fmax=12.0)
    h1 = frf(rec, "u", "y", **kw)
    h2 = frf(rec, "u", "y", estimator="H2", **kw)
    ht = truth(h1.freq, FS, TWO_DOF, GAINS_11)
    r2 = np.abs(h2.pair("y")) / np.abs(ht)
    # H1: unbiased as a complex estimate (|H1| alone is inflated by its random error)
    assert np.median((h1.pair("y") / ht).real) == pytest.approx(1.0, abs=0.01)
    # H2: biased by 1 + Gnn/Gyy; Gxx = 2/fs (unit white), Gnn = 2 sigma_n^2 / fs
    expected = 1.0 + sigma_n ** 2 / np.abs(ht) ** 2
    assert np.median(r2 / expected) == pytest.approx(1.0, abs=0.02)
    assert np.median(r2) > 1.2


def test_input_noise_h1_biased_low_h2_unbiased():
    rec, _ = _noisy_run(0.5, 0.0)                                 # Nxx/Gxx = 0.25
    kw = dict(nperseg=4096, fmin=0.5, fmax=20.0)
    h1 = frf(rec, "u", "y", **kw)
    h2 = frf(rec, "u", "y", estimator="H2", **kw)
    ht = truth(h1.freq, FS, TWO_DOF, GAINS_11)
    r1 = np.abs(h1.pair("y")) / np.abs(ht)
    r2 = np.abs(h2.pair("y")) / np.abs(ht)
    assert np.median(r1) == pytest.approx(1 / (1 + 0.25), abs=0.01)
    assert np.median(r2) == pytest.approx(1.0, abs=0.01)


def test_hv_between_h1_and_h2_and_unbiased_with_equal_noise():
    rng = np.random.default_rng(2)
    n = 200_000
    u = rng.standard_normal(n)
    modes, gains = [(5.0, 0.05)], [(2 * np.pi * 5.0) ** 2]      # unit static gain
    y = simulate(u, FS, modes, gains)
    um = u + 0.4 * rng.standard_normal(n)
    ym = y + 0.4 * rng.standard_normal(n)                       # equal noise spectra
    rec = sysid.Record(np.c_[um, ym], FS, ["u", "y"])
    kw = dict(nperseg=4096, fmin=0.5, fmax=8.0)
    h1, h2, hv = (frf(rec, "u", "y", estimator=e, **kw).pair("y") for e in ("H1", "H2", "Hv"))
    ht = truth(np.asarray(frf(rec, "u", "y", **kw).freq), FS, modes, gains)
    assert np.all(np.abs(h1) <= np.abs(hv) * (1 + 1e-9))
    assert np.all(np.abs(hv) <= np.abs(h2) * (1 + 1e-9))
    r1, r2, rv = (np.median(np.abs(h) / np.abs(ht)) for h in (h1, h2, hv))
    assert r1 < 0.93 and r2 > 1.07                               # both biased ...
    assert rv == pytest.approx(1.0, abs=0.015)                  # ... Hv is not
    phase = np.degrees(np.angle(hv / ht))
    assert abs(np.mean(phase)) < 0.5 and np.median(np.abs(phase)) < 3.0


def test_frf_from_spectra_shapes_and_h2_needs_one_reference():
    G = np.ones((2, 2, 5), complex) + np.eye(2)[:, :, None]
    with pytest.raises(ParameterError, match="H2.*one reference"):
        frf_from_spectra(G, np.ones((1, 5)), np.ones((1, 2, 5)), "H2")
    with pytest.raises(ParameterError, match="shapes do not match"):
        frf_from_spectra(G, np.ones((1, 4)), np.ones((1, 2, 5)))
    with pytest.raises(ParameterError, match="invalid estimator 'H3'"):
        frf_from_spectra(G, np.ones((1, 5)), np.ones((1, 2, 5)), "H3")


# -- default segment length ----------------------------------------------------

def test_default_nperseg_rule_and_report():
    assert choose_nperseg(6000, 100.0, "sweep")[0] == 2048           # 60 s sweep
    n, rule = choose_nperseg(120_000, 200.0, "random")
    assert n == 16384 and ">= 8 averages" in rule
    assert (120_000 - n) // (n // 2) + 1 >= 8
    assert (120_000 - 2 * n) // n + 1 < 8                            # the next power fails
    n, rule = choose_nperseg(900, 100.0, "random")
    assert n == 256 and rule.startswith("short record")
    assert choose_nperseg(10_000, 100.0, resolution=0.03)[0] == 3334
    with pytest.raises(DataError, match="at least 16"):
        choose_nperseg(10, 100.0)


def test_sixty_second_sweep_resolves_a_1p4_hz_mode():
    fs, T = 100.0, 60.0
    t = np.arange(int(fs * T)) / fs
    u = ss.chirp(t, 0.2, T, 5.0)
    modes = [(1.4, 0.02)]
    y = simulate(u, fs, modes, [1.0])
    rec = sysid.Record(np.c_[u, y], fs, ["u", "y"], kind="sweep")
    h = frf(rec, "u", "y", fmax=5.0)
    p = h.params
    assert p["nperseg"] == u.size and p["n_averages"] == 1          # the full record
    assert p["resolution_hz"] == pytest.approx(fs / u.size)
    assert "sweep" in p["nperseg_rule"] and p["spectrum"] == "full record"
    assert np.isnan(h.coherence).all() and "coherence is undefined" in p["notes"][0]
    from sysid.estimate.peaks import interpolate_peak

    mag = np.abs(h.pair("y"))
    k = int(np.argmax(mag))
    f_peak, _ = interpolate_peak(h.freq, mag, k)
    f_res = 1.4 * np.sqrt(1 - 2 * 0.02 ** 2)                      # |H| (displacement) peak
    assert abs(f_peak - f_res) < 0.02


# -- results, export, provenance -----------------------------------------------

def test_frf_params_provenance_and_parquet_round_trip(tmp_path, two_dof_run):
    u, y1, y2 = two_dof_run
    rec = sysid.Record(np.c_[u[:20000], y1[:20000]], FS,
                       [sysid.Channel("f", "N", "input"), sysid.Channel("x", "m", "output")],
                       provenance=sysid.Provenance("run.csv", "ab" * 32, "csv"))
    h = frf(rec, "f", "x", nperseg=2048, fmin=1.0, fmax=15.0)
    assert h.input_units == ["N"] and h.output_units == ["m"]
    assert h.freq[0] >= 1.0 and h.freq[-1] <= 15.0
    for key in ("nperseg", "noverlap", "window", "n_averages", "resolution_hz", "nperseg_rule"):
        assert key in h.params
    assert h.params["n_averages"] == (20000 - 2048) // 1024 + 1
    assert h.provenance.source == "run.csv" and h.provenance.history[-1]["step"] == "frf"
    path = tmp_path / "h.parquet"
    sysid.io.write(h, path)
    back = sysid.io.read_frf(path)
    np.testing.assert_array_equal(back.data, h.data)
    np.testing.assert_array_equal(back.coherence, h.coherence)
    np.testing.assert_array_equal(back.freq, h.freq)
    assert back.params["nperseg"] == 2048 and back.output_units == ["m"]
    assert back.provenance.sha256 == "ab" * 32
    sysid.io.write(h, tmp_path / "h.csv")
    import pandas as pd

    df = pd.read_csv(tmp_path / "h.csv")
    np.testing.assert_allclose(df["re"], h.data[0, 0].real, rtol=1e-12)
    with pytest.raises(ParameterError, match="FRF file extension"):
        sysid.io.write(h, tmp_path / "h.xlsx")


def test_plots_return_artists(two_dof_run):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    u, y1, y2 = two_dof_run
    rec = sysid.Record(np.c_[u[:20000], y1[:20000], y2[:20000]], FS, ["f", "x1", "x2"])
    h = frf(rec, "f", ["x1", "x2"], nperseg=1024)
    out = h.plot()
    assert len(out.axes) == 3 and set(out.artists["lines"]) == {("x1", "f"), ("x2", "f")}
    np.testing.assert_allclose(out.artists["lines"][("x1", "f")][0].get_ydata(),
                               20 * np.log10(np.abs(h.pair("x1"))))
    np.testing.assert_allclose(out.artists["lines"][("x2", "f")][2].get_ydata(),
                               h.coherence_of("x2"))
    out = h.plot(outputs="x2", magnitude="log", coherence=False)
    assert len(out.axes) == 2
    sp = psd(rec, ["x1"], nperseg=1024)
    res = sp.plot()
    np.testing.assert_allclose(res.artists["lines"]["x1"].get_ydata(), sp.of("x1")[sp.freq > 0])
    plt.close("all")


# -- bad input -------------------------------------------------------------------

@pytest.fixture
def small_rec():
    rng = np.random.default_rng(0)
    return sysid.Record(rng.standard_normal((4000, 2)), 100.0, ["u", "y"],
                        provenance=sysid.Provenance(source="run7.csv"))


def test_missing_channel_lists_available(small_rec):
    with pytest.raises(ChannelError, match=r"no channel 'z' in run7.csv; available: u, y"):
        frf(small_rec, "u", "z")


def test_nperseg_longer_than_record(small_rec):
    with pytest.raises(ParameterError, match=r"nperseg 8192 .* longer than the record \(4000 samples"):
        frf(small_rec, "u", "y", nperseg=8192)


@pytest.mark.parametrize("band", [(-1.0, 10.0), (10.0, 60.0), (20.0, 10.0)])
def test_band_outside_nyquist(small_rec, band):
    with pytest.raises(ParameterError, match=r"outside 0\.\.50 Hz \(fs/2\)"):
        frf(small_rec, "u", "y", fmin=band[0], fmax=band[1])


def test_nan_in_data_names_channel_and_row():
    x = np.random.default_rng(0).standard_normal((3000, 2))
    x[1234, 1] = np.nan
    rec = sysid.Record(x, 100.0, ["u", "y"], provenance=sysid.Provenance(source="a.csv"))
    with pytest.raises(DataError, match=r"channel 'y' in a.csv: sample 1235 is nan \(1 non-finite"):
        frf(rec, "u", "y")
    with pytest.raises(DataError, match=r"channel 'y' in a.csv: sample 1235 is nan"):
        psd(rec, "y")
    with pytest.raises(DataError, match=r"channel 'y0': sample 1235 is nan"):
        frf_arrays(x[:, 0], x[:, 1], 100.0)


def test_separate_arrays_of_different_length_or_rate():
    rng = np.random.default_rng(0)
    with pytest.raises(DataError, match=r"reference 'force' has 3000 samples but response 'acc' has 2999"):
        frf_arrays(rng.standard_normal(3000), rng.standard_normal(2999), 100.0,
                   input_names=["force"], output_names=["acc"])
    with pytest.raises(DataError, match=r"sampled at 100 Hz but response 'y0' at 200 Hz"):
        frf_arrays(rng.standard_normal(3000), rng.standard_normal(3000), 100.0, fs_output=200.0)


def test_bad_options(small_rec):
    with pytest.raises(ParameterError, match="invalid estimator 'H5'"):
        frf(small_rec, "u", "y", estimator="H5")
    with pytest.raises(ParameterError, match="invalid window 'nosuch'"):
        frf(small_rec, "u", "y", window="nosuch")
    with pytest.raises(ParameterError, match=r"invalid overlap 1.0"):
        frf(small_rec, "u", "y", overlap=1.0)
    with pytest.raises(ParameterError, match="H2.*one input"):
        frf(sysid.Record(np.ones((4000, 3)), 100.0, ["u", "v", "y"]), ["u", "v"], "y",
            estimator="H2")
    with pytest.raises(ParameterError, match="nperseg 256 and resolution 0.5 both given"):
        frf(small_rec, "u", "y", nperseg=256, resolution=0.5)
    with pytest.raises(ParameterError, match="invalid detrend 'quadratic'"):
        psd(small_rec, detrend="quadratic")


def test_dead_input_is_an_error_not_a_nan_result():
    y = np.random.default_rng(0).standard_normal(4000)
    rec = sysid.Record(np.c_[np.zeros(4000), y], 100.0, ["u", "y"])
    with pytest.raises(EstimationError, match=r"'u' -> 'y' is undefined at .* Hz"):
        frf(rec, "u", "y", nperseg=256)


def test_spectrum_shape_checked():
    with pytest.raises(DataError, match="does not match"):
        Spectrum(np.arange(5.0), np.ones((2, 4)), ["a", "b"])


# -- real data ---------------------------------------------------------------------

def test_f16_gvt_sweep_frf_peaks_at_published_modes(shared_data):
    from sysid.estimate.peaks import spectral_peaks

    rec = sysid.read(shared_data / "f16-gvt" / "F16Data_SineSw_Level1.mat", kind="sweep")
    h = frf(rec, "Force", "Acceleration_2", fmin=2.0, fmax=15.0)
    assert h.params["nperseg"] == rec.n_samples and h.params["n_averages"] == 1
    pk = spectral_peaks(h.freq, np.abs(h.pair("Acceleration_2")) ** 2, count=2)
    # the two most prominent resonances in 2-15 Hz: wing bending and wing torsion
    np.testing.assert_allclose(pk["freq_hz"], [5.2, 7.3], atol=0.05)
    hw = frf(rec, "Force", "Acceleration_2", fmin=2.0, fmax=15.0, nperseg=32768)
    assert hw.params["n_averages"] == 5
    coh = hw.coherence_of("Acceleration_2")[np.searchsorted(hw.freq, pk["freq_hz"])]
    assert np.all(coh > 0.99)


@pytest.mark.parametrize("fs, bin_hz", [(200.0, 1 / 60.0), (1000.0, 1 / 60.0)])
@pytest.mark.parametrize("fn", [1.37, 1.42])
def test_sixty_second_sweep_places_a_light_1p4_hz_mode(fs, bin_hz, fn):
    """The issue's case with the demo's 0.5 % bending damping, at the sample rate
    where the old power-of-two rule gave its finest (200 Hz: 0.049 Hz) and its
    coarsest (1 kHz: 0.061 Hz) bins; the full-record FRF has 1/60 Hz bins at
    both: its peak (interpolated) is within 0.02 Hz of the resonance, the PSD
    peak within 0.005 Hz."""
    from sysid.estimate.peaks import interpolate_peak, psd_peaks

    T, zeta = 60.0, 0.005
    t = np.arange(int(fs * T)) / fs
    u = ss.chirp(t, 0.2, T, 5.0, method="logarithmic")
    w = 2 * np.pi * fn
    y = simulate(u, fs, [(fn, zeta)], [w * w])
    y = y + 1e-3 * np.random.default_rng(0).standard_normal(y.size)
    rec = sysid.Record(np.c_[u, y], fs, ["u", "y"], kind="sweep")
    h = frf(rec, "u", "y", fmin=0.5, fmax=3.0)
    assert h.params["resolution_hz"] == pytest.approx(bin_hz)
    assert h.params["n_averages"] == 1 and "sweep" in h.params["nperseg_rule"]
    mag = np.abs(h.pair("y"))
    k = int(np.argmax(mag))
    f_peak, _ = interpolate_peak(h.freq, mag, k)
    f_res = fn * np.sqrt(1 - 2 * zeta**2)
    assert abs(f_peak - f_res) < 0.02
    pk = psd_peaks(rec, "y", count=1, fmin=0.5, fmax=3.0)
    assert abs(pk.freq_hz[0] - f_res) < 0.005


# -- resolution bias in mag_std -------------------------------------------------
def _sdof_run(zeta: float, seed: int = 3, n: int = 120000, fs: float = 100.0):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    y = simulate(u, fs, [(5.0, zeta)], [1.0]) * 1e3
    y += 0.01 * y.std() * rng.standard_normal(n)
    return sysid.Record(np.c_[u, y], fs, [sysid.Channel("u", role="input"), "y"],
                        kind="random", id="sdof")


def test_an_unresolved_resonance_has_no_sigma_and_a_warning():
    """ζ 0.2 %: half-power width 0.02 Hz against a Hann window of 0.59 Hz (nperseg 256).
    The peak |H| is far below the truth; its mag_std must be null, not the small
    coherence-based number, and a warning names the pair and how to resolve it."""
    h = frf(_sdof_run(0.002), "u", "y", nperseg=256)
    js = h.summary()["outputs"]["y"]
    k = int(np.argmin(np.abs(h.freq - 5.0)))
    mag = np.abs(h.data[0, 0])
    true = np.abs(truth(h.freq, 100.0, [(5.0, 0.002)], [1.0]))[k] * 1e3
    assert mag[k] < 0.5 * true                      # the bias the σ must not hide
    assert js["mag_std"][k] is None
    far = int(np.argmin(np.abs(h.freq - 15.0)))
    assert js["mag_std"][far] is not None and js["mag_std"][far] > 0
    (w,) = [w for w in h.params["warnings"] if "not resolved" in w]
    assert "'u' -> 'y'" in w and "nperseg 1024" in w


def test_a_resolved_resonance_adds_the_window_bias_to_the_random_error():
    """ζ 2 %: half-power 0.2 Hz, Hann B_e 0.037 Hz (nperseg 4096): the peak's bias is
    (B_e/B_r)^2/6 ≈ 0.6 % of |H|, added in quadrature to the random error; the truth
    lies within 3 mag_std at the peak's lines."""
    h = frf(_sdof_run(0.02), "u", "y", nperseg=4096)
    assert not [w for w in h.params["warnings"] if "not resolved" in w]
    assert h.params["enbw_hz"] == pytest.approx(1.5 * 100.0 / 4096, rel=1e-3)
    k = int(np.argmin(np.abs(h.freq - 5.0)))
    b_r = 2 * 0.02 * 5.0
    assert h.mag_bias[0, 0, k] == pytest.approx((h.params["enbw_hz"] / b_r) ** 2 / 6, rel=0.5)
    js = h.summary()["outputs"]["y"]
    rnd = h.random_error()[0, 0, k] * abs(h.data[0, 0, k])
    assert js["mag_std"][k] > rnd
    true = np.abs(truth(h.freq, 100.0, [(5.0, 0.02)], [1.0])) * 1e3
    mag = np.abs(h.data[0, 0])
    near = slice(k - 3, k + 4)
    assert np.all(np.abs(mag[near] - true[near]) <= 3 * np.asarray(js["mag_std"][near]))
    assert any("resolution bias" in n for n in h.params["notes"])


def test_unresolved_resonance_nulls_its_skirts_and_survives_a_parquet_round_trip(tmp_path):
    """The lines beside a flattened peak carry its leaked power (10-35 % high): null too;
    written and read back, the FRF keeps its mag_bias, so its mag_std stays null."""
    from sysid.io import read_frf, write

    h = frf(_sdof_run(0.002), "u", "y", nperseg=256)
    k = int(np.argmin(np.abs(h.freq - 5.0)))
    js = h.summary()["outputs"]["y"]
    assert all(js["mag_std"][j] is None for j in range(k - 2, k + 3))
    path = tmp_path / "h.parquet"
    write(h, path)
    back = read_frf(path).summary()["outputs"]["y"]["mag_std"]
    assert [v is None for v in back] == [v is None for v in js["mag_std"]]


def test_one_segment_or_pure_noise_raises_no_resolution_warning():
    rng = np.random.default_rng(4)
    u = rng.standard_normal(4096)
    rec = sysid.Record(np.c_[u, 2 * u + 0.3 * rng.standard_normal(4096)], 100.0,
                       [sysid.Channel("u", role="input"), "y"], kind="random")
    h = frf(rec, "u", "y", nperseg=4096)
    assert h.mag_bias is None
    assert not [w for w in h.params["warnings"] if "not resolved" in w]
    x = rng.standard_normal((60000, 5))
    noise = sysid.Record(x, 100.0, [sysid.Channel("u", role="input"), "a", "b", "c", "d"],
                         kind="random")
    hn = frf(noise, "u", ["a", "b", "c", "d"], nperseg=1024)
    assert hn.mag_bias is not None
    assert not [w for w in hn.params["warnings"] if "not resolved" in w]


def test_frf_arrays_widens_mag_std_as_frf_does():
    rec = _sdof_run(0.002)
    a = frf_arrays(rec["u"], rec["y"], 100.0, kind="random", nperseg=256)
    b = frf(rec, "u", "y", nperseg=256)
    assert np.array_equal(np.isnan(a.mag_bias), np.isnan(b.mag_bias))
    assert [w for w in a.params["warnings"] if "not resolved" in w]
