"""Benchmark: the report's build time, HTML against PDF, on the demo campaign.

Run on demand: ``python tests/benchmarks/bench_report.py [--old CHECKOUT] [--repeat 3]``.
Writes the demo campaign into a temporary folder, runs it once and keeps the sections
its report was built from (59 task figures, 43 pages). Then, each in its own child
process and repeated, renders those sections to HTML (the baseline, measured in the
same run), to the PDF (Typst), and with ``--old`` to the PDF of another checkout's
``sysid/report/render.py`` (the matplotlib page layout before Typst: ``git worktree
add /tmp/old 490c8f7~1``), and prints the median CPU and wall seconds, each as a
ratio to the HTML's, the peak resident memory of each child and the file size.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = r"""
import json, os, pickle, resource, sys, time
sections, meta = pickle.load(open(sys.argv[1], "rb"))
kind, out = sys.argv[2], sys.argv[3]
if kind == "old":
    src = open(os.path.join(sys.argv[4], "sysid", "report", "render.py")).read()
    mod = type(sys)("sysid.report.oldrender")
    mod.__package__ = "sysid.report"
    exec(compile(src, "old render.py", "exec"), mod.__dict__)
    fn = mod.render_pdf
else:
    from sysid.report import render
    fn = render.render_html if kind == "html" else render.render_pdf
import matplotlib
matplotlib.use("Agg")
c0, t0 = time.process_time(), time.perf_counter()
fn(sections, out, meta)
print(json.dumps({"cpu": time.process_time() - c0, "wall": time.perf_counter() - t0,
                  "rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "bytes": os.path.getsize(out)}))
"""

KEEP = r"""
import pickle, sys
import sysid.report
import sysid.report.render
real, kept = sysid.report.render.render_pdf, sys.argv[1]
def keep(sections, path, meta):
    with open(kept, "wb") as fh:
        pickle.dump((sections, meta), fh)
    return real(sections, path, meta)
sysid.report.render_pdf = sysid.report.render.render_pdf = keep
from sysid.cli import main
sys.argv = ["sysid", "run", sys.argv[2]]
try:
    main()
except SystemExit:
    pass
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", help="a checkout whose render_pdf to time as well")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    with tempfile.TemporaryDirectory() as tmp:
        pkl = Path(tmp) / "sections.pkl"
        # the demo written and run, then its report rebuilt here to keep its sections
        subprocess.run([sys.executable, "-m", "sysid", "demo", "--root", str(Path(tmp) / "d")],
                       check=True, env=env, capture_output=True)
        (Path(tmp) / "d" / "reports" / "demo" / ".sysid-report.json").unlink()
        proc = subprocess.run([sys.executable, "-c", KEEP, str(pkl),
                               str(Path(tmp) / "d" / "experiments" / "demo")],
                              env=env, capture_output=True, text=True)
        if not pkl.is_file():
            sys.exit(f"the demo's report was not rebuilt: {proc.stdout[-800:]}{proc.stderr[-800:]}")
        sections, _ = pickle.loads(pkl.read_bytes())
        print(f"# demo report: {len(sections)} sections, "
              f"{sum(len(s.figures) for s in sections)} figures")
        kinds = [("html", "HTML (baseline)", "r.html"), ("pdf", "PDF, Typst", "r.pdf")]
        if a.old:
            kinds.append(("old", f"PDF, {a.old}", "old.pdf"))
        runs: dict[str, list[dict]] = {k: [] for k, _, _ in kinds}
        for _ in range(a.repeat):                       # interleaved, medians below
            for kind, _, name in kinds:
                args = [sys.executable, "-c", CHILD, str(pkl), kind, str(Path(tmp) / name)]
                if kind == "old":
                    args.append(a.old)
                proc = subprocess.run(args, check=True, env=env, capture_output=True,
                                      text=True)
                runs[kind].append(json.loads(proc.stdout.strip().splitlines()[-1]))
    med = {k: {f: statistics.median(r[f] for r in v) for f in v[0]} for k, v in runs.items()}
    base = med["html"]
    print(f"{'renderer':28s} {'cpu s':>7s} {'wall s':>7s} {'cpu/html':>9s} {'peak RSS':>9s}"
          f" {'size':>8s}")
    for kind, label, _ in kinds:
        m = med[kind]
        print(f"{label:28s} {m['cpu']:7.2f} {m['wall']:7.2f} {m['cpu'] / base['cpu']:8.1f}x"
              f" {m['rss_mib']:6.0f} MiB {m['bytes'] / 1e6:6.2f} MB")
    if a.old:
        print(f"Typst PDF against the old PDF: {med['old']['cpu'] / med['pdf']['cpu']:.1f}x "
              f"less CPU, {med['old']['wall'] / med['pdf']['wall']:.1f}x less wall")


if __name__ == "__main__":
    main()
