"""Coverage draws of the cross-run statistics: the ``trends`` slope and the ``compare``
difference, through :func:`sysid.estimate.trends.trends` and ``compare`` on per-run
results shaped as the log decrement's JSON.

Each draw: new true line (or group means), 4-8 runs at new tag values, per-run σ
spread over a factor 4; in half the draws the σ are right, in the other half the runs
scatter 1-4 times more than their σ say (an unmodelled condition: excess scatter).

The curvature draws (``curvature_rows``, their own random stream so the draws above do
not move): a new true quadratic (curvature of either sign or none), 5-8 runs at distinct
tag values, the same σ and excess scatter; the quadratic's ``curvature`` ± its σ.
"""

from __future__ import annotations

import math

import numpy as np

from sysid.estimate.trends import compare, trends


def _upstream(values, sigmas, prefix="r"):
    return [{"run": f"{prefix}{k}", "result": {"zeta_each": [], "zeta": float(v),
                                               "zeta_std": float(s), "freq_hz": 1.4,
                                               "freq_std_hz": 1e-3}}
            for k, (v, s) in enumerate(zip(values, sigmas))]


def _scatter(rng, n):
    """Per-run σ (as reported) and the actual spread of each run's value."""
    sig = 1e-3 * rng.uniform(0.5, 2.0, n) * rng.uniform(0.3, 3.0)
    excess = rng.uniform(1.0, 4.0) * float(np.median(sig)) if rng.random() < 0.5 else 0.0
    return sig, np.sqrt(sig ** 2 + excess ** 2)


def _trend_draw(rng) -> dict:
    n = int(rng.integers(4, 9))
    x = np.sort(rng.uniform(0.0, 1.0, n))
    x[0], x[-1] = 0.0, rng.uniform(0.6, 1.0)
    slope, icpt = rng.uniform(-0.03, 0.03), rng.uniform(0.01, 0.04)
    sig, spread = _scatter(rng, n)
    y = icpt + slope * x + spread * rng.standard_normal(n)
    r = trends(_upstream(y, sig), {f"r{k}": {"q": v} for k, v in enumerate(x)}, against="q")
    s = r.summary()
    return {"estimator": "trend", "parameter": "slope", "truth": slope,
            "estimate": s["slope"], "std": s.get("slope_std")}


def _compare_draw(rng) -> dict:
    na, nb = int(rng.integers(2, 7)), int(rng.integers(2, 7))
    mu_a = rng.uniform(0.01, 0.04)
    mu_b = mu_a * rng.uniform(0.8, 1.3)
    sig_a, spread_a = _scatter(rng, na)
    sig_b, spread_b = _scatter(rng, nb)
    a = mu_a + spread_a * rng.standard_normal(na)
    b = mu_b + spread_b * rng.standard_normal(nb)
    ups = _upstream(a, sig_a, "a") + _upstream(b, sig_b, "b")
    tags = {u["run"]: {"cfg": u["run"][0]} for u in ups}
    c = compare(ups, tags, groups={"A": {"cfg": "a"}, "B": {"cfg": "b"}})
    s = c.summary()
    std = s.get("difference_std")
    if "difference_std" not in s:       # before the key existed: Welch's standard error
        g = s["groups"]
        std = math.sqrt(g["A"]["std"] ** 2 / g["A"]["n"] + g["B"]["std"] ** 2 / g["B"]["n"])
    return {"estimator": "compare", "parameter": "difference", "truth": mu_b - mu_a,
            "estimate": s["difference"], "std": std}


def _curvature_draw(rng) -> dict:
    n = int(rng.integers(5, 9))
    x = np.sort(rng.choice(np.arange(0.0, 1.01, 0.1), n, replace=False))
    c = np.array([rng.uniform(0.005, 0.02), rng.uniform(-0.02, 0.05), rng.uniform(-0.04, 0.02)])
    sig, spread = _scatter(rng, n)
    y = c[0] + c[1] * x + c[2] * x ** 2 + spread * rng.standard_normal(n)
    s = trends(_upstream(y, sig), {f"r{k}": {"q": v} for k, v in enumerate(x)},
               against="q").summary()
    return {"estimator": "trend", "parameter": "curvature", "truth": float(c[2]),
            "estimate": s["curvature"], "std": s["curvature_std"]}


def curvature_rows(n_draws: int, seed: int) -> list[dict]:
    rng = np.random.default_rng([seed, 2])
    return [_curvature_draw(rng) for _ in range(n_draws)]


def run(n_draws: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(n_draws):
        rows.append(_trend_draw(rng))
        rows.append(_compare_draw(rng))
    return rows + curvature_rows(n_draws, seed)
