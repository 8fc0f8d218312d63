"""Benchmark: how long the MAT reader takes to refuse what it must refuse.

Run on demand: ``python tests/benchmarks/bench_read_limits.py``. Times, each in the
same run and against the read of a valid file of the same kind (the baseline):

- the damaged v7.3 files of ``tests/data/mat`` that hang or crash libhdf5, refused
  when the child process reading them reaches ``V73_TIMEOUT_S`` (set to 2 s here, as
  in ``tests/io/test_mat.py``) or dies;
- a MAT v5 zlib bomb (a 40 MB variable in ~40 kB) refused from its tag under a
  16 MiB budget, against reading the same file with room for it.

These were test assertions once ("< 10 s"); on a loaded machine they are figures.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.io import savemat

DATA = Path(__file__).resolve().parents[1] / "data" / "mat"


def _seconds(fn) -> tuple[float, str]:
    t0 = time.perf_counter()
    try:
        fn()
        outcome = "read"
    except Exception as exc:  # noqa: BLE001 - the outcome is printed, whatever it is
        outcome = type(exc).__name__
    return time.perf_counter() - t0, outcome


def main() -> None:
    import sysid
    from sysid.io import mat

    rows = []
    mat.V73_TIMEOUT_S = 2.0
    base, _ = _seconds(lambda: sysid.read(DATA / "v73_plain.mat"))
    rows.append(("v7.3 valid (baseline)", base, base, "read"))
    for name in ("damaged_attribute_hang.mat", "damaged_attribute_crash.mat"):
        s, out = _seconds(lambda: sysid.read(DATA / name))
        rows.append((f"v7.3 {name}", s, base, out))
    with tempfile.TemporaryDirectory() as tmp:
        bomb = Path(tmp) / "bomb.mat"
        savemat(bomb, {"u": np.zeros((5_000_000, 1)), "fs": 100.0}, do_compression=True)
        full, _ = _seconds(lambda: sysid.read(bomb))
        rows.append(("v5 40 MB variable (baseline)", full, full, "read"))
        real = mat._memory_budget
        mat._memory_budget = lambda: 4 * (16 << 20)
        try:
            s, out = _seconds(lambda: sysid.read(bomb))
        finally:
            mat._memory_budget = real
        rows.append(("v5 same, 16 MiB budget", s, full, out))
    print(f"{'file':40} {'seconds':>8} {'vs baseline':>12}  outcome")
    for name, s, b, out in rows:
        print(f"{name:40} {s:8.3f} {s / b:11.2f}x  {out}")


if __name__ == "__main__":
    main()
