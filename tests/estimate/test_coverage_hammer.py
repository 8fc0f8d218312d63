"""Fast coverage of the hammer σ (issue 18): 40 fixed draws of the coverage family
``tests/benchmarks/coverage/hammer.py`` (1-5 hits, zeta 0.3-8 %, SNR 20-50 dB,
hits that may still ring). The σ of one hit's spread (sqrt(n) too large) or a
formal-only σ (far too small) leaves the band."""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "coverage" / "hammer.py"


@pytest.fixture(scope="module")
def rows():
    spec = importlib.util.spec_from_file_location("coverage_hammer", PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.run(40, 7)


@pytest.mark.parametrize("parameter", ["freq_hz", "zeta"])
def test_hammer_sigma_covers_at_its_nominal_rate(rows, parameter):
    sel = [r for r in rows if r["parameter"] == parameter]
    assert len(sel) >= 60                       # ~2 modes per draw found
    assert all(r["std"] is not None and math.isfinite(r["std"]) and r["std"] > 0 for r in sel)
    z = np.array([abs(r["estimate"] - r["truth"]) / r["std"] for r in sel])
    assert 0.75 <= np.mean(z <= 1.645) <= 0.99
    assert 0.3 <= np.median(z) <= 1.2           # calibrated: 0.674
