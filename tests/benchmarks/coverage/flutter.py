"""Coverage draws of the flutter-onset predictors (damping extrapolation, flutter margin).

Each draw is a typical section (plunge and pitch, quasi-steady aerodynamics: stiffness
growing with q, damping with sqrt(q)) with a new coupling strength and structural damping,
so a new true onset ``q_F`` (the first q where a mode's damping reaches zero); a new
number of subcritical runs (4 to 8, from 0.1-0.3 q_F up to 0.7-0.95 q_F); and new
per-run modes: the true frequency and damping of both modes plus Gaussian noise of the
stated std (damping 3-15 % of itself plus 0.0005-0.002, frequency 0.1-0.5 %), which the
modes carry as ``freq_std_hz`` / ``zeta_std``, while the actual scatter is 0.5-4x
those stated stds (log-uniform: real per-run stds are seldom exact, and the fits'
reduced chi-square is what widens the intervals then). The library call is the campaign's
``flutter`` analysis (:func:`sysid.envelope.flutter`) on those per-run modes.

A predictor gives a two-sided 90 % interval, not a std: the row's ``std`` is
``(q_high - q_low) / (2 * 1.645)``, so "truth within +-1.645 std of the estimate" reads
as "within the interval's half width" (the intervals are not symmetric about the
estimate, so this is the benchmark's reading of them, not the interval test itself).
An open interval (no upper bound) or no onset found gives ``std`` None. The model-based
predictor needs sweeps and a grey-box model per draw and is not drawn here.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from sysid.envelope import flutter

Z90 = 1.645

M = np.array([[1.0, 0.2], [0.2, 0.25]])
WH, WA = 2 * np.pi * 2.0, 2 * np.pi * 5.0


def _section(rng: np.random.Generator):
    """A typical section drawn for this draw: a function q -> (freq_hz, zeta) of its two
    modes (lower frequency first) and its flutter onset."""
    k1 = rng.uniform(0.75, 1.3) * np.array([[0.0, 60.0], [0.0, -15.0]])
    c1 = rng.uniform(0.8, 1.25) * np.array([[1.0, 0.0], [-0.25, 0.15]])
    zs = rng.uniform(0.005, 0.02)
    K0 = np.diag([WH ** 2, 0.25 * WA ** 2])
    C0 = np.diag([2 * zs * WH, 2 * zs * WA * 0.25])
    Mi = np.linalg.inv(M)

    def lam(q):
        q = np.atleast_1d(np.asarray(q, float))
        C = C0 + np.sqrt(q)[:, None, None] * c1
        K = K0 + q[:, None, None] * k1
        top = np.broadcast_to(np.hstack([np.zeros((2, 2)), np.eye(2)]), (q.size, 2, 4))
        A = np.concatenate([top, np.concatenate([-Mi @ K, -Mi @ C], axis=2)], axis=1)
        ev = np.sort_complex(np.linalg.eigvals(A))          # conjugate pairs, by real part
        return ev

    def modes(q):
        ev = lam(q)[0]
        ev = ev[ev.imag > 0]
        ev = ev[np.argsort(ev.imag)]
        return np.abs(ev) / (2 * np.pi), -ev.real / np.abs(ev)

    # the onset: the first q where the largest real part reaches zero (refined by Brent)
    grid = np.linspace(0.05, 40.0, 801)
    g = lam(grid).real.max(axis=1)
    k = int(np.flatnonzero(g >= 0)[0])
    q_f = brentq(lambda q: float(lam(q).real.max()), grid[k - 1], grid[k], xtol=1e-12)
    return modes, q_f


def _draw(rng: np.random.Generator) -> tuple[list, dict, dict, float]:
    modes, q_f = _section(rng)
    n = int(rng.integers(4, 9))
    q = np.linspace(rng.uniform(0.1, 0.3), rng.uniform(0.7, 0.95), n) * q_f
    rz, az, rf = rng.uniform(0.03, 0.15), rng.uniform(0.0005, 0.002), rng.uniform(0.001, 0.005)
    # the stated stds are those of a real estimator: right within a factor (0.5 to 4x
    # the stated std is the actual scatter), as the reduced chi-square then shows
    under = float(np.exp(rng.uniform(np.log(0.5), np.log(4.0))))
    ups, tags = [], {}
    for i, qi in enumerate(q):
        f, z = modes(qi)
        sz, sf = rz * z + az, rf * f
        rows = [{"freq_hz": float(fk + under * sfk * rng.standard_normal()),
                 "zeta": float(zk + under * szk * rng.standard_normal()),
                 "freq_std_hz": float(sfk), "zeta_std": float(szk)}
                for fk, zk, sfk, szk in zip(f, z, sf, sz)]
        ups.append({"run": f"r{i}", "analysis": "modes", "result": {"modes": rows}})
        tags[f"r{i}"] = {"q": float(qi)}
    f0, _ = modes(q[0])
    return ups, tags, {"plunge": float(f0[0]), "pitch": float(f0[1])}, q_f


def _row(name: str, v: dict | None, truth: float) -> dict:
    if v is None or not v.get("found") or v.get("q") is None:
        return {"estimator": name, "parameter": "onset_q", "truth": truth,
                "estimate": math.nan, "std": None}
    lo, hi = v.get("q_low"), v.get("q_high")
    std = None if lo is None or hi is None else (hi - lo) / (2 * Z90)
    return {"estimator": name, "parameter": "onset_q", "truth": truth, "estimate": v["q"],
            "std": std}


def run(n_draws: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(n_draws):
        ups, tags, pair, q_f = _draw(rng)
        onset = flutter(ups, tags, against="q", pair=pair).summary()["onset"]
        rows.append(_row("damping", onset.get("damping"), q_f))
        rows.append(_row("margin", onset.get("margin"), q_f))
    return rows
