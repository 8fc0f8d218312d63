"""Coverage draws of the impact-hammer test (:func:`sysid.estimate.hammer.hammer_test`).

Each draw is a new simulated continuous record: 1-3 modes (frequencies 4-40 Hz, at
least 15 % apart, zeta 0.3-8 %), 1-5 half-sine hits whose spacing sometimes leaves
the lightest mode still ringing when the next hit comes and at the record's end,
10 % scatter of the hit force, and noise on force and response at an SNR of 20-50 dB
(response RMS over the hits' decays against the noise RMS). Rows: ``freq_hz`` and
``zeta`` of every true mode the estimate found (the nearest estimated mode within
3 %), with its ``freq_std_hz`` / ``zeta_std``.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

FS = 256.0


def draw(rng: np.random.Generator):
    """(record, true modes) of one draw."""
    from scipy import signal
    import sysid

    n_modes = int(rng.integers(1, 4))
    while True:
        fn = np.sort(rng.uniform(4.0, 40.0, n_modes))
        if n_modes == 1 or np.min(np.diff(fn) / fn[:-1]) > 0.15:
            break
    zeta = np.exp(rng.uniform(math.log(0.003), math.log(0.08), n_modes))
    amp = rng.uniform(0.5, 1.5, n_modes)
    n_hits = int(rng.integers(1, 6))
    # time for the lightest mode to decay to 1 %; spacing 0.5-1.5 x that (so
    # hits may still ring), at least 1.5 s and at most 12 s
    t_decay = float(np.max(math.log(100.0) / (2 * np.pi * fn * zeta)))
    spacing = float(np.clip(rng.uniform(0.5, 1.5) * t_decay, 1.5, 12.0))
    contact = rng.uniform(0.003, 0.006)
    first = 0.5
    hits = first + spacing * np.arange(n_hits)
    t = np.arange(int((hits[-1] + spacing) * FS)) / FS
    f = np.zeros_like(t)
    for th in hits:
        m = (t >= th) & (t <= th + contact)
        f[m] += 100 * (1 + 0.1 * rng.standard_normal()) * np.sin(np.pi * (t[m] - th) / contact)
    y = np.zeros_like(t)
    for w, z, a in zip(2 * np.pi * fn, zeta, amp):
        b, den, _ = signal.cont2discrete(([a, 0, 0], [1, 2 * z * w, w * w]), 1 / FS,
                                         method="foh")
        y += signal.lfilter(np.ravel(b), np.ravel(den), f)
    snr = rng.uniform(20.0, 50.0)
    live = t >= first
    rms = float(np.sqrt(np.mean(y[live] ** 2)))
    y = y + rms * 10 ** (-snr / 20) * rng.standard_normal(t.size)
    f = f + 100 * 10 ** (-snr / 20) * 0.05 * rng.standard_normal(t.size)
    rec = sysid.Record(np.c_[f, y], FS, ["F", "a1"], kind="impact")
    return rec, list(zip(fn, zeta)), {"n_hits": n_hits, "spacing": spacing, "snr": snr}


def rows_of(res, truth) -> list[dict]:
    out = []
    if res.modes is None or res.modes.n_modes == 0:
        return out
    f_est = np.asarray(res.modes.freq_hz)
    for fn, z in truth:
        k = int(np.argmin(np.abs(f_est - fn)))
        if abs(f_est[k] - fn) > 0.03 * fn:
            continue
        fs_, zs = float(res.modes.freq_std_hz[k]), float(res.modes.zeta_std[k])
        out.append({"estimator": "hammer", "parameter": "freq_hz", "truth": float(fn),
                    "estimate": float(f_est[k]), "std": fs_ if math.isfinite(fs_) else None})
        out.append({"estimator": "hammer", "parameter": "zeta", "truth": float(z),
                    "estimate": float(res.modes.zeta[k]), "std": zs if math.isfinite(zs) else None})
    return out


def run(n_draws: int, seed: int) -> list[dict]:
    from sysid.errors import SysidError
    from sysid.estimate.hammer import hammer_test

    rows: list[dict] = []
    for d in range(n_draws):
        rng = np.random.default_rng([seed, d])
        rec, truth, _ = draw(rng)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                res = hammer_test(rec, "F", "a1")
        except SysidError:
            continue
        rows += rows_of(res, truth)
    return rows
