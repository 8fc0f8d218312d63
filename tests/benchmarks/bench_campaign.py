"""Benchmark: a generated 200-run campaign through ``sysid run``.

Run on demand: ``python tests/benchmarks/bench_campaign.py [N_RUNS]``. Writes a
campaign of N dwell runs (the demo's five dwell logs, copied under new ids and
``q_frac`` tags), ingests it once, then times the analyses (log decrement and
PSD peaks per run, one damping trend over all runs) from an empty results
folder with ``--jobs 1`` (the baseline, measured in the same run), ``--jobs 2``
and ``--scheduler local`` (a Dask LocalCluster of 2 workers), checks the three
give identical results, and times an unchanged rerun. Each configuration runs
in its own child process; peak memory is the child's ``ru_maxrss``.

``--loop [--baseline REF]`` times what a user waits for during a test campaign
(issue 21): a fresh ``sysid run`` of N runs (default 25) with its report, then the
rerun after one raw file changed, both ``--jobs 1``, as CPU seconds of the child
and its workers. With ``--baseline REF`` the same is done, interleaved, with the code
of git revision REF (exported to a temporary folder and put first on the child's
``PYTHONPATH``; same interpreter and packages): the ratio is old over new.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import resource
import shutil
import subprocess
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


LOOP_CHILD = """
import json, resource, sys, time
from pathlib import Path
sys.path.insert(0, sys.argv[2])
from bench_campaign import touch_one_raw_file
from sysid.campaign.runner import run

def cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime

def step(tag):
    c0, t0 = cpu(), time.perf_counter()
    res = run(sys.argv[1], jobs=1, report=True)
    return {tag + "_cpu": cpu() - c0, tag + "_wall": time.perf_counter() - t0,
            tag + "_failed": len(res.failed),
            tag + "_cached": sum(bool(o["cached"]) for o in res.outcomes),
            "tasks": len(res.outcomes)}

out = {"start_cpu": cpu()}
if sys.argv[3] == "fresh":
    out.update(step("fresh"))          # a fresh campaign, then in the same process
    touch_one_raw_file(Path(sys.argv[1]))
    out.update(step("warm"))           # the rerun after one raw file changed (--watch)
else:
    out.update(step("cold"))           # the rerun in a new process (sysid run)
print(json.dumps(out))
"""


def _loop_step(folder: Path, pythonpath: str | None, what: str) -> dict:
    """``run(folder, jobs=1, report=True)`` in a child: ``fresh`` (then, in the same
    process, the rerun after one raw file changed) or ``cold`` (a rerun in a new process)."""
    env = dict(os.environ, MPLBACKEND="Agg")
    if pythonpath:
        env["PYTHONPATH"] = pythonpath + os.pathsep + env.get("PYTHONPATH", "")
    # outside the checkout: `python -c` puts the working folder first on sys.path
    proc = subprocess.Popen([sys.executable, "-c", LOOP_CHILD, str(folder),
                             str(Path(__file__).parent), what],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                            cwd=str(folder.parent))
    out, err = proc.communicate()
    if proc.returncode:
        raise SystemExit(f"campaign run failed ({pythonpath or 'this tree'}):\n{err.decode()}")
    return json.loads(out.decode().strip().splitlines()[-1])


def touch_one_raw_file(folder: Path) -> str:
    """Change one sample of the first run's raw CSV (its last digit): a new file to the cache."""
    doc = tomllib.loads((folder / "campaign.toml").read_text())
    raw = folder / doc["runs"][0]["file"]
    lines = raw.read_text().splitlines(keepends=True)
    k = len(lines) // 2
    body = lines[k].rstrip("\n")
    last = body[-1]
    lines[k] = body[:-1] + ("1" if last != "1" else "2") + "\n"
    raw.write_text("".join(lines))
    return doc["runs"][0]["id"]


def loop(n_runs: int, baseline: str | None) -> None:
    """Fresh campaign and the one-file-change rerun, this tree against ``baseline``."""
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        src = build(tmp / "src", n_runs)
        trees = {"this tree": None}
        if baseline:
            from baseline_code import export

            trees[f"{baseline} (baseline)"] = str(export(baseline, tmp / "old-code"))
        folders = {}
        for k, name in enumerate(trees):          # one campaign folder per code
            folders[name] = tmp / f"code-{k}" / "big"
            shutil.copytree(src, folders[name])
        got: dict = {name: [] for name in trees}
        for _ in range(2):                        # interleaved: the same machine load
            for name, path in trees.items():
                shutil.rmtree(folders[name] / "results", ignore_errors=True)
                shutil.rmtree(folders[name] / "reports", ignore_errors=True)
                r = _loop_step(folders[name], path, "fresh")
                touch_one_raw_file(folders[name])   # a second change, for the new process
                r.update(_loop_step(folders[name], path, "cold"))
                got[name].append(r)
        print(f"{n_runs} runs (log decrement and PSD peaks each, one damping trend), "
              "--jobs 1, report on; best of 2; CPU s of the child (RUSAGE_SELF)")
        print(f"{'code':22} {'fresh':>7} {'one file, same process':>23} "
              f"{'one file, new process':>22} {'import':>7}")
        best = {}
        for name, runs in got.items():
            r = min(runs, key=lambda x: x["fresh_cpu"])
            best[name] = r["fresh_cpu"]
            warm, cold = min(x["warm_cpu"] for x in runs), min(x["cold_cpu"] for x in runs)
            print(f"{name:22} {r['fresh_cpu']:7.2f} {warm:9.2f} ({warm / r['fresh_cpu']:5.1%}) "
                  f"{r['warm_cached']:3d}/{r['tasks']} {cold:9.2f} ({cold / r['fresh_cpu']:5.1%})"
                  f" {r['cold_cached']:3d}/{r['tasks']} {r['start_cpu']:7.2f}")
            for x in runs:
                if x["fresh_failed"] or x["warm_failed"] or x["cold_failed"]:
                    print(f"  failed tasks: {x['fresh_failed']} fresh, {x['warm_failed']} "
                          f"and {x['cold_failed']} reruns")
                    break
        print("(the new-process rerun adds its own imports; the import column is the CPU "
              "before the first run)")
        if baseline:
            old_name = f"{baseline} (baseline)"
            print(f"fresh campaign: {best[old_name] / best['this tree']:.2f}x less CPU than "
                  f"{baseline} (target >= 2x); one-file rerun target <= 10 % of fresh")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("n_runs", nargs="?", type=int)
    ap.add_argument("--loop", action="store_true",
                    help="fresh campaign with report and the one-file-change rerun")
    ap.add_argument("--baseline", help="git revision to compare with (with --loop)")
    args = ap.parse_args()
    if args.loop:
        loop(args.n_runs or 25, args.baseline)
    else:
        main(args.n_runs or 200)
