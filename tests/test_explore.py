"""Notebook exploration of raw logs (issue 20, item 6): time slices, a spectrogram of a
run, and a zoomable view of a long record that stays light (the explore extra)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import sysid
from sysid.errors import ParameterError
from sysid.estimate import spectrogram


def _rec(n=1000, fs=100.0, t0=0.0, channels=1):
    data = np.arange(n * channels, dtype=float).reshape(channels, n).T.copy()
    return sysid.Record(data, fs=fs, channels=[f"c{k}" for k in range(channels)], t0=t0,
                        id="run-1")


def test_between_keeps_the_samples_in_the_half_open_interval_on_the_records_clock():
    rec = _rec(t0=12.5)
    part = rec.between(14.0, 15.5)
    assert part.n_samples == 150 and part.t0 == pytest.approx(14.0)
    np.testing.assert_array_equal(part["c0"], np.arange(150, 300))
    np.testing.assert_allclose(part.time, rec.time[150:300])
    assert part.provenance.history[-1] == {"step": "between", "t0": 14.0, "t1": 15.5}
    # between sample times: the first sample at or after t0, none at t1
    odd = rec.between(14.004, 14.0301)
    np.testing.assert_array_equal(odd["c0"], [151, 152, 153])
    # clipped to the record at either end
    assert rec.between(-5, 13.0).n_samples == 50 and rec.between(22.0, 99).n_samples == 50


@pytest.mark.parametrize("t0, t1", [(3.0, 3.0), (4.0, 2.0), (float("nan"), 1.0),
                                    (100.0, 200.0)])
def test_between_refuses_an_empty_or_reversed_interval_naming_the_run(t0, t1):
    with pytest.raises(ParameterError, match="run-1"):
        _rec().between(t0, t1)


def test_spectrogram_follows_a_sweeps_ridge_and_keeps_its_power():
    fs, T = 200.0, 60.0
    t = np.arange(int(T * fs)) / fs
    f_inst = 1.0 + 19.0 * t / T
    x = 2.0 * np.sin(2 * np.pi * np.cumsum(f_inst) / fs)
    rec = sysid.Record(x[:, None], fs=fs, channels=[sysid.Channel("y", "deg", "output")],
                       t0=5.0)
    sg = spectrogram(rec, "y", nperseg=256)
    ridge = sg.freq[sg.psd.argmax(axis=0)]
    truth = 1.0 + 19.0 * (sg.time - 5.0) / T              # the record starts at t0 = 5 s
    assert np.max(np.abs(ridge - truth)) <= sg.params["df"]
    # each column is a one-sided density: it integrates to the mean square (A²/2 = 2)
    ms = sg.psd.sum(axis=0) * sg.params["df"]
    assert np.median(ms) == pytest.approx(2.0, rel=0.03)
    assert sg.to_pandas().shape == (sg.freq.size, sg.time.size)
    with pytest.raises(ParameterError, match="nperseg"):
        spectrogram(rec, "y", nperseg=4)


def test_spectrogram_plot_is_labelled_in_db_of_the_channels_unit():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rec = sysid.Record(np.random.default_rng(1).normal(size=(4000, 1)), fs=100.0,
                       channels=[sysid.Channel("strain", "ue", "output")])
    p = spectrogram(rec, "strain").plot()
    assert "ue²/Hz" in p.artists["colorbar"].ax.get_ylabel()
    assert p.axes[0].get_ylabel() == "frequency [Hz]"
    plt.close(p.figure)


def test_explore_a_ten_minute_sixteen_channel_record_stays_light_and_zooms_to_full_rate():
    import plotly_resampler  # noqa: F401 - the explore extra, in the test extra: no skip
    fs, n = 2000.0, 2000 * 600
    data = np.random.default_rng(0).standard_normal((n, 16))
    data[777_777, 3] = 50.0                                 # one spike in channel 3
    rec = sysid.Record(data, fs=fs, channels=[sysid.Channel(f"acc{k}", "g", "output")
                                              for k in range(16)], id="long")
    fig = rec.explore(shown=2000)
    payload = fig.to_json()
    assert len(payload) < 2_000_000                         # what the notebook gets first
    assert len(json.loads(payload)["data"]) == 16
    assert max(fig.data[3].y) == 50.0                      # min-max decimation keeps it
    # zoomed to one second, the view is redrawn from the full samples: 2000 of them
    t_spike = 777_777 / fs
    update = fig._construct_update_data({"xaxis4.range[0]": t_spike - 0.5,
                                         "xaxis4.range[1]": t_spike + 0.5})
    trace = next(u for u in update[1:] if u["index"] == 3)
    assert len(trace["y"]) >= 1990 and max(trace["y"]) == 50.0
    np.testing.assert_allclose(np.diff(np.asarray(trace["x"], dtype=float)), 1 / fs)


def test_explore_without_the_extra_says_how_to_install_it(monkeypatch):
    import builtins

    real = builtins.__import__

    def no_plotly(name, *a, **k):
        if name.startswith("plotly"):
            raise ImportError(name)
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_plotly)
    with pytest.raises(ImportError, match=r"sysid\[explore\]"):
        _rec().explore()
