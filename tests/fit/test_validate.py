"""Time-domain validation against analytic responses: simulation (FOH/ZOH,
delay, initial state), time fit, step metrics, model comparison."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal as sig

import sysid
from sysid.errors import DataError, ParameterError
from sysid.fit.tfest import tfest
from sysid.fit.validate import (
    ModelComparison, compare_models, simulate, step_metrics, time_fit, validate_model,
)

FS = 500.0
DEMO = ([1394.0], [1.0, 62.2, 1461.0])
CHANNELS = [sysid.Channel("cmd", "deg", "input"), sysid.Channel("pos", "deg", "output")]


def record(u, y, kind="sweep", id="run"):
    return sysid.Record(np.c_[u, y], FS, CHANNELS, kind=kind, id=id)


def fine_response(num, den, u_fine, up):
    """Exact response on a grid ``up`` times finer (FOH), sampled back."""
    dn, dd, _ = sig.cont2discrete((num, den), 1 / (FS * up), method="foh")
    return sig.lfilter(np.ravel(dn), dd, u_fine)[::up]


def sweep_run(num, den, rng, T=60.0, tail=2.0, up=4, noise=0.05):
    fu = FS * up
    t = np.arange(int(round(fu * (T + tail)))) / fu
    fade = np.clip(np.minimum(t, T - t) / 0.5, 0, 1) ** 2 * (t < T)
    u = 15.0 * sig.chirp(t, 0.1, T, 10.0, method="logarithmic") * fade
    y = fine_response(num, den, u, up)
    q = 90 / 4096
    ym = np.round((y + noise * rng.standard_normal(y.size)) / q) * q
    return record(np.round(u[::up] / q) * q, ym, id="sweep")


def step_run(num, den, rng, amp=10.0, t_step=1.0, T=3.0, up=20, noise=0.05):
    """A 10 deg command step at t = 1 s; the servo simulated on a fine grid."""
    fu = FS * up
    t = np.arange(int(round(fu * T))) / fu
    u = amp * (t >= t_step)
    y = fine_response(num, den, u, up)
    ym = y + noise * rng.standard_normal(y.size)
    return record(u[::up], ym, kind="step", id="step")


# --------------------------------------------------------------------------
# simulate
# --------------------------------------------------------------------------
def test_simulate_foh_matches_analytic_first_order_sine_response():
    tau, w, A = 0.05, 2 * np.pi * 3.0, 2.0
    t = np.arange(4000) / FS
    u = A * np.sin(w * t)
    y_true = A / (1 + (w * tau) ** 2) * (np.sin(w * t) - w * tau * np.cos(w * t)
                                         + w * tau * np.exp(-t / tau))
    y = simulate(([1.0], [tau, 1.0]), record(u, u), "cmd")
    # exact for a piecewise-linear input; the sine departs from its chords by (wT)^2/8
    assert np.max(np.abs(y - y_true)) < (w / FS) ** 2 / 8 * A


def test_simulate_foh_delay_matches_delayed_analytic_response():
    tau, w, A, delay = 0.05, 2 * np.pi * 2.0, 1.0, 0.0073
    t = np.arange(5000) / FS
    u = A * np.sin(w * t)
    td = np.clip(t - delay, 0, None)
    y_true = A / (1 + (w * tau) ** 2) * (np.sin(w * td) - w * tau * np.cos(w * td)
                                         + w * tau * np.exp(-td / tau)) * (t >= delay)
    y = simulate(([1.0], [tau, 1.0], delay), record(u, u), "cmd")
    # chords of the sine, once for the samples and once for the delayed samples
    assert np.max(np.abs(y - y_true)) < 2 * (w / FS) ** 2 / 8 * A


@pytest.mark.parametrize("num,den", [DEMO, ([0.5, 30.0, 1400.0], [1.0, 60.0, 1500.0])])
def test_simulate_zoh_fractional_delay_is_exact_for_held_input(num, den):
    rng = np.random.default_rng(0)
    u = np.repeat(rng.standard_normal(100), 10)          # a held, stepped command
    up, d_fine = 100, 237                               # delay 2.37 samples
    y = simulate((num, den, d_fine / (FS * up)), record(u, u), "cmd", method="zoh",
                 initial="zero")
    u_fine = np.r_[np.zeros(d_fine), np.repeat(u, up)][: u.size * up]
    dn, dd, _ = sig.cont2discrete((num, den), 1 / (FS * up), method="zoh")
    y_ref = sig.lfilter(np.ravel(dn), dd, u_fine)[::up]
    np.testing.assert_allclose(y, y_ref, atol=1e-9 * np.max(np.abs(y_ref)))


def test_simulate_steady_initial_state_and_estimate_input():
    u = np.full(1000, 2.0)
    y = simulate(DEMO, record(u, u), "cmd")
    np.testing.assert_allclose(y, 2.0 * 1394 / 1461, rtol=1e-12)
    f = np.linspace(0.1, 10, 300)
    s = 2j * np.pi * f
    est = tfest(sysid.FRF(f, 1394 / (s**2 + 62.2 * s + 1461), ["cmd"], ["pos"]), 2, 0)
    np.testing.assert_allclose(simulate(est, record(u, u)), y, rtol=1e-9)


def test_simulate_bad_model_and_input():
    u = np.ones(100)
    with pytest.raises(ParameterError, match="improper model"):
        simulate(([1.0, 2.0, 3.0], [1.0, 1.0]), record(u, u), "cmd")
    with pytest.raises(ParameterError, match="invalid method 'tustin'"):
        simulate(DEMO, record(u, u), "cmd", method="tustin")
    bad = u.copy()
    bad[17] = np.nan
    rec = sysid.Record(np.c_[bad, u], FS, CHANNELS, id="r")
    with pytest.raises(DataError, match="input channel 'cmd' has a non-finite sample at row 17"):
        simulate(DEMO, rec, "cmd")


# --------------------------------------------------------------------------
# time fit
# --------------------------------------------------------------------------
def test_time_fit_of_true_model_equals_noise_limited_value():
    rng = np.random.default_rng(1)
    rec = sweep_run(*DEMO, rng)
    tf = time_fit(DEMO, rec, "cmd", "pos")
    y = rec["pos"]
    y_clean = fine_response(*DEMO, np.interp(np.arange(y.size * 4) / (4 * FS), rec.time,
                                             rec["cmd"]), 4)
    expected = 100 * (1 - np.linalg.norm(y - y_clean) / np.linalg.norm(y - y.mean()))
    assert tf.fit_percent == pytest.approx(expected, abs=0.05)
    assert tf.fit_percent > 99.0
    assert tf.residual_rms == pytest.approx(0.05, rel=0.1)     # the potentiometer noise
    wrong = time_fit(([1394.0], [1.0, 40.0, 1461.0]), rec, "cmd", "pos")
    assert wrong.fit_percent < tf.fit_percent - 5


# --------------------------------------------------------------------------
# step metrics
# --------------------------------------------------------------------------
@pytest.mark.parametrize("zeta", [0.3, 0.5, 0.7])
def test_model_step_overshoot_matches_second_order_formula(zeta):
    wn = 10.0
    m = step_metrics(([wn**2], [1.0, 2 * zeta * wn, wn**2]))
    expected = 100 * np.exp(-np.pi * zeta / np.sqrt(1 - zeta**2))
    assert m.overshoot_percent == pytest.approx(expected, rel=1e-4)


def test_model_step_rise_and_settling_first_order():
    tau = 0.2
    m = step_metrics(([1.0], [tau, 1.0]))
    assert m.overshoot_percent == 0.0
    assert m.rise_time_s == pytest.approx(tau * np.log(9), rel=1e-4)
    assert m.settling_time_s == pytest.approx(tau * np.log(50), rel=1e-4)
    delayed = step_metrics(([1.0], [tau, 1.0], 0.05))
    assert delayed.settling_time_s == pytest.approx(tau * np.log(50) + 0.05, rel=1e-4)
    assert delayed.rise_time_s == pytest.approx(tau * np.log(9), rel=1e-4)


def test_measured_step_metrics_match_the_true_servo():
    rng = np.random.default_rng(2)
    rec = step_run(*DEMO, rng)
    meas = step_metrics(rec, "cmd", "pos")
    truth = step_metrics(DEMO)
    assert meas.step_time_s == pytest.approx(1.0, abs=1 / FS)
    assert meas.final == pytest.approx(10 * 1394 / 1461, rel=2e-3)
    assert meas.overshoot_percent == pytest.approx(truth.overshoot_percent, abs=0.4)
    assert meas.rise_time_s == pytest.approx(truth.rise_time_s, rel=0.03)
    assert meas.settling_time_s == pytest.approx(truth.settling_time_s, rel=0.1)
    # the model on the same measured input sees the same step
    mod = step_metrics(rec, "cmd", "pos", model=DEMO)
    assert mod.rise_time_s == pytest.approx(meas.rise_time_s, rel=0.03)
    assert mod.overshoot_percent == pytest.approx(meas.overshoot_percent, abs=0.4)


@pytest.mark.parametrize("t_step", [0.005, 0.01, 0.06, 0.1, 0.14, 1.5])
def test_step_found_wherever_it_is(t_step):
    """A step in the first 5 % of the run (0.15 s of 3 s) took the baseline
    window with it and was not found; it is found wherever it is, with the
    same figures as a step at 1 s."""
    rng = np.random.default_rng(7)
    rec = step_run(*DEMO, rng, t_step=t_step, T=3.0 + t_step)
    meas = step_metrics(rec, "cmd", "pos")
    truth = step_metrics(DEMO)
    assert meas.step_time_s == pytest.approx(t_step, abs=1 / FS)
    assert meas.final == pytest.approx(10 * 1394 / 1461, rel=3e-3)
    assert meas.rise_time_s == pytest.approx(truth.rise_time_s, rel=0.05)
    assert meas.overshoot_percent == pytest.approx(truth.overshoot_percent, abs=0.6)


def test_step_metrics_without_a_step_is_refused():
    rng = np.random.default_rng(3)
    u = 0.01 * rng.standard_normal(1000)
    rec = sysid.Record(np.c_[u, u], FS, CHANNELS, id="quiet")
    with pytest.raises(DataError, match="quiet .cmd -> pos.: no step found in the input"):
        step_metrics(rec, "cmd", "pos")


def test_validate_model_on_step_run():
    rng = np.random.default_rng(4)
    val = validate_model(DEMO, step_run(*DEMO, rng), "cmd", "pos")
    d = val.summary()
    assert d["time_fit_percent"] > 98
    assert set(d["step"]) == {"measured", "model"}
    assert d["step"]["model"]["overshoot_percent"] == pytest.approx(
        d["step"]["measured"]["overshoot_percent"], abs=0.4)


# --------------------------------------------------------------------------
# model comparison
# --------------------------------------------------------------------------
CANDIDATES = [{"name": "with zero", "poles": 2, "zeros": 1},
              {"name": "no zero", "poles": 2, "zeros": 0}]


def test_compare_models_prefers_no_zero_for_the_demo_servo():
    rng = np.random.default_rng(5)
    sweep, step = sweep_run(*DEMO, rng), step_run(*DEMO, rng)
    cmp_ = compare_models(sweep, CANDIDATES, input="cmd", output="pos", validation=step,
                          fmin=0.5, fmax=8.0)
    assert isinstance(cmp_, ModelComparison)
    assert cmp_.preferred == "no zero"
    assert "rule: prefer the simpler model" in cmp_.reason and "validation run" in cmp_.reason
    est = cmp_.estimate("no zero")
    np.testing.assert_allclose(np.r_[est.num, est.den[1:]], [1394, 62.2, 1461], rtol=3e-3)
    df = cmp_.to_pandas()
    assert list(df["name"]) == ["with zero", "no zero", "measured (validation run)"]
    for col in ("frf_fit_percent", "sweep_time_fit_percent", "validation_time_fit_percent",
                "overshoot_percent", "rise_time_s", "settling_time_s"):
        assert np.all(np.isfinite(df[col].iloc[:2].astype(float))), col
    assert np.all(df["validation_time_fit_percent"].iloc[:2] > 98)
    d = cmp_.summary()
    assert d["preferred"] == "no zero" and len(d["models"]) == 2


def test_compare_models_prefers_the_zero_when_the_servo_has_one():
    wn, zeta, b0 = 2 * np.pi * 7.5, 0.85, 20.0
    num, den = [wn**2 / b0, wn**2], [1.0, 2 * zeta * wn, wn**2]
    rng = np.random.default_rng(6)
    sweep, step = sweep_run(num, den, rng), step_run(num, den, rng)
    cmp_ = compare_models(sweep, CANDIDATES, validation=step, fmin=0.5, fmax=8.0)
    assert cmp_.preferred == "with zero"
    fits = cmp_.to_pandas().set_index("name")["validation_time_fit_percent"]
    assert fits["with zero"] > fits["no zero"] + 1.0


def test_compare_models_without_validation_uses_the_frf_aicc():
    # the rule without a validation run was the sweep's time fit (issue 17 item 5: it
    # cannot tell a second mode in a narrow band); it is the FRF's AICc now
    rng = np.random.default_rng(10)
    sweep = sweep_run(*DEMO, rng, T=30.0)
    cmp_ = compare_models(sweep, CANDIDATES, fmin=0.5, fmax=8.0)
    assert cmp_.preferred == "no zero" and "lowest AICc" in cmp_.reason
    assert cmp_.summary()["preferred_by"] == "FRF AICc"
    aic = {c["name"]: c["estimate"].aicc for c in cmp_.candidates}
    assert aic["no zero"] <= aic["with zero"] + 2.0
    assert cmp_.measured_step is None
    df = cmp_.to_pandas()
    assert list(df["name"]) == ["with zero", "no zero"]
    assert df["validation_time_fit_percent"].isna().all()
    assert np.all(df["sweep_time_fit_percent"] > 98)


def test_compare_models_bad_candidates():
    rng = np.random.default_rng(7)
    sweep = sweep_run(*DEMO, rng, T=10.0)
    with pytest.raises(ParameterError, match="at least one candidate"):
        compare_models(sweep, [])
    with pytest.raises(ParameterError, match="candidate 0: expected keys name, poles, zeros"):
        compare_models(sweep, [{"name": "x", "poles": 2}])
    with pytest.raises(ParameterError, match="more zeros"):
        compare_models(sweep, [{"name": "x", "poles": 1, "zeros": 2}])


def test_plots_return_their_artists():
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(8)
    sweep, step = sweep_run(*DEMO, rng, T=20.0), step_run(*DEMO, rng)
    cmp_ = compare_models(sweep, CANDIDATES, validation=step, fmin=0.5, fmax=8.0)
    out = cmp_.plot()
    assert set(out.artists["lines"]) == {"with zero", "no zero"} and len(out.axes) == 3
    plt.close(out.figure)
    tf = time_fit(DEMO, step, "cmd", "pos")
    out = tf.plot()
    np.testing.assert_array_equal(out.artists["residual"].get_ydata(), tf.residual)
    plt.close(out.figure)
    df = tf.to_pandas()
    assert list(df.columns) == ["measured", "simulated", "residual"]


def test_step_metrics_use_the_first_step_only():
    rng = np.random.default_rng(9)
    up = 20
    t = np.arange(int(FS * up * 4.0)) / (FS * up)
    u = 10.0 * ((t >= 1.0) & (t < 2.5)) - 5.0 * (t >= 2.5)
    y = fine_response(*DEMO, u, up) + 0.02 * rng.standard_normal(u[::up].size)
    rec = record(u[::up], y, kind="step")
    m = step_metrics(rec, "cmd", "pos")
    truth = step_metrics(DEMO)
    assert m.step_time_s == pytest.approx(1.0, abs=1 / FS)
    assert m.params["window_s"][1] == pytest.approx(2.5, abs=2 / FS)
    assert m.final == pytest.approx(10 * 1394 / 1461, rel=2e-3)
    assert m.rise_time_s == pytest.approx(truth.rise_time_s, rel=0.03)
    assert m.overshoot_percent == pytest.approx(truth.overshoot_percent, abs=0.3)


# --------------------------------------------------------------------------
# the demo campaign's servo bench (simulated with a 12 ms transport delay)
# --------------------------------------------------------------------------
def test_demo_campaign_servo_comparison(tmp_path):
    from sysid.demo import BENCH_SERVO, write_demo

    folder = write_demo(tmp_path)
    sweep = sysid.read(folder / "raw" / "servo_sweep.csv", kind="sweep")
    step = sysid.read(folder / "raw" / "servo_step.csv", fs=sweep.fs, kind="step")
    cmp_ = compare_models(sweep, CANDIDATES, input="cmd", output="pos", validation=step,
                          fmin=0.5, fmax=8.0, delay="auto")
    assert cmp_.preferred == "no zero"
    assert "with zero: num[0] not significant" in cmp_.reason
    est = cmp_.estimate()
    truth = np.r_[BENCH_SERVO.num, BENCH_SERVO.den[1:]]
    np.testing.assert_allclose(np.r_[est.num, est.den[1:]], truth, rtol=3e-3)   # meas. 0.03 %
    assert est.delay == pytest.approx(BENCH_SERVO.delay_s, abs=5e-4)
    df = cmp_.to_pandas()
    assert list(df["name"]) == ["with zero", "no zero", "measured (validation run)"]
    assert np.all(df["validation_time_fit_percent"].iloc[:2] > 98)
    true_step = step_metrics((list(BENCH_SERVO.num), list(BENCH_SERVO.den), BENCH_SERVO.delay_s))
    assert df["overshoot_percent"].iloc[2] == pytest.approx(true_step.overshoot_percent, abs=0.4)
    assert df["rise_time_s"].iloc[2] == pytest.approx(true_step.rise_time_s, rel=0.03)
    # the same comparison from the command line (sysid tfest --compare)
    import json

    from click.testing import CliRunner

    from sysid.cli import cli

    res = CliRunner().invoke(cli, [
        "tfest", str(folder / "raw" / "servo_sweep.csv"), "--input", "cmd", "--output", "pos",
        "--poles", "2", "--zeros", "0", "--compare", "with zero=2/1", "--fmin", "0.5",
        "--fmax", "8", "--delay", "auto", "--validate", str(folder / "raw" / "servo_step.csv"),
        "--fs", str(sweep.fs), "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    np.testing.assert_allclose(d["num"] + d["den"][1:], truth, rtol=3e-3)
    assert d["delay_s"] == pytest.approx(BENCH_SERVO.delay_s, abs=5e-4)
    c = d["comparison"]
    assert c["preferred"] == "2p0z" and "with zero: num[0] not significant" in c["reason"]
    assert [r["name"] for r in c["table"]] == ["2p0z", "with zero", "measured (validation run)"]
    assert all(r["validation_time_fit_percent"] > 98 for r in c["table"][:2])
