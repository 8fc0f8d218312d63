"""Results never depend on the unit a tag is given in (DESIGN.md, "Uncertainty"):
a trend against q in Pa or kPa, a comparison, the same significance and statement
numbers scaled by the unit."""

from __future__ import annotations

import numpy as np
import pytest

from sysid.estimate.trends import trends


def _upstream(seed: int = 3):
    rng = np.random.default_rng(seed)
    q_kpa = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.5])
    zeta = 0.01 + 0.02 * q_kpa + rng.normal(0.0, 4e-4, q_kpa.size)
    up = [{"run": f"r{k}", "result": {"modes": [{"freq_hz": 1.4, "freq_std_hz": 1e-3,
                                                      "zeta": float(z), "zeta_std": 3e-4}]}}
          for k, z in enumerate(zeta)]
    return up, q_kpa


@pytest.mark.parametrize("scale", [1000.0, 1e-3, 1.0 / 0.42])
def test_trend_slope_scales_with_the_unit_and_nothing_else_changes(scale):
    up, q = _upstream()
    kpa = trends(up, {f"r{k}": {"q": float(v)} for k, v in enumerate(q)}, against="q")
    other = trends(up, {f"r{k}": {"q": float(v * scale)} for k, v in enumerate(q)}, against="q")
    a, b = kpa.summary(), other.summary()
    assert b["slope"] * scale == pytest.approx(a["slope"], rel=1e-9)
    assert b["slope_std"] * scale == pytest.approx(a["slope_std"], rel=1e-9)
    assert np.asarray(b["slope_ci"]) * scale == pytest.approx(np.asarray(a["slope_ci"]), rel=1e-9)
    assert b["intercept"] == pytest.approx(a["intercept"], rel=1e-9)
    assert b["p_value"] == pytest.approx(a["p_value"], rel=1e-9)
    assert b["significant"] == a["significant"]
    assert b["extra_scatter"] == pytest.approx(a["extra_scatter"], rel=1e-9, abs=1e-15)
