"""The gust vane's B column with the rest of the model fixed (issue 22 item 4):
recovered within 2 % on simulated gust runs with unmeasured turbulence, and the
model with it reproduces a gust run not used for the fit."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import scipy.signal

import sysid
from sysid.fit.greybox import fit_input_column

B_GUST = np.array([0, 2.5, 0, -30.0, 0, 400.0])
FREE_ROWS = [1, 3, 5]


def _articles():
    path = Path(__file__).parent / "test_greybox.py"
    spec = importlib.util.spec_from_file_location("greybox_articles_column", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


ART = _articles()


def gust_run(true, seed, fs=200.0, duration=60.0, turbulence=0.15, noise=0.02):
    """Vane angle (Butterworth-filtered noise from rest) plus unmeasured turbulence
    entering through the same column; 2 % sensor noise on each output."""
    A, B, C, D = true
    rng = np.random.default_rng(seed)
    n = int(duration * fs)
    t = np.arange(n) / fs
    g = scipy.signal.lfilter(*scipy.signal.butter(2, 4.0, fs=fs), rng.standard_normal(n))
    g *= 3 * np.minimum(1.0, t)
    turb = turbulence * scipy.signal.lfilter(*scipy.signal.butter(1, 3.0, fs=fs),
                                             rng.standard_normal(n))
    sys = scipy.signal.StateSpace(A, B_GUST[:, None], C, np.zeros((2, 1)))
    _, y, _ = scipy.signal.lsim(sys, g + turb * np.minimum(1.0, t), t)
    y = y + noise * y.std(axis=0) * rng.standard_normal(y.shape)
    return sysid.Record(np.c_[g, y], fs, ["gust_vane"] + ART.OUTPUTS, kind="gust",
                        id=f"gust-{seed}")


@pytest.fixture(scope="module")
def fitted():
    true, _ = ART.make_article(4)
    runs = [gust_run(true, 11), gust_run(true, 12)]
    return true, fit_input_column(ART.model_of(true), runs, "gust_vane")


def test_column_recovered_within_two_percent(fitted):
    _, res = fitted
    np.testing.assert_allclose(res.column[FREE_ROWS], B_GUST[FREE_ROWS], rtol=0.02)
    s = res.summary()
    assert s["column"]["eta2_dot"] == pytest.approx(400.0, rel=0.02)
    assert s["column"]["theta"] == 0.0 and s["column_std"]["theta"] is None
    assert all(s["column_std"][st] > 0 for st in ("q", "eta1_dot", "eta2_dot"))
    # the std covers the error (2-sided, generous: one draw)
    z = np.abs(res.column[FREE_ROWS] - B_GUST[FREE_ROWS]) / res.std[FREE_ROWS]
    assert np.all(z < 3.5), z
    assert s["warnings"] == [] and s["notes"]


def test_time_fit_on_a_run_not_used_for_fitting(fitted):
    true, res = fitted
    assert min(res.fit_percent.values()) > 90
    held_out = res.validate([gust_run(true, 13)])
    assert set(held_out) == {"pitch/gust_vane", "strain/gust_vane"}
    assert min(held_out.values()) > 90, held_out
    # a wrong column (the vane 30 % less effective) fits the held-out run worse
    wrong = res.model.replace(B=np.c_[res.model.B[:, :-1], 0.7 * res.model.B[:, -1]])
    worse = type(res)(**{**res.__dict__, "model": wrong}).validate([gust_run(true, 13)])
    assert worse["strain/gust_vane"] < held_out["strain/gust_vane"] - 3


def test_vane_to_strain_frf_compared_with_the_measurement(fitted):
    _, res = fitted
    s = res.summary()
    assert set(s["fit_percent_frf"]) == {"pitch/gust_vane", "strain/gust_vane"}
    assert s["fit_percent_frf"]["strain/gust_vane"] > 70
    assert len(res.frf_measured) == len(res.frf_fitted) == 2
