"""Coverage of the flutter predictors' 90 % intervals, the fast version of
``bench_coverage.py --only flutter`` (issue 18): fixed seeds, 40 draws of a typical
section with a new onset, a new number of runs and new per-run mode noise each draw.

The row's std is the interval's half width over 1.645 (see the draw module), so the
1.645σ coverage is that of the interval's width; a regression to intervals from the
stated stds alone (no reduced chi-square scaling: the draws state stds 0.5-4x off)
falls below 0.75. The damping extrapolation is not held here: on a hump mode its
interval misses (0.78 at 1.645σ over 200 draws, where it predicts at all; see
``bench_coverage.py``).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

DRAWS = Path(__file__).resolve().parents[1] / "benchmarks" / "coverage" / "flutter.py"


@pytest.fixture(scope="module")
def rows():
    spec = importlib.util.spec_from_file_location("coverage_flutter", DRAWS)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.run(40, 20261222)


def _z(rows, estimator):
    sel = [r for r in rows if r["estimator"] == estimator and r["std"] is not None]
    return np.array([abs(r["estimate"] - r["truth"]) / r["std"] for r in sel])


def test_flutter_margin_interval_covers(rows):
    z = _z(rows, "margin")
    assert z.size >= 35                          # an open or missing interval is rare
    assert 0.75 <= np.mean(z <= 1.645) <= 0.99
