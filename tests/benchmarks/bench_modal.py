"""Benchmark: sysid's LSCF against sdypy-EMA's LSCF on the same simulated FRFs.

Run on demand: ``python tests/benchmarks/bench_modal.py [--repeats 3] [--seed 0]``.
Eight accelerances (1600 lines, 0..400 Hz) of a four-mode structure with 1 % complex
noise; both estimators fit model orders up to 40 (sdypy-EMA's ``pol_order_high``),
sdypy-EMA picks its poles nearest the true frequencies (its semi-automatic use),
sysid selects its own. Prints per estimator the best-of-``repeats`` time, the ratio
sysid / sdypy-EMA, the peak memory (tracemalloc), the modes found and the largest
frequency and damping errors against the truth. Target (issue 21): ratio <= 1 with the
same modes. sdypy-EMA is not a dependency of sysid: the sdypy-EMA half is skipped with
a message when it is not installed (``pip install sdypy-EMA``).
"""

from __future__ import annotations

import argparse
import os
import time
import tracemalloc

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from sysid.core import FRF  # noqa: E402
from sysid.estimate.modal import lscf  # noqa: E402

MODES = [(52.0, 0.012), (118.0, 0.02), (205.0, 0.015), (310.0, 0.025)]
N_OUT, N_LINES, F_MAX, MAX_ORDER = 8, 1600, 400.0, 40


def simulated_frfs(seed: int):
    """``(freq, H (n_out, F))``: accelerances of MODES with random shapes and 1 % noise."""
    rng = np.random.default_rng(seed)
    freq = np.linspace(F_MAX / N_LINES, F_MAX, N_LINES)
    s = 2j * np.pi * freq
    shapes = rng.uniform(-1, 1, (N_OUT, len(MODES)))
    h = np.zeros((N_OUT, freq.size), dtype=complex)
    for m, (fn, z) in enumerate(MODES):
        wn = 2 * np.pi * fn
        h += shapes[:, [m]] * s**2 / (s**2 + 2 * z * wn * s + wn**2)
    scale = 0.01 * np.sqrt(np.mean(np.abs(h) ** 2, axis=1, keepdims=True))
    h += scale * (rng.standard_normal(h.shape) + 1j * rng.standard_normal(h.shape)) / np.sqrt(2)
    return freq, h


def errors(found_f, found_z):
    """Largest relative frequency and damping errors of the found mode nearest each true one."""
    found_f, found_z = np.asarray(found_f), np.asarray(found_z)
    ef = ez = 0.0
    for fn, z in MODES:
        if found_f.size == 0:
            return float("nan"), float("nan")
        k = int(np.argmin(np.abs(found_f - fn)))
        ef = max(ef, abs(found_f[k] - fn) / fn)
        ez = max(ez, abs(found_z[k] - z) / z)
    return ef, ez


def run_sysid(freq, h):
    res = lscf(FRF(freq, h[:, None, :], ["F"], [f"a{k}" for k in range(N_OUT)]),
               max_order=MAX_ORDER)
    return res.freq_hz, res.zeta


def run_sdypy(freq, h):
    import sdypy.EMA as ema

    m = ema.Model(frf=h, freq=freq, lower=freq[0], upper=freq[-1], pol_order_high=MAX_ORDER,
                  frf_type="accelerance")
    m.get_poles(show_progress=False)
    m.select_closest_poles([fn for fn, _ in MODES], f_window=10)
    m.get_constants(whose_poles="own", FRF_ind="all")
    return np.asarray(m.nat_freq), np.asarray(m.nat_xi)


def measure(fn, freq, h, repeats):
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn(freq, h)
        best = min(best, time.perf_counter() - t0)
    tracemalloc.start()
    fn(freq, h)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return best, peak, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    freq, h = simulated_frfs(a.seed)
    rows = {"sysid": measure(run_sysid, freq, h, a.repeats)}
    try:
        import sdypy.EMA  # noqa: F401
    except ImportError:
        print("sdypy-EMA is not installed (pip install sdypy-EMA): its half is skipped")
    else:
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rows["sdypy-EMA"] = measure(run_sdypy, freq, h, a.repeats)
    print(f"{N_OUT} responses, {N_LINES} lines, {len(MODES)} modes, orders to {MAX_ORDER}")
    print(f"{'estimator':<10} {'time_s':>8} {'peak_MiB':>9} {'modes':>6} {'max_df':>9} {'max_dz':>8}  found")
    for name, (t, peak, (f, z)) in rows.items():
        ef, ez = errors(f, z)
        found = ", ".join(f"{x:.2f}" for x in np.sort(f))
        print(f"{name:<10} {t:8.3f} {peak / 2**20:9.1f} {len(f):6d} {ef:9.2e} {ez:8.2e}  {found}")
    if "sdypy-EMA" in rows:
        print(f"ratio sysid / sdypy-EMA: {rows['sysid'][0] / rows['sdypy-EMA'][0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
