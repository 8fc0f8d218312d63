"""Benchmark: a generated 200-run campaign through ``sysid run``.

Run on demand: ``python tests/benchmarks/bench_campaign.py [N_RUNS]``. Writes a
campaign of N dwell runs (the demo's five dwell logs, copied under new ids and
``q_frac`` tags), ingests it once, then times the analyses (log decrement and
PSD peaks per run, one damping trend over all runs) from an empty results
folder with ``--jobs 1`` (the baseline, measured in the same run), ``--jobs 2``
and ``--scheduler local`` (a Dask LocalCluster of 2 workers), checks the three
give identical results, and times an unchanged rerun. Each configuration runs
in its own child process; peak memory is the child's ``ru_maxrss``.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import resource
import shutil
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import tomli_w


def build(root: Path, n_runs: int) -> Path:
    from sysid.demo import write_demo

    demo = write_demo(root / "demo-src")
    doc = tomllib.loads((demo / "campaign.toml").read_text())
    dwells = [r for r in doc["runs"] if r["kind"] == "dwell"]
    folder = root / "experiments" / "big"
    (folder / "raw").mkdir(parents=True)
    runs = []
    for k in range(n_runs):
        src = dwells[k % len(dwells)]
        rid = f"dwell-{k:03d}"
        dst = f"raw/{rid}.csv"
        shutil.copy(demo / src["file"], folder / dst)
        runs.append({**src, "id": rid, "file": dst,
                     "tags": {**src["tags"], "q_frac": round(0.8 * k / n_runs, 4)}})
    analyses = [
        {"id": "damping", "type": "logdec", "select": {"kind": "dwell"}, "channel": "strain",
         "start": 16.0, "band": [0.8, 2.5]},
        {"id": "peaks", "type": "peaks", "select": {"kind": "dwell"}, "channel": "strain",
         "count": 2, "band": [0.5, 5.0]},
        {"id": "trend", "type": "trends", "of": "damping", "against": "q_frac"},
    ]
    (folder / "campaign.toml").write_text(tomli_w.dumps({"name": "big", "runs": runs,
                                                        "analyses": analyses}))
    return folder


def _child(folder: str, jobs: int, scheduler, queue) -> None:
    from sysid.campaign.runner import run

    t0 = time.perf_counter()
    res = run(folder, jobs=jobs, scheduler=scheduler, report=False)
    seconds = time.perf_counter() - t0
    queue.put({"seconds": seconds, "failed": len(res.failed),
               "cached": sum(o["cached"] for o in res.outcomes),
               "results": json.dumps({f"{o['analysis']}/{o['run']}": o["result"]
                                      for o in res.outcomes}, sort_keys=True),
               "maxrss_mib": (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
                              + resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024})


def measure(folder: Path, jobs: int, scheduler=None, fresh=True) -> dict:
    if fresh:
        shutil.rmtree(folder / "results", ignore_errors=True)
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_child, args=(str(folder), jobs, scheduler, q))
    p.start()
    out = q.get()
    p.join()
    return out


def _first_diff(x, y, path=""):
    """Where two JSON values first differ (for the report of a mismatch)."""
    if isinstance(x, dict) and isinstance(y, dict):
        for k in x:
            if k not in y or x[k] != y[k]:
                return _first_diff(x[k], y.get(k), f"{path}.{k}")
    if isinstance(x, list) and isinstance(y, list) and len(x) == len(y):
        for i, (u, v) in enumerate(zip(x, y)):
            if u != v:
                return _first_diff(u, v, f"{path}[{i}]")
    return None if x == y else f"{path}: {str(x)[:60]} != {str(y)[:60]}"


def main(n_runs: int = 200) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        folder = build(Path(tmp), n_runs)
        measure(folder, 1)                       # ingest once (not timed below)
        base = measure(folder, 1)
        two = measure(folder, 2)
        dask = measure(folder, 2, "local")
        rerun = measure(folder, 2, fresh=False)
        same = base["results"] == two["results"] == dask["results"]
        if not same:
            a, b2, c = (json.loads(r["results"]) for r in (base, two, dask))
            for k in a:
                if not (a[k] == b2[k] == c[k]):
                    print(f"differs: {k}: {_first_diff(a[k], b2[k])} / {_first_diff(a[k], c[k])}")
                    break
        print(f"{n_runs} runs, {n_runs * 2 + 1} tasks, on {mp.cpu_count()} cores")
        print(f"{'configuration':28} {'seconds':>8} {'vs jobs 1':>10} {'peak MiB':>9}")
        for name, r in (("--jobs 1 (baseline)", base), ("--jobs 2", two),
                        ("--scheduler local (2 workers)", dask), ("unchanged rerun", rerun)):
            print(f"{name:28} {r['seconds']:8.2f} {base['seconds'] / r['seconds']:9.2f}x "
                  f"{r['maxrss_mib']:9.0f}")
        print(f"identical results across jobs 1 / jobs 2 / dask: {same}; "
              f"failed: {base['failed']}, {two['failed']}, {dask['failed']}; "
              f"rerun cached {rerun['cached']} of {n_runs * 2 + 1}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 200)
