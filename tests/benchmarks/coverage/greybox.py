"""Coverage draws of the grey-box fit (:func:`sysid.fit.greybox.fit_greybox`).

The article: a small modal-form model, two modes (``[[0, 1], [-w^2, -2 zeta w]]``
blocks), one input and two outputs (C fixed), the stiffness and damping entries of A
and the forcing rows of B free. Each draw: new true frequencies (0.8-2 Hz and
3-8 Hz), damping (0.3-8 %) and forcing; the prior 5-10 % off in frequency, damping a
factor 2 off, forcing 20 % off; two runs (a log sweep and a random-excitation run),
each 40 s at 50 Hz, with white sensor noise at SNR 20-50 dB, in half the draws plus
coloured (low-pass) output noise of comparable size; the last seconds of each run
still ring. Rows: the four free A entries and each mode's freq_hz and zeta.
"""

from __future__ import annotations

import numpy as np
import scipy.signal

import sysid
from sysid.fit.greybox import fit_greybox
from sysid.models import StateSpaceModel

STATES = ["x1", "x1_dot", "x2", "x2_dot"]
FREE_A = [(1, 0), (1, 1), (3, 2), (3, 3)]
FS = 50.0


def _matrices(f, z, b):
    A = np.zeros((4, 4))
    for k in range(2):
        w = 2 * np.pi * f[k]
        A[2 * k, 2 * k + 1] = 1.0
        A[2 * k + 1, 2 * k] = -w ** 2
        A[2 * k + 1, 2 * k + 1] = -2 * z[k] * w
    B = np.array([[0.0], [b[0]], [0.0], [b[1]]])
    C = np.array([[1.0, 0.0, 0.6, 0.0], [0.0, 0.0, 1.0, 0.0]])
    return A, B, C, np.zeros((2, 1))


def _model(mats):
    free_a = np.zeros((4, 4), int)
    for r, c in FREE_A:
        free_a[r, c] = 1
    return StateSpaceModel(STATES, ["u"], ["y1", "y2"], *mats,
                           free_spec={"A": free_a.tolist(), "B": "nonzero", "C": "fixed",
                                      "D": "fixed"})


def _inputs(rng, n):
    t = np.arange(n) / FS
    sweep = scipy.signal.chirp(t, 0.3, t[-1] * 0.85, 12.0, method="logarithmic", phi=-90)
    sweep *= np.minimum(1.0, t / 1.0) * (t < t[-1] * 0.85)      # the record ends ringing
    rand = scipy.signal.lfilter(*scipy.signal.butter(2, 12.0, fs=FS), rng.standard_normal(n))
    rand *= np.minimum(1.0, t / 1.0) * (t < t[-1] * 0.9) / rand.std()
    return t, [sweep, rand]


def _runs(rng, true, snr_db, coloured, duration=40.0, level=1.0):
    n = int(duration * FS)
    t, us = _inputs(rng, n)
    A, B, C, D = true
    recs = []
    for k, u in enumerate(us):
        _, y, _ = scipy.signal.lsim(scipy.signal.StateSpace(A, B, C, D), u, t)
        sd = y.std(axis=0) * 10 ** (-snr_db / 20)
        noise = sd * rng.standard_normal(y.shape)
        if coloured:
            lp = scipy.signal.butter(1, rng.uniform(1.0, 5.0), fs=FS)
            c = scipy.signal.lfilter(*lp, rng.standard_normal(y.shape), axis=0)
            noise += level * sd * c / c.std(axis=0)
        y = y + noise
        recs.append(sysid.Record(np.c_[u, y], FS, ["u", "y1", "y2"], kind="sweep",
                                 id=f"run{k}"))
    return recs


def _draw(rng, fast: bool = False, coloured: bool | None = None,
          level: float = 1.0) -> list[dict]:
    """One draw; ``fast``: the time stage only, from a prior 1-2 % off
    (the test suite's version: the same covariance, a tenth of the cost)."""
    f = np.array([rng.uniform(0.8, 2.0), rng.uniform(3.0, 8.0)])
    z = np.exp(rng.uniform(np.log(0.003), np.log(0.08), 2))
    b = np.array([rng.uniform(2.0, 6.0), rng.uniform(-40.0, -10.0)])
    true = _matrices(f, z, b)
    off = (0.01, 0.02) if fast else (0.05, 0.10)
    prior = _matrices(f * (1 + rng.choice([-1, 1], 2) * rng.uniform(*off, 2)),
                      z * (rng.uniform(0.9, 1.1, 2) if fast else rng.choice([0.5, 2.0], 2)),
                      b * rng.uniform(0.8, 1.2, 2))
    recs = _runs(rng, true, rng.uniform(20.0, 50.0),
                 (rng.random() < 0.5) if coloured is None else coloured, 40.0, level)
    res = fit_greybox(_model(prior), recs, fmin=0.2, fmax=15.0,
                      stages=("time",) if fast else ("logmag", "log", "time"))
    rows = []
    fitted = res.model.A
    by_entry = {p["entry"]: p for p in res.parameters}
    for r, c in FREE_A:
        name = f"A[{STATES[r]},{STATES[c]}]"
        p = by_entry[name]
        rows.append({"estimator": "greybox", "parameter": f"A[{r},{c}]",
                     "truth": float(true[0][r, c]), "estimate": float(fitted[r, c]),
                     "std": p["std"] if np.isfinite(p["std"]) else None})
    for k, m in enumerate(res.modes[:2]):
        for q, std in (("freq_hz", "freq_std_hz"), ("zeta", "zeta_std")):
            truth = f[k] if q == "freq_hz" else z[k]
            rows.append({"estimator": "greybox", "parameter": f"mode{k + 1}_{q}",
                         "truth": float(truth), "estimate": float(m[q]),
                         "std": m.get(std)})
    return rows


def run(n_draws: int, seed: int, fast: bool = False, coloured: bool | None = None,
        level: float = 1.0) -> list[dict]:
    """``coloured``: coloured output noise in every draw (True), none (False), or in
    half of them (None, the benchmark); ``level``: its std over the white noise's."""
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(n_draws):
        rows += _draw(rng, fast, coloured, level)
    return rows
