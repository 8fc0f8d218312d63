"""Fast coverage of the spectral family's sigma (issue 18): 40 fixed-seed draws of
``tests/benchmarks/coverage/spectral.py``; the 1.645-sigma coverage of the PSD peak
frequency and of the Welch |H| lies in 0.75-0.99 (a formal-only sigma falls out), and
the full-record sweep FRF gives no sigma (null) rather than a small one."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "coverage" / "spectral.py"


@pytest.fixture(scope="module")
def rows():
    spec = importlib.util.spec_from_file_location("coverage_spectral", _PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.run(40, 1)


def _cover(rows, estimator, k=1.645):
    z = [abs(r["estimate"] - r["truth"]) / r["std"] for r in rows
         if r["estimator"] == estimator and r["std"] is not None and np.isfinite(r["std"])
         and r["std"] > 0]
    return float(np.mean(np.asarray(z) <= k)), len(z)


@pytest.mark.parametrize("estimator, least", [("psd_peak", 10), ("welch_frf", 100)])
def test_coverage_in_band(rows, estimator, least):
    c, n = _cover(rows, estimator)
    assert n >= least
    assert 0.75 <= c <= 0.99


def test_sweep_frf_sigma_is_null(rows):
    sweep = [r for r in rows if r["estimator"] == "sweep_frf"]
    assert sweep and all(r["std"] is None or not np.isfinite(r["std"]) for r in sweep)
