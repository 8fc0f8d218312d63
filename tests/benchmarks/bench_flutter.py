"""Flutter-onset predictors over demo seeds (issue 12's acceptance figures).

For each seed: the demo campaign's clearance series (elevator and aileron
sweeps at q_frac 0..1), the per-run modal fits and the ``flutter`` analysis,
run as a campaign without a report; then the same with the runs up to
q_frac 0.6 only and a next step just beyond the true onset. Prints, per
predictor, the coverage of the true onset by the 90% interval and the median
error, and whether the reduced series says stop on every seed.

Run: ``python tests/benchmarks/bench_flutter.py [n_seeds] [--jobs N]``
(about a minute per seed on 2 cores).
"""

from __future__ import annotations

import json
import math
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np
import tomli_w

from sysid.campaign.runner import run
from sysid.demo import write_demo

QS = (0, 2, 4, 6, 8, 10)


def _campaign(folder: Path, keep_q: tuple, next_q: float | None) -> None:
    doc = tomllib.loads((folder / "campaign.toml").read_text())
    want = {f"{s}-sweep-q{k:02d}" for k in keep_q for s in ("elev", "ail")}
    doc["runs"] = [r for r in doc["runs"] if r["id"] in want]
    keep = []
    for a in doc["analyses"]:
        if a["id"] == "pitch-modes":
            a["runs"] = [f"elev-sweep-q{k:02d}" for k in keep_q]
        elif a["id"] == "bending-modes":
            a["runs"] = [f"ail-sweep-q{k:02d}" for k in keep_q]
        elif a["id"] == "envelope":
            a["runs"] = sorted(want)
            if next_q is not None:
                a["next"] = next_q
        else:
            continue
        keep.append(a)
    doc["analyses"] = keep
    (folder / "campaign.toml").write_text(tomli_w.dumps(doc))


def _flutter(result) -> dict:
    return next(a["result"] for a in result.summary()["analyses"] if a["type"] == "flutter")


def main(n_seeds: int = 20, jobs: int = 2) -> dict:
    rows = []
    for seed in range(n_seeds):
        t0 = time.perf_counter()
        root = Path(tempfile.mkdtemp(prefix=f"flutter-{seed}-"))
        folder = write_demo(root, seed=seed)
        truth = json.loads((folder / "truth.json").read_text())["flutter"]["onset_q_frac"]
        _campaign(folder, QS, None)
        full = _flutter(run(folder, jobs=jobs, report=False))
        root6 = Path(tempfile.mkdtemp(prefix=f"flutter6-{seed}-"))
        folder6 = write_demo(root6, seed=seed)
        _campaign(folder6, (0, 2, 4, 6), round(truth * 1.02, 3))
        part = _flutter(run(folder6, jobs=jobs, report=False))
        row = {"seed": seed, "truth": truth, "stop_06": part["stop"],
               "statement_06": part["statement"], "seconds": time.perf_counter() - t0}
        for k, v in full["onset"].items():
            q, lo, hi = v["q"], v["q_low"], v["q_high"]
            row[k] = {"q": q, "q_low": lo, "q_high": hi,
                      "err": None if q is None else (q - truth) / truth,
                      "covers": (lo is not None and lo <= truth
                                 and (hi is None or truth <= hi)) if v["found"] else False}
        rows.append(row)
        print(json.dumps(row), flush=True)
    out = {}
    for k in ("model", "damping", "margin"):
        errs = [abs(r[k]["err"]) for r in rows if k in r and r[k]["err"] is not None]
        cov = sum(bool(r.get(k, {}).get("covers")) for r in rows)
        out[k] = {"coverage": f"{cov}/{len(rows)}",
                  "found": sum(k in r and r[k]["err"] is not None for r in rows),
                  "median_abs_error_pct": 100 * float(np.median(errs)) if errs else math.nan,
                  "max_abs_error_pct": 100 * float(np.max(errs)) if errs else math.nan}
    out["stop_with_runs_to_0.6"] = f"{sum(r['stop_06'] for r in rows)}/{len(rows)}"
    out["seconds_per_seed"] = float(np.mean([r["seconds"] for r in rows]))
    print(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    argv = sys.argv[1:]
    jobs = 2
    if "--jobs" in argv:
        i = argv.index("--jobs")
        jobs = int(argv[i + 1])
        del argv[i:i + 2]
    main(int(argv[0]) if argv else 20, jobs)
