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


def _module():
    spec = importlib.util.spec_from_file_location("coverage_spectral", _PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def rows():
    return _module().run(40, 1)


@pytest.fixture(scope="module")
def peak_rows():
    # half the peaks are too narrow for the smoothing and have no σ: 160 draws give ~80
    return _module().run(160, 1, only="psd_peak")


def _cover(rows, estimator, k=1.645):
    z = [abs(r["estimate"] - r["truth"]) / r["std"] for r in rows
         if r["estimator"] == estimator and r["std"] is not None and np.isfinite(r["std"])
         and r["std"] > 0]
    return float(np.mean(np.asarray(z) <= k)), len(z)


# welch_frf: 120 lines, of which those inside a resonance the default segments do not
# resolve (ζ under ~1 %) have no σ (about a third of the peak lines)
def test_welch_frf_coverage_in_band(rows):
    c, n = _cover(rows, "welch_frf")
    assert n >= 80
    assert 0.75 <= c <= 0.99


def test_psd_peak_coverage_in_band(peak_rows):
    """The parabola's σ over the peak's top counts the window's correlation of
    neighbouring lines (Hann: 0.44). Seed 1: 78 peaks with a σ, 0.91 covered at 1.645σ,
    median |z| 0.66; as if the lines were independent: 0.81 and 0.88."""
    c, n = _cover(peak_rows, "psd_peak")
    assert n >= 60
    assert 0.85 <= c <= 0.99
    assert 0.5 <= _median_z(peak_rows, "psd_peak") <= 0.8


def _median_z(rows, estimator):
    return float(np.median([abs(r["estimate"] - r["truth"]) / r["std"] for r in rows
                            if r["estimator"] == estimator and r["std"] is not None]))


def test_sweep_frf_sigma_is_null(rows):
    sweep = [r for r in rows if r["estimator"] == "sweep_frf"]
    assert sweep and all(r["std"] is None or not np.isfinite(r["std"]) for r in sweep)
