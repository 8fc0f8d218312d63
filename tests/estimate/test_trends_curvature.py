"""The curvature test of ``trends`` (issue 20): a weighted quadratic beside the line,
chosen by AICc, its curvature with a σ that covers, and the damping turnover that
precedes flutter, against simulated truth."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from sysid.analyses import get  # noqa: E402
from sysid.core import StoredResult, json_default  # noqa: E402
from sysid.estimate.trends import curvature_test, trends  # noqa: E402

Q = np.array([0.0, 0.2, 0.4, 0.6, 0.8, 1.0])
#: true damping with a maximum at q = 0.05 / 0.068 = 0.735, falling 0.0234 -> 0.0210 at q 1
TURN = (0.005, 0.05, -0.034)
TURN_X = -TURN[1] / (2 * TURN[2])
SIGMA = 6e-4


def _upstream(y, sig, quantity="zeta"):
    """Results shaped as the log decrement's JSON: ``y`` the damping (or the frequency)."""
    other = {"zeta": ("freq_hz", 1.4, "freq_std_hz"), "freq_hz": ("zeta", 0.02, "zeta_std")}
    key, value, std = other[quantity]
    return [{"run": f"r{k}", "result": {"zeta_each": [], quantity: float(v),
                                        ("zeta_std" if quantity == "zeta" else "freq_std_hz"):
                                        float(s), key: value, std: 1e-3}}
            for k, (v, s) in enumerate(zip(y, sig))]


def _tags(x, tag="q_frac"):
    return {f"r{k}": {tag: float(v)} for k, v in enumerate(x)}


def _draw(seed, coef, excess=0.0, x=Q):
    """Per-run σ spread over a factor 2.7; the runs scatter by sqrt(σ² + excess²)."""
    rng = np.random.default_rng(seed)
    sig = SIGMA * rng.uniform(0.6, 1.6, x.size)
    y = coef[0] + coef[1] * x + coef[2] * x ** 2
    return y + np.sqrt(sig ** 2 + excess ** 2) * rng.standard_normal(x.size), sig


def _turnover_trend(seed, quantity="zeta"):
    y, sig = _draw(seed, TURN)
    return trends(_upstream(y, sig), _tags(Q), quantity=quantity, against="q_frac")


def test_true_turnover_is_chosen_located_and_warned():
    z = []
    for seed in range(100):
        r = _turnover_trend(seed)
        s = r.summary()
        assert s["model"] == "quadratic", seed
        assert s["aicc"]["quadratic"] < s["aicc"]["linear"]
        t = s["turnover"]
        assert t["kind"] == "maximum" and t["within_data"] and t["precedes_flutter"]
        # σ-consistent: within 3σ always, and the σ is small enough to mean something
        assert abs(t["x"] - TURN_X) <= 3 * t["x_std"] and t["x_std"] < 0.1, seed
        z.append(abs(t["x"] - TURN_X) / t["x_std"])
        assert s["curvature_significant"] and s["curvature"] < 0
        assert any(w.startswith("the damping ratio turns over at q_frac ≈ ")
                   and "precedes flutter" in w for w in s["warnings"])
        # the statement says it in words, not "rises ... significant" alone
        assert "to a maximum at q_frac ≈" in s["statement"]
        assert "does not describe it" in s["statement"]
        # the slope keys scripts read are still the line's
        assert s["slope"] == pytest.approx(r.trend.slope) and len(s["slope_ci"]) == 2
    assert 0.8 <= np.mean(np.array(z) <= 1.645) <= 0.99


@pytest.mark.parametrize("excess", [0.0, 2 * SIGMA])
def test_linear_truth_rarely_takes_the_quadratic_and_never_warns(excess):
    n_quad = n_warn = 0
    for seed in range(100):
        y, sig = _draw(1000 + seed, (0.005, 0.02, 0.0), excess)
        s = trends(_upstream(y, sig), _tags(Q), against="q_frac").summary()
        n_quad += s["model"] == "quadratic"
        n_warn += any("turns over" in w or "precedes flutter" in w for w in s["warnings"])
        if s["model"] == "linear":
            assert s["turnover"] is None
            assert "rises with q_frac: slope" in s["statement"]
    assert n_quad <= 15
    assert n_warn == 0


def test_curvature_sigma_covers_over_200_draws():
    """The draws of ``tests/benchmarks/coverage/trends.py``: new quadratic (either sign
    or none), 5-8 runs, σ right in half the draws and too small in the other half."""
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "coverage" / "trends.py"
    spec = importlib.util.spec_from_file_location("coverage_trends_curvature", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    rows = mod.curvature_rows(200, 1)
    assert len(rows) == 200 and all(r["std"] is not None and r["std"] > 0 for r in rows)
    z = np.array([abs(r["estimate"] - r["truth"]) / r["std"] for r in rows])
    assert 0.85 <= np.mean(z <= 1.645) <= 0.95


def test_curvature_against_numpy_polyfit_weighted():
    y, sig = _draw(3, TURN)
    c = curvature_test(Q, y, sig)
    ref = np.polyfit(Q, y, 2, w=1 / np.sqrt(sig ** 2 + c.extra_scatter ** 2))
    assert c.coefficients[::-1] == pytest.approx(ref, rel=1e-9)
    assert c.curvature == pytest.approx(ref[0], rel=1e-9)


def test_four_points_report_the_curvature_but_keep_the_line():
    x = Q[:4]
    y, sig = _draw(5, TURN, x=x)
    s = trends(_upstream(y, sig), _tags(x), against="q_frac").summary()
    assert s["model"] == "linear" and s["aicc"]["quadratic"] is None
    assert s["aicc"]["linear"] is not None
    assert s["curvature"] is not None and s["curvature_std"] > 0
    assert s["turnover"] is None


def test_three_tag_values_no_curvature_test():
    x = np.array([0.0, 0.5, 0.5, 1.0])
    y, sig = _draw(6, (0.005, 0.02, 0.0), x=x)
    s = trends(_upstream(y, sig), _tags(x), against="q_frac").summary()
    assert s["model"] == "linear" and s["curvature"] is None and s["turnover"] is None
    assert any("no curvature test" in n for n in s["notes"])
    json.dumps(s, default=json_default, allow_nan=False)


def test_frequency_turnover_and_damping_minimum_do_not_warn_of_flutter():
    f = trends(_upstream(*_draw(7, (1.4, 0.5, -0.34)), "freq_hz"), _tags(Q),
               quantity="freq_hz", against="q_frac").summary()
    assert f["model"] == "quadratic" and f["turnover"]["kind"] == "maximum"
    assert not f["turnover"]["precedes_flutter"] and f["warnings"] == []
    m = trends(_upstream(*_draw(7, (0.025, -0.05, 0.034))), _tags(Q),
               against="q_frac").summary()
    assert m["model"] == "quadratic" and m["turnover"]["kind"] == "minimum"
    assert not m["turnover"]["precedes_flutter"]
    assert "falls with q_frac to a minimum" in m["statement"]


def test_turnover_scales_with_the_tag_unit():
    y, sig = _draw(8, TURN)
    a = trends(_upstream(y, sig), _tags(Q, "q"), against="q").summary()
    b = trends(_upstream(y, sig), _tags(Q * 1000.0, "q"), against="q").summary()
    assert b["model"] == a["model"] == "quadratic"
    assert b["turnover"]["x"] == pytest.approx(1000.0 * a["turnover"]["x"], rel=1e-9)
    assert b["turnover"]["x_std"] == pytest.approx(1000.0 * a["turnover"]["x_std"], rel=1e-9)
    assert b["curvature"] * 1e6 == pytest.approx(a["curvature"], rel=1e-9)
    assert b["aicc"]["quadratic"] == pytest.approx(a["aicc"]["quadratic"], rel=1e-9)


def test_figure_draws_the_quadratic_and_marks_the_turnover():
    r = _turnover_trend(9)
    p = r.plot()
    try:
        assert {"line", "band", "quadratic", "quadratic_band", "turnover"} <= set(p.artists)
        xd = p.artists["quadratic"].get_xdata()
        assert np.allclose(p.artists["quadratic"].get_ydata(),
                           np.polyval(r.quadratic.coefficients[::-1], xd))
    finally:
        plt.close(p.figure)
    lin = trends(_upstream(*_draw(10, (0.005, 0.02, 0.0))), _tags(Q), against="q_frac").plot()
    try:
        assert "quadratic" not in lin.artists and "turnover" not in lin.artists
    finally:
        plt.close(lin.figure)


def test_report_verdict_names_a_damping_turnover():
    atype = get("trends")
    outcome = {"analysis": "damping-trend", "type": "trends", "run": None, "error": None}
    stored = json.loads(json.dumps(_turnover_trend(11).summary(), default=json_default))
    v = atype.verdict(outcome, StoredResult("trends", stored))
    assert v is not None and not v["stop"] and v["headline"] == ""
    assert v["lines"][0].startswith("damping turnover: damping-trend (mode near 1.4 Hz, "
                                    "q_frac ≈ 0.7")
    flat = json.loads(json.dumps(trends(_upstream(*_draw(12, (0.005, 0.02, 0.0))), _tags(Q),
                                        against="q_frac").summary(), default=json_default))
    assert atype.verdict(outcome, StoredResult("trends", flat)) is None


def test_maximum_within_one_step_beyond_the_range_warns_and_a_far_one_does_not():
    """True maxima at q 1.1 (half a step beyond the highest run, 1.0) and at 1.6."""
    near = far = 0
    for seed in range(50):
        s = trends(_upstream(*_draw(200 + seed, (0.005, 0.044, -0.02))), _tags(Q),
                   against="q_frac").summary()
        if any("levels off towards a maximum at q_frac ≈" in w for w in s["warnings"]):
            near += 1
            assert s["turnover"]["x"] > 1.0 and not s["turnover"]["within_data"]
            assert "levelling off towards a maximum" in s["statement"]
        s = trends(_upstream(*_draw(200 + seed, (0.005, 0.032, -0.01))), _tags(Q),
                   against="q_frac").summary()
        far += bool(s["warnings"])
    assert near >= 40 and far == 0


def test_a_vertex_far_off_the_data_is_not_marked():
    r = trends(_upstream(*_draw(13, (1.42, -0.06, -0.035)), "freq_hz"), _tags(Q),
               quantity="freq_hz", against="q_frac")
    assert r.quadratic.model == "quadratic" and r.quadratic.turnover["x"] < -0.5
    p = r.plot()
    try:
        assert "quadratic" in p.artists and "turnover" not in p.artists
    finally:
        plt.close(p.figure)
