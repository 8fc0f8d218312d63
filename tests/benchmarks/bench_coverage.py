"""Benchmark: does every ±σ cover the truth at its nominal rate?

Run on demand: ``python tests/benchmarks/bench_coverage.py [--draws 200] [--seed 1]
[--only decay,modal] [--csv coverage.csv]``. Every module in ``coverage/`` simulates
independent draws (new noise and new true parameters each draw) through one estimator
family and returns, per draw and parameter, the truth, the estimate and its σ. This
prints, per estimator and parameter, the fraction of draws whose truth lies within
±1σ (nominal 0.683) and ±1.645σ (nominal 0.90), the median |error|/σ (0.674 for a
calibrated Gaussian σ), how many draws gave no σ, the seconds and peak memory of the
family, and writes the table as CSV. Target (issue 18): 0.85–0.95 at 1.645σ and
0.60–0.76 at 1σ on every row.
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import math
import os
import sys
import time
import tracemalloc
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent / "coverage"
COLUMNS = ("family", "estimator", "parameter", "n", "no_std", "cover_1s", "cover_1645s",
           "median_abs_z", "in_target")


def families() -> dict[str, Path]:
    return {p.stem: p for p in sorted(HERE.glob("*.py")) if not p.stem.startswith("_")}


def load(path: Path):
    spec = importlib.util.spec_from_file_location(f"coverage_{path.stem}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def table(family: str, rows: list[dict]) -> list[dict]:
    """Coverage per (estimator, parameter) from draw rows."""
    out = []
    keys = list(dict.fromkeys((r["estimator"], r["parameter"]) for r in rows))
    for est, par in keys:
        sel = [r for r in rows if r["estimator"] == est and r["parameter"] == par]
        z = []
        no_std = 0
        for r in sel:
            s = r.get("std")
            if s is None or not math.isfinite(float(s)) or float(s) <= 0:
                no_std += 1
                continue
            z.append(abs(float(r["estimate"]) - float(r["truth"])) / float(s))
        z = np.asarray(z)
        c1 = float(np.mean(z <= 1.0)) if z.size else float("nan")
        c2 = float(np.mean(z <= 1.645)) if z.size else float("nan")
        out.append({"family": family, "estimator": est, "parameter": par, "n": len(sel),
                    "no_std": no_std, "cover_1s": c1, "cover_1645s": c2,
                    "median_abs_z": float(np.median(z)) if z.size else float("nan"),
                    "in_target": bool(0.85 <= c2 <= 0.95 and 0.60 <= c1 <= 0.76)})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--only", default="", help="comma-separated family names")
    ap.add_argument("--csv", default="coverage.csv")
    a = ap.parse_args(argv)
    fams = families()
    only = [s for s in a.only.split(",") if s]
    unknown = [s for s in only if s not in fams]
    if unknown:
        print(f"error: no coverage family {unknown} (have {sorted(fams)})", file=sys.stderr)
        return 2
    result = []
    for name, path in fams.items():
        if only and name not in only:
            continue
        tracemalloc.start()
        t0 = time.perf_counter()
        rows = load(path).run(a.draws, a.seed)
        dt = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
        t = table(name, rows)
        result += t
        print(f"# {name}: {a.draws} draws in {dt:.1f} s, peak {peak:.0f} MiB (Python heap)",
              flush=True)
    print(f"{'family':<10} {'estimator':<18} {'parameter':<22} {'n':>4} {'noσ':>4} "
          f"{'±1σ':>6} {'±1.645σ':>8} {'med|z|':>7}  target")
    for r in result:
        print(f"{r['family']:<10} {r['estimator']:<18} {r['parameter']:<22} {r['n']:>4} "
              f"{r['no_std']:>4} {r['cover_1s']:>6.3f} {r['cover_1645s']:>8.3f} "
              f"{r['median_abs_z']:>7.3f}  {'ok' if r['in_target'] else 'OUT'}")
    with open(a.csv, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(result)
    print(f"wrote {a.csv}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
