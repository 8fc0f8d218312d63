"""Every result object has the same four members: ``summary()`` (JSON-ready),
``to_pandas()``, ``plot(ax=None)`` returning a :class:`sysid.plot.Plot`, and
``_repr_html_()`` (escaped). Each is built here from small simulated data."""

from __future__ import annotations

import json
import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from scipy import signal  # noqa: E402

import sysid  # noqa: E402
from sysid.core import json_default, power_unit, ratio_unit  # noqa: E402
from sysid.estimate import (compare_damping, correlate, frf, hammer_test, log_decrement,  # noqa: E402
                            lscf, peaks_across, psd, psd_peaks, trend, welch_test)
from sysid.fit import (StateSpaceModel, compare_models, fit_greybox, fit_input_column,  # noqa: E402
                       tfest, validate_model)
from sysid.fit.validate import step_metrics, time_fit  # noqa: E402
from sysid.plot import Plot  # noqa: E402

FS = 200.0
FN, ZETA = 5.0, 0.05           # the plant: a second-order low-pass, displacement per force
WN = 2 * math.pi * FN
NUM, DEN = [WN**2], [1.0, 2 * ZETA * WN, WN**2]
ODD = "$\\foo$"                 # a channel name matplotlib mathtext cannot parse


def _respond(u, num=NUM, den=DEN, fs=FS):
    b, a, _ = signal.cont2discrete((num, den), 1 / fs, method="foh")
    return signal.lfilter(np.ravel(b), np.ravel(a), u)


def _random_run(seed, n=12000):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    y = _respond(u) + 0.01 * rng.standard_normal(n)
    acc = np.gradient(np.gradient(y, 1 / FS), 1 / FS)
    chans = [sysid.Channel("u", "N", "input"), sysid.Channel("y", "m", "output"),
             sysid.Channel(ODD, "m/s^2", "response")]
    return sysid.Record(np.c_[u, y, acc], FS, chans, kind="random", id=f"run-{seed}",
                        tags={"q_frac": 0.1 * seed})


def _sweep_run(duration=60.0):
    t = np.arange(int(duration * FS)) / FS
    u = signal.chirp(t, 0.5, duration, 20.0, method="logarithmic")
    y = _respond(u) + 1e-3 * np.random.default_rng(4).standard_normal(t.size)
    return sysid.Record(np.c_[u, y], FS, [sysid.Channel("u", "N", "input"),
                                          sysid.Channel("y", "m", "output")],
                        kind="sweep", id="sweep")


def _step_run():
    t = np.arange(int(4 * FS)) / FS
    u = (t >= 1.0).astype(float)
    y = _respond(u) + 1e-4 * np.random.default_rng(3).standard_normal(t.size)
    return sysid.Record(np.c_[u, y], FS, [sysid.Channel("u", "N", "input"),
                                          sysid.Channel("y", "m", "output")],
                        kind="step", id="step")


def _dwell_run(f1=1.5, z1=0.03, t_stop=10.0, t_total=40.0):
    rng = np.random.default_rng(1)
    t = np.arange(int(t_total * FS)) / FS
    tau = t - t_stop
    wd = 2 * math.pi * f1 * math.sqrt(1 - z1**2)
    free = tau >= 0
    y = np.where(free, np.exp(-z1 * 2 * math.pi * f1 * tau), 1.0) * np.cos(wd * tau)
    y += 0.003 * rng.standard_normal(t.size)
    u = np.where(free, 0.0, np.sin(wd * tau))
    return sysid.Record(np.c_[u, y], FS, [sysid.Channel("cmd", "V", "input"),
                                          sysid.Channel("strain", "ue", "output")],
                        kind="dwell", id="dwell", tags={"q_frac": 0.5})


def _impact_run(fs=2048.0, hits=(0.5, 2.5, 4.5, 6.5), duration=8.5):
    t = np.arange(int(duration * fs)) / fs
    f = np.zeros_like(t)
    width = 2e-3
    for t0 in hits:
        m = (t >= t0) & (t <= t0 + width)
        f[m] = 100 * np.sin(np.pi * (t[m] - t0) / width)
    y = np.zeros_like(t)
    for fn, z, a in ((40.0, 0.02, 1.0), (95.0, 0.02, -0.6)):
        w = 2 * np.pi * fn
        y += _respond(f, [a, 0, 0], [1, 2 * z * w, w**2], fs)
    y += 1e-4 * np.random.default_rng(2).standard_normal(t.size)
    return sysid.Record(np.c_[f, y], fs, [sysid.Channel("F", "N", "force"),
                                          sysid.Channel("a1", "m/s^2", "response")],
                        kind="impact", id="impact")


def _ss(wn=WN, zeta=ZETA, gain=WN**2):
    return StateSpaceModel(["x", "v"], ["u"], ["y"],
                           np.array([[0.0, 1.0], [-wn**2, -2 * zeta * wn]]),
                           np.array([[0.0], [gain]]), np.array([[1.0, 0.0]]), np.zeros((1, 1)))


@pytest.fixture(scope="module")
def results():
    rec = _random_run(1)
    h = frf(rec, "u", ["y", ODD], nperseg=1024)
    sp = psd(rec, nperseg=1024)
    est = tfest(frf(rec, "u", "y", nperseg=1024), 2, 0, fmin=0.5, fmax=20.0)
    decay = log_decrement(_dwell_run(), "strain")
    f = np.linspace(0.5, 3.0, 2001)
    w = 2 * np.pi * f
    mode = sysid.FRF(f, 1.0 / ((2 * np.pi * 1.5) ** 2 - w**2 + 2j * 0.03 * 2 * np.pi * 1.5 * w),
                     ["cmd"], ["strain"], input_units=["V"], output_units=["ue"])
    hammer = hammer_test(_impact_run(), "F", "a1")
    comparison = compare_models(rec, [{"name": "2p0z", "poles": 2, "zeros": 0},
                                      {"name": "2p1z", "poles": 2, "zeros": 1}],
                                input="u", output="y", validation=_step_run(),
                                fmin=0.5, fmax=20.0)
    prior = _ss(wn=WN * 1.1, zeta=ZETA * 1.5, gain=WN**2 * 1.2)
    rng = np.random.default_rng(7)
    g = signal.lfilter(*signal.butter(2, 8.0, fs=FS), rng.standard_normal(8000))
    yg = _respond(g, [0.5 * WN**2], DEN) + 1e-3 * rng.standard_normal(g.size)
    gust = sysid.Record(np.c_[g, yg], FS, ["g", sysid.Channel("y", "m", "output")],
                        kind="gust", id="gust")
    modal_f = np.arange(1.0, 30.0, 0.05)
    s = 2j * np.pi * modal_f
    H = sum(1.0 / (s**2 + 2 * z * (2 * np.pi * fn) * s + (2 * np.pi * fn) ** 2)
            for fn, z in ((8.0, 0.02), (17.0, 0.03)))
    modal_frf = sysid.FRF(modal_f, H, ["u"], ["y"], input_units=["N"], output_units=["m"])
    tf = time_fit(est, rec, "u", "y")
    return {
        "Record": rec,
        "FRF": h,
        "Spectrum": sp,
        "PeakResult": psd_peaks(rec, "y", count=1, nperseg=1024),
        "PeakStats": peaks_across([rec, _random_run(2)], "y", count=1, nperseg=1024),
        "DecayResult": decay,
        "DampingComparison": compare_damping(decay, mode),
        "HammerResult": hammer,
        "Hit": hammer.hits[0],
        "ModalResult": lscf(modal_frf, 2.0, 28.0, max_order=20, frf_type="receptance"),
        "TrendResult": trend(pd.DataFrame({"q_frac": [0.1, 0.2, 0.3, 0.4],
                                           "zeta": [0.02, 0.024, 0.029, 0.031],
                                           "zeta_std": [0.001] * 4}), "q_frac"),
        "WelchResult": welch_test([0.020, 0.021, 0.019], [0.030, 0.029, 0.031]),
        "CorrelationResult": correlate({"bending": 5.21}, {"bending": 5.4}),
        "TFEstimate": est,
        "TimeFit": tf,
        "Validation": validate_model(est, _step_run(), "u", "y"),
        "ModelComparison": comparison,
        "StepMetrics": step_metrics(_step_run(), "u", "y"),
        "GreyboxResult": fit_greybox(prior, [_sweep_run()], fmin=0.5, fmax=20.0),
        "InputColumnResult": fit_input_column(_ss(), [gust], "g"),
    }


NAMES = ["Record", "FRF", "Spectrum", "PeakResult", "PeakStats", "DecayResult",
         "DampingComparison", "HammerResult", "Hit", "ModalResult", "TrendResult",
         "WelchResult", "CorrelationResult", "TFEstimate", "TimeFit", "Validation",
         "ModelComparison", "StepMetrics", "GreyboxResult", "InputColumnResult"]


@pytest.mark.parametrize("name", NAMES)
def test_protocol(results, name):
    res = results[name]
    assert type(res).__name__ == name
    s = res.summary()
    assert isinstance(s, dict) and s
    json.loads(json.dumps(s, default=json_default))
    assert not hasattr(res, "to_dict")
    table = res.to_pandas()
    assert isinstance(table, (pd.DataFrame, pd.Series)) and len(table) > 0
    drawn = res.plot()
    try:
        assert type(drawn) is Plot
        assert isinstance(drawn.figure, matplotlib.figure.Figure)
        assert isinstance(drawn.axes, tuple) and drawn.axes
        assert all(isinstance(a, matplotlib.axes.Axes) for a in drawn.axes)
        assert isinstance(drawn.artists, dict)
        drawn.figure.canvas.draw()          # labels from names must survive mathtext
    finally:
        plt.close("all")
    fig, ax = plt.subplots()
    try:
        if name not in ("Record", "FRF", "HammerResult", "DecayResult", "TFEstimate", "TimeFit",
                        "Validation", "ModelComparison", "GreyboxResult", "InputColumnResult",
                        "ModalResult"):
            assert res.plot(ax=ax).axes[0] is ax     # single-axes plots draw where told
    finally:
        plt.close("all")
    page = res._repr_html_()
    assert page.startswith("<") and "<table>" in page


def test_repr_html_escapes_names():
    rec = _random_run(1).replace(id="<b>run</b>")
    assert "<b>run</b>" not in rec._repr_html_() and "&lt;b&gt;run" in rec._repr_html_()
    pk = psd_peaks(_random_run(1), "y", count=1, nperseg=1024)
    pk.channel = "<i>y</i>"
    assert "<i>" not in pk._repr_html_() and "&lt;i&gt;y" in pk._repr_html_()


def test_units_on_axis_labels(results):
    assert power_unit("m/s^2") == "(m/s^2)^2/Hz" and power_unit("N") == "N^2/Hz"
    assert power_unit("") == "1/Hz" and ratio_unit("m/s^2", "N") == "(m/s^2)/N"
    sp = results["Spectrum"]
    assert sp.summary()["units"] == {"u": "N^2/Hz", "y": "m^2/Hz", ODD: "(m/s^2)^2/Hz"}
    try:
        drawn = psd(results["Record"], [ODD], nperseg=512).plot()
        assert drawn.axes[0].get_ylabel() == "PSD [(m/s^2)^2/Hz]"
        drawn.figure.canvas.draw()
        drawn = results["FRF"].plot(outputs="y", magnitude="log")
        assert drawn.axes[0].get_ylabel() == "|H| [m/N]"
        drawn = results["FRF"].plot(outputs=ODD)
        assert drawn.axes[0].get_ylabel() == "|H| [dB re 1 (m/s^2)/N]"
        assert drawn.artists["lines"][(ODD, "u")][0].get_label() == "u \u2192 \\$\\foo\\$"
        drawn.figure.canvas.draw()
        drawn = results["Record"].plot(channels=[ODD])
        assert drawn.axes[0].get_ylabel() == "\\$\\foo\\$\n[m/s^2]"
        drawn.figure.canvas.draw()
    finally:
        plt.close("all")


def test_hammer_table_is_the_modes_by_default(results):
    res = results["HammerResult"]
    assert list(res.to_pandas().index) == list(range(res.modes.n_modes))
    assert res.to_pandas("hits").index.name == "hit"


def test_frf_and_spectrum_files_are_written_by_io(results, tmp_path):
    from sysid.io import results as io_results

    h, sp = results["FRF"], results["Spectrum"]
    sysid.io.write(h, tmp_path / "h.parquet")
    back = sysid.io.read_frf(tmp_path / "h.parquet")
    np.testing.assert_array_equal(back.data, h.data)
    io_results.write_frf(h, tmp_path / "h.csv")
    assert pd.read_csv(tmp_path / "h.csv").shape[0] == h.data.size
    sysid.io.write(sp, tmp_path / "p.csv")
    np.testing.assert_allclose(pd.read_csv(tmp_path / "p.csv")["y"], sp.of("y"), rtol=1e-12)
    with pytest.raises(sysid.SysidError, match="invalid spectrum file extension '.txt'"):
        sysid.io.write(sp, tmp_path / "p.txt")
