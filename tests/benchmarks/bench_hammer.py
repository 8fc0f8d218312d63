"""Benchmark: the impact-hammer path on real and simulated hits (issue 21 item 5).

Run on demand: ``python tests/benchmarks/bench_hammer.py``. Cases:

- the five real pyFRF hits (``/work/shared/data/pyfrf-impact``, 1 s each at 25.6 kHz),
  one hit alone and all five as one continuous 5 s record (loaded with numpy; the
  Record is built here, reading ``.npy`` files is sysid.io's job);
- one simulated 1 s hit at 51.2 kHz (three modes).

For each: CPU seconds of :func:`sysid.estimate.hammer.hammer_test`, the ratio to
``scipy.signal.csd`` of the same force and response (the baseline, measured in this
process), and the peak Python-heap memory (tracemalloc). Not a timed test.
"""

from __future__ import annotations

import os
import sys
import time
import tracemalloc
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

DATA = Path("/work/shared/data/pyfrf-impact")


def pyfrf_record(n_hits: int):
    import sysid

    arr = [np.load(DATA / f"measurements_{k}.npy") for k in range(1, n_hits + 1)]
    fs = 1.0 / float(arr[0][0, 1] - arr[0][0, 0])
    f = np.concatenate([a[1] for a in arr])
    y = np.concatenate([a[2] for a in arr])
    return sysid.Record(np.c_[f, y], round(fs), ["force", "acc"], kind="impact")


def simulated_hit(fs: float = 51200.0):
    from scipy import signal
    import sysid

    rng = np.random.default_rng(0)
    t = np.arange(int(fs)) / fs
    f = np.zeros_like(t)
    m = (t >= 0.01) & (t <= 0.0103)
    f[m] = 200 * np.sin(np.pi * (t[m] - 0.01) / 3e-4)
    y = np.zeros_like(t)
    for fn, z in [(1071.6, 0.033), (1245.9, 0.040), (3100.0, 0.01)]:
        w = 2 * np.pi * fn
        b, den, _ = signal.cont2discrete(([1, 0, 0], [1, 2 * z * w, w * w]), 1 / fs,
                                         method="foh")
        y += signal.lfilter(np.ravel(b), np.ravel(den), f)
    y += 1e-3 * np.abs(y).max() * rng.standard_normal(t.size)
    f += 0.05 * rng.standard_normal(t.size)
    return sysid.Record(np.c_[f, y], fs, ["force", "acc"], kind="impact")


def measure(name: str, rec) -> dict:
    import scipy.signal as sig
    from sysid.estimate.hammer import hammer_test

    f, y = rec["force"], rec["acc"]
    t0 = time.process_time()
    for _ in range(5):
        sig.csd(f, y, fs=rec.fs, nperseg=min(f.size, int(rec.fs)))
    base = (time.process_time() - t0) / 5
    t0 = time.process_time()
    res = hammer_test(rec, "force", "acc")
    cpu = time.process_time() - t0
    # memory in a second run: tracemalloc slows every allocation (not timed)
    tracemalloc.start()
    hammer_test(rec, "force", "acc")
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    return {"case": name, "cpu_s": cpu, "csd_s": base, "ratio": cpu / base if base else float("nan"),
            "peak_mib": peak, "hits_used": res.hits_used,
            "modes": 0 if res.modes is None else res.modes.n_modes,
            "time_refinement": (res.params.get("time_refinement") or {}).get("applied")}


def main() -> int:
    import scipy.optimize  # noqa: F401  (imports are not the hammer's cost)
    import scipy.signal  # noqa: F401
    import scipy.stats  # noqa: F401

    cases = []
    if DATA.exists():
        cases += [("pyfrf 1 hit, 25.6 kHz", pyfrf_record(1)),
                  ("pyfrf 5 hits, 25.6 kHz, one record", pyfrf_record(5))]
    else:
        print(f"# {DATA} not found: real cases skipped", file=sys.stderr)
    cases.append(("simulated 1 hit, 51.2 kHz", simulated_hit()))
    print(f"{'case':<38} {'CPU s':>7} {'csd s':>7} {'ratio':>7} {'peak MiB':>9}  hits modes refined")
    for name, rec in cases:
        r = measure(name, rec)
        print(f"{r['case']:<38} {r['cpu_s']:>7.2f} {r['csd_s']:>7.4f} {r['ratio']:>7.0f} "
              f"{r['peak_mib']:>9.0f}  {r['hits_used']:>4} {r['modes']:>5} {r['time_refinement']}",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
