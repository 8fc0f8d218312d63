"""The report's verdict box names a damping trend that turns over (issue 20), and says
nothing of one that does not."""

from __future__ import annotations

import json

import numpy as np

from sysid.analyses import get
from sysid.campaign.report import _verdict_section
from sysid.core import json_default
from sysid.estimate.trends import trends

Q = np.array([0.0, 0.2, 0.4, 0.6, 0.8, 1.0])


def _outcome(analysis, coef, seed):
    rng = np.random.default_rng(seed)
    sig = np.full(Q.size, 6e-4)
    y = coef[0] + coef[1] * Q + coef[2] * Q ** 2 + sig * rng.standard_normal(Q.size)
    up = [{"run": f"r{k}", "result": {"zeta_each": [], "zeta": float(v), "zeta_std": 6e-4,
                                      "freq_hz": 1.42, "freq_std_hz": 1e-3}}
          for k, v in enumerate(y)]
    res = trends(up, {f"r{k}": {"q_frac": float(q)} for k, q in enumerate(Q)},
                 against="q_frac", of="dwell-damping")
    summary = json.loads(json.dumps(res.summary(), default=json_default))
    return {"analysis": analysis, "type": "trends", "run": None, "error": None,
            "result": summary, "key": "k", "cached": False}


def test_verdict_names_the_turnover_and_counts_its_warning():
    outcomes = [_outcome("damping-trend", (0.005, 0.05, -0.034), 1),
                _outcome("steady-trend", (0.005, 0.02, 0.0), 2)]
    results = [get("trends").load(o["result"]) for o in outcomes]
    sec = _verdict_section(None, outcomes, results, [])
    text = " ".join([sec.text, *sec.paragraphs])
    assert "No analysis of this campaign judges a next step" in sec.text
    turn = outcomes[0]["result"]["turnover"]
    assert turn["precedes_flutter"] and abs(turn["x"] - 0.735) < 3 * turn["x_std"]
    lines = [p for p in sec.paragraphs if p.startswith("damping turnover:")]
    assert len(lines) == 1 and lines[0].startswith(
        "damping turnover: damping-trend (mode near 1.42 Hz, q_frac ≈ 0.7")
    assert "steady-trend" not in text
    assert "1 warning(s)" in text
