"""Trends across runs and Welch's t-test: power and false-positive rate."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

import sysid
from sysid.errors import DataError, ParameterError
from sysid.estimate.decay import log_decrement
from sysid.estimate.trends import (
    compare_configurations,
    linear_trend,
    runs_table,
    trend,
    welch_test,
)

Q = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7])


def test_exact_line_and_interval():
    x = np.arange(6.0)
    y = 0.02 + 0.005 * x
    r = linear_trend(x, y + np.array([1, -1, 1, -1, 1, -1]) * 1e-4)
    assert r.slope == pytest.approx(0.005, rel=0.02)
    assert r.intercept == pytest.approx(0.02, rel=0.01)
    assert r.slope_ci[0] < r.slope < r.slope_ci[1]
    assert r.significant and r.p_value < 1e-6
    # textbook OLS standard error, t interval with n-2 dof
    res = stats.linregress(x, r.y)
    assert r.slope_se == pytest.approx(res.stderr, rel=1e-9)
    # the std covers: +-1.645 std is the 90% Student-t interval (issue 18)
    assert r.slope_std == pytest.approx(res.stderr * stats.t.ppf(0.95, 4) / 1.645, rel=1e-3)
    assert r.p_value == pytest.approx(res.pvalue, rel=1e-6)
    half = stats.t.ppf(0.975, 4) * res.stderr
    assert r.slope_ci[1] - r.slope == pytest.approx(half, rel=1e-9)


def test_weighted_by_inverse_variance():
    x = np.array([0.0, 1.0, 2.0, 3.0])
    y = np.array([1.0, 2.0, 3.0, 10.0])
    sig = np.array([0.1, 0.1, 0.1, 100.0])     # the outlier barely counts
    r = linear_trend(x, y, sig)
    assert r.weighted
    assert r.slope == pytest.approx(1.0, abs=1e-3)
    u = linear_trend(x, y)
    assert not u.weighted and u.slope > 2.5


def test_finds_real_damping_increase_with_dynamic_pressure():
    rng = np.random.default_rng(3)
    found = 0
    for _ in range(50):
        sig = np.full(Q.size, 0.0015)
        zeta = 0.02 + 0.01 * Q + sig * rng.standard_normal(Q.size)
        r = linear_trend(Q, zeta, sig, x_name="q_frac", y_name="zeta")
        found += r.significant and r.slope > 0
        assert r.slope_ci[0] - 0.03 < 0.01 < r.slope_ci[1] + 0.03
    assert found >= 43     # slope/se ~ 4.3 with 6 dof: power ~0.95


def test_false_positive_rate_is_about_5_percent():
    rng = np.random.default_rng(11)
    n_draws = 200
    hits, covered = 0, 0
    for _ in range(n_draws):
        sig = rng.uniform(0.001, 0.003, Q.size)
        zeta = 0.03 + sig * rng.standard_normal(Q.size)
        r = linear_trend(Q, zeta, sig)
        hits += r.significant
        covered += r.slope_ci[0] <= 0.0 <= r.slope_ci[1]
    assert 0.01 <= hits / n_draws <= 0.12
    assert covered == n_draws - hits    # CI excludes 0 exactly when significant


def test_trend_from_decay_results():
    fs = 100.0
    t = np.arange(int(25 * fs)) / fs
    rng = np.random.default_rng(2)
    results = []
    for q in (0.2, 0.4, 0.6, 0.8):
        z = 0.02 + 0.02 * q
        y = np.exp(-z * 2 * np.pi * 1.5 * t) * np.cos(2 * np.pi * 1.5 * np.sqrt(1 - z**2) * t)
        y += 0.003 * rng.standard_normal(t.size)
        rec = sysid.Record(y, fs, ["y"], tags={"q_frac": q, "config": "+Foam"}, id=f"q{q}")
        results.append(log_decrement(rec, "y", start=0.0))
    df = runs_table(results)
    assert list(df["run"]) == ["q0.2", "q0.4", "q0.6", "q0.8"]
    assert {"q_frac", "config", "zeta", "zeta_std", "freq_hz"} <= set(df.columns)
    r = trend(results, "q_frac")
    assert r.weighted and r.significant
    assert r.slope == pytest.approx(0.02, rel=0.03)
    assert r.intercept == pytest.approx(0.02, rel=0.03)
    assert r.slope_ci[0] < 0.02 < r.slope_ci[1]
    assert r.to_pandas()["run"].tolist() == list(df["run"])
    art = r.plot().artists
    assert art["line"].get_xdata().size == r.line_x.size
    f = trend(df, "q_frac", "freq_natural_hz")
    assert abs(f.slope) < 2e-3 and f.intercept == pytest.approx(1.5, rel=1e-3)


def test_welch_detects_foam_effect_and_matches_scipy():
    rng = np.random.default_rng(5)
    a = 0.020 + 0.001 * rng.standard_normal(6)
    b = 0.026 + 0.003 * rng.standard_normal(5)
    r = welch_test(a, b, labels=("-Foam", "+Foam"))
    ref = stats.ttest_ind(b, a, equal_var=False)
    assert r.p_value == pytest.approx(ref.pvalue, rel=1e-12)
    assert r.t == pytest.approx(ref.statistic, rel=1e-12)
    assert r.significant
    assert r.difference_ci[0] < r.difference < r.difference_ci[1]
    assert r.difference_ci[0] < 0.006 < r.difference_ci[1]
    art = r.plot().artists
    assert "mean_1" in art


def test_welch_false_positive_rate():
    rng = np.random.default_rng(8)
    hits = sum(
        welch_test(0.03 + 0.002 * rng.standard_normal(5),
                   0.03 + 0.004 * rng.standard_normal(7)).significant
        for _ in range(200)
    )
    assert 0.01 <= hits / 200 <= 0.12


def test_compare_configurations_table():
    import pandas as pd

    df = pd.DataFrame({"config": ["-Foam"] * 3 + ["+Foam"] * 3,
                       "zeta": [0.020, 0.021, 0.019, 0.030, 0.029, 0.031]})
    r = compare_configurations(df, "config", "-Foam", "+Foam")
    assert r.significant and r.difference == pytest.approx(0.01, rel=1e-9)
    assert r.labels == ("config=-Foam", "config=+Foam")
    assert list(r.to_pandas()["n"]) == [3, 3]


def test_bad_inputs():
    with pytest.raises(DataError, match="at least 3 runs"):
        linear_trend([1, 2], [0.1, 0.2])
    with pytest.raises(DataError, match="same q_frac"):
        linear_trend([0.5, 0.5, 0.5], [0.1, 0.2, 0.3], x_name="q_frac")
    with pytest.raises(DataError, match="group '\\+Foam' has 1 finite zeta"):
        welch_test([0.1, 0.2], [0.3], labels=("-Foam", "+Foam"))
    with pytest.raises(ParameterError, match="confidence"):
        linear_trend([1, 2, 3], [1, 2, 3], confidence=95)
    import pandas as pd

    with pytest.raises(DataError, match="no column 'mach'"):
        trend(pd.DataFrame({"zeta": [1, 2, 3]}), "mach")
    with pytest.raises(DataError, match="tag 'config' is not numeric"):
        trend(pd.DataFrame({"config": ["a", "b", "c"], "zeta": [1, 2, 3]}), "config")


def test_welch_standard_errors_are_in_the_result():
    a, b = [0.020, 0.021, 0.019, 0.022], [0.030, 0.029, 0.031]
    r = welch_test(a, b)
    assert r.sem_a == pytest.approx(np.std(a, ddof=1) / 2.0, rel=1e-12)
    assert r.sem_b == pytest.approx(np.std(b, ddof=1) / np.sqrt(3), rel=1e-12)
    assert r.summary()["sem_a"] == r.sem_a
    art = r.plot().artists
    bars = art["mean_1"].lines[2][0].get_segments()[0]
    assert bars[1, 1] - bars[0, 1] == pytest.approx(2 * r.sem_b, rel=1e-9)


# ---- issue 17: the excess-scatter rule, each part pinned by an independent solution
from scipy import optimize  # noqa: E402

from sysid.estimate.trends import trends  # noqa: E402

#: The demo's dwell damping: a curved trend, the wind-off run 20x more precise.
PINNED_X = np.array([0.0, 0.2, 0.4, 0.6, 0.8])
PINNED_Y = np.array([0.005, 0.0207, 0.0271, 0.0321, 0.0363])
PINNED_SIG = np.array([3.6e-5, 3e-4, 4.5e-4, 7.5e-4, 9.7e-4])


def _trend_of(x, y, sig):
    ups = [{"run": f"r{k}", "result": {"zeta_each": [], "zeta": float(v), "zeta_std": float(s),
                                       "freq_hz": 1.4, "freq_std_hz": 1e-3}}
           for k, (v, s) in enumerate(zip(y, sig))]
    return trends(ups, {f"r{k}": {"q": float(v)} for k, v in enumerate(x)}, against="q")


def _reduced_chi2(x, y, sig, tau):
    """Straight line by numpy's weighted polyfit (weights multiply the residuals)."""
    tot = np.sqrt(sig ** 2 + tau ** 2)
    line = np.polyval(np.polyfit(x, y, 1, w=1.0 / tot), x)
    return float(np.sum(((y - line) / tot) ** 2)) / (x.size - 2)


def test_excess_scatter_tau_solves_reduced_chi2_of_one():
    tau = optimize.brentq(lambda t: _reduced_chi2(PINNED_X, PINNED_Y, PINNED_SIG, t) - 1.0,
                          0.0, 0.1, xtol=1e-12)
    assert tau == pytest.approx(0.0040789, rel=1e-4)
    r = _trend_of(PINNED_X, PINNED_Y, PINNED_SIG)
    assert r.extra_scatter == pytest.approx(tau, rel=1e-6)
    assert r.summary()["extra_scatter"] == pytest.approx(tau, rel=1e-6)


def test_excess_scatter_weights_are_inverse_total_variance():
    r = _trend_of(PINNED_X, PINNED_Y, PINNED_SIG)
    tau = r.extra_scatter
    slope = np.polyfit(PINNED_X, PINNED_Y, 1, w=1.0 / np.sqrt(PINNED_SIG ** 2 + tau ** 2))[0]
    assert slope == pytest.approx(0.0371542, rel=1e-5)
    assert r.summary()["slope"] == pytest.approx(slope, rel=1e-6)
    # other weightings give other slopes: 1/sigma^2 alone and 1/(sigma + tau)^2
    assert abs(np.polyfit(PINNED_X, PINNED_Y, 1, w=1.0 / PINNED_SIG)[0] - slope) > 1e-3
    assert abs(np.polyfit(PINNED_X, PINNED_Y, 1, w=1.0 / (PINNED_SIG + tau))[0]
               - slope) > 1e-5


def _residual_pattern(x):
    """A unit vector orthogonal to [1, x]: residuals a straight line cannot absorb."""
    X = np.column_stack([np.ones_like(x), x])
    v = np.cos(np.arange(x.size) * 2.0)
    v = v - X @ np.linalg.lstsq(X, v, rcond=None)[0]
    return v / np.linalg.norm(v)


@pytest.mark.parametrize("p_target, scattered", [(0.217, False), (0.03, True)])
def test_excess_scatter_test_is_at_five_percent(p_target, scattered):
    x = np.array([0.0, 0.2, 0.4, 0.6, 0.8])
    sig = np.full(x.size, 1e-3)
    chi2 = stats.chi2.isf(p_target, x.size - 2)       # reduced chi-square 1.48 at p = 0.217
    y = 0.02 + 0.01 * x + sig[0] * np.sqrt(chi2) * _residual_pattern(x)
    assert stats.chi2.sf(_reduced_chi2(x, y, sig, 0.0) * (x.size - 2), 3) == \
        pytest.approx(p_target, rel=1e-6)
    r = _trend_of(x, y, sig)
    if scattered:
        assert r.extra_scatter > 0
        assert _reduced_chi2(x, y, sig, r.extra_scatter) == pytest.approx(1.0, rel=1e-6)
    else:
        assert r.extra_scatter == 0.0
        assert r.summary()["slope"] == pytest.approx(np.polyfit(x, y, 1, w=1 / sig)[0],
                                                     rel=1e-9)
        # the sigmas are scaled up by the Birge ratio: chi2/dof = 1.48 > 1
        X = np.column_stack([np.ones_like(x), x]) / sig[:, None]
        formal = np.sqrt(np.linalg.inv(X.T @ X)[1, 1])
        assert r.summary()["slope_se"] == pytest.approx(formal * np.sqrt(chi2 / 3), rel=1e-9)


def test_trend_result_has_warnings_notes_and_check():
    r = _trend_of(PINNED_X, PINNED_Y, PINNED_SIG).summary()
    assert r["warnings"] == [] or all(isinstance(w, str) for w in r["warnings"])
    assert any("tau" in n for n in r["notes"])
    (c,) = r["checks"]
    assert c["check"] == "weighted vs unweighted least squares"
    assert c["other"] == pytest.approx(np.polyfit(PINNED_X, PINNED_Y, 1)[0], rel=1e-9)
    # a clean case: right sigmas, no excess scatter -> no warning, no tau note
    rng = np.random.default_rng(4)
    sig = np.full(6, 1e-3)
    x = np.linspace(0, 1, 6)
    clean = _trend_of(x, 0.02 + 0.01 * x + sig * rng.standard_normal(6), sig).summary()
    assert clean["warnings"] == [] and clean["checks"][0]["agrees"]
    assert clean["extra_scatter"] == 0.0
