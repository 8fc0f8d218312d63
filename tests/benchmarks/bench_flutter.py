"""Flutter-onset benchmarks: the demo's envelope analysis in CPU-s and in either unit
of its dynamic-pressure tag (issues 18 and 21), and the predictors over demo seeds
(issue 12's acceptance figures).

``python tests/benchmarks/bench_flutter.py [--root DIR]`` (the default): the demo's
``envelope`` analysis run through the library (:func:`sysid.envelope.flutter` on the
per-run modes the campaign's ``pitch-modes`` and ``bending-modes`` wrote, the sweeps
and the model file), once with ``q_frac`` as tagged and once with the tag in Pa
(q_frac 1 taken as 1 kPa, so x 1000), printing the CPU-s of each, the onsets and
intervals against ``truth.json`` and their relative differences between the units.
Without ``--root`` the demo is written to a temporary folder first (about a minute).

``python tests/benchmarks/bench_flutter.py --seeds N [--jobs N]``: for each seed the
demo campaign's clearance series (elevator and aileron sweeps at q_frac 0..1), the
per-run modal fits and the ``flutter`` analysis, run as a campaign without a report;
then the same with the runs up to q_frac 0.6 only and a next step just beyond the
true onset. Prints, per predictor, the coverage of the true onset by the 90% interval
and the median error, and whether the reduced series says stop on every seed (about
a minute per seed on 2 cores).
"""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
import time
import tomllib
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import tomli_w  # noqa: E402

QS = (0, 2, 4, 6, 8, 10)
#: the demo's q_frac as a pressure: 1 kPa at q_frac 1 (so "Pa" is x1000 of "kPa")
KPA_PER_QFRAC = 1.0


def demo_inputs(folder: Path, analysis: str = "envelope") -> dict:
    """What the campaign hands the ``flutter`` analysis of ``folder``: upstream results,
    tags, records and the model (the per-run modal analyses must have run)."""
    from sysid.campaign.cache import read_summary
    from sysid.campaign.manifest import load
    from sysid.io import read, read_model
    from sysid.store import run_path

    camp = load(folder)
    spec = next(a for a in camp.analyses if a.id == analysis)
    ups = []
    for of in spec.of:
        up = next(a for a in camp.analyses if a.id == of)
        for r in up.runs:
            s = read_summary(folder / "results" / of / r)
            ups.append({"run": r, "analysis": of, "result": None if s is None else s["result"]})
    records = []
    for r in spec.runs:
        rec = read(run_path(camp.store_dir, r))
        rec.id = rec.id or r
        records.append(rec)
    tags = {r.id: dict(r.tags) for r in camp.runs}
    model = read_model(folder / spec.params["model"])
    return {"upstream": ups, "tags": tags, "records": records, "model": model,
            "params": dict(spec.params), "against": spec.params["against"],
            "pair": spec.params["pair"]}


def run_in_unit(inp: dict, scale: float) -> tuple[dict, float]:
    """The flutter analysis with the tag multiplied by ``scale``: (onsets in the tag's
    unit of q_frac, CPU-s)."""
    from sysid.envelope import flutter

    against = inp["against"]
    tags = {r: {**t, against: t[against] * scale} if against in t else dict(t)
            for r, t in inp["tags"].items()}
    p = dict(inp["params"])
    for k in ("next", "q_max"):
        if p.get(k) is not None:
            p[k] = p[k] * scale
    t0 = time.process_time()
    res = flutter(inp["upstream"], tags, against=against, pair=inp["pair"],
                  records=inp["records"], model=inp["model"], params=p)
    cpu = time.process_time() - t0
    onset = {k: {f: (None if v[f] is None else v[f] / scale) for f in ("q", "q_low", "q_high")}
             for k, v in res.summary()["onset"].items()}
    return onset, cpu


def demo_units(root: Path | None) -> dict:
    if root is None:
        from sysid.demo import write_demo
        from sysid.campaign.runner import run

        root = Path(tempfile.mkdtemp(prefix="flutter-demo-"))
        folder = write_demo(root)
        _campaign(folder, QS, None)
        run(folder, jobs=2, report=False)
    else:
        folder = root / "experiments" / "demo" if (root / "experiments").is_dir() else root
    truth = json.loads((folder / "truth.json").read_text())["flutter"]["onset_q_frac"]
    inp = demo_inputs(folder)
    out = {"truth_q_frac": truth}
    for unit, scale in (("q_frac", 1.0), ("Pa", 1000.0 * KPA_PER_QFRAC)):
        onset, cpu = run_in_unit(inp, scale)
        out[unit] = {"cpu_s": round(cpu, 2), "onset": onset,
                     "error_pct": {k: None if v["q"] is None else 100 * (v["q"] / truth - 1)
                                   for k, v in onset.items()}}
        print(json.dumps({unit: out[unit]}), flush=True)
    diff = {}
    for k in out["q_frac"]["onset"]:
        a, b = out["q_frac"]["onset"][k], out["Pa"]["onset"][k]
        diff[k] = {f: None if a[f] is None or b[f] is None else abs(b[f] / a[f] - 1)
                   for f in ("q", "q_low", "q_high")}
    out["relative_difference_between_units"] = diff
    print(json.dumps({"truth_q_frac": truth, "relative_difference_between_units": diff},
                     indent=1))
    return out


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


def seeds(n_seeds: int = 20, jobs: int = 2) -> dict:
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

    def option(name, default, kind):
        if name in argv:
            i = argv.index(name)
            value = kind(argv[i + 1])
            del argv[i:i + 2]
            return value
        return default

    jobs = option("--jobs", 2, int)
    n = option("--seeds", 0, int)
    root = option("--root", None, Path)
    if n:
        seeds(n, jobs)
    else:
        demo_units(root)
