"""What the flutter predictors advertise, each held by a test that fails when it is broken
(issue 17), and the onset that does not depend on the unit of q (issue 18, item 4).

Each test names what it holds; each was broken on purpose and seen to fail.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats
from scipy.optimize import brentq

from sysid.envelope import damping_extrapolation, flutter, flutter_margin, margin
from sysid.envelope.margin import margin_std
from sysid.envelope.parametric import draw_vectors, first_crossings
from sysid.envelope.predict import _statement, draw_interval

Q = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])


def _lower_band_zero(p, k):
    """Where the lower band of ``p``'s fit (quantile ``k``) crosses zero below its onset:
    computed here from the coefficients and covariance, not by the library."""
    c = np.asarray(p.coefficients)
    cov = np.asarray(p.covariance)

    def lower(x):
        X = x ** np.arange(c.size)
        return X @ c - k * math.sqrt(X @ cov @ X)

    return brentq(lower, 0.0, p.q, xtol=1e-12)


# ------------------------------------------------------------ Student t, two-sided

def test_scaled_band_uses_the_two_sided_student_t_quantile():
    rng = np.random.default_rng(11)
    z = 0.04 * (1 - Q / 10) + 0.002 * rng.standard_normal(Q.size)
    p = damping_extrapolation(Q, z, np.full(Q.size, 2e-4), forms=("linear",))
    assert p.scaled and p.dof == 4
    k = stats.t.ppf(0.95, 4)                        # 2.132, not 1.645 (normal) nor 1.533 (t, 0.90)
    assert p.quantile == pytest.approx(k, rel=1e-12)
    assert p.q_low == pytest.approx(_lower_band_zero(p, k), rel=1e-9)
    assert "Student t, 4 dof" in p.note


def test_trusted_stds_use_the_two_sided_normal_quantile():
    rng = np.random.default_rng(12)
    sig = np.full(Q.size, 2e-3)
    z = 0.04 * (1 - Q / 10) + 0.2 * sig * rng.standard_normal(Q.size)   # chi2_red < 1
    p = damping_extrapolation(Q, z, sig, forms=("linear",))
    assert not p.scaled and p.chi2_red < 1
    assert p.quantile == pytest.approx(stats.norm.ppf(0.95), rel=1e-12)   # 1.645, two-sided 90%
    assert p.q_low == pytest.approx(_lower_band_zero(p, stats.norm.ppf(0.95)), rel=1e-9)
    # at 80% the interval narrows to the 10/90% quantiles
    p80 = damping_extrapolation(Q, z, sig, forms=("linear",), confidence=0.8)
    assert p80.quantile == pytest.approx(stats.norm.ppf(0.9), rel=1e-12)


def test_monte_carlo_interval_is_two_sided():
    draws = np.linspace(0.0, 1.0, 10001)
    lo, hi = draw_interval(draws, 0.9)
    assert lo == pytest.approx(0.05, abs=1e-9) and hi == pytest.approx(0.95, abs=1e-9)
    # draws without an onset count as beyond every bound
    lo, hi = draw_interval(np.r_[draws[:9000], np.full(1001, np.inf)], 0.9)
    assert lo == pytest.approx(draws[500], abs=1e-9) and math.isinf(hi)


# ------------------------------------------------------------ the root above the runs

def test_damping_root_is_taken_above_the_highest_run_only():
    # zeta = c (q - 0.5)(10 - q): positive over the runs (3..8), roots at 0.5 and 10
    q = np.array([3.0, 4.0, 5.0, 6.0, 7.0, 8.0])
    z = 0.002 * (q - 0.5) * (10 - q)
    p = damping_extrapolation(q, z, np.full(q.size, 1e-4), forms=("quadratic",))
    assert p.found and p.q == pytest.approx(10.0, rel=1e-9)


# ------------------------------------------------------------ sigma of the flutter margin

def test_margin_std_carries_the_frequency_stds():
    f1, z1, f2, z2 = np.array([2.0]), np.array([0.03]), np.array([3.0]), np.array([0.02])
    sf1, sf2 = np.array([0.01]), np.array([0.02])
    zero = np.zeros(1)
    s = margin_std(f1, z1, f2, z2, sf1, zero, sf2, zero)
    # the derivatives by a wide central difference here, independent of the library's step
    h = 1e-4
    d1 = (margin(f1 + h, z1, f2, z2) - margin(f1 - h, z1, f2, z2)) / (2 * h)
    d2 = (margin(f1, z1, f2 + h, z2) - margin(f1, z1, f2 - h, z2)) / (2 * h)
    assert s[0] == pytest.approx(math.hypot(d1[0] * sf1[0], d2[0] * sf2[0]), rel=1e-5)
    assert s[0] > 0
    # and the prediction weights by them: frequency stds alone make a weighted fit
    q = np.array([1.0, 2.0, 3.0, 4.0])
    n = q.size
    p = flutter_margin(q, np.full(n, 2.0), 0.03 - 0.005 * q, np.full(n, 3.0), np.full(n, 0.02),
                       freq1_std_hz=np.full(n, 0.01), freq2_std_hz=np.full(n, 0.02))
    expect = margin_std(np.full(n, 2.0), 0.03 - 0.005 * q, np.full(n, 3.0), np.full(n, 0.02),
                        np.full(n, 0.01), np.zeros(n), np.full(n, 0.02), np.zeros(n))
    np.testing.assert_allclose([x["y_std"] for x in p.points], expect, rtol=1e-12)


# ------------------------------------------------------------ the statement

def test_statement_takes_the_lowest_lower_bound():
    # the cautious predictor has the later best estimate but the lower bound below the step
    preds = [("flutter margin", 1.6, 1.5, 1.7), ("damping extrapolation", 2.0, 1.0, 3.0)]
    text, stop = _statement(1.2, preds, "q", 1.0)
    assert stop is True
    assert text.startswith("the next step to q = 1.2 is inside the 90% interval of the "
                           "damping extrapolation prediction")
    text, stop = _statement(0.9, preds, "q", 0.8)
    assert stop is False and text.startswith("damping extrapolation prediction")
    assert "margin of 11% to its lower bound" in text


# ------------------------------------------------------------ the margin's points

def _up(run, freqs, zetas):
    return {"run": run, "analysis": "m",
            "result": {"modes": [{"freq_hz": f, "zeta": z, "freq_std_hz": 1e-3, "zeta_std": 1e-3}
                                 for f, z in zip(freqs, zetas)]}}


def _series(qs, scale=1.0):
    """A falling pair: pitch rising towards bending, the bending damping falling."""
    ups, tags = [], {}
    for k, q in enumerate(qs):
        ups.append(_up(f"r{k}", [0.3 + 0.4 * q, 1.42 - 0.05 * q],
                       [0.05 + 0.01 * q, 0.03 - 0.012 * q + 0.001 * q * q]))
        tags[f"r{k}"] = {"q": q * scale}
    return ups, tags


def test_margin_is_extrapolated_from_the_last_margin_points():
    qs = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
    ups, tags = _series(qs)
    pair = {"pitch": 0.3, "bending1": 1.42}
    for n in (3, 4):
        res = flutter(ups, tags, against="q", pair=pair, params={"margin_points": n})
        assert [x["q"] for x in res.margin.points] == list(qs[-n:])
        assert res.margin.note.startswith(f"from the last {n} values of q")


# ------------------------------------------------------------ the Monte Carlo draws

def test_draws_spread_as_the_covariance():
    rng = np.random.default_rng(3)
    cov = np.array([[4.0, 1.2, 0.0], [1.2, 1.0, -0.3], [0.0, -0.3, 0.25]])
    theta = np.array([1.0, -2.0, 0.5])
    d = draw_vectors(theta, cov, 40000, rng)
    np.testing.assert_allclose(d.mean(axis=0), theta, atol=0.03)
    np.testing.assert_allclose(np.cov(d.T), cov, rtol=0.05, atol=0.01)
    # a semi-definite covariance (one exact direction) is drawn without failing
    d = draw_vectors(theta, np.diag([1.0, 0.0, 4.0]), 20000, rng)
    assert np.all(d[:, 1] == pytest.approx(-2.0, abs=1e-12))
    assert np.std(d[:, 2]) == pytest.approx(2.0, rel=0.03)


# ------------------------------------------------------------ the first crossing

def test_first_crossing_is_the_first_and_refined():
    # growth (q - a)(q - a - 0.6)(q - a - 1.2): up at a, down at a + 0.6, up again at a + 1.2
    a = np.array([1.2345, 5.0, 1.05])

    def growth(q, rows):
        x = q - a[rows][:, None]
        return x * (x - 0.6) * (x - 1.2)

    # on [1, 3] in steps of 0.5 no grid point is a root; curve 0 crosses up twice on the grid
    out = first_crossings(growth, 3, np.linspace(1.0, 3.0, 5))
    assert out[0] == pytest.approx(1.2345, rel=1e-9)      # the first, not 2.4345, not 1.5
    assert math.isinf(out[1])                              # below zero over the whole grid
    assert out[2] == pytest.approx(1.05, rel=1e-9)
    # a curve already at or above zero at the start is at the start
    out = first_crossings(lambda q, rows: np.ones_like(q), 2, np.linspace(2.0, 4.0, 11))
    np.testing.assert_array_equal(out, [2.0, 2.0])


# ------------------------------------------------------------ the unit of q

@pytest.mark.parametrize("scale", [1000.0, 1e-3, 0.25])
def test_onsets_do_not_depend_on_the_unit_of_q(scale):
    qs = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
    pair = {"pitch": 0.3, "bending1": 1.42}
    a = flutter(*_series(qs), against="q", pair=pair).summary()["onset"]
    b = flutter(*_series(qs, scale), against="q", pair=pair).summary()["onset"]
    for k in ("damping", "margin"):
        assert a[k]["found"] and b[k]["found"]
        for f in ("q", "q_low", "q_high"):
            if a[k][f] is None:                      # an open end stays open
                assert b[k][f] is None, (k, f)
                continue
            assert b[k][f] / scale == pytest.approx(a[k][f], rel=1e-3), (k, f)
    assert a["margin"]["q_high"] is not None            # both ends compared at least once


def test_an_open_interval_is_a_warning_and_scaling_is_a_note():
    qs = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
    ups, tags = _series(qs)
    rng = np.random.default_rng(4)
    for u in ups:                  # scatter 10x the stated stds: the fits are scaled
        for m in u["result"]["modes"]:
            m["zeta"] += 0.01 * rng.standard_normal()
    s = flutter(ups, tags, against="q", pair={"pitch": 0.3, "bending1": 1.42}).summary()
    open_ = [k for k, v in s["onset"].items() if v["found"] and v["q_high"] is None]
    assert len([w for w in s["warnings"] if "has no upper bound below q = " in w]) == len(open_)
    assert s["checks"] == []                         # no model: nothing to check against
    scaled = [n for n in s["notes"] if "so its covariance and interval are scaled by it" in n]
    assert scaled and all("reduced chi-square" in n for n in scaled)
    fits = [*s["damping"].values(), s["margin"]]
    assert len(scaled) == sum(f["scaled"] and f["chi2_red"] > 1 for f in fits)
