"""Ingest benchmark: a >= 1 GB CSV log into the Parquet store.

Compares ``sysid.store.ingest_file`` (streaming: parse, check NaN/time base,
hash, write Parquet with metadata) with pyarrow's own ``read_csv`` +
``write_table`` on the same file, each in a fresh subprocess in the same run,
and prints wall times, the throughput ratio and each process's peak memory.

Run on demand::

    python tests/benchmarks/bench_ingest.py [--size-gb 1.0] [--dir /tmp]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv

N_CHANNELS = 16

SYSID = """
import resource, sys, time
from sysid import store
t = time.perf_counter()
e = store.ingest_file(sys.argv[1], sys.argv[2], kind="sweep")
dt = time.perf_counter() - t
print(dt, e.n_samples, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""

PYARROW = """
import resource, sys, time
import pyarrow.csv as pacsv, pyarrow.parquet as pq
t = time.perf_counter()
table = pacsv.read_csv(sys.argv[1])
pq.write_table(table, sys.argv[2])
dt = time.perf_counter() - t
print(dt, table.num_rows, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def make_csv(path: Path, size_gb: float, fs: float = 2048.0) -> int:
    """Write a sweep-like log of about ``size_gb`` GB; return the number of rows."""
    rng = np.random.default_rng(0)
    rows = 0
    chunk = 200_000
    names = ["time_s"] + [f"ch{k} [m/s^2]" for k in range(N_CHANNELS)]
    with open(path, "wb") as f:
        first = True
        while f.tell() < size_gb * 1e9:
            t = (rows + np.arange(chunk)) / fs
            cols = [pa.array(t)] + [pa.array(np.round(rng.standard_normal(chunk), 6))
                                    for _ in range(N_CHANNELS)]
            buf = pa.BufferOutputStream()
            pacsv.write_csv(pa.Table.from_arrays(cols, names=names), buf,
                            write_options=pacsv.WriteOptions(include_header=first,
                                                             quoting_style="none"))
            f.write(buf.getvalue().to_pybytes())
            first = False
            rows += chunk
    return rows


def run(code: str, *args: str) -> tuple[float, int, float]:
    out = subprocess.run([sys.executable, "-c", code, *args], check=True,
                         capture_output=True, text=True).stdout.split()
    return float(out[0]), int(out[1]), int(out[2]) / 1024  # s, rows, MiB


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size-gb", type=float, default=1.0)
    ap.add_argument("--dir", default=None)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(dir=args.dir) as d:
        d = Path(d)
        src = d / "big_sweep.csv"
        # in a child: Linux counts a parent's peak RSS into its children's ru_maxrss
        rows = int(subprocess.run(
            [sys.executable, "-c", "import sys; sys.path.insert(0, sys.argv[1]); "
             "from bench_ingest import make_csv; from pathlib import Path; "
             "print(make_csv(Path(sys.argv[2]), float(sys.argv[3])))",
             str(Path(__file__).parent), str(src), str(args.size_gb)],
            check=True, capture_output=True, text=True).stdout.split()[-1])
        size = src.stat().st_size
        best = {"sysid": None, "pyarrow": None}
        for _ in range(args.repeat):
            for name, code, out in (("pyarrow", PYARROW, str(d / "pa.parquet")),
                                    ("sysid", SYSID, str(d / "store"))):
                if name == "sysid":
                    (d / "store" / "big_sweep.parquet").unlink(missing_ok=True)
                r = run(code, str(src), out)
                if best[name] is None or r[0] < best[name][0]:
                    best[name] = r
        (ts, ns, ms), (tp, n_pa, mp) = best["sysid"], best["pyarrow"]
        assert ns == n_pa == rows, (ns, n_pa, rows)
        res = {
            "file_gb": size / 1e9, "rows": rows, "channels": N_CHANNELS,
            "sysid_s": ts, "pyarrow_s": tp,
            "sysid_mb_per_s": size / 1e6 / ts, "pyarrow_mb_per_s": size / 1e6 / tp,
            "throughput_ratio": tp / ts,
            "sysid_peak_mib": ms, "pyarrow_peak_mib": mp,
        }
        print(json.dumps(res, indent=1))
        print(f"sysid ingest {res['sysid_mb_per_s']:.0f} MB/s vs pyarrow read_csv+write_table "
              f"{res['pyarrow_mb_per_s']:.0f} MB/s: ratio {res['throughput_ratio']:.2f} "
              f"(target >= 0.5); peak memory {ms:.0f} MiB (target < 1024) vs {mp:.0f} MiB")


if __name__ == "__main__":
    started = time.time()
    main()
    print(f"benchmark wall time {time.time() - started:.0f} s")
