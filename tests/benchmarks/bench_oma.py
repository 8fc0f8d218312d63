"""Benchmark: output-only modal analysis, sysid against pyOMA-2 on the same records.

Run on demand: ``python tests/benchmarks/bench_oma.py [--seeds 20] [--no-pyoma]``.
Records as issue 22's done-when asks: simulated turbulence runs, 3-4 sensors, SNR 30-40 dB,
three modes at damping 1-4 % (one weakly excited), 1000-2000 cycles of the lowest mode.
Per estimator: modes found / missed / spurious, max and median |frequency error| (%),
median |damping error| (% of ζ), coverage of the 90 % interval (±1.645σ) of f and ζ where
the estimator gives a σ, seconds per record and peak Python memory. sysid's default
(``oma``: SSI-cov with EFDD cross-check) runs with no settings; pyOMA-2's SSIcov and
FDD/EFDD (installed only in the benchmark's environment; skipped with a message when
missing) get the band, the order range and the true frequencies to pick, the settings a
specialist would give them.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import tracemalloc

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from sysid.core import Record  # noqa: E402
from sysid.estimate.oma import oma, simulate_modes  # noqa: E402


def draw(rng):
    """One record of the done-when family and its truth."""
    m = int(rng.integers(3, 5))
    f1 = rng.uniform(1.0, 2.5)
    freqs = np.array([f1, f1 * rng.uniform(2.2, 3.0), 0.0])
    freqs[2] = freqs[1] * rng.uniform(1.6, 2.0)
    zetas = rng.uniform(0.01, 0.04, 3)
    shapes = rng.uniform(-1, 1, (m, 3))
    shapes[np.abs(shapes) < 0.2] = 0.4
    amps = np.ones(3)
    amps[rng.integers(1, 3)] = rng.uniform(0.1, 0.2)
    fs = float(2 * round(5 * freqs[2]))
    dur = rng.uniform(1000, 2000) / f1
    y = simulate_modes(freqs, zetas, shapes, fs=fs, duration=dur, amplitudes=amps,
                       snr_db=rng.uniform(30, 40), seed=rng.integers(2**31))
    return y, fs, freqs, zetas


def match(modes, freqs):
    """Index of the estimated mode nearest each true one (within 5 %), spurious count."""
    got = [m["freq_hz"] for m in modes]
    idx = []
    for f in freqs:
        k = int(np.argmin([abs(g / f - 1) for g in got])) if got else None
        idx.append(k if k is not None and abs(got[k] / f - 1) < 0.05 else None)
    return idx, len([g for g in got if min(abs(g / f - 1) for f in freqs) >= 0.05])


def sysid_ssi(y, fs, freqs):
    r = oma(Record(y, fs, [f"a{k}" for k in range(y.shape[1])], id="bench"))
    return r.modes, r


def sysid_efdd(res):
    by = {}
    for c in res.checks:
        by.setdefault(c["mode"], {})[c["quantity"]] = c
    out = []
    for k, m in enumerate(res.modes):
        c = by.get(k + 1)
        if c:
            out.append({"freq_hz": c["freq_hz"]["other"], "freq_std_hz":
                        c["freq_hz"]["other_std"], "zeta": c["zeta"]["other"],
                        "zeta_std": c["zeta"]["other_std"]})
    return out


def pyoma_runs(y, fs, freqs):
    """pyOMA-2's SSI (method "cov", its bootstrap uncertainty) and EFDD, their modes
    picked at the true frequencies (pyOMA-2's ``mpe`` with ``sel_freq``)."""
    from pyoma2.algorithms import EFDD, SSI
    from pyoma2.setup import SingleSetup

    out = {}
    setup = SingleSetup(y, fs=fs)
    ssi = SSI(name="SSIcov", method="cov", br=int(max(20, fs / (0.7 * freqs[0]))),
              ordmax=40, calc_unc=True)
    efdd = EFDD(name="EFDD", nxseg=int(2 * y.shape[0] / 33), method_SD="per")
    setup.add_algorithms(ssi, efdd)
    t = time.perf_counter()
    setup.run_by_name("SSIcov")
    setup.mpe("SSIcov", sel_freq=list(freqs), order_in="find_min")
    r = setup["SSIcov"].result
    out["pyOMA-2 SSIcov"] = (_rows(r.Fn, r.Xi, getattr(r, "Fn_std", None),
                                   getattr(r, "Xi_std", None)), time.perf_counter() - t)
    t = time.perf_counter()
    setup.run_by_name("EFDD")
    setup.mpe("EFDD", sel_freq=list(freqs), MAClim=0.8)
    r = setup["EFDD"].result
    out["pyOMA-2 EFDD"] = (_rows(r.Fn, r.Xi, None, None), time.perf_counter() - t)
    return out


def _rows(fn, xi, fs_, xs_):
    fn, xi = np.ravel(fn), np.ravel(xi)
    rows = []
    for k in range(fn.size):
        rows.append({"freq_hz": float(fn[k]), "zeta": float(xi[k]),
                     "freq_std_hz": None if fs_ is None else float(np.ravel(fs_)[k]),
                     "zeta_std": None if xs_ is None else float(np.ravel(xs_)[k])})
    return rows


def score(name, per_seed):
    found = missed = spurious = 0
    ferr, zerr, fcov, zcov = [], [], [], []
    for modes, freqs, zetas in per_seed:
        idx, sp = match(modes, freqs)
        spurious += sp
        for k, f, z in zip(idx, freqs, zetas):
            if k is None:
                missed += 1
                continue
            found += 1
            m = modes[k]
            ferr.append(abs(m["freq_hz"] / f - 1) * 100)
            zerr.append(abs(m["zeta"] / z - 1) * 100)
            if m.get("freq_std_hz"):
                fcov.append(abs(m["freq_hz"] - f) <= 1.645 * m["freq_std_hz"])
            if m.get("zeta_std"):
                zcov.append(abs(m["zeta"] - z) <= 1.645 * m["zeta_std"])
    cov = lambda c: f"{np.mean(c):.2f}" if c else "n/a"  # noqa: E731
    return (f"{name:<18} {found:>5} {missed:>6} {spurious:>5} {max(ferr, default=np.nan):>9.3f} "
            f"{np.median(ferr) if ferr else np.nan:>9.3f} "
            f"{np.median(zerr) if zerr else np.nan:>9.1f} {cov(fcov):>6} {cov(zcov):>6}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--no-pyoma", action="store_true")
    ap.add_argument("--pyoma-seeds", type=int, default=None,
                    help="run pyOMA-2 on the first N seeds only (its bootstrap is slow)")
    a = ap.parse_args(argv)
    have_pyoma = not a.no_pyoma
    if have_pyoma:
        try:
            import pyoma2  # noqa: F401
        except ImportError:
            print("pyOMA-2 is not installed (pip install pyOMA-2 in the benchmark's "
                  "environment): sysid only", file=sys.stderr)
            have_pyoma = False
    results: dict[str, list] = {}
    times: dict[str, float] = {}
    peak: dict[str, float] = {}
    warn_count = 0
    for seed in range(a.seeds):
        y, fs, freqs, zetas = draw(np.random.default_rng(1000 + seed))
        tracemalloc.start()
        t = time.perf_counter()
        modes, res = sysid_ssi(y, fs, freqs)
        times["sysid ssi-cov"] = times.get("sysid ssi-cov", 0) + time.perf_counter() - t
        peak["sysid ssi-cov"] = max(peak.get("sysid ssi-cov", 0),
                                    tracemalloc.get_traced_memory()[1] / 2**20)
        tracemalloc.stop()
        warn_count += len(res.warnings)
        results.setdefault("sysid ssi-cov", []).append((modes, freqs, zetas))
        results.setdefault("sysid efdd", []).append((sysid_efdd(res), freqs, zetas))
        if have_pyoma and seed < (a.seeds if a.pyoma_seeds is None else a.pyoma_seeds):
            tracemalloc.start()
            try:
                for name, (rows, dt) in pyoma_runs(y, fs, freqs).items():
                    results.setdefault(name, []).append((rows, freqs, zetas))
                    times[name] = times.get(name, 0) + dt
            except Exception as e:  # a foreign tool's failure is a row, not a crash
                print(f"pyOMA-2 failed on seed {seed}: {type(e).__name__}: {e}",
                      file=sys.stderr)
            peak["pyOMA-2"] = max(peak.get("pyOMA-2", 0),
                                  tracemalloc.get_traced_memory()[1] / 2**20)
            tracemalloc.stop()
    print(f"# {a.seeds} seeds; modes at ζ 1-4 %, SNR 30-40 dB, 3-4 sensors, 1000-2000 cycles")
    print(f"{'estimator':<18} {'found':>5} {'missed':>6} {'spur.':>5} {'max|df|%':>9} "
          f"{'med|df|%':>9} {'med|dζ|%':>9} {'covf90':>6} {'covζ90':>6}")
    for name, per_seed in results.items():
        print(score(name, per_seed))
    print(f"sysid warnings over all seeds: {warn_count}")
    for name, t in times.items():
        print(f"time {name}: {t / len(results[name if name in results else 'sysid ssi-cov']):.2f}"
              " s per record")
    for name, p in peak.items():
        print(f"peak Python memory {name}: {p:.0f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
