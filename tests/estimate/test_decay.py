"""Free-decay damping against analytic 2-mode dwell-then-stop records."""

from __future__ import annotations

import math

import numpy as np
import pytest

import sysid
from sysid.errors import EstimationError, ParameterError
from sysid.estimate.decay import (
    compare_damping,
    damped_sine_fit,
    decay_segment,
    log_decrement,
    zeta_from_decrement,
)

FS = 100.0
T_STOP = 8.0


def dwell_record(f1=1.5, z1=0.03, *, f2=10.3, z2=0.003, a2=0.1, offset=2.5, noise=0.003,
                 seed=0, with_input=True, t_total=None):
    """Dwell at the first mode's damped frequency until T_STOP, then the exact
    free response of a 2-mode system: mode 1 from unit amplitude, mode 2
    (lightly damped, near 10 Hz) ringing from amplitude ``a2``; plus a DC
    offset and white noise (std ``noise``) on the response."""
    rng = np.random.default_rng(seed)
    if t_total is None:  # long enough to reach the noise floor, plus a tail
        t_total = T_STOP + 1.3 * math.log(1 / noise) / (z1 * 2 * math.pi * f1) + 5.0
    n = int(t_total * FS)
    t = np.arange(n) / FS
    wd1 = 2 * math.pi * f1 * math.sqrt(1 - z1**2)
    wd2 = 2 * math.pi * f2 * math.sqrt(1 - z2**2)
    tau = t - T_STOP
    free = tau >= 0
    y = np.where(free, np.exp(-z1 * 2 * math.pi * f1 * tau), 1.0) * np.cos(wd1 * tau)
    y += np.where(free, a2 * np.exp(-z2 * 2 * math.pi * f2 * tau) * np.sin(wd2 * tau), 0.0)
    y += offset + noise * rng.standard_normal(n)
    u = np.where(free, 0.0, np.sin(wd1 * tau)) + 1e-3 * rng.standard_normal(n)
    strain = sysid.Channel("strain", "ue", "output")
    if with_input:
        return sysid.Record(np.c_[u, y], FS, [sysid.Channel("cmd", "V", "input"), strain],
                            kind="dwell", id="dwell", tags={"q_frac": 0.5})
    return sysid.Record(y, FS, [strain], kind="dwell")


def free_decay(z, f=1.5, *, fs=FS, duration=20.0, amp=1.0, offset=0.0):
    t = np.arange(int(duration * fs)) / fs
    wd = 2 * math.pi * f * math.sqrt(1 - z**2)
    return t, amp * np.exp(-z * 2 * math.pi * f * t) * np.cos(wd * t) + offset


# -- accuracy --------------------------------------------------------------

CASES = [(1.2, 0.015), (1.35, 0.03), (1.5, 0.05), (1.7, 0.08), (1.6, 0.02), (1.25, 0.065)]


@pytest.mark.parametrize("f1, z1", CASES)
def test_two_mode_dwell_zeta_within_1pct(f1, z1):
    res = [log_decrement(dwell_record(f1, z1, seed=s), "strain") for s in range(4)]
    zeta = np.array([r.zeta for r in res])
    fn = np.array([r.freq_natural_hz for r in res])
    assert abs(zeta.mean() / z1 - 1) < 0.01
    assert np.all(np.abs(zeta / z1 - 1) < 0.02)
    assert np.all(np.abs(fn / f1 - 1) < 0.005)
    r = res[0]
    assert abs(r.t_stop - T_STOP) < 0.05                    # from the input channel
    assert r.t_start > r.t_stop and r.n_peaks >= 6
    assert r.stable and 0 < r.zeta_std < 0.05 * z1
    assert r.band[0] is None and r.band[1] == pytest.approx(2.5 * f1, rel=0.01)
    # damped-sine fit of the same segment agrees
    assert abs(r.fit.zeta / z1 - 1) < 0.01
    assert abs(r.fit.freq_natural_hz / f1 - 1) < 0.005
    # the successive estimates scatter around the truth
    assert abs(r.zeta_each_mean / z1 - 1) < 0.03
    assert r.zeta_each.size >= r.n_peaks - 3


def test_unfiltered_log_decrement_reads_low():
    z1 = 0.03
    res = [log_decrement(dwell_record(1.5, z1, seed=s), "strain") for s in range(3)]
    unf = np.mean([r.zeta_unfiltered for r in res])
    filt = np.mean([r.zeta for r in res])
    # second-mode ringing and noise lift the late peaks of the raw signal
    assert unf < 0.97 * z1
    assert abs(filt / z1 - 1) < 0.01
    assert abs(filt - z1) < 0.2 * abs(unf - z1)


def test_stop_from_response_envelope_without_input():
    z1 = 0.04
    r = log_decrement(dwell_record(1.4, z1, with_input=False, seed=3), "strain")
    assert r.params["stop_from"] == "envelope"
    assert abs(r.t_stop - T_STOP) < 1.0 / 1.4
    assert abs(r.zeta / z1 - 1) < 0.015
    assert abs(r.freq_natural_hz / 1.4 - 1) < 0.005


def test_offset_is_removed():
    r = log_decrement(dwell_record(1.5, 0.03, offset=-40.0), "strain")
    assert r.offset == pytest.approx(-40.0, abs=0.01)
    assert abs(r.zeta / 0.03 - 1) < 0.01


def test_noiseless_sdof_every_estimate_exact():
    z = 0.02
    t, y = free_decay(z, offset=0.3)
    rec = sysid.Record(y, FS, ["y"])
    r = log_decrement(rec, "y", start=0.0)
    assert r.zeta == pytest.approx(z, rel=2e-4)
    np.testing.assert_allclose(r.zeta_each, z, rtol=2e-3)
    assert zeta_from_decrement(r.delta_n_cycles) == pytest.approx(z, rel=1e-3)
    assert r.freq_hz == pytest.approx(1.5 * math.sqrt(1 - z**2), rel=1e-5)
    assert r.freq_natural_hz == pytest.approx(1.5, rel=1e-5)
    # peaks lie on the analytic envelope
    env = np.exp(-z * 2 * math.pi * 1.5 * r.peak_times)
    np.testing.assert_allclose(np.abs(r.peak_amplitudes), env, rtol=2e-3)


def test_zeta_from_decrement_formula():
    for z in (0.001, 0.05, 0.3):
        delta = 2 * math.pi * z / math.sqrt(1 - z**2)
        assert zeta_from_decrement(delta) == pytest.approx(z, rel=1e-12)
    assert zeta_from_decrement(-0.1) < 0


def test_damped_sine_fit_recovers_parameters():
    t, y = free_decay(0.045, f=2.0, amp=3.0, offset=1.2)
    y = y + 0.01 * np.random.default_rng(1).standard_normal(y.size)
    fit = damped_sine_fit(t, y, freq_hz=2.1)
    assert fit.zeta == pytest.approx(0.045, rel=5e-3)
    assert fit.freq_natural_hz == pytest.approx(2.0, rel=1e-3)
    assert fit.offset == pytest.approx(1.2, abs=1e-3)
    assert fit.amplitude == pytest.approx(3.0, rel=5e-3)
    assert abs(fit.zeta - 0.045) < 5 * fit.zeta_std + 1e-4


def test_zeta_std_matches_scatter_over_noise_draws():
    z = 0.03
    t, y0 = free_decay(z, duration=25.0)
    rng = np.random.default_rng(7)
    res = [log_decrement(sysid.Record(y0 + 0.01 * rng.standard_normal(y0.size), FS, ["y"]),
                         "y", start=0.0) for _ in range(25)]
    spread = np.std([r.zeta for r in res], ddof=1)
    claimed = np.mean([r.zeta_std for r in res])
    # 1.39 on these 25 draws, whose scatter happens to be low (1.06 over 100)
    assert 0.7 < claimed / spread < 1.5
    assert abs(np.mean([r.zeta for r in res]) / z - 1) < 0.01
    # white noise is taken for noise (the filtered noise level, 0.01 through
    # the zero-phase low-pass at 2.5 f0), not for a turbulence response
    from scipy import signal

    sos = signal.butter(4, 2.5 * 1.5, fs=FS, output="sos")
    imp = np.zeros(4096)
    imp[2048] = 1.0
    noise_rms = 0.01 * math.sqrt(np.sum(signal.sosfiltfilt(sos, imp, padtype=None) ** 2))
    got = np.array([r.params["disturbance_noise_rms"] for r in res])
    assert np.mean(got) == pytest.approx(noise_rms, rel=0.1)
    assert np.mean([r.params["disturbance_mode_rms"] for r in res]) < 0.3 * noise_rms


def test_growing_oscillation_reports_negative_damping():
    z = -0.01
    t, y = free_decay(z, duration=15.0)
    rec = sysid.Record(y + 0.001 * np.random.default_rng(2).standard_normal(y.size), FS, ["y"])
    r = log_decrement(rec, "y", start=0.0)
    assert r.zeta == pytest.approx(z, rel=0.02)
    assert not r.stable
    assert r.summary()["zeta"] < 0


def test_user_band_pass():
    z1 = 0.03
    r = log_decrement(dwell_record(1.5, z1, seed=1), "strain", fmin=0.5, fmax=4.0)
    assert r.band == (0.5, 4.0)
    assert abs(r.zeta / z1 - 1) < 0.015


# -- results ----------------------------------------------------------------

def test_result_views(tmp_path):
    r = log_decrement(dwell_record(1.5, 0.03), "strain")
    df = r.to_pandas()
    assert len(df) == r.n_peaks
    assert list(df.columns) == ["time_s", "amplitude", "cycle", "ln_amplitude"]
    d = r.summary()
    for key in ("zeta", "zeta_std", "zeta_each", "freq_hz", "n_peaks", "t_start",
                "freq_natural_hz", "zeta_fit", "zeta_unfiltered", "band"):
        assert key in d
    assert r.tags == {"q_frac": 0.5} and r.run_id == "dwell"
    drawn = r.plot()
    axes, lines = drawn.axes, drawn.artists
    assert len(axes) == 2 and "peaks" in lines
    assert lines["peaks"].get_xdata().size == r.n_peaks
    np.testing.assert_allclose(lines["regression"].get_ydata(), r.peak_ln_fit)
    assert np.max(np.abs(r.peak_ln_fit - df["ln_amplitude"])) < 0.1


def test_compare_damping_with_half_power_bandwidth():
    z1, f1 = 0.03, 1.5
    r = log_decrement(dwell_record(f1, z1), "strain")
    f = np.linspace(0.5, 3.0, 5001)
    w, wn = 2 * np.pi * f, 2 * np.pi * f1
    h = 1.0 / (wn**2 - w**2 + 2j * z1 * wn * w)
    frf = sysid.FRF(f, h, ["cmd"], ["strain"], estimator="H1")
    cmp = compare_damping(r, frf)
    df = cmp.to_pandas()
    assert list(df["method"]) == ["log decrement (filtered)", "log decrement (unfiltered)",
                                  "damped-sine fit", "half-power bandwidth"]
    hp = df.set_index("method").loc["half-power bandwidth"]
    assert hp["zeta"] == pytest.approx(z1, rel=0.03)
    assert hp["freq_hz"] == pytest.approx(f1, rel=0.005)
    ax = cmp.plot().axes[0]
    assert len(ax.get_yticklabels()) == 4
    # a response PSD of random excitation: |H|^2 S0, half power at PSD/2
    from sysid.estimate.spectral import Spectrum

    spec = Spectrum(f, 3.0 * np.abs(h) ** 2, ["strain"], ["ue"])
    row = compare_damping(r, spec, output="strain").rows[-1]
    assert row["method"] == "half-power bandwidth" and row["source"] == "PSD strain"
    assert row["zeta"] == pytest.approx(z1, rel=0.03)


# -- bad input --------------------------------------------------------------

def test_input_never_stops():
    t = np.arange(3000) / FS
    u = np.sin(2 * np.pi * 1.5 * t)
    rec = sysid.Record(np.c_[u, 2 * u + 1], FS,
                       [sysid.Channel("cmd", "V", "input"), sysid.Channel("y", "mm", "output")])
    with pytest.raises(EstimationError, match="input channel 'cmd' is still active"):
        log_decrement(rec, "y")


def test_response_never_falls():
    t = np.arange(3000) / FS
    rec = sysid.Record(np.sin(2 * np.pi * 1.5 * t) + 3.0, FS, ["y"])
    with pytest.raises(EstimationError, match="response channel 'y' never falls"):
        log_decrement(rec, "y")


def test_fewer_than_three_peaks():
    t, y = free_decay(0.03, duration=20.0)
    rec = sysid.Record(y, FS, ["y"])
    with pytest.raises(EstimationError, match=r"only \d usable peaks in channel 'y'"):
        log_decrement(rec, "y", start=19.2)


def test_band_outside_nyquist():
    rec = dwell_record(1.5, 0.03)
    with pytest.raises(ParameterError, match=r"fmax = 60 Hz .* Nyquist = 50 Hz"):
        log_decrement(rec, "strain", fmax=60.0)
    with pytest.raises(ParameterError, match=r"band \[3, 2\] Hz .*0 < fmin < fmax"):
        decay_segment(rec, "strain", fmin=3.0, fmax=2.0)
    with pytest.raises(ParameterError, match="fmin = -1 Hz"):
        log_decrement(rec, "strain", fmin=-1.0, fmax=3.0)


def test_start_outside_record():
    rec = dwell_record(1.5, 0.03)
    with pytest.raises(ParameterError, match="start 1000 s is outside the record"):
        log_decrement(rec, "strain", start=1000.0)


def test_dwell_on_upper_mode_with_lower_mode_ringing():
    # dwell on the 9 Hz mode; the 1.5 Hz mode rings at half its amplitude
    fs, z, f = 200.0, 0.02, 9.0
    t = np.arange(int(20 * fs)) / fs
    tau = t - 4.0
    free = tau >= 0
    wd = 2 * math.pi * f * math.sqrt(1 - z**2)
    y = np.where(free, np.exp(-z * 2 * math.pi * f * tau), 1.0) * np.cos(wd * tau)
    y += np.where(free, 0.5 * np.exp(-0.01 * 2 * math.pi * 1.5 * tau)
                  * np.sin(2 * math.pi * 1.5 * tau), 0.0)
    y += 0.002 * np.random.default_rng(4).standard_normal(t.size)
    u = np.where(free, 0.0, np.sin(wd * tau))
    rec = sysid.Record(np.c_[u, y], fs, [sysid.Channel("cmd", "V", "input"), "acc"])
    r = log_decrement(rec, "acc")
    lo, hi = r.band
    assert lo == pytest.approx(math.sqrt(1.5 * 9.0), rel=0.02)   # edge half-way to 1.5 Hz
    assert hi == pytest.approx(2.5 * 9.0, rel=0.01)
    assert abs(r.zeta / z - 1) < 0.01
    assert abs(r.freq_natural_hz / f - 1) < 0.005
    assert r.zeta_unfiltered < 0.9 * z or r.zeta_unfiltered > 1.1 * z


def _impact_record(path):
    d = np.load(path)                                   # rows: time, force, response
    fs = 1.0 / (d[0, 1] - d[0, 0])
    return sysid.Record(d[1:].T, fs, [sysid.Channel("force", "N", "input"),
                                      sysid.Channel("acc", "m/s2", "output")], kind="impact")


def test_real_impact_hits_ring_down_consistently(shared_data):
    """The 2640 Hz mode of the five LADISK hammer hits (README: FRF peak ~2640 Hz,
    half-power damping 3e-4..2e-3, resolution-limited): each hit's ring-down
    gives the same damping, the fit agrees, and the frequency is the FRF peak."""
    res = [log_decrement(_impact_record(shared_data / "pyfrf-impact" / f"measurements_{k}.npy"),
                         "acc", fmin=2300.0, fmax=3100.0) for k in range(1, 6)]
    z = np.array([r.zeta for r in res])
    assert np.all(np.array([r.params["stop_from"] for r in res]) == "input:force")
    assert np.all((z > 3e-4 * 0.5) & (z < 2e-3))
    assert np.std(z, ddof=1) / z.mean() < 0.05                   # repeatable hit to hit
    assert np.all(np.abs([r.fit.zeta / r.zeta - 1 for r in res]) < 0.15)
    np.testing.assert_allclose([r.freq_natural_hz for r in res], 2640.0, rtol=0.002)
    assert min(r.n_peaks for r in res) > 100


# -- review fixes -------------------------------------------------------------

def _four_surface_dwell(f1=1.4, z1=0.03, *, dwell_surface="aileron_out", stops=True, seed=0):
    """A wind-tunnel dwell as the demo logs it: four surface inputs, one
    dwelling at the first mode and stopping at T_STOP, the others idle
    (potentiometer noise); strain with an offset."""
    rng = np.random.default_rng(seed)
    rec = dwell_record(f1, z1, seed=seed)
    u = rec["cmd"] if stops else np.sin(2 * math.pi * f1 * rec.time)
    y = rec["strain"]
    names = ["elevator", "aileron_in", "aileron_out", "gust_vane"]
    cols = [4.0 * u if n == dwell_surface else 0.04 * rng.standard_normal(y.size) for n in names]
    chans = [sysid.Channel(n, "deg", "input") for n in names] + [sysid.Channel("strain", "ue",
                                                                              "output")]
    return sysid.Record(np.column_stack(cols + [y]), FS, chans, kind="dwell", id="dwell-4s")


def test_stop_from_the_one_input_of_several_that_stops():
    # the demo's dwell runs: sysid logdec without --input used to take the
    # first input-role channel (an idle elevator) and refuse the record
    z1 = 0.03
    r = log_decrement(_four_surface_dwell(1.4, z1), "strain")
    assert r.params["stop_from"] == "input:aileron_out"
    assert abs(r.t_stop - T_STOP) < 0.05
    assert abs(r.zeta / z1 - 1) < 0.01
    assert abs(r.freq_natural_hz / 1.4 - 1) < 0.005
    r = log_decrement(_four_surface_dwell(1.4, z1, dwell_surface="elevator"), "strain")
    assert r.params["stop_from"] == "input:elevator"


def test_several_inputs_none_stopping_falls_back_to_envelope():
    r = log_decrement(_four_surface_dwell(1.4, 0.03, dwell_surface="none"), "strain")
    assert r.params["stop_from"] == "envelope"
    assert abs(r.t_stop - T_STOP) < 1.0 / 1.4
    assert abs(r.zeta / 0.03 - 1) < 0.015
    # the named input that never stops is still refused, naming it
    rec = _four_surface_dwell(1.4, 0.03, stops=False)
    with pytest.raises(EstimationError, match="input channel 'aileron_out' is still active"):
        log_decrement(rec, "strain", input="aileron_out")


@pytest.mark.parametrize("seed", range(4))
def test_noise_peaks_are_not_taken_for_neighbour_modes(seed):
    # noisy decay (noise 3% of the amplitude, 0.8% in band): noise peaks in
    # the decay's spectrum used to pass for modes at 1.2-2.5 f0, pull the
    # low-pass edge to ~1.2 f0 (settling 1.4-3.6 s) and leave no usable decay
    z1, f1 = 0.08, 1.5
    r = log_decrement(dwell_record(f1, z1, noise=0.03, seed=seed), "strain")
    assert r.band[0] is None and r.band[1] == pytest.approx(2.5 * f1, rel=0.01)
    assert r.params["settle_s"] < 0.8
    assert abs(r.zeta / z1 - 1) < 0.05 and abs(r.zeta - z1) < 3 * r.zeta_std
    assert abs(r.freq_natural_hz / f1 - 1) < 0.01


def _turbulent_decay(seed, z=0.03, f=1.5, rms=0.01, duration=30.0):
    """Free decay plus the random response of the same mode to white
    turbulence (narrow-band, correlated over ~1/(zeta omega) s), as in a
    wind tunnel at speed."""
    from scipy import signal

    rng = np.random.default_rng(seed)
    n = int(duration * FS)
    t = np.arange(n) / FS
    wn = 2 * math.pi * f
    wd = wn * math.sqrt(1 - z**2)
    y = np.exp(-z * wn * t) * np.cos(wd * t)
    # the same mode driven by white noise (exact discretisation of its poles)
    p = np.exp((-z * wn + 1j * wd) / FS)
    w = signal.lfilter([1.0], [1.0, -2 * p.real, abs(p) ** 2], rng.standard_normal(n + 2000))[2000:]
    y += rms * w / np.std(w) + 0.002 * rng.standard_normal(n)
    return sysid.Record(y, FS, ["y"])


def test_zeta_std_covers_turbulence_response():
    """The regression standard error assumes independent peak errors; the
    random response to turbulence is correlated over many cycles. Measured
    here: claimed/actual scatter 0.26 from the regression alone, 0.38 with
    the fit residual propagated as it stood (the one-mode fit absorbs most of
    the disturbance it is used to measure), 1.09 with that absorption
    accounted for; the damped-sine fit's white-residual error was ~20x too
    small, ~3x with the sandwich."""
    z = 0.03
    res = [log_decrement(_turbulent_decay(s, z), "y", start=0.0) for s in range(30)]
    zeta = np.array([r.zeta for r in res])
    spread = np.std(zeta, ddof=1)
    claimed = np.mean([r.zeta_std for r in res])
    regression = np.mean([r.params["zeta_std_regression"] for r in res])
    assert abs(zeta.mean() / z - 1) < 0.015                 # unbiased
    assert regression / spread < 0.35                       # what it used to claim
    assert claimed > 1.3 * regression and 0.7 < claimed / spread < 1.4
    assert sum(r.params["zeta_std_from"] == "disturbance propagation" for r in res) > 20
    # the disturbance level is the turbulence response, not what the fit left
    mode_rms = np.mean([r.params["disturbance_mode_rms"] for r in res])
    assert mode_rms == pytest.approx(0.01, rel=0.15)
    fz = np.array([r.fit.zeta for r in res])
    assert abs(fz.mean() / z - 1) < 0.01
    assert 0.25 < np.mean([r.fit.zeta_std for r in res]) / np.std(fz, ddof=1) < 2.0


def test_damped_sine_fit_std_white_noise_unchanged():
    # for white residuals the coloured (sandwich) estimate equals the usual one
    t, y0 = free_decay(0.03, duration=20.0)
    rng = np.random.default_rng(3)
    fits = [damped_sine_fit(t, y0 + 0.01 * rng.standard_normal(t.size), freq_hz=1.5)
            for _ in range(30)]
    ratio = np.mean([f.zeta_std for f in fits]) / np.std([f.zeta for f in fits], ddof=1)
    assert 0.7 < ratio < 1.5


def test_compare_damping_flags_resolution_limited_half_power():
    z1, f1 = 0.03, 1.5
    r = log_decrement(dwell_record(f1, z1), "strain")
    w, wn = 2 * np.pi * np.arange(0.5, 3.0, 0.1), 2 * np.pi * f1       # df = 0.1 Hz
    frf = sysid.FRF(w / (2 * np.pi), 1.0 / (wn**2 - w**2 + 2j * z1 * wn * w),
                    ["cmd"], ["strain"], estimator="H1")
    cmp = compare_damping(r, frf)
    row = cmp.rows[-1]
    assert row["method"] == "half-power bandwidth"
    assert "resolution-limited" in row["note"]
    assert cmp.params["half_power"]["resolution_limited"] is True
    assert cmp.params["half_power"]["n_lines"] < 3
    assert "note" in cmp.to_pandas().columns


def test_constant_channel_is_refused_clearly():
    rec = sysid.Record(np.full(3000, 2.5), FS, ["y"])
    with pytest.raises(EstimationError, match=r"channel 'y' is constant \(2.5\): no oscillation"):
        log_decrement(rec, "y")


def test_plotted_log_amplitudes_come_from_the_result():
    r = log_decrement(dwell_record(1.5, 0.03), "strain")
    np.testing.assert_allclose(np.exp(r.peak_ln_amplitudes), np.abs(r.peak_amplitudes))
    lines = r.plot().artists
    np.testing.assert_array_equal(lines["ln_peaks"].get_ydata(), r.peak_ln_amplitudes)
    np.testing.assert_array_equal(lines["ln_unfiltered"].get_ydata(),
                                  r.unfiltered_peak_ln_amplitudes)


@pytest.mark.parametrize("seed", [0, 1, 4, 5])
def test_drift_is_not_taken_for_a_mode_below(seed):
    # a wandering offset (random walk, as laser and strain signals drift)
    # shows as low-frequency spectral peaks; the automatic high-pass edge put
    # towards them settles for ~3.5 s, longer than a zeta = 0.08 decay lasts:
    # every one of these seeds used to fail ("no decay above the noise floor")
    from sysid.estimate.decay import _decay_segment

    rec = dwell_record(1.5, 0.08, seed=seed)
    drift = 0.01 * np.cumsum(np.random.default_rng(100 + seed).standard_normal(rec.time.size))
    rec = sysid.Record(np.c_[rec["cmd"], rec["strain"] + drift / math.sqrt(FS)], FS,
                       rec.channels, kind="dwell")
    used: dict = {}
    with pytest.raises(EstimationError):
        _decay_segment(rec, "strain", used=used)          # with the automatic high-pass
    assert used["auto_highpass"]
    r = log_decrement(rec, "strain")
    assert r.band[0] is None
    assert abs(r.zeta / 0.08 - 1) < 0.05
    assert abs(r.freq_natural_hz / 1.5 - 1) < 0.01


def _dwell_in_turbulence(seed, z=0.03, f=1.5, *, rms=0.01, t_stop=5.0, decay=25.0):
    """Dwell-then-stop as in the wind tunnel at speed: the turbulence response
    of the mode (rms ``rms``, exact discretisation of its poles) goes on
    through the dwell and the free decay; white noise, an offset, the input
    channel marks the stop."""
    from scipy import signal

    rng = np.random.default_rng(seed)
    n = int((t_stop + decay) * FS)
    t = np.arange(n) / FS
    wn = 2 * math.pi * f
    wd = wn * math.sqrt(1 - z**2)
    tau = t - t_stop
    free = tau >= 0
    p = np.exp((-z * wn + 1j * wd) / FS)
    w = signal.lfilter([1.0], [1.0, -2 * p.real, abs(p) ** 2], rng.standard_normal(n + 3000))[3000:]
    y = np.where(free, np.exp(-z * wn * tau), 1.0) * np.cos(wd * tau) + 2.0
    y += rms * w / np.std(w) + 0.002 * rng.standard_normal(n)
    u = np.where(free, 0.0, np.sin(wd * tau)) + 1e-3 * rng.standard_normal(n)
    return sysid.Record(np.c_[u, y], FS, [sysid.Channel("cmd", "V", "input"),
                                          sysid.Channel("strain", "ue", "output")], kind="dwell")


@pytest.mark.parametrize("z, decay", [(0.03, 25.0), (0.05, 12.0)])
def test_zeta_std_matches_scatter_in_turbulence_over_draws(z, decay):
    """Review of issue 4: zeta_std was 1.5-2x optimistic under turbulence
    (claimed/actual 0.43 and 0.66 here, 0.47-0.57 on the demo's dwell runs),
    the one-mode fit absorbing part of the disturbance it measured. Now
    1.08 and 1.18 here; 0.86-1.13 on 100 draws of the demo's dwells at
    q_frac 0.2-0.8."""
    res = [log_decrement(_dwell_in_turbulence(s, z, decay=decay), "strain") for s in range(25)]
    zeta = np.array([r.zeta for r in res])
    ratio = np.mean([r.zeta_std for r in res]) / np.std(zeta, ddof=1)
    assert 0.7 < ratio < 1.5
    assert abs(zeta.mean() / z - 1) < 0.015
    assert all(r.params["stop_from"] == "input:cmd" for r in res)
    assert np.mean([r.params["disturbance_mode_rms"] for r in res]) == pytest.approx(0.01, rel=0.15)
    assert all(r.params["zeta_std_from"] == "disturbance propagation" for r in res)
