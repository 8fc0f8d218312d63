"""Benchmark: ``sysid demo`` end to end, and an unchanged rerun of its campaign.

Run on demand: ``python tests/benchmarks/bench_demo.py``. In the same run, as the
baseline, times a fixed scipy workload (Welch spectra and a least-squares fit of
the size the demo's analyses make, in a fresh interpreter), then ``sysid demo``
(write the campaign, ingest, every analysis, the report) and ``sysid run`` on the
unchanged campaign (every result and the report cached), each in its own child
process, and prints the seconds, each as a ratio to the baseline, and the speed-up
of the cached rerun. These were test assertions once ("< 90 s", ">= 20x"); on a
loaded machine they are figures to compare, not pass/fail.

``--baseline REF`` (issue 21) also times ``sysid demo`` with the code of git revision
REF (exported to a temporary folder, first on the child's ``PYTHONPATH``; same
interpreter and packages), interleaved with this tree's ``sysid demo`` (its default
``--jobs``: the cores) and ``sysid demo --jobs 1``, twice each, and prints the best
wall and CPU seconds of each and the speed-up over REF.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BASELINE = """
import numpy as np
from scipy import linalg, signal
rng = np.random.default_rng(0)
x = rng.standard_normal((8, 600_000))
for _ in range(5):
    signal.welch(x, fs=200.0, nperseg=4096, axis=-1)
    signal.csd(x[0], x[1:], fs=200.0, nperseg=4096)
a = rng.standard_normal((4000, 200))
for _ in range(20):
    linalg.lstsq(a, a[:, 0])
"""


def _timed(args: list[str], env: dict, cwd: str | None = None
           ) -> tuple[float, subprocess.CompletedProcess]:
    """(wall seconds, the finished process) of one child process."""
    t0 = time.perf_counter()
    proc = subprocess.run(args, capture_output=True, text=True, env=env, cwd=cwd)
    seconds = time.perf_counter() - t0
    if proc.returncode != 0:
        sys.exit(f"{' '.join(args[1:])} exited {proc.returncode}: {proc.stderr[-2000:]}")
    return seconds, proc


def _demo_cpu(args: list[str], env: dict) -> tuple[float, float]:
    """(wall, CPU seconds of the child and every process it waited for) of one demo
    (a worker forked by the fork server is not counted: CPU is the main process's)."""
    import resource

    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    # outside the checkout: `python -m` puts the working folder first on sys.path
    wall, _ = _timed(args, env, cwd=tempfile.gettempdir())
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def against(baseline: str, repeat: int = 2) -> None:
    """``sysid demo`` of this tree against the code of ``baseline``, interleaved."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    py = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        from baseline_code import export

        old_env = dict(env, PYTHONPATH=str(export(baseline, tmp / "old-code")))
        cases = {f"{baseline} sysid demo": ([], old_env), "sysid demo": ([], env),
                 "sysid demo --jobs 1": (["--jobs", "1"], env)}
        best: dict = {}
        for k in range(repeat):
            for name, (extra, e) in cases.items():
                root = tmp / f"run-{k}-{len(best.get(name, []))}-{name.split()[0]}"
                got = _demo_cpu([py, "-m", "sysid", "demo", "--root", str(root), *extra], e)
                best.setdefault(name, []).append(got)
                shutil.rmtree(root, ignore_errors=True)
    print(f"sysid demo, best of {repeat}, interleaved, on {os.cpu_count()} cores")
    print(f"{'code':30} {'wall s':>7} {'CPU s':>7} {'wall vs old':>12}")
    ref = min(w for w, _ in best[f"{baseline} sysid demo"])
    for name, runs in best.items():
        wall, cpu = min(runs)
        print(f"{name:30} {wall:7.1f} {min(c for _, c in runs):7.1f} {ref / wall:11.2f}x")


def main() -> None:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    py = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        base, _ = _timed([py, "-c", BASELINE], env)
        demo, proc = _timed([py, "-m", "sysid", "demo", "--root", str(root), "--json"], env)
        out = json.loads(proc.stdout)
        folder = root / "experiments" / "demo"
        rerun, proc = _timed([py, "-m", "sysid", "run", str(folder), "--json"], env)
        again = json.loads(proc.stdout)
    cached = sum(a["cached"] for a in again["analyses"])
    print(f"demo: {len(out['analyses'])} analysis results, {len(out['runs'])} runs, "
          f"failed {out['failed']}, on {os.cpu_count()} cores")
    print(f"{'step':34} {'seconds':>8} {'vs baseline':>12}")
    for name, s in (("scipy workload (baseline)", base), ("sysid demo (everything)", demo),
                    ("sysid run, unchanged (cached)", rerun)):
        print(f"{name:34} {s:8.2f} {s / base:11.2f}x")
    print(f"cached rerun: {demo / rerun:.1f}x faster than the demo; "
          f"{cached} of {len(again['analyses'])} results cached")


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--baseline":
        against(sys.argv[2])
    else:
        main()
