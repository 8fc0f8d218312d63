"""Coverage draws of the spectral family: PSD peak frequency, Welch FRF |H|, sweep FRF |H|.

Each draw: a new SDOF (f_n 2-20 Hz, zeta 0.3-8 %, log-uniform), a new record length
(short to long), new sensor noise at SNR 20-50 dB. The truth of each quantity is that
of the simulated (discrete, zero-order-hold) system itself, evaluated on a fine grid:
the peak of |H(e^jw)|^2 for the PSD peak, |H| at the estimate's own lines for the FRFs.
"""

from __future__ import annotations

import numpy as np
import scipy.signal as ss

import sysid
from sysid.estimate.peaks import psd_peaks
from sysid.estimate.spectral import frf


def _system(rng):
    fn = float(np.exp(rng.uniform(np.log(2.0), np.log(20.0))))
    zeta = float(np.exp(rng.uniform(np.log(0.003), np.log(0.08))))
    fs = 25.0 * fn * rng.uniform(0.8, 1.2)
    wn = 2 * np.pi * fn
    A, B, C, D, _ = ss.cont2discrete(ss.tf2ss([wn ** 2], [1, 2 * zeta * wn, wn ** 2]),
                                     1 / fs, method="zoh")
    b, a = ss.ss2tf(A, B, C, D)
    return fn, zeta, fs, (A, B, C, D), (b[0], a)


def _simulate(tf, fs, u, snr_db, rng):
    y = ss.lfilter(tf[0], tf[1], u)
    noise = np.std(y) * 10 ** (-snr_db / 20)
    return y + noise * rng.standard_normal(y.size)


def _mag(tf, f, fs):
    return np.abs(ss.freqz(tf[0], tf[1], worN=np.asarray(f), fs=fs)[1])


def _lines(h, fn, zeta):
    """Three lines: the resonance, a half-power point and half the natural frequency."""
    f = h.freq
    picks = [fn, fn * (1 + zeta), 0.5 * fn]
    return sorted({int(np.argmin(np.abs(f - p))) for p in picks})


def _draw(rng, only: str | None = None):
    rows = []
    fn, zeta, fs, sys_ss, tf = _system(rng)
    snr = rng.uniform(20, 50)
    # record length: 30 to 300 periods of the decay time constant ... of the mode
    n = int(fs * rng.uniform(60, 400) / fn * 10)
    n = max(4096, min(n, 60000))
    u = rng.standard_normal(n)
    y = _simulate(tf, fs, u, snr, rng)
    rec = sysid.Record(np.c_[u, y], fs, [sysid.Channel("u", role="input"), "y"], kind="random")
    # PSD peak (the response PSD under white force: the peak of |H|^2)
    fine = np.linspace(0.5 * fn, 1.5 * fn, 20001)
    f_true = float(fine[np.argmax(_mag(tf, fine, fs))])
    pk = psd_peaks(rec, "y", count=1, fmin=0.5 * fn, fmax=1.5 * fn)
    if len(pk):
        sd = pk.freq_std_hz[0]
        rows.append({"estimator": "psd_peak", "parameter": "freq_hz", "truth": f_true,
                     "estimate": float(pk.freq_hz[0]),
                     "std": float(sd) if np.isfinite(sd) else None})
    if only == "psd_peak":
        return rows
    # Welch FRF |H|
    h = frf(rec, "u", "y")
    js = h.summary()["outputs"]["y"]
    mag = np.hypot(js["re"], js["im"])
    truth = _mag(tf, h.freq, fs)
    for k, name in zip(_lines(h, fn, zeta), ("|H| line a", "|H| line b", "|H| line c")):
        sd = js["mag_std"][k] if js["mag_std"] is not None else None
        rows.append({"estimator": "welch_frf", "parameter": name, "truth": float(truth[k]),
                     "estimate": float(mag[k]), "std": sd})
    # sweep FRF |H| (full record)
    ns = max(8192, min(n, 40000))
    t = np.arange(ns) / fs
    us = ss.chirp(t, 0.3 * fn, t[-1], 2.5 * fn)
    ys = _simulate(tf, fs, us, snr, rng)
    recs = sysid.Record(np.c_[us, ys], fs, ["u", "y"])
    try:
        hs = frf(recs, "u", "y")
    except sysid.errors.SysidError:
        return rows
    js = hs.summary()["outputs"]["y"]
    mag = np.hypot(js["re"], js["im"])
    truth = _mag(tf, hs.freq, fs)
    for k, name in zip(_lines(hs, fn, zeta), ("|H| line a", "|H| line b", "|H| line c")):
        sd = js["mag_std"][k] if js["mag_std"] is not None else None
        rows.append({"estimator": "sweep_frf", "parameter": name, "truth": float(truth[k]),
                     "estimate": float(mag[k]), "std": sd})
    return rows


def run(n_draws: int, seed: int, only: str | None = None) -> list[dict]:
    """``only="psd_peak"``: the PSD peak rows alone (the same draws, no FRFs)."""
    rng = np.random.default_rng(seed)
    rows: list[dict] = []
    for _ in range(n_draws):
        rows += _draw(np.random.default_rng(rng.integers(2 ** 63)), only)
    return rows
