"""Benchmark: 2-pole tfest on 2000 frequency lines vs a plain scipy fit.

Run on demand: ``python tests/benchmarks/bench_tfest.py``. Prints the
library time (median of repeated runs) beside a plain
:func:`scipy.optimize.least_squares` fit of the same complex output error
with a finite-difference Jacobian, measured in the same run, and the
coefficient error of both against the truth.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import least_squares

import sysid
from sysid.fit.tfest import tfest

TRUTH = np.array([1394.0, 62.2, 1461.0])       # k, a1, a0 of k/(s^2 + a1 s + a0)
N_LINES = 2000
REPEAT = 30


def make_frf(seed=0):
    rng = np.random.default_rng(seed)
    f = np.linspace(0.05, 10.0, N_LINES)
    s = 2j * np.pi * f
    G = TRUTH[0] / (s**2 + TRUTH[1] * s + TRUTH[2])
    noise = 0.003 * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
    coh = np.full(f.size, 0.999)
    return sysid.FRF(f, G + noise, ["cmd"], ["pos"], coherence=coh), f, G + noise


def sweep_record(fs=500.0, T=60.0):
    """A 60 s 0.1-10 Hz log sweep through the servo (FOH-exact), 0.05 deg noise."""
    import scipy.signal as sig

    t = np.arange(int(fs * T)) / fs
    u = 15.0 * sig.chirp(t, 0.1, T, 10.0, method="logarithmic")
    dn, dd, _ = sig.cont2discrete(([TRUTH[0]], [1.0, *TRUTH[1:]]), 1 / fs, method="foh")
    y = sig.lfilter(np.ravel(dn), dd, u) + 0.05 * np.random.default_rng(1).standard_normal(t.size)
    return sysid.Record(np.c_[u, y], fs, ["cmd", "pos"], kind="sweep")


def scipy_plain(f, G, x0=(1000.0, 50.0, 1000.0)):
    """What a user writes with scipy alone: complex error, FD Jacobian, a start
    guessed from the right order of magnitude."""
    s = 2j * np.pi * f

    def resid(x):
        e = G - x[0] / (s**2 + x[1] * s + x[2])
        return np.concatenate([e.real, e.imag])

    res = least_squares(resid, x0=list(x0))
    return res.x, res


def timed(fn, repeat=REPEAT):
    times = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


def main() -> None:
    frf, f, G = make_frf()
    tfest(frf, 2, 0)                                  # warm imports
    t_lib, est = timed(lambda: tfest(frf, 2, 0))
    t_lib_u, est_u = timed(lambda: tfest(frf, 2, 0, weight="uniform"))
    t_sp, (x_sp, res_sp) = timed(lambda: scipy_plain(f, G))
    lib = np.r_[est.num, est.den[1:]]
    err_lib = 100 * np.abs(lib / TRUTH - 1)
    err_sp = 100 * np.abs(x_sp / TRUTH - 1)
    print(f"2-pole fit, {N_LINES} lines, median of {REPEAT} runs")
    print(f"  sysid tfest (coherence weights) : {1e3 * t_lib:7.2f} ms  "
          f"max coef error {err_lib.max():.4f} %  iterations {est.iterations}  "
          f"std {np.round(100 * np.r_[est.num_std, est.den_std[1:]] / TRUTH, 4)} %")
    print(f"  sysid tfest (uniform weights)   : {1e3 * t_lib_u:7.2f} ms  "
          f"max coef error {100 * np.abs(np.r_[est_u.num, est_u.den[1:]] / TRUTH - 1).max():.4f} %")
    print(f"  scipy least_squares, FD jac     : {1e3 * t_sp:7.2f} ms  "
          f"max coef error {err_sp.max():.4f} %  nfev {res_sp.nfev}  (no std, no band, "
          f"no stability)")
    x_bad, res_bad = scipy_plain(f, G, x0=(1.0, 1.0, 1.0))
    print(f"  scipy from x0 = [1, 1, 1]       : coefficients {np.round(x_bad, 1)} "
          f"(status {res_bad.status}: 'converged'); sysid needs no start values")
    print(f"  ratio library / scipy           : {t_lib / t_sp:7.2f}")
    print(f"  target < 50 ms (2000-line fit)  : {'met' if t_lib < 0.05 else 'NOT met'}")
    rec = sweep_record()
    t_rec, est_r = timed(lambda: tfest(rec, 2, 0, input="cmd", output="pos", fmin=0.5, fmax=8.0),
                         repeat=5)
    err_r = 100 * np.abs(np.r_[est_r.num, est_r.den[1:]] / TRUTH - 1).max()
    print(f"  from a 60 s sweep Record        : {1e3 * t_rec:7.2f} ms  ({est_r.freq.size} lines; "
          f"full-record FRF, Welch coherence and transient term included) max coef error "
          f"{err_r:.4f} %")


if __name__ == "__main__":
    main()
