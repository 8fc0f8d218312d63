"""Benchmark: how soon ``sysid run --watch`` picks up a run file once it is complete.

Run on demand: ``python tests/benchmarks/bench_watch.py [--settle S] [--interval S]``.
Builds a campaign of three demo dwells and their damping trend, watches it (in a
thread, as ``tests/campaign/test_watch.py`` does), adds a fourth dwell to the manifest
and writes its file in ten chunks over about 2 s, then prints the seconds from the
file's completion to its result and to the cycle's end. The baseline, measured in
the same run, is what the cycle must do at least: ``--settle`` + ``--interval`` plus
an unwatched ``sysid run`` of the same change (timed on a copy). Once a test
assertion ("within 5 s"); on a loaded machine it is a figure, not pass/fail.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import threading
import time
import tomllib
from pathlib import Path

import tomli_w

ANALYSES = [
    {"id": "dwell-damping", "type": "logdec", "select": {"kind": "dwell"},
     "channel": "strain", "start": 16.0, "band": [0.8, 2.5]},
    {"id": "damping-trend", "type": "trends", "of": "dwell-damping", "quantity": "zeta",
     "against": "q_frac"},
]
START = ["dwell-q00", "dwell-q04", "dwell-q06"]
NEW = "dwell-q08"


def build(demo: Path, folder: Path) -> dict:
    """The watched campaign in ``folder``; returns the manifest entry of the run to add."""
    doc = tomllib.loads((demo / "campaign.toml").read_text())
    runs = {r["id"]: r for r in doc["runs"]}
    (folder / "raw").mkdir(parents=True)
    for rid in START:
        shutil.copy2(demo / runs[rid]["file"], folder / runs[rid]["file"])
    (folder / "campaign.toml").write_text(tomli_w.dumps(
        {"name": "bench", "runs": [runs[r] for r in START], "analyses": ANALYSES}))
    return runs[NEW]


def add_run(folder: Path, run: dict) -> None:
    doc = tomllib.loads((folder / "campaign.toml").read_text())
    doc["runs"].append(run)
    (folder / "campaign.toml").write_text(tomli_w.dumps(doc))


def baseline(demo: Path, folder: Path, run: dict) -> float:
    """Seconds of an unwatched ``sysid run`` after the same change, on a copy."""
    from sysid.campaign.runner import run as run_campaign

    copy = folder.parent / "baseline"
    shutil.copytree(folder, copy)
    add_run(copy, run)
    shutil.copy2(demo / run["file"], copy / run["file"])
    t0 = time.perf_counter()
    run_campaign(copy, reports_dir=folder.parent / "baseline-report")
    return time.perf_counter() - t0


def main(settle: float, interval: float) -> None:
    from sysid.campaign.runner import run as run_campaign
    from sysid.campaign.watch import watch
    from sysid.demo import write_demo

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        demo = write_demo(root / "demo-src")
        folder = root / "experiments" / "bench"
        new = build(demo, folder)
        run_campaign(folder)                             # the watch starts from a cached state
        base = settle + interval + baseline(demo, folder, new)
        cycles: list = []
        stop = threading.Event()
        thread = threading.Thread(target=watch, args=(folder,), daemon=True, kwargs=dict(
            interval=interval, settle=settle, stop=stop,
            on_cycle=lambda c: cycles.append((time.time(), c))))
        thread.start()
        while not cycles:
            time.sleep(0.05)
        add_run(folder, new)
        data = (demo / new["file"]).read_bytes()
        with open(folder / new["file"], "wb") as f:
            for k in range(10):
                f.write(data[k * len(data) // 10:(k + 1) * len(data) // 10])
                f.flush()
                time.sleep(0.2)
        t_complete = time.time()
        while not any(c.result is not None and any(e.id == NEW for e in c.result.runs)
                      for _, c in cycles):
            time.sleep(0.05)
        t_done = next(t for t, c in cycles if c.result is not None
                      and any(e.id == NEW for e in c.result.runs))
        summary = folder / "results" / "dwell-damping" / NEW / "summary.json"
        analysed = summary.stat().st_mtime - t_complete
        stop.set()
        thread.join()
    print(f"--settle {settle:g} s, --interval {interval:g} s")
    print(f"{'after the file was complete':34} {'seconds':>8} {'vs baseline':>12}")
    for name, s in (("baseline (settle+interval+run)", base), ("its result written", analysed),
                    ("the cycle done (report too)", t_done - t_complete)):
        print(f"{name:34} {s:8.2f} {s / base:11.2f}x")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--settle", type=float, default=1.0)
    ap.add_argument("--interval", type=float, default=0.2)
    args = ap.parse_args()
    main(args.settle, args.interval)
