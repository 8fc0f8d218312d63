"""Analyses that combine runs, on known numbers: trends (with excess scatter),
compare (over runs and over repeat hits), correlate."""

from __future__ import annotations

import numpy as np
import pytest

from sysid.estimate.correlate import correlate_modes
from sysid.estimate.trends import compare, quantity_of, trends


def _decays(values, sigmas):
    return [{"run": f"r{k}", "result": {"zeta_each": [], "zeta": v, "zeta_std": s,
                                        "freq_hz": 1.4, "freq_std_hz": 1e-3}}
            for k, (v, s) in enumerate(zip(values, sigmas))]


def test_trend_recovers_a_known_slope_within_its_interval():
    rng = np.random.default_rng(1)
    x = np.linspace(0, 0.8, 6)
    sig = np.full(x.size, 4e-4)
    hits = 0
    for _ in range(200):
        y = 0.01 + 0.03 * x + sig * rng.standard_normal(x.size)
        r = trends(_decays(y, sig), {f"r{k}": {"q": v} for k, v in enumerate(x)}, against="q")
        lo, hi = r.summary()["slope_ci"]
        hits += lo <= 0.03 <= hi
        assert r.extra_scatter == 0.0 or r.summary()["p_value"] < 1
    assert 0.90 <= hits / 200 <= 0.99                     # a 95% interval covers ~95%


def test_trend_pinned_by_one_precise_run_gets_extra_scatter():
    """The demo's dwell damping: a curved trend, the wind-off run 20x more precise."""
    truth = np.array([0.005, 0.0207, 0.0271, 0.0321, 0.0363])
    sig = np.array([3.6e-5, 3e-4, 4.5e-4, 7.5e-4, 9.7e-4])
    x = np.array([0.0, 0.2, 0.4, 0.6, 0.8])
    r = trends(_decays(truth, sig), {f"r{k}": {"q_frac": v} for k, v in enumerate(x)},
               against="q_frac")
    plain = np.polyfit(x, truth, 1)[0]
    assert r.extra_scatter > 0 and "scatter" in r.statement
    assert r.summary()["slope"] == pytest.approx(plain, rel=0.05)   # not 0.052 pinned at q=0
    lo, hi = r.summary()["slope_ci"]
    assert lo < plain < hi and r.summary()["significant"]


def test_compare_over_runs_and_over_hits():
    tags = {"a1": {"cfg": "A"}, "a2": {"cfg": "A"}, "b1": {"cfg": "B"}, "b2": {"cfg": "B"}}
    ups = [{"run": r, "result": {"zeta_each": [], "zeta": z, "zeta_std": 1e-4,
                                 "freq_hz": 1.0}}
           for r, z in (("a1", 0.020), ("a2", 0.021), ("b1", 0.030), ("b2", 0.031))]
    c = compare(ups, tags, groups={"A": {"cfg": "A"}, "B": {"cfg": "B"}})
    assert c.significant and c.method == "Welch's t-test over runs"
    assert c.difference_percent == pytest.approx(100 * 0.010 / 0.0205)
    assert "B changed the damping ratio by +48.8% against A" in c.statement
    # one impact run per group: the test is over the hits inside each
    hits = [{"run": r, "result": {"hits_used": 5, "modes": [
        {"freq_hz": 1.4, "zeta": z, "zeta_std": s, "freq_std_hz": 1e-3}]}}
        for r, z, s in (("a1", 0.0050, 0.0020), ("b1", 0.0055, 0.0020))]
    c = compare(hits, tags, groups={"A": {"cfg": "A"}, "B": {"cfg": "B"}})
    assert not c.significant and "did not change the damping ratio significantly" in c.statement
    from scipy import stats

    # zeta_std is the σ of the estimate over the 5 hits: one hit spreads √5 more
    per_hit = 0.002 * np.sqrt(5)
    ref = stats.ttest_ind_from_stats(0.0055, per_hit, 5, 0.005, per_hit, 5, equal_var=False)
    assert c.p_value == pytest.approx(ref.pvalue)
    assert c.summary()["groups"]["A"]["std"] == pytest.approx(per_hit)


def test_compare_over_hits_covers_the_true_difference():
    """One impact run per group, σ of each estimate over its hits (as sysid hammer
    gives): the difference's ±1.645σ holds the truth ~90 % of draws."""
    rng = np.random.default_rng(7)
    tags = {"a": {"cfg": "A"}, "b": {"cfg": "B"}}
    inside, n_draws = 0, 400
    for _ in range(n_draws):
        n_a, n_b = rng.integers(3, 8, 2)
        za, zb = rng.uniform(0.005, 0.03), rng.uniform(0.005, 0.03)
        spread = rng.uniform(0.02, 0.2) * za          # one hit's scatter
        ha = za + spread * rng.standard_normal(n_a)
        hb = zb + spread * rng.standard_normal(n_b)
        ups = [{"run": r, "result": {"hits_used": int(h.size), "modes": [
            {"freq_hz": 1.4, "zeta": float(h.mean()), "freq_std_hz": 1e-3,
             "zeta_std": float(h.std(ddof=1) / np.sqrt(h.size))}]}}
            for r, h in (("a", ha), ("b", hb))]
        s = compare(ups, tags, groups={"A": {"cfg": "A"}, "B": {"cfg": "B"}}).summary()
        inside += abs(s["difference"] - (zb - za)) <= 1.645 * s["difference_std"]
    assert 0.85 <= inside / n_draws <= 0.95


def test_quantity_picks_the_mode_nearest_a_frequency():
    res = {"hits_used": 4, "modes": [{"freq_hz": 1.42, "zeta": 0.005, "zeta_std": 1e-4},
                                     {"freq_hz": 10.3, "zeta": 0.01, "zeta_std": 2e-4}]}
    assert quantity_of(res, "zeta", 10.0)["value"] == 0.01
    assert quantity_of(res, "zeta")["value"] == 0.005                  # the lowest
    assert quantity_of(res, "freq_hz", 1.0)["n"] == 4


def test_correlate_says_by_how_much_the_model_is_off():
    ups = [{"run": "r", "result": {"zeta_each": [], "zeta": 0.02, "zeta_std": 1e-4,
                                   "freq_hz": 1.38, "freq_natural_hz": 1.39}}]
    c = correlate_modes(ups, {"first_bending": 1.45}, reference_name="handbook")
    [row] = c.rows
    assert row["difference_percent"] == pytest.approx(100 * (1.45 - 1.39) / 1.39)
    assert row["statement"] == "handbook over-predicts by 4.3%"
