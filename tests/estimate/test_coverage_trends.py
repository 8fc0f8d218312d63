"""Fast coverage of the trend slope and the compare difference (issue 18).

The draws are those of ``tests/benchmarks/coverage/trends.py`` (per-run σ right in
half the draws, too small in the other half): 40 draws, fixed seed; the 90 %
interval must cover 0.75-0.99 so that a regression to formal-only σ fails.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

DRAWS = Path(__file__).resolve().parents[1] / "benchmarks" / "coverage" / "trends.py"


def _load():
    spec = importlib.util.spec_from_file_location("coverage_trends_draws", DRAWS)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def rows():
    return _load().run(40, 7)


@pytest.mark.parametrize("estimator, parameter", [("trend", "slope"),
                                                  ("compare", "difference")])
def test_ninety_percent_interval_covers(rows, estimator, parameter):
    sel = [r for r in rows if r["estimator"] == estimator and r["parameter"] == parameter]
    assert len(sel) == 40 and all(r["std"] is not None and r["std"] > 0 for r in sel)
    z = np.array([abs(r["estimate"] - r["truth"]) / r["std"] for r in sel])
    assert 0.75 <= np.mean(z <= 1.645) <= 0.99
