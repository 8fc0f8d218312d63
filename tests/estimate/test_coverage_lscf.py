"""The LSCF σ of frequency and damping covers the truth (issue 18): a fast version of
``tests/benchmarks/coverage/lscf.py`` (fixed seeds, simulated impact tests)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "coverage" / "lscf.py"


def _family():
    spec = importlib.util.spec_from_file_location("coverage_lscf", PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def rows():
    return _family().run(24, seed=7)


@pytest.mark.parametrize("parameter", ["freq_hz", "zeta"])
def test_lscf_sigma_covers(rows, parameter):
    sel = [r for r in rows if r["parameter"] == parameter]
    with_std = [r for r in sel if r["std"] is not None]
    assert len(sel) >= 40 and len(with_std) >= 0.75 * len(sel)
    z = np.array([abs(r["estimate"] - r["truth"]) / r["std"] for r in with_std])
    cover = float(np.mean(z <= 1.645))
    assert 0.75 <= cover <= 0.99, (parameter, cover)
