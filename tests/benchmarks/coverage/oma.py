"""Coverage draws of the ``oma`` family: SSI-cov and EFDD on simulated turbulence runs.

Each draw: 3 or 4 sensors, three modes (the lowest 1-3 Hz, the others spread above it,
one of them weakly excited), damping 0.5-6 %, SNR 25-45 dB, a record of 800-2000 cycles
of the lowest mode; new noise and new truth each draw. Rows for ``ssi-cov`` and
``efdd`` (the cross-check's own σ), parameters ``freq_hz`` and ``zeta``; a mode not found
is a row with a NaN estimate and no σ.
"""

from __future__ import annotations

import numpy as np

from sysid.core import Record
from sysid.estimate.oma import oma, simulate_modes


def draw(rng: np.random.Generator, cycles: tuple = (800, 2000)):
    """One simulated run and its truth: (record, freqs, zetas)."""
    m = int(rng.integers(3, 5))
    f1 = rng.uniform(1.0, 3.0)
    freqs = np.array([f1, f1 * rng.uniform(2.0, 3.0), 0.0])
    freqs[2] = freqs[1] * rng.uniform(1.5, 2.2)
    zetas = rng.uniform(0.005, 0.06, 3)
    shapes = rng.uniform(-1, 1, (m, 3))
    shapes[np.abs(shapes) < 0.15] = 0.3
    amps = np.ones(3)
    amps[rng.integers(1, 3)] = rng.uniform(0.1, 0.25)        # the weakly excited mode
    fs = 20.0 * freqs[2] / 2 // 1 * 2                            # ~10 x the top mode
    duration = rng.uniform(*cycles) / f1
    y = simulate_modes(freqs, zetas, shapes, fs=fs, duration=duration, amplitudes=amps,
                       snr_db=rng.uniform(25, 45), seed=rng.integers(2**31))
    rec = Record(y, fs, [f"acc{k + 1}" for k in range(m)], id="draw")
    return rec, freqs, zetas


def rows_of(res, freqs, zetas) -> list[dict]:
    out = []
    ssi = res.modes
    efdd = {c["mode"]: c for c in res.checks if c["quantity"] == "zeta"}
    efdd_f = {c["mode"]: c for c in res.checks if c["quantity"] == "freq_hz"}
    for f, z in zip(freqs, zetas):
        k = None
        if ssi:
            k = int(np.argmin([abs(m["freq_hz"] / f - 1) for m in ssi]))
            if abs(ssi[k]["freq_hz"] / f - 1) > 0.05:
                k = None
        for est, par, truth in (("ssi-cov", "freq_hz", f), ("ssi-cov", "zeta", z),
                                ("efdd", "freq_hz", f), ("efdd", "zeta", z)):
            e, s = float("nan"), None
            if k is not None and est == "ssi-cov":
                e, s = ssi[k][par], ssi[k][par.replace("freq_hz", "freq_std_hz")
                                            if par == "freq_hz" else "zeta_std"]
            elif k is not None:
                c = (efdd_f if par == "freq_hz" else efdd).get(k + 1)
                if c is not None:
                    e, s = c["other"], c["other_std"]
            out.append({"estimator": est, "parameter": par, "truth": float(truth),
                        "estimate": float(e), "std": s})
    return out


def run(n_draws: int, seed: int, cycles: tuple = (800, 2000)) -> list[dict]:
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(n_draws):
        rec, freqs, zetas = draw(rng, cycles)
        rows += rows_of(oma(rec), freqs, zetas)
    return rows
