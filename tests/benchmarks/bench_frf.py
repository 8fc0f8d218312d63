"""Benchmark: ``sysid frf`` against a plain scipy script, same file, same run.

1 reference x 16 responses, 10 minutes at 2048 Hz, nperseg 4096. Both run
as separate processes (import, read the Parquet file, estimate, write), so
the figures are whole-command wall times; peak memory is each child's
``ru_maxrss``. H1 of both must agree to 1e-10 (relative).

Run on demand (not collected by pytest)::

    python tests/benchmarks/bench_frf.py [--repeat 3] [--minutes 10]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

FS = 2048.0
NPERSEG = 4096
N_RESPONSES = 16

SCIPY_SCRIPT = textwrap.dedent('''
    import sys
    import numpy as np
    import pyarrow.parquet as pq
    import scipy.signal as ss

    path, out, nperseg = sys.argv[1], sys.argv[2], int(sys.argv[3])
    table = pq.read_table(path)
    meta_fs = 2048.0
    u = table.column("u").to_numpy()
    names = [n for n in table.column_names if n != "u"]
    H, C = [], []
    for name in names:
        y = table.column(name).to_numpy()
        f, pxy = ss.csd(u, y, meta_fs, nperseg=nperseg)
        _, pxx = ss.welch(u, meta_fs, nperseg=nperseg)
        _, cxy = ss.coherence(u, y, meta_fs, nperseg=nperseg)
        H.append(pxy / pxx)
        C.append(cxy)
    np.savez(out, freq=f, H=np.array(H), C=np.array(C))
''')


def make_file(path: Path, minutes: float) -> None:
    import scipy.signal as ss

    import sysid
    from sysid.io.parquet import write

    n = int(minutes * 60 * FS)
    rng = np.random.default_rng(0)
    u = rng.standard_normal(n)
    cols = [u]
    for k in range(N_RESPONSES):
        fn, zeta = 20.0 + 40.0 * k, 0.02
        w = 2 * np.pi * fn
        b, a, _ = ss.cont2discrete(([w * w], [1.0, 2 * zeta * w, w * w]), 1 / FS, method="foh")
        cols.append(ss.lfilter(np.ravel(b), a, u) + 0.05 * rng.standard_normal(n))
    names = ["u"] + [f"y{k + 1}" for k in range(N_RESPONSES)]
    write(sysid.Record(np.column_stack(cols), FS, names, kind="random", id="bench"), path)


def timed(cmd: list[str]) -> tuple[float, float]:
    """Wall time (s) and peak RSS (MiB) of one child process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    err = proc.stderr.read().decode() if proc.stderr else ""
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"command failed: {' '.join(cmd)}\n{err}")
    return wall, usage.ru_maxrss / 1024.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--minutes", type=float, default=10.0)
    args = ap.parse_args()
    sysid_exe = str(Path(sys.executable).with_name("sysid"))
    with tempfile.TemporaryDirectory(prefix="bench_frf_") as tmpdir:
        tmp = Path(tmpdir)
        data = tmp / "run.parquet"
        t0 = time.perf_counter()
        # in a child: Linux counts a parent's peak RSS into its children's ru_maxrss
        subprocess.run([sys.executable, "-c",
                        "import sys; sys.path.insert(0, sys.argv[1]); from bench_frf import "
                        "make_file; from pathlib import Path; make_file(Path(sys.argv[2]), "
                        "float(sys.argv[3]))", str(Path(__file__).parent), str(data),
                        str(args.minutes)], check=True)
        print(f"wrote {data.stat().st_size / 2**20:.0f} MiB test file in "
              f"{time.perf_counter() - t0:.1f} s")
        script = tmp / "scipy_frf.py"
        script.write_text(SCIPY_SCRIPT)
        outputs = [a for k in range(N_RESPONSES) for a in ("--output", f"y{k + 1}")]
        ours_cmd = [sysid_exe, "frf", str(data), "--input", "u", *outputs, "--nperseg",
                    str(NPERSEG), "--out", str(tmp / "h1.parquet"), "--json"]
        scipy_cmd = [sys.executable, str(script), str(data), str(tmp / "scipy.npz"),
                     str(NPERSEG)]
        ours, base = [], []
        for _ in range(args.repeat):          # interleaved: same machine load for both
            ours.append(timed(ours_cmd))
            base.append(timed(scipy_cmd))
        from sysid.io import read_frf

        h = read_frf(tmp / "h1.parquet")
        ref = np.load(tmp / "scipy.npz")
        # sysid drops the DC line (undefined after detrending)
        Href = ref["H"][:, 1:]
        Hours = h.data[:, 0, :]
        rel = np.max(np.abs(Hours - Href) / np.abs(Href))
        crel = np.max(np.abs(h.coherence[:, 0, :] - ref["C"][:, 1:]) / ref["C"][:, 1:])
        t_ours = min(w for w, _ in ours)
        t_base = min(w for w, _ in base)
        print(f"sysid frf : best {t_ours:6.2f} s of {args.repeat} "
              f"({', '.join(f'{w:.2f}' for w, _ in ours)}), peak RSS {max(m for _, m in ours):.0f} MiB")
        print(f"scipy     : best {t_base:6.2f} s of {args.repeat} "
              f"({', '.join(f'{w:.2f}' for w, _ in base)}), peak RSS {max(m for _, m in base):.0f} MiB")
        print(f"speed-up  : {t_base / t_ours:.2f}x (target >= 4x)")
        print(f"H1 max relative difference {rel:.2e}, coherence {crel:.2e} (must be < 1e-10)")
        assert rel < 1e-10 and crel < 1e-10
    engine_scaling(args.repeat)


def engine_scaling(repeat: int, minutes: float = 5.0) -> None:
    """The Welch engine in this process: one thread against all cores, 16 and 64 outputs.

    ``SYSID_THREADS=1`` is the one-thread baseline, measured in the same run; the
    figure is nanoseconds per sample per channel (best of ``repeat``).
    """
    from sysid.estimate import spectral

    n = int(minutes * 60 * FS)
    rng = np.random.default_rng(1)
    per_sample = {}
    print(f"engine ({spectral._engine_threads()} cores), {minutes:g} min at {FS:g} Hz, "
          f"nperseg {NPERSEG}, 1 reference:")
    for n_out in (16, 64):
        x = rng.standard_normal((n_out + 1, n))
        setup = spectral._setup(n, FS, spectral.WelchOptions(nperseg=NPERSEG), kind="random")
        best = {}
        for threads in ("1", ""):
            os.environ["SYSID_THREADS"] = threads
            times = []
            for _ in range(repeat):
                t0 = time.perf_counter()
                spectral._welch_engine(x, setup, range(1))
                times.append(time.perf_counter() - t0)
            best[threads] = min(times)
        os.environ.pop("SYSID_THREADS")
        per_sample[n_out] = best[""] / ((n_out + 1) * n) * 1e9
        print(f"  {n_out:2d} outputs: one thread {best['1']:.3f} s, all cores {best['']:.3f} s "
              f"= {best['1'] / best['']:.2f}x (target >= 1.5x); "
              f"{per_sample[n_out]:.1f} ns per sample and channel")
    print(f"  64 outputs cost {per_sample[64] / per_sample[16]:.2f}x per sample what 16 do "
          "(target <= 1)")


if __name__ == "__main__":
    main()
