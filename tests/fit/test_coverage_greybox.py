"""Fast coverage of the grey-box σ (issue 18) and the line-correlation factor of
the frequency-stage covariance.

The draws are those of ``tests/benchmarks/coverage/greybox.py`` (two-mode modal-form
model, two runs, SNR 20-50 dB), here with coloured output noise in every draw, through
the default stages. The full path costs about a CPU-second a draw, so 12 draws, fixed
seed, pooled over the four free A entries and the two modes' frequency and damping
(96 values): the 90 % interval must cover 0.75-0.99, and at least 0.88: on these
draws the sandwich covariance covers 0.958, the white-noise Gauss-Newton
``s^2 (J^T J)^-1`` (the formal σ this replaced) 0.833, so a regression fails.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from sysid.fit.greybox import _line_correlation_factor

DRAWS = Path(__file__).resolve().parents[1] / "benchmarks" / "coverage" / "greybox.py"


def _load():
    spec = importlib.util.spec_from_file_location("coverage_greybox_draws", DRAWS)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_ninety_percent_interval_covers():
    rows = _load().run(12, 5, coloured=True)
    assert len(rows) == 12 * 8
    assert all(r["std"] is not None and r["std"] > 0 for r in rows)
    z = np.array([abs(r["estimate"] - r["truth"]) / r["std"] for r in rows])
    cover = np.mean(z <= 1.645)
    assert 0.75 <= cover <= 0.99
    assert cover >= 0.88, cover
    assert 0.3 < np.median(z) < 1.2


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.8])
def test_line_correlation_factor_of_ar1_residuals(rho):
    rng = np.random.default_rng(2)
    lines, p = 4000, 2
    e = rng.standard_normal((2, lines, p))
    r = np.empty_like(e)
    r[:, 0] = e[:, 0]
    for k in range(1, lines):
        r[:, k] = rho * r[:, k - 1] + np.sqrt(1 - rho ** 2) * e[:, k]
    f = _line_correlation_factor(r.ravel(), [(2, lines, p)])
    assert f == pytest.approx((1 + rho) / (1 - rho), rel=0.1, abs=0.06)
    # anti-correlated or white lines never shrink the std
    assert _line_correlation_factor(np.tile([1.0, -1.0], 500), [(1, 1000, 1)]) == 1.0
