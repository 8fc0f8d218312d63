"""The servo step (issue 17 item 8): a validation run that does not start at rest and an
output with an offset; the validation estimates the initial state and the offset as an
output-error fit would. And the self-check FRF fit vs validation time fit."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal as sig

import sysid
from sysid.fit.identify import identify_tf
from sysid.fit.validate import time_fit, validate_model

FS, UP = 500.0, 20
NUM, DEN = [1394.0], [1.0, 62.2, 1461.0]
CHANNELS = [sysid.Channel("cmd", "deg", "input"), sysid.Channel("pos", "deg", "output")]


def response(num, den, u_fine):
    dn, dd, _ = sig.cont2discrete((num, den), 1 / (FS * UP), method="foh")
    return sig.lfilter(np.ravel(dn), np.ravel(dd), u_fine)


def sweep(rng, T=40.0):
    t = np.arange(int(FS * UP * T)) / (FS * UP)
    fade = np.clip(np.minimum(t, T - t) / 0.5, 0, 1) ** 2
    u = 15.0 * sig.chirp(t, 0.1, T, 10.0, method="logarithmic") * fade
    y = response(NUM, DEN, u)[::UP] + 0.05 * rng.standard_normal(t[::UP].size)
    return sysid.Record(np.c_[u[::UP], y], FS, CHANNELS, kind="sweep", id="sweep")


def late_step(rng, num=NUM, den=DEN, offset=0.8, lead=0.04, T=2.0):
    """A 10 deg step at 0.5 s, logged from ``lead`` s after a previous 5 deg command
    (the servo is still moving when the log starts), the position sensor reads
    ``offset`` deg high."""
    t = np.arange(int(FS * UP * (T + lead))) / (FS * UP)
    u = 5.0 * (t >= 0.0) + 10.0 * (t >= lead + 0.5)
    y = response(num, den, u) + offset
    keep = t >= lead
    y, u = y[keep][::UP], u[keep][::UP]
    y = y + 0.03 * rng.standard_normal(y.size)
    return sysid.Record(np.c_[u, y], FS, CHANNELS, kind="step", id="step")


def test_validation_estimates_the_start_and_the_offset():
    rng = np.random.default_rng(11)
    ident = identify_tf(sweep(rng), input="cmd", output="pos", poles=2, zeros=0,
                        validation=late_step(rng), fmin=0.5, fmax=8.0)
    val = ident.validation
    assert val.time_fit.params["initial"] == "estimate"
    assert val.time_fit.params["offset"] == pytest.approx(0.8, abs=0.03)
    assert val.time_fit.fit_percent > 98.0
    s = ident.summary()
    assert s["validation"]["time_fit_percent"] == pytest.approx(val.time_fit.fit_percent)
    assert any("initial state and output offset estimated" in n for n in s["notes"])
    assert s["warnings"] == []
    check = [c for c in s["checks"] if c["check"] == "tfest FRF fit vs validation time fit"]
    assert len(check) == 1 and check[0]["agrees"]
    # what the old validation (a steady start, no offset) made of the same model and run
    old = time_fit(ident.estimate, val.time_fit and late_step(np.random.default_rng(12)),
                   "cmd", "pos", initial="steady")
    assert old.fit_percent < val.time_fit.fit_percent - 5.0


def test_the_estimated_start_equals_the_true_models_own():
    rng = np.random.default_rng(13)
    step = late_step(rng)
    true = validate_model((NUM, DEN), step, "cmd", "pos")
    steady = validate_model((NUM, DEN), step, "cmd", "pos", initial="steady")
    # before the step the true model's free response and the offset absorb the start:
    # the residual is the noise (0.03 deg); from a steady start it is the unsettled servo
    before = step.time < 0.45
    assert np.std(true.time_fit.residual[before]) == pytest.approx(0.03, rel=0.1)
    assert np.sqrt(np.mean(steady.time_fit.residual[before] ** 2)) > 0.5
    assert not steady.notes and true.notes


def test_a_validation_run_of_another_servo_is_a_warning():
    rng = np.random.default_rng(14)
    other = late_step(rng, num=[400.0], den=[1.0, 10.0, 400.0], offset=0.0)
    ident = identify_tf(sweep(rng), input="cmd", output="pos", poles=2, zeros=0,
                        validation=other, fmin=0.5, fmax=8.0)
    s = ident.summary()
    check = [c for c in s["checks"] if c["check"] == "tfest FRF fit vs validation time fit"][0]
    assert not check["agrees"] and check["other"] > 98
    assert any("validation run step only to" in w for w in s["warnings"])
