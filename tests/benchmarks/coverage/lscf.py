"""Coverage draws of the LSCF/PolyMAX modal fit: σ of each mode's frequency and damping.

Each draw is a new simulated impact test: 1..3 modes (a close pair, 3..8 % apart, in a
third of the draws) between 20 and 200 Hz with damping 0.3..8 %, 2..4 responses with
random mode shapes, 1..3 hits of 2 ms, 4 s records that may end ringing (the hammer
processing's exponential window then applies), response noise at 20..50 dB SNR. The FRF
comes from :func:`sysid.estimate.hammer.hammer_test` (``modal=False``: averages, H1,
windows); the modes from :func:`sysid.estimate.modal.lscf` on a band around them, with
the window's ``tau``. Per true mode the nearest estimate within 3 % (a mode not found
counts as a miss: estimate NaN, no σ).
"""

from __future__ import annotations

import numpy as np
from scipy import signal

import sysid
from sysid.errors import EstimationError
from sysid.estimate.hammer import hammer_test
from sysid.estimate.modal import lscf

FS, SPACING, CONTACT = 1024.0, 4.0, 2e-3


def draw_modes(rng):
    n = int(rng.integers(1, 4))
    f = np.sort(rng.uniform(20.0, 200.0, n))
    if n >= 2 and rng.random() < 0.5:  # a close pair
        f[1] = f[0] * (1 + rng.uniform(0.03, 0.08))
    f = np.sort(f)
    for k in range(1, n):  # keep distinct modes apart by 3 % at least
        f[k] = max(f[k], f[k - 1] * 1.03)
    zeta = np.exp(rng.uniform(np.log(0.003), np.log(0.08), n))
    return f, zeta


def impact_record(rng, f, zeta, n_out, n_hits, snr_db):
    """A continuous record of ``n_hits`` hits ``SPACING`` s apart on accelerances."""
    t = np.arange(int((0.5 + SPACING * n_hits) * FS)) / FS
    force = np.zeros_like(t)
    for k in range(n_hits):
        th = 0.5 + SPACING * k
        m = (t >= th) & (t <= th + CONTACT)
        force[m] += 100 * (1 + 0.1 * rng.standard_normal()) * np.sin(np.pi * (t[m] - th) / CONTACT)
    shapes = rng.uniform(0.3, 1.0, (n_out, f.size)) * rng.choice([-1, 1], (n_out, f.size))
    ys = []
    for o in range(n_out):
        y = np.zeros_like(t)
        for m in range(f.size):
            w = 2 * np.pi * f[m]
            b, a, _ = signal.cont2discrete(([shapes[o, m], 0, 0], [1, 2 * zeta[m] * w, w * w]),
                                           1 / FS, method="foh")
            y += signal.lfilter(np.ravel(b), np.ravel(a), force)
        peak_rms = np.sqrt(np.mean(y[: int(0.5 * FS) + int(0.5 * FS)] ** 2)) or 1.0
        ys.append(y + peak_rms * 10 ** (-snr_db / 20) * rng.standard_normal(t.size))
    fm = force + 0.2 * rng.standard_normal(t.size)
    names = [sysid.Channel("F", "N", "force")] + [
        sysid.Channel(f"a{o + 1}", "m/s^2", "response") for o in range(n_out)]
    return sysid.Record(np.c_[fm, np.array(ys).T], FS, names, kind="impact", id="sim")


def one_draw(rng) -> list[dict]:
    f, zeta = draw_modes(rng)
    n_out = int(rng.integers(2, 5))
    n_hits = int(rng.integers(1, 4))
    snr = float(rng.uniform(20.0, 50.0))
    rec = impact_record(rng, f, zeta, n_out, n_hits, snr)
    ham = hammer_test(rec, "F", [f"a{o + 1}" for o in range(n_out)], modal=False,
                      fmax=min(1.3 * f[-1] + 10, 0.4 * FS))
    band = (max(0.7 * f[0] - 5, 1.0), min(1.3 * f[-1] + 10, 0.4 * FS))
    try:
        res = lscf(ham.frf, *band, tau=ham.window["tau_s"])
        ef, ez, sf, sz = res.freq_hz, res.zeta, res.freq_std_hz, res.zeta_std
    except EstimationError:
        ef = ez = sf = sz = np.zeros(0)
    rows = []
    for fn, z in zip(f, zeta):
        k = int(np.argmin(np.abs(ef - fn))) if ef.size else -1
        ok = k >= 0 and abs(ef[k] - fn) <= 0.03 * fn
        for par, truth, est, std in (("freq_hz", fn, ef, sf), ("zeta", z, ez, sz)):
            s = float(std[k]) if ok and np.isfinite(std[k]) else None
            rows.append({"estimator": "lscf", "parameter": par, "truth": float(truth),
                         "estimate": float(est[k]) if ok else float("nan"), "std": s})
    return rows


def run(n_draws: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    rows: list[dict] = []
    for _ in range(n_draws):
        rows += one_draw(np.random.default_rng(rng.integers(2**63)))
    return rows
