"""Benchmark: grey-box fit against a plain scipy least_squares baseline (run on demand).

    /work/venv/bin/python tests/benchmarks/bench_greybox.py [N_ARTICLES]

For each simulated 6-state article (see tests/fit/test_greybox.py: 120 s
log sweeps 0.1-15 Hz at 200 Hz, 2% noise, FE-like prior with modes 8-15%
off, damping /10, effectiveness +20-50%), both methods start from the same
prior and see the same measured FRFs (rows ``0+``/``0-``: the worst prior of
the issue, every mode exactly 15% high/low):

- ours: :func:`sysid.fit.greybox.fit_greybox` (log-magnitude, log-complex,
  time-domain output error; analytic Jacobians, batched evaluation);
- baseline: ``scipy.optimize.least_squares`` (trf, 2-point finite-difference
  Jacobian) on the coherence-weighted relative complex FRF error, the model
  FRF computed in a Python loop over frequencies with ``np.linalg.solve``.

Printed: wall time of each, the ratio, worst modal frequency/damping error and
worst FRF fit to the true system over 0.2-14 Hz. Both run in this process
with single-threaded BLAS (set before numpy is imported), which is what small
matrices want on a shared machine.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import importlib.util  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import scipy.optimize  # noqa: E402

from sysid.estimate import spectral  # noqa: E402
from sysid.fit import greybox as gb  # noqa: E402


def _articles():
    path = Path(__file__).resolve().parents[1] / "fit" / "test_greybox.py"
    spec = importlib.util.spec_from_file_location("greybox_articles", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def baseline_fit(model, recs, nperseg):
    """Plain approach: per-frequency loop, finite-difference Jacobian."""
    par = model.parametrisation()
    data = []
    for i, rec in enumerate(recs):
        fr = spectral.frf(rec, model.inputs[i], model.outputs, nperseg=nperseg)
        keep = (fr.freq > 0) & (fr.freq < 0.45 * rec.fs) & np.all(fr.coherence[:, 0] >= 0.6, axis=0)
        w = np.sqrt(np.clip(fr.coherence[:, 0, keep], 0, 0.99))
        data.append((i, fr.freq[keep], fr.data[:, 0, keep], w))

    def residual(x):
        A, B, C, D = par.matrices(x * par.scales)
        out = []
        for i, f, Hm, w in data:
            for k, fk in enumerate(f):
                h = C @ np.linalg.solve(2j * np.pi * fk * np.eye(A.shape[0]) - A, B[:, i]) + D[:, i]
                e = w[:, k] * (h - Hm[:, k]) / np.abs(Hm[:, k])
                out.append(e.real)
                out.append(e.imag)
        return np.concatenate(out)

    sol = scipy.optimize.least_squares(residual, par.prior / par.scales, method="trf")
    return par.to_model(sol.x * par.scales), sol


def score(model, true, art):
    df, dz = art.mode_errors(model.A, true[0])
    fits = art.true_fit(model, true)
    return max(df) * 100, max(dz) * 100, min(fits.values())


def main(n: int = 5) -> None:
    art = _articles()
    rows = []
    print(f"{'seed':>4} {'ours s':>7} {'base s':>7} {'ratio':>6} | {'ours df%':>8} {'dz%':>6} "
          f"{'fit%':>6} | {'base df%':>8} {'dz%':>6} {'fit%':>7}")
    cases = [(seed, 0) for seed in range(n)] + [(0, +1), (0, -1)]
    for seed, extreme in cases:
        true, prior = art.make_article(seed)
        if extreme:     # every mode exactly 15% off, damping /10, effectiveness +50%
            prior = art.extreme_prior(true, extreme)
        recs = art.sweeps(true, seed)
        model = art.model_of(prior)
        t0 = time.perf_counter()
        res = gb.fit_greybox(model, recs)
        t_ours = time.perf_counter() - t0
        nperseg = res.params["nperseg"][0]
        t0 = time.perf_counter()
        base, _ = baseline_fit(model, recs, nperseg)
        t_base = time.perf_counter() - t0
        so, sb = score(res.model, true, art), score(base, true, art)
        rows.append((t_ours, t_base, so, sb))
        label = f"{seed}{'+-'[extreme < 0] if extreme else ''}"
        print(f"{label:>4} {t_ours:7.2f} {t_base:7.2f} {t_base / t_ours:6.1f} | {so[0]:8.4f} "
              f"{so[1]:6.3f} {so[2]:6.2f} | {sb[0]:8.4f} {sb[1]:6.2f} {sb[2]:7.2f}")
    t_o = np.array([r[0] for r in rows])
    t_b = np.array([r[1] for r in rows])
    print(f"median time: ours {np.median(t_o):.2f} s, baseline {np.median(t_b):.2f} s, "
          f"ratio {np.median(t_b / t_o):.1f}x (min {np.min(t_b / t_o):.1f}x)")
    print(f"worst over articles: ours df {max(r[2][0] for r in rows):.4f}% "
          f"dz {max(r[2][1] for r in rows):.3f}% fit {min(r[2][2] for r in rows):.2f}%; "
          f"baseline df {max(r[3][0] for r in rows):.4f}% dz {max(r[3][1] for r in rows):.2f}% "
          f"fit {min(r[3][2] for r in rows):.2f}%")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
