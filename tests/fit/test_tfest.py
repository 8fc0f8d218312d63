"""tfest against known transfer functions: exact FRFs, simulated servo sweeps
with potentiometer noise and quantization, coverage of the +-2 sigma bands,
stability, delay, fixed coefficients and bad input."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal as sig

import sysid
from sysid.errors import ChannelError, EstimationError, ParameterError
from sysid.fit.tfest import TFEstimate, tfest

FS = 500.0
POT_NOISE = 0.05            # deg rms, potentiometer noise
QUANT = 90.0 / 4096         # deg, 12-bit over +-45 deg


def servo(fn_hz, zeta, b0=None):
    """k(s+b0)/(s^2+2 zeta wn s+wn^2) (unit DC gain) or k/(...) without zero."""
    wn = 2 * np.pi * fn_hz
    den = [1.0, 2 * zeta * wn, wn**2]
    num = [wn**2 / b0, wn**2] if b0 else [wn**2]
    return num, den


DEMO = ([1394.0], [1.0, 62.2, 1461.0])
SERVOS = {
    "5Hz-0.6-nozero": servo(5.0, 0.6),
    "7.5Hz-0.85-zero20": servo(7.5, 0.85, 20.0),
    "6Hz-0.7-zero40": servo(6.0, 0.7, 40.0),
    "demo": DEMO,
}


def sweep_response(num, den, T=60.0, tail=2.0, up=4):
    """60 s log sweep 0.1-10 Hz, 15 deg, faded in/out, then 2 s at rest.

    Simulated exactly (FOH) at 4x the sample rate so the samples are those
    of the continuous servo driven by the continuous sweep.
    """
    fu = FS * up
    t = np.arange(int(round(fu * (T + tail)))) / fu
    fade = np.clip(np.minimum(t, T - t) / 0.5, 0, 1) ** 2 * (t < T)
    u = 15.0 * sig.chirp(t, 0.1, T, 10.0, method="logarithmic") * fade
    dn, dd, _ = sig.cont2discrete((num, den), 1 / fu, method="foh")
    y = sig.lfilter(np.ravel(dn), dd, u)
    return u[::up], y[::up]


def measure(u, y, rng):
    """Potentiometer noise, then 12-bit quantization of both channels."""
    ym = np.round((y + POT_NOISE * rng.standard_normal(y.size)) / QUANT) * QUANT
    um = np.round(u / QUANT) * QUANT
    return um, ym


def full_record_frf(um, ym):
    """Sweep FRF as the ratio of full-record DFTs, with its inverse-variance weights."""
    U, Y = np.fft.rfft(um), np.fft.rfft(ym)
    f = np.fft.rfftfreq(um.size, 1 / FS)
    return sysid.FRF(f, Y / U, ["cmd"], ["pos"], estimator="measured"), np.abs(U) ** 2


def welch_frf(um, ym, nperseg=4096):
    f, pxx = sig.welch(um, FS, nperseg=nperseg)
    _, pyx = sig.csd(um, ym, FS, nperseg=nperseg)
    _, pyy = sig.welch(ym, FS, nperseg=nperseg)
    n_avg = (um.size - nperseg) // (nperseg // 2) + 1
    return sysid.FRF(f, pyx / pxx, ["cmd"], ["pos"], coherence=np.abs(pyx) ** 2 / (pxx * pyy),
                     params={"n_averages": n_avg, "nperseg": nperseg})


def coefficients(est):
    return np.r_[est.num, est.den[1:]]


def stds(est):
    return np.r_[est.num_std, est.den_std[1:]]


def exact_frf(num, den, f, delay=0.0):
    s = 2j * np.pi * f
    return sysid.FRF(f, np.polyval(num, s) / np.polyval(den, s) * np.exp(-s * delay),
                     ["u"], ["y"])


# --------------------------------------------------------------------------
# exact data
# --------------------------------------------------------------------------
@pytest.mark.parametrize("num,den", [
    DEMO,
    servo(6.0, 0.7, 30.0),
    ([2.0, 300.0, 9000.0], [1.0, 40.0, 2500.0, 30000.0]),           # 3 poles, 2 zeros
    ([5e4], [1.0, 30.0, 3000.0, 4e4, 8e5]),                          # 4 poles, two modes
])
def test_exact_frf_recovers_coefficients(num, den):
    f = np.linspace(0.05, 20, 800)
    est = tfest(exact_frf(num, den, f), len(den) - 1, len(num) - 1)
    np.testing.assert_allclose(est.num, num, rtol=1e-7)
    np.testing.assert_allclose(est.den, den, rtol=1e-7)
    assert est.den[0] == 1.0 and len(est.num) == len(num)
    assert est.fit_percent > 99.9999
    assert est.converged
    assert isinstance(est, TFEstimate)


def test_demo_modes_dc_gain_and_sys():
    f = np.linspace(0.1, 10, 500)
    est = tfest(exact_frf(*DEMO, f), 2, 0)
    wn = np.sqrt(1461.0)
    (mode,) = est.modes
    assert mode["freq_hz"] == pytest.approx(wn / (2 * np.pi), rel=1e-9)
    assert mode["zeta"] == pytest.approx(62.2 / (2 * wn), rel=1e-9)
    assert est.dc_gain == pytest.approx(1394 / 1461, rel=1e-9)
    np.testing.assert_allclose(np.sort_complex(est.poles), np.sort_complex(np.roots(DEMO[1])))
    assert est.zeros.size == 0
    import control

    np.testing.assert_allclose(control.dcgain(est.sys), 1394 / 1461, rtol=1e-9)


# --------------------------------------------------------------------------
# simulated servo sweeps: accuracy
# --------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(SERVOS))
def test_servo_sweep_full_record_frf_within_0p3_percent(name):
    num, den = SERVOS[name]
    u, y = sweep_response(num, den)
    um, ym = measure(u, y, np.random.default_rng(11))
    frf, w = full_record_frf(um, ym)
    est = tfest(frf, 2, len(num) - 1, fmin=0.5, fmax=8.0, weight=w)
    truth = np.r_[num, den[1:]]
    rel = np.abs(coefficients(est) / truth - 1)
    assert np.all(rel < 0.003), rel            # measured: <= 0.08 %
    assert est.fit_percent >= 95.0              # measured: ~99.5 %
    assert len(est.num) == len(num) and len(est.den) == 3 and est.den[0] == 1.0
    assert est.band[0] >= 0.5 and est.band[1] <= 8.0
    # the truth lies within 4 sigma (sigma honest, not inflated to pass)
    assert np.all(np.abs(coefficients(est) - truth) < 4 * stds(est))
    assert np.all(stds(est) / truth < 0.002)


@pytest.mark.parametrize("name", list(SERVOS))
def test_servo_sweep_welch_h1_coherence_weighted_within_1_percent(name):
    num, den = SERVOS[name]
    u, y = sweep_response(num, den)
    um, ym = measure(u, y, np.random.default_rng(5))
    est = tfest(welch_frf(um, ym), 2, len(num) - 1, fmin=0.5, fmax=8.0)
    truth = np.r_[num, den[1:]]
    rel = np.abs(coefficients(est) / truth - 1)
    assert np.all(rel < 0.01), rel             # measured: <= 0.35 %
    assert est.fit_percent >= 95.0
    assert est.params["weight"].startswith("coherence")
    assert len(est.num) == len(num)


@pytest.mark.parametrize("name", list(SERVOS))
def test_servo_sweep_record_within_0p3_percent(name):
    """From the Record: tfest picks the full-record spectrum for a sweep."""
    num, den = SERVOS[name]
    u, y = sweep_response(num, den)
    um, ym = measure(u, y, np.random.default_rng(21))
    rec = sysid.Record(np.c_[um, ym], FS, [sysid.Channel("cmd", "deg", "input"),
                                          sysid.Channel("pos", "deg", "output")], kind="sweep")
    est = tfest(rec, 2, len(num) - 1, fmin=0.5, fmax=8.0)
    rel = np.abs(coefficients(est) / np.r_[num, den[1:]] - 1)
    assert np.all(rel < 0.003), rel            # measured: <= 0.1 %
    assert est.fit_percent >= 95.0
    assert est.params["frf_params"]["spectrum"] == "full record"
    assert est.coherence is not None and np.median(est.coherence) > 0.95
    assert (est.input, est.output, est.output_unit) == ("cmd", "pos", "deg")


def test_record_default_band_is_the_coherent_band():
    num, den = SERVOS["demo"]
    u, y = sweep_response(num, den)
    um, ym = measure(u, y, np.random.default_rng(22))
    rec = sysid.Record(np.c_[um, ym], FS, ["cmd", "pos"], kind="sweep")
    est = tfest(rec, 2, 0, input="cmd", output="pos")
    assert est.band[0] < 0.2 and 8.0 < est.band[1] < 10.5       # the sweep spans 0.1-10 Hz
    assert "coherent band" in est.params["band_rule"]
    np.testing.assert_allclose(coefficients(est), np.r_[num, den[1:]], rtol=3e-3)


def test_random_excitation_record_uses_welch_h1():
    rng = np.random.default_rng(23)
    n = int(60 * FS)
    b, a = sig.butter(4, 15.0, fs=FS)
    u = 10 * sig.lfilter(b, a, rng.standard_normal(n))
    dn, dd, _ = sig.cont2discrete(DEMO, 1 / FS, method="foh")
    y = sig.lfilter(np.ravel(dn), dd, u) + POT_NOISE * rng.standard_normal(n)
    rec = sysid.Record(np.c_[u, y], FS, ["cmd", "pos"], kind="random")
    est = tfest(rec, 2, 0, input="cmd", output="pos", fmin=0.5, fmax=8.0)
    assert est.params["frf_params"].get("spectrum") != "full record"
    assert est.params["weight"].startswith("coherence")
    # FOH-discretised truth: its FRF differs from the continuous one by < 0.1 % below 8 Hz
    np.testing.assert_allclose(coefficients(est), np.r_[DEMO[0], DEMO[1][1:]], rtol=0.01)


def test_no_zero_structure_is_exact_even_when_data_has_one():
    """Requested structure is obeyed: 2 poles / 0 zeros gives a constant numerator."""
    num, den = servo(6.0, 0.7, 30.0)
    f = np.linspace(0.5, 8, 400)
    est = tfest(exact_frf(num, den, f), 2, 0)
    assert est.num.shape == (1,) and est.zeros.size == 0
    assert est.fit_percent < 99.0   # the zero is visible in the data, not hidden by the fit


# --------------------------------------------------------------------------
# honest standard deviations
# --------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["7.5Hz-0.85-zero20", "5Hz-0.6-nozero"])
def test_two_sigma_coverage_over_noise_draws(name):
    num, den = SERVOS[name]
    truth = np.r_[num, den[1:]]
    u, y = sweep_response(num, den)
    inside, errs, sigmas = [], [], []
    for draw in range(40):
        um, ym = measure(u, y, np.random.default_rng(1000 + draw))
        frf, w = full_record_frf(um, ym)
        est = tfest(frf, 2, len(num) - 1, fmin=0.5, fmax=8.0, weight=w)
        inside.append(np.abs(coefficients(est) - truth) <= 2 * stds(est))
        errs.append(coefficients(est) - truth)
        sigmas.append(stds(est))
    coverage = np.mean(inside)
    assert 0.85 <= coverage <= 1.0, coverage        # measured: 0.93-0.98
    # the reported sigma matches the spread over draws (not merely generous)
    ratio = np.mean(sigmas, axis=0) / np.std(errs, axis=0)
    assert np.all((ratio > 0.7) & (ratio < 1.5)), ratio


def test_classic_covariance_option_agrees_on_white_residuals():
    num, den = SERVOS["demo"]
    u, y = sweep_response(num, den)
    frf, w = full_record_frf(*measure(u, y, np.random.default_rng(2)))
    hac = tfest(frf, 2, 0, fmin=0.5, fmax=8.0, weight=w)
    classic = tfest(frf, 2, 0, fmin=0.5, fmax=8.0, weight=w, covariance="classic")
    np.testing.assert_allclose(hac.num, classic.num)
    np.testing.assert_allclose(stds(hac), stds(classic), rtol=0.3)
    assert classic.params["covariance"] == "classic"


def test_mode_and_dc_gain_uncertainty():
    num, den = SERVOS["demo"]
    u, y = sweep_response(num, den)
    frf, w = full_record_frf(*measure(u, y, np.random.default_rng(3)))
    est = tfest(frf, 2, 0, fmin=0.5, fmax=8.0, weight=w)
    (mode,) = est.modes
    wn = np.sqrt(1461.0)
    assert mode["freq_std_hz"] > 0 and mode["zeta_std"] > 0
    assert abs(mode["freq_hz"] - wn / (2 * np.pi)) < 4 * mode["freq_std_hz"]
    assert abs(mode["zeta"] - 62.2 / (2 * wn)) < 4 * mode["zeta_std"]
    assert abs(est.dc_gain - 1394 / 1461) < 4 * est.dc_gain_std


# --------------------------------------------------------------------------
# stability, delay, fixed coefficients
# --------------------------------------------------------------------------
def test_unstable_data_gives_stable_model_when_enforced():
    # mirror image of the demo servo: same magnitude, poles in the right half plane
    num, den = [1394.0], [1.0, -62.2, 1461.0]
    f = np.linspace(0.2, 10, 300)
    frf = exact_frf(num, den, f)
    free = tfest(frf, 2, 0, stable=False)
    np.testing.assert_allclose(free.den, den, rtol=1e-6)     # it really is unstable
    est = tfest(frf, 2, 0, stable=True)
    assert np.all(est.poles.real < 0)
    assert "Hurwitz" in est.message or "reflected" in est.message


@pytest.mark.parametrize("poles,zeros", [(1, 0), (2, 0), (2, 1), (3, 1), (4, 2)])
def test_stable_enforced_on_random_frfs_is_never_unstable(poles, zeros):
    rng = np.random.default_rng(poles * 10 + zeros)
    f = np.linspace(0.1, 10, 200)
    for _ in range(12):
        G = rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)
        est = tfest(sysid.FRF(f, G, ["u"], ["y"]), poles, zeros, stable=True, max_iter=60)
        assert np.all(est.poles.real < 0), est.poles
        assert np.all(np.isfinite(est.num)) and np.all(np.isfinite(est.den))


def test_fixed_delay_and_estimated_delay():
    num, den = SERVOS["demo"]
    f = np.linspace(0.2, 10, 500)
    frf = exact_frf(num, den, f, delay=0.008)
    fixed = tfest(frf, 2, 0, delay=0.008)
    np.testing.assert_allclose(fixed.den, den, rtol=1e-7)
    assert fixed.delay == 0.008 and fixed.delay_std == 0.0
    auto = tfest(frf, 2, 0, delay="auto")
    assert auto.delay == pytest.approx(0.008, abs=1e-7)
    np.testing.assert_allclose(auto.den, den, rtol=1e-5)
    np.testing.assert_allclose(auto.num, num, rtol=1e-5)
    none = tfest(frf, 2, 0)                      # ignoring the delay biases the model
    assert abs(none.den[1] / den[1] - 1) > 0.05
    # the hint is a warning now (it was a part of ``message``): the residual phase of the
    # delay-free fit falls linearly, which is what a missing delay does
    assert any("input delay would do this" in w and "residual phase" in w
               for w in none.warnings), none.warnings
    pade = tfest(frf, 2, 1)                      # ... or gives a right-half-plane zero
    assert any("--delay auto" in w for w in pade.warnings) and np.any(pade.zeros.real > 0)
    assert not any("delay" in w for w in auto.warnings)


def test_estimated_delay_on_noisy_sweep():
    num, den = SERVOS["6Hz-0.7-zero40"]
    u, y = sweep_response(num, den)
    d = 6                                         # 12 ms transport delay
    y = np.r_[np.zeros(d), y[:-d]]
    frf, w = full_record_frf(*measure(u, y, np.random.default_rng(8)))
    est = tfest(frf, 2, 1, fmin=0.5, fmax=8.0, weight=w, delay="auto")
    assert est.delay == pytest.approx(d / FS, abs=max(4 * est.delay_std, 1e-4))
    assert np.all(np.abs(coefficients(est) / np.r_[num, den[1:]] - 1) < 0.01)


def test_fixed_coefficients_are_kept_and_others_fitted():
    num, den = servo(6.0, 0.7, 30.0)
    f = np.linspace(0.2, 10, 400)
    frf = exact_frf(num, den, f)
    est = tfest(frf, 2, 1, fixed={"den": [1, None, den[2]], "num": {1: num[1]}})
    assert est.den[2] == den[2] and est.num[1] == num[1]
    assert est.den_std[2] == 0.0 and est.num_std[1] == 0.0
    np.testing.assert_allclose(est.num[0], num[0], rtol=1e-7)
    np.testing.assert_allclose(est.den[1], den[1], rtol=1e-7)
    # a wrong fixed value is respected too (the fit does the best it can)
    wrong = tfest(frf, 2, 1, fixed={"den": [1, None, 1.1 * den[2]]})
    assert wrong.den[2] == pytest.approx(1.1 * den[2], rel=1e-12)
    assert wrong.fit_percent < est.fit_percent


# --------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------
def test_more_zeros_than_poles_is_refused():
    frf = exact_frf(*DEMO, np.linspace(0.1, 10, 50))
    with pytest.raises(ParameterError, match=r"more zeros \(3\) than poles \(2\)"):
        tfest(frf, 2, 3)


def test_band_without_coherent_data_is_refused():
    rng = np.random.default_rng(0)
    n = 20000
    u, y = rng.standard_normal(n), rng.standard_normal(n)      # y unrelated to u
    frf = welch_frf(u, y, nperseg=1024)
    pattern = r"no coherent data in 0\.97\d*\.\.7\.81\d* Hz: coherence below 0\.5 everywhere"
    with pytest.raises(EstimationError, match=pattern):
        tfest(frf, 2, 0, fmin=0.5, fmax=8.0)


def test_non_convergence_is_reported_with_best_model():
    num, den = SERVOS["demo"]
    u, y = sweep_response(num, den)
    frf = welch_frf(*measure(u, y, np.random.default_rng(1)))
    est = tfest(frf, 2, 0, fmin=0.5, fmax=8.0, max_iter=1)
    assert est.converged is False
    assert "did not converge" in est.message and "best model" in est.message
    assert np.all(np.isfinite(est.den)) and est.fit_percent > 90
    assert est.summary()["converged"] is False


@pytest.mark.parametrize("kwargs,exc,pattern", [
    ({"poles": 0, "zeros": 0}, ParameterError, "poles must be at least 1"),
    ({"poles": 2, "zeros": -1}, ParameterError, "zeros must be a non-negative integer"),
    ({"poles": 2, "zeros": 0, "fmin": 20.0, "fmax": 30.0}, ParameterError, "contains no FRF line"),
    ({"poles": 2, "zeros": 0, "fmin": 5.0, "fmax": 1.0}, ParameterError, "invalid band"),
    ({"poles": 2, "zeros": 0, "delay": "soon"}, ParameterError, "invalid delay 'soon'"),
    ({"poles": 2, "zeros": 0, "delay": -1.0}, ParameterError, "delay must be"),
    ({"poles": 2, "zeros": 0, "fixed": {"den": [2, None, None]}}, ParameterError,
     "den\\[0\\] is always 1"),
    ({"poles": 2, "zeros": 0, "fixed": {"den": [1, None]}}, ParameterError, "expected 3"),
    ({"poles": 2, "zeros": 0, "weight": "magic"}, ParameterError, "invalid weight 'magic'"),
    ({"poles": 2, "zeros": 0, "output": "pos"}, ChannelError, "no output 'pos' in FRF"),
    ({"poles": 2, "zeros": 0, "fmin": 1.0, "fmax": 1.05}, EstimationError, "cannot determine"),
])
def test_bad_arguments(kwargs, exc, pattern):
    frf = exact_frf(*DEMO, np.linspace(0.1, 10, 100))
    with pytest.raises(exc, match=pattern):
        tfest(frf, **kwargs)


def test_bad_weights_and_min_coherence():
    frf = exact_frf(*DEMO, np.linspace(0.1, 10, 100))
    with pytest.raises(ParameterError, match="weight array has 7 values; expected one per FRF"):
        tfest(frf, 2, 0, weight=np.ones(7))
    with pytest.raises(ParameterError, match="weights must be finite"):
        tfest(frf, 2, 0, weight=-np.ones(100))
    with pytest.raises(ParameterError, match=r"min_coherence must be in \[0, 1\)"):
        tfest(frf, 2, 0, min_coherence=1.5)


def test_hurwitz_refit_reports_finite_uncertainty():
    f = np.linspace(0.2, 10, 300)
    rng = np.random.default_rng(31)
    G = np.polyval([1394.0], 2j * np.pi * f) / np.polyval([1.0, -62.2, 1461.0], 2j * np.pi * f)
    G = G + 0.01 * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
    est = tfest(sysid.FRF(f, G, ["u"], ["y"]), 2, 0)
    assert est.params["parametrisation"] == "hurwitz factors"
    assert np.all(est.poles.real < 0)
    assert np.all(np.isfinite(est.den_std)) and np.all(np.isfinite(est.num_std))


def test_nan_in_frf_names_the_frequency():
    f = np.linspace(0.1, 10, 100)
    frf = exact_frf(*DEMO, f)
    frf.data[0, 0, 10] = np.nan
    with pytest.raises(EstimationError, match=r"non-finite FRF value at 1\.1 Hz"):
        tfest(frf, 2, 0)


# --------------------------------------------------------------------------
# views
# --------------------------------------------------------------------------
def test_to_pandas_to_dict_and_plot():
    import matplotlib

    matplotlib.use("Agg")
    num, den = SERVOS["demo"]
    u, y = sweep_response(num, den)
    frf = welch_frf(*measure(u, y, np.random.default_rng(4)))
    est = tfest(frf, 2, 0, fmin=0.5, fmax=8.0, delay="auto")
    df = est.to_pandas()
    assert list(df["term"]) == ["num[0] (s^0)", "den[0] (s^2)", "den[1] (s^1)", "den[2] (s^0)",
                                "delay (s)"]
    np.testing.assert_allclose(df["value"].iloc[:4], np.r_[est.num, est.den])
    d = est.summary()
    for key in ("num", "den", "fit_percent", "num_std", "den_std", "poles", "zeros", "modes",
                "dc_gain", "delay_s", "band", "converged"):
        assert key in d
    import json

    json.dumps(d)
    out = est.plot()
    assert len(out.axes) == 3
    np.testing.assert_allclose(out.artists["model_mag"].get_ydata(), np.abs(est.model_response))
    matplotlib.pyplot.close(out.figure)


# --------------------------------------------------------------------------
# serialisation
# --------------------------------------------------------------------------
@pytest.mark.parametrize("ext", ["toml", "json"])
def test_save_load_round_trip_is_exact(tmp_path, ext):
    from sysid.io.model import read_tf_model as load_model, write_tf_model as save_model
    from sysid.fit.validate import simulate

    num, den = SERVOS["6Hz-0.7-zero40"]
    u, y = sweep_response(num, den)
    um, ym = measure(u, y, np.random.default_rng(9))
    rec = sysid.Record(np.c_[um, ym], FS, [sysid.Channel("cmd", "deg", "input"),
                                          sysid.Channel("pos", "deg", "output")],
                       kind="sweep", provenance=sysid.Provenance("raw/sweep.csv", "ab" * 32,
                                                                 "csv"))
    est = tfest(rec, 2, 1, fmin=0.5, fmax=8.0, delay="auto")
    path = save_model(est, tmp_path / f"servo.{ext}")
    m = load_model(path)
    for a in ("num", "den", "num_std", "den_std"):
        assert np.array_equal(getattr(m, a), getattr(est, a)), a
    assert m.delay == est.delay and m.delay_std == est.delay_std
    assert m.band == est.band and m.fit_percent == est.fit_percent
    assert np.array_equal(m.cov, est.cov)
    assert m.source["path"] == "raw/sweep.csv" and m.source["sha256"] == "ab" * 32
    assert (m.input, m.output, m.input_unit) == ("cmd", "pos", "deg")
    assert m.params["spectrum"] == "auto" and m.params["delay"] == "auto"
    assert m.params["transient"] == est.params["transient"]
    # JSON keeps null for free coefficients; TOML, which has no null, writes "none"
    assert m.params["fixed"]["num"] == ([None, None] if ext == "json" else ["none", "none"])
    np.testing.assert_array_equal(simulate(m, rec), simulate(est, rec))
    assert not list(tmp_path.glob(".*tmp"))          # no temporary file left behind


def test_load_model_bad_files(tmp_path):
    from sysid.errors import FormatError
    from sysid.io.model import read_tf_model as load_model, write_tf_model as save_model

    with pytest.raises(FormatError, match="absent.toml: no such model file"):
        load_model(tmp_path / "absent.toml")
    p = tmp_path / "bad.toml"
    p.write_text('kind = "transfer_function"\nnum = [1.0]\n')
    with pytest.raises(FormatError, match="bad.toml: missing key 'den'"):
        load_model(p)
    p.write_text('kind = "transfer_function"\nnum = [1.0]\nden = [2.0, 1.0]\n')
    with pytest.raises(FormatError, match=r"bad.toml: 'den' must be monic"):
        load_model(p)
    p.write_text("num = [1.0\n")
    with pytest.raises(FormatError, match="bad.toml: not a valid model file"):
        load_model(p)
    est = tfest(exact_frf(*DEMO, np.linspace(0.1, 10, 100)), 2, 0)
    with pytest.raises(ParameterError, match="end in .toml or .json"):
        save_model(est, tmp_path / "servo.yaml")
    assert not (tmp_path / "servo.yaml").exists()


# --------------------------------------------------------------------------
# leakage: records that do not start and end at rest (transient term)
# --------------------------------------------------------------------------
def abrupt_sweep(num, den, T=60.0, up=4, method="logarithmic"):
    """A 60 s 0.1-10 Hz sweep that stops at full amplitude at the end of the
    record (no fade, no rest): the servo is still moving when the log ends."""
    fu = FS * up
    t = np.arange(int(round(fu * T))) / fu
    u = 15.0 * sig.chirp(t, 0.1, T, 10.0, method=method)
    dn, dd, _ = sig.cont2discrete((num, den), 1 / fu, method="foh")
    return u[::up], sig.lfilter(np.ravel(dn), dd, u)[::up]


def servo_record(um, ym):
    return sysid.Record(np.c_[um, ym], FS, [sysid.Channel("cmd", "deg", "input"),
                                           sysid.Channel("pos", "deg", "output")], kind="sweep")


@pytest.mark.parametrize("name,method", [("7.5Hz-0.85-zero20", "logarithmic"),
                                         ("7.5Hz-0.85-zero20", "linear"),
                                         ("5Hz-0.6-nozero", "linear"),
                                         ("demo", "logarithmic")])
def test_sweep_ending_at_full_amplitude_within_0p3_percent(name, method):
    num, den = SERVOS[name]
    truth = np.r_[num, den[1:]]
    um, ym = measure(*abrupt_sweep(num, den, method=method), np.random.default_rng(41))
    est = tfest(servo_record(um, ym), 2, len(num) - 1, fmin=0.5, fmax=8.0)
    rel = np.abs(coefficients(est) / truth - 1)
    assert np.all(rel < 0.003), rel                  # measured: <= 0.04 %
    assert est.fit_percent >= 99.0                   # measured: >= 99.5 %
    assert np.all(np.abs(coefficients(est) - truth) < 4 * stds(est))
    assert len(est.num) == len(num) and est.params["transient"] is not None


def test_transient_term_removes_the_leakage_of_an_abrupt_end():
    num, den = SERVOS["7.5Hz-0.85-zero20"]
    truth = np.r_[num, den[1:]]
    um, ym = measure(*abrupt_sweep(num, den), np.random.default_rng(41))
    rec = servo_record(um, ym)
    est = tfest(rec, 2, 1, fmin=0.5, fmax=8.0)
    tr = est.params["transient"]
    assert tr["rms_relative"] > 0.01                 # the leakage was there (1.3 %) ...
    assert tr["fit_percent_uncorrected"] < 95.0      # ... and visible in the raw FRF (94.0 %)
    assert est.fit_percent > 99.0                    # measured: 99.5 %
    # the measured FRF kept in the result is the leakage-corrected one
    assert 100 * (1 - np.linalg.norm(est.measured - est.model_response)
                  / np.linalg.norm(est.measured - est.measured.mean())) == pytest.approx(
        est.fit_percent, abs=1e-9)
    # without the transient term the same data gives a biased, poorer fit
    plain = tfest(rec, 2, 1, fmin=0.5, fmax=8.0, transient=False)
    assert plain.params["transient"] is None
    assert plain.fit_percent < 95.0                  # measured: 94.0 %
    rel = np.abs(coefficients(est) / truth - 1)
    assert np.max(np.abs(coefficients(plain) / truth - 1)) > 4 * np.max(rel)  # 0.28 vs 0.04 %


def test_cropped_record_is_leakage_free():
    """A log cut out of the middle of a sweep (servo moving at both ends)."""
    num, den = SERVOS["demo"]
    truth = np.r_[num, den[1:]]
    u, y = sweep_response(num, den)
    um, ym = measure(u, y, np.random.default_rng(42))
    a, b = int(5.0 * FS), int(45.0 * FS)               # the sweep is at 3.2 Hz at 45 s
    rec = servo_record(um[a:b], ym[a:b])
    est = tfest(rec, 2, 0, fmin=0.5, fmax=3.0)
    assert np.all(np.abs(coefficients(est) / truth - 1) < 0.003)   # measured: 0.07 %
    assert est.fit_percent > 99.0
    assert np.all(np.abs(coefficients(est) - truth) < 4 * stds(est))
    plain = tfest(rec, 2, 0, fmin=0.5, fmax=3.0, transient=False)
    assert np.max(np.abs(coefficients(plain) / truth - 1)) > 0.03  # measured: 6 %


def test_transient_term_needs_a_full_record_spectrum():
    frf = exact_frf(*DEMO, np.linspace(0.1, 10, 100))
    with pytest.raises(ParameterError, match="transient=True needs a Record"):
        tfest(frf, 2, 0, transient=True)
    assert tfest(frf, 2, 0).params["transient"] is None


@pytest.mark.parametrize("tau_free", [False, True])
def test_output_error_jacobians_with_transient_match_finite_differences(tau_free):
    """Both parametrisations (coefficients, Hurwitz factors) with delay and transient."""
    from sysid.fit.tfest import _OutputError

    rng = np.random.default_rng(50)
    sigma = 1j * np.linspace(0.2, 3.0, 40)
    G = rng.standard_normal(40) + 1j * rng.standard_normal(40)
    q = np.exp(1j * rng.uniform(0, 2 * np.pi, 40)) * rng.uniform(0.5, 2.0, 40)
    numf, denf = np.full(2, np.nan), np.r_[np.full(3, np.nan), 1.0]        # 3 poles, 1 zero
    prob = _OutputError(sigma, G, rng.uniform(0.5, 1.0, 40), numf, denf, tau_free, 1.0, q)
    extra = [0.3] if tau_free else []
    for resid, jac, theta in (
            (prob._resid, prob._jac, np.r_[0.7, -0.2, 1.5, 2.0, 1.2, extra, 0.4, -0.3, 0.2]),
            (prob._resid_u, prob._jac_u, np.r_[0.7, -0.2, 0.1, -0.4, 0.3, extra, 0.4, -0.3, 0.2])):
        J = jac(theta, 0.1)
        h = 1e-6
        Jn = np.column_stack([(resid(theta + h * e, 0.1) - resid(theta - h * e, 0.1)) / (2 * h)
                              for e in np.eye(theta.size)])
        np.testing.assert_allclose(J, Jn, rtol=1e-6, atol=1e-8)


def test_messages_for_welch_on_a_sweep_and_an_unexcited_band():
    num, den = SERVOS["demo"]
    u, y = sweep_response(num, den)
    um, ym = measure(u, y, np.random.default_rng(43))
    rec = servo_record(um, ym)
    est = tfest(rec, 2, 0, fmin=0.5, fmax=8.0, spectrum="welch")
    assert "Welch-averaged FRF of a sweep run" in est.message
    full = tfest(rec, 2, 0, fmin=0.5, fmax=8.0)
    assert "Welch" not in full.message
    # why the full-record spectrum is the default for sweeps: the Welch FRF
    # is biased (measured: 1.3-2.5 %, 6-9 sigma), the full-record one is not
    truth = np.r_[num, den[1:]]
    assert np.max(np.abs(coefficients(est) / truth - 1)) > 0.01
    assert np.max(np.abs(coefficients(est) - truth) / stds(est)) > 4
    assert np.max(np.abs(coefficients(full) / truth - 1)) < 0.003
    # 40 s of the sweep reach 2.2 Hz: most of a 0.5-8 Hz band has no input
    n = int(40 * FS)
    short = tfest(servo_record(um[:n], ym[:n]), 2, 0, fmin=0.5, fmax=8.0)
    assert "the input has almost no power" in short.message
    assert "fit the excited band" in short.message
    assert "try delay" not in short.message


@pytest.mark.parametrize("d", [0, 5])
def test_two_sigma_coverage_from_records_with_transient_and_delay(d):
    """The default path (Record -> full-record FRF + transient term, delay
    estimated when there is one) on a sweep that stops at full amplitude."""
    num, den = SERVOS["6Hz-0.7-zero40"]
    truth = np.r_[num, den[1:], d / FS]
    u, y = abrupt_sweep(num, den)
    if d:                                             # 10 ms transport delay
        y = np.r_[np.zeros(d), y[:-d]]
    inside, errs, sigmas = [], [], []
    for draw in range(20):
        um, ym = measure(u, y, np.random.default_rng(2000 + draw))
        est = tfest(servo_record(um, ym), 2, 1, fmin=0.5, fmax=8.0,
                    delay="auto" if d else None)
        c, sd = np.r_[coefficients(est), est.delay], np.r_[stds(est), est.delay_std]
        if not d:
            c, sd = c[:-1], sd[:-1]
        inside.append(np.abs(c - truth[:c.size]) <= 2 * sd)
        errs.append(c - truth[:c.size])
        sigmas.append(sd)
    coverage = np.mean(inside)
    assert 0.85 <= coverage <= 1.0, coverage         # measured: 0.99 (d=0), 0.91 (d=5)
    ratio = np.mean(sigmas, axis=0) / np.std(errs, axis=0)
    # d=5: the delayed input cut off at the end leaves a small systematic error
    # (about 1 sigma) that the sandwich covariance absorbs into wider sigmas
    hi = 1.5 if d == 0 else 2.0                      # measured: 1.0-1.3, 1.4-1.45
    assert np.all((ratio > 0.7) & (ratio < hi)), ratio
    assert np.all(np.abs(np.mean(errs, axis=0) / truth[:c.size]) < 0.003)   # bias < 0.3 %


def test_plot_labels_the_leakage_corrected_frf():
    import matplotlib

    matplotlib.use("Agg")
    num, den = SERVOS["demo"]
    um, ym = measure(*abrupt_sweep(num, den, T=20.0), np.random.default_rng(44))
    est = tfest(servo_record(um, ym), 2, 0, fmin=0.5, fmax=8.0)
    out = est.plot()
    assert out.artists["measured_mag"].get_label() == "measured (leakage-corrected)"
    np.testing.assert_allclose(out.artists["measured_mag"].get_ydata(), np.abs(est.measured))
    matplotlib.pyplot.close(out.figure)


def test_stability_enforced_with_transient_term_on_unstable_data():
    """Record path (full-record FRF + transient term) through the Hurwitz refit."""
    u, _ = abrupt_sweep(*DEMO, T=20.0)
    f = np.fft.rfftfreq(u.size, 1 / FS)
    s = 2j * np.pi * f
    # a servo with its poles mirrored into the right half plane (same |G|)
    y = np.fft.irfft(np.fft.rfft(u) * 1394.0 / (s**2 - 62.2 * s + 1461.0), n=u.size)
    y = y + POT_NOISE * np.random.default_rng(45).standard_normal(y.size)
    rec = servo_record(u, y)
    free = tfest(rec, 2, 0, fmin=0.5, fmax=8.0, stable=False)
    np.testing.assert_allclose(free.den, [1.0, -62.2, 1461.0], rtol=3e-3)   # really unstable
    est = tfest(rec, 2, 0, fmin=0.5, fmax=8.0, stable=True, max_iter=50)
    assert est.params["parametrisation"] == "hurwitz factors"
    assert est.params["transient"] is not None
    assert np.all(est.poles.real < 0)
    assert np.all(np.isfinite(est.den_std)) and np.all(np.isfinite(est.num_std))
    assert "Hurwitz" in est.message
