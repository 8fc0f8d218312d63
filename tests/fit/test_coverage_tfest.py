"""Fast coverage of tfest's σ (issue 18): 40 independent simulated draws (new structure,
sweep length, damping 0.3-8 %, SNR 20-50 dB each draw) through ``tfest``; the truth must lie
within ±1.645σ of the estimate at close to the nominal 90 %. The plain sandwich σ of the
previous code covered 0.81 of these parameters pooled (frequencies 0.78): it fails here."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

DRAWS = Path(__file__).resolve().parents[1] / "benchmarks" / "coverage" / "tfest.py"


def _draws():
    spec = importlib.util.spec_from_file_location("coverage_tfest", DRAWS)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.run(40, 1)


def test_tfest_sigma_covers_the_truth_at_the_nominal_rate():
    rows = _draws()
    inside = {}
    for r in rows:
        assert r["std"] is not None and r["std"] > 0, r
        z = abs(r["estimate"] - r["truth"]) / r["std"]
        inside.setdefault(r["parameter"], []).append(z <= 1.645)
    assert {"den[1]", "den[2]", "freq_hz", "zeta"} <= set(inside)
    assert len(inside["freq_hz"]) >= 55           # 20 one-mode + 20 two-mode draws
    for par in ("den[1]", "den[2]", "freq_hz", "zeta"):      # den[3]: 20 draws only
        ok = inside[par]
        assert 0.75 <= np.mean(ok) <= 0.99, (par, np.mean(ok))
    pooled = np.mean([v for ok in inside.values() for v in ok])
    assert 0.85 <= pooled <= 0.97, pooled
