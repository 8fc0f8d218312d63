"""Level dependence with no band: follow each resonance in every run (issue 17 item 1)."""

from __future__ import annotations

import numpy as np
import pytest

import sysid
from sysid.estimate.trends import linearity

FS, T = 100.0, 120.0
F_LIN, F_SOFT, ZETA = 4.0, 7.3, 0.02
#: Softening cubic stiffness of the 7.3 Hz mode: k (1 + EPS x^2), EPS < 0.
EPS = -900.0


def _runs(levels=(0.4, 0.6, 0.8, 1.0), seed=0):
    """A 12 -> 2 Hz sweep (0.083 Hz/s) on two modes in parallel: a linear 4 Hz mode
    with the larger |H| and a softening (cubic) 7.3 Hz one; RK4 at 4x the sample rate."""
    rng = np.random.default_rng(seed)
    n = int(T * FS)
    sub = 4
    h = 1.0 / (FS * sub)
    t = np.arange(n * sub) * h
    f0, f1 = 12.0, 2.0
    phase = 2 * np.pi * (f0 * t + (f1 - f0) * t ** 2 / (2 * T))
    a = np.asarray(levels)[:, None]
    force = a * np.sin(phase)[None, :]
    w1, w2 = 2 * np.pi * F_LIN, 2 * np.pi * F_SOFT

    def acc(x, v, fk):
        x1, x2 = x
        v1, v2 = v
        return np.array([fk - 2 * ZETA * w1 * v1 - w1 ** 2 * x1,
                         fk - 2 * ZETA * w2 * v2 - w2 ** 2 * x2 * (1 + EPS * x2 ** 2)])

    x = np.zeros((2, len(levels)))
    v = np.zeros((2, len(levels)))
    out = np.empty((len(levels), n))
    for k in range(n * sub):
        fk = force[:, k]
        fm = force[:, min(k + 1, n * sub - 1)]
        fh = 0.5 * (fk + fm)
        k1x, k1v = v, acc(x, v, fk)
        k2x, k2v = v + 0.5 * h * k1v, acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v, fh)
        k3x, k3v = v + 0.5 * h * k2v, acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v, fh)
        k4x, k4v = v + h * k3v, acc(x + h * k3x, v + h * k3v, fm)
        x = x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        v = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        if k % sub == 0:
            out[:, k // sub] = x.sum(axis=0)
    recs = []
    for j, lev in enumerate(levels):
        u = force[j, ::sub]
        y = out[j] + 1e-3 * np.std(out[j]) * rng.standard_normal(n)
        recs.append(sysid.Record(np.c_[u, y], FS, ["force", "acc"], id=f"level{j + 1}",
                                 tags={"force_n": float(lev)}))
    return recs


@pytest.fixture(scope="module")
def runs():
    return _runs()


def test_default_linearity_finds_the_softening_mode(runs):
    res = linearity(runs, input="force", output="acc", against="force_n")
    s = res.summary()
    assert s["significant"] is True and s["slope"] < 0
    f = [p["peak_freq_hz"] for p in s["points"]]
    assert abs(f[0] / F_SOFT - 1) < 0.01                   # the lowest level nearly linear
    assert f[-1] < f[0] * 0.98                              # the highest has softened
    assert len(s["modes"]) == 2
    lin = min(s["modes"], key=lambda m: m["freq_mean_hz"])
    assert abs(lin["freq_mean_hz"] / F_LIN - 1) < 0.005 and lin["significant"] is False
    assert any("resonances followed" in n for n in s["notes"])
    assert s["warnings"] == []


def test_largest_peak_only_says_linear(runs):
    """The old rule (the largest |H| of each run) follows the linear mode: with a band
    around it that is what a user gets, and it is right there."""
    res = linearity(runs, input="force", output="acc", against="force_n", fmin=3.0, fmax=5.0)
    assert res.summary()["significant"] is False
    assert abs(res.freq_mean_hz / F_LIN - 1) < 0.005
