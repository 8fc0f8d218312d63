"""Coverage draws of the free-decay family: ``log_decrement`` (zeta, damped frequency).

Each draw is a new dwell-then-stop record with new true parameters: natural
frequency 1-20 Hz, zeta 0.3-8 % (log-uniform), SNR 20-50 dB (first peak against
the white measurement noise), a record that ends after 1.5-8 decay time constants
(some still ringing), a DC offset, and in 40 % of the draws a second, weaker mode
(2.6-5x the frequency, 5-30 % of the amplitude), and in a third of them the
random response of the mode to turbulence going on through the decay (rms 0.3-3 %
of the first peak, as on a wind-tunnel dwell). ``freq_hz`` of a log decrement is
the damped frequency of the decay, so its truth is ``fn sqrt(1 - zeta^2)``.
"""

from __future__ import annotations

import math

import numpy as np

import sysid
from sysid.errors import SysidError
from sysid.estimate.decay import log_decrement


def draw(rng: np.random.Generator) -> tuple[sysid.Record, float, float]:
    """One simulated dwell-then-stop record and its (zeta, damped frequency)."""
    fn = float(np.exp(rng.uniform(math.log(1.0), math.log(20.0))))
    z = float(np.exp(rng.uniform(math.log(0.003), math.log(0.08))))
    snr_db = rng.uniform(20.0, 50.0)
    fs = float(rng.choice([20.0, 30.0, 50.0])) * fn
    wn = 2 * math.pi * fn
    wd = wn * math.sqrt(1 - z**2)
    tau_c = 1.0 / (z * wn)                       # decay time constant (s)
    decay = max(rng.uniform(1.5, 8.0) * tau_c, 12.0 / fn)   # at least 12 cycles
    decay = min(decay, 4000.0 / fn)
    t_stop = rng.uniform(2.0, 5.0) / fn * 4
    n = int((t_stop + decay) * fs)
    t = np.arange(n) / fs
    tau = t - t_stop
    free = tau >= 0
    y = np.where(free, np.exp(-z * wn * tau), 1.0) * np.cos(wd * tau)
    if rng.random() < 0.4:
        f2 = fn * rng.uniform(2.6, 5.0)
        z2 = float(np.exp(rng.uniform(math.log(0.002), math.log(0.02))))
        w2 = 2 * math.pi * f2
        a2 = rng.uniform(0.05, 0.3)
        y = y + np.where(free, a2 * np.exp(-z2 * w2 * tau) * np.sin(w2 * math.sqrt(1 - z2**2) * tau
                                                                   + rng.uniform(0, 6.3)), 0.0)
    if rng.random() < 1.0 / 3.0:
        # a wind-tunnel dwell: turbulence keeps exciting the mode through the decay
        # (its random response, rms 0.3-3 % of the first peak; exact discretisation)
        from scipy import signal

        p = np.exp((-z * wn + 1j * wd) / fs)
        w = signal.lfilter([1.0], [1.0, -2 * p.real, abs(p) ** 2],
                           rng.standard_normal(n + int(5 * tau_c * fs) + 100))[-n:]
        y = y + float(np.exp(rng.uniform(math.log(0.003), math.log(0.03)))) * w / np.std(w)
    noise = 10 ** (-snr_db / 20.0) / math.sqrt(2.0)
    y = y + rng.uniform(-2.0, 2.0) + noise * rng.standard_normal(n)
    u = np.where(free, 0.0, np.sin(wd * tau)) + 1e-3 * rng.standard_normal(n)
    rec = sysid.Record(np.c_[u, y], fs, [sysid.Channel("cmd", "V", "input"),
                                         sysid.Channel("y", "m", "output")], kind="dwell")
    return rec, z, wd / (2 * math.pi)


def run(n_draws: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    rows: list[dict] = []
    for _ in range(n_draws):
        rec, z, fd = draw(rng)
        try:
            res = log_decrement(rec, "y")
        except SysidError:
            rows += [{"estimator": "logdec", "parameter": p, "truth": v, "estimate": math.nan,
                      "std": None} for p, v in (("zeta", z), ("freq_hz", fd))]
            continue
        rows.append({"estimator": "logdec", "parameter": "zeta", "truth": z,
                     "estimate": res.zeta, "std": res.zeta_std})
        rows.append({"estimator": "logdec", "parameter": "freq_hz", "truth": fd,
                     "estimate": res.freq_hz, "std": res.freq_std_hz})
    return rows
