"""Coverage draws of ``tfest`` (issue 18): denominators, modal frequency and damping.

Each draw simulates a new structure and a new record: a force -> displacement
structure with one mode (2 poles / 0 zeros) or two well separated modes (4 poles /
2 zeros), natural frequencies drawn over 2-20 Hz, zeta 0.3-8 %, excited by a linear
sweep over a band around the modes whose length (20-120 s) is drawn too, output noise
at an SNR of 20-50 dB, and the sweep ends with the structure still ringing. ``tfest``
fits the full-record spectrum of the Record with its defaults (band from the
excitation) and reports ``den`` coefficients and, per complex pole pair, frequency
and damping with their standard deviations.
"""

from __future__ import annotations

import numpy as np


def _simulate(rng: np.random.Generator, two_modes: bool):
    import scipy.signal as sig

    fs = 200.0
    f1 = rng.uniform(2.0, 12.0)
    z1 = np.exp(rng.uniform(np.log(0.003), np.log(0.08)))
    modes = [(f1, z1)]
    if two_modes:
        f2 = f1 * rng.uniform(1.5, 2.5)
        z2 = np.exp(rng.uniform(np.log(0.003), np.log(0.08)))
        modes.append((f2, z2))
    den = np.array([1.0])
    num = np.array([0.0])
    for k, (f, z) in enumerate(modes):
        w = 2 * np.pi * f
        d = np.array([1.0, 2 * z * w, w * w])
        # modal sum of receptances with unit residues (scaled by w^2 so |H| ~ 1 at DC)
        num = np.polyadd(np.polymul(num, d), np.polymul([w * w * (1 + 0.5 * k)], den))
        den = np.polymul(den, d)
    num = np.trim_zeros(num, "f")
    duration = rng.uniform(20.0, 120.0)
    # simulated on a grid 10 times finer and sampled: the samples of the continuous
    # response, as an anti-aliased acquisition gives them (a FOH simulation at fs itself
    # would add its own discretisation error to the model)
    up = 10
    n = int(duration * fs)
    t = np.arange(n * up) / (fs * up)
    fa = max(0.6 * modes[0][0], 0.5)
    fb = 1.4 * modes[-1][0]
    u = sig.chirp(t, fa, t[-1], fb, method="linear")
    dn, dd, _ = sig.cont2discrete((num, den), 1 / (fs * up), method="foh")
    y = sig.lfilter(np.ravel(dn), np.ravel(dd), u)[::up]
    u = u[::up]
    snr_db = rng.uniform(20.0, 50.0)
    y = y + rng.normal(0.0, np.std(y) * 10 ** (-snr_db / 20), n)
    return fs, u, y, num, den, modes


def run(n_draws: int, seed: int) -> list[dict]:
    import sysid
    from sysid.fit.tfest import tfest

    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n_draws):
        two = bool(i % 2)
        fs, u, y, num, den, modes = _simulate(rng, two)
        rec = sysid.Record(np.c_[u, y], fs=fs, channels=["f", "x"], kind="sweep")
        try:
            est = tfest(rec, 4 if two else 2, 2 if two else 0, input="f", output="x")
        except sysid.SysidError:
            continue
        for k in (1, 2, 3):
            if k < len(den):
                rows.append({"estimator": "tfest", "parameter": f"den[{k}]",
                             "truth": float(den[k]), "estimate": float(est.den[k]),
                             "std": _std(est.den_std[k])})
        cplx = [m for m in est.modes if not m.get("real")]
        if len(cplx) != len(modes):
            continue
        for (f, z), m in zip(modes, cplx):
            rows.append({"estimator": "tfest", "parameter": "freq_hz", "truth": f,
                         "estimate": m["freq_hz"], "std": _std(m["freq_std_hz"])})
            rows.append({"estimator": "tfest", "parameter": "zeta", "truth": z,
                         "estimate": m["zeta"], "std": _std(m["zeta_std"])})
    return rows


def _std(s):
    return None if s is None or not np.isfinite(s) else float(s)
