"""Flutter onset predictors against a simulated 2-DOF binary section with a known flutter point."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from sysid.errors import DataError, ParameterError
from sysid.envelope import OnsetPrediction, damping_extrapolation, flutter_margin, margin

# ------------------------------------------------------------ the binary section
# Plunge h and pitch alpha, mass-normalised: M x'' + (C0 + V C1) x' + (K0 + q K1) x = 0
# with quasi-steady aerodynamics (aerodynamic stiffness grows with q, damping with V = sqrt(q)).
WH, WA = 2 * np.pi * 2.0, 2 * np.pi * 5.0
XA, RA2 = 0.2, 0.25
M = np.array([[1.0, XA], [XA, RA2]])
K0 = np.diag([WH**2, RA2 * WA**2])
K1 = np.array([[0.0, 60.0], [0.0, -15.0]])
C0 = np.diag([2 * 0.01 * WH, 2 * 0.01 * WA * RA2])      # 1% structural damping
C1 = np.array([[1.0, 0.0], [-0.25, 0.15]])


def _matrices(q):
    return C0 + math.sqrt(q) * C1, K0 + q * K1


def _modes(q):
    """(natural frequency Hz, damping ratio) of the two modes, lower frequency first."""
    C, K = _matrices(q)
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Mi @ K, -Mi @ C]])
    lam = np.linalg.eigvals(A)
    lam = lam[lam.imag > 0]
    lam = lam[np.argsort(lam.imag)]
    return np.abs(lam) / (2 * np.pi), -lam.real / np.abs(lam)


Q_F = brentq(lambda q: _modes(q)[1].min(), 0.5, 10.0, xtol=1e-14)
Q_RUNS = np.linspace(0.2, 0.7, 6) * Q_F
FREQ = np.array([_modes(q)[0] for q in Q_RUNS])
ZETA = np.array([_modes(q)[1] for q in Q_RUNS])


def _routh_parameter(q):
    """-(A1/A3)^2 + A2 A1/A3 - A0 of det(M s^2 + C s + K) = 0, normalised to a monic quartic:
    computed from the matrices, not from the eigenvalues."""
    C, K = _matrices(q)
    P = [[np.array([M[i, j], C[i, j], K[i, j]]) for j in range(2)] for i in range(2)]
    det = np.polysub(np.polymul(P[0][0], P[1][1]), np.polymul(P[0][1], P[1][0]))
    a4, a3, a2, a1, a0 = det / det[0]
    return -(a1 / a3) ** 2 + a2 * a1 / a3 - a0


def test_binary_section_flutters_where_expected():
    # the pitch mode goes unstable (coalescence flutter); both modes damped below
    f, z = _modes(0.99 * Q_F)
    assert np.all(z > 0)
    assert _modes(1.01 * Q_F)[1].min() < 0
    assert 4.0 < Q_F < 5.0


# ------------------------------------------------------------ (b) the margin itself

def test_margin_is_the_routh_parameter_of_the_coupled_system():
    for q in np.r_[0.05, Q_RUNS, 0.95 * Q_F, Q_F, 1.05 * Q_F]:
        f, z = _modes(q)
        F = margin(f[0], z[0], f[1], z[1])
        assert F == pytest.approx(_routh_parameter(q), rel=1e-7, abs=1e-7 * _routh_parameter(0.05))


def test_margin_zero_at_flutter_positive_below():
    f0, z0 = _modes(Q_RUNS[0])
    scale = margin(f0[0], z0[0], f0[1], z0[1])
    f, z = _modes(Q_F)
    assert abs(margin(f[0], z[0], f[1], z[1])) < 1e-6 * scale
    for q in np.linspace(0.02, 0.98, 25) * Q_F:
        f, z = _modes(q)
        assert margin(f[0], z[0], f[1], z[1]) > 0
    f, z = _modes(1.05 * Q_F)
    assert margin(f[0], z[0], f[1], z[1]) < 0


def test_margin_vectorised_symmetric_and_damped_frequency():
    F = margin(FREQ[:, 0], ZETA[:, 0], FREQ[:, 1], ZETA[:, 1])
    assert F.shape == (6,) and np.all(np.diff(F) < 0)
    # the modes' order does not matter
    np.testing.assert_allclose(margin(FREQ[:, 1], ZETA[:, 1], FREQ[:, 0], ZETA[:, 0]), F, rtol=1e-12)
    # the same poles given as damped frequencies
    fd = FREQ * np.sqrt(1 - ZETA**2)
    np.testing.assert_allclose(margin(fd[:, 0], ZETA[:, 0], fd[:, 1], ZETA[:, 1], freq_kind="damped"),
                               F, rtol=1e-10)
    # an undamped mode sits on the boundary
    assert margin(2.0, 0.0, 3.0, 0.02) == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(ParameterError, match="freq_kind"):
        margin(2.0, 0.01, 3.0, 0.02, freq_kind="modal")


# ------------------------------------------------------------ (a) flutter-margin prediction

def _noisy(rng, zeta_rel=0.03, freq_rel=0.002):
    z = ZETA * (1 + zeta_rel * rng.standard_normal(ZETA.shape))
    f = FREQ * (1 + freq_rel * rng.standard_normal(FREQ.shape))
    return f, z


def test_flutter_margin_noiseless_close_to_truth():
    p = flutter_margin(Q_RUNS, FREQ[:, 0], ZETA[:, 0], FREQ[:, 1], ZETA[:, 1])
    assert p.found and p.form == "quadratic" and p.method == "flutter margin"
    # F is only nearly quadratic with structural damping: ~1.3% short
    assert p.q == pytest.approx(Q_F, rel=0.02)
    assert p.points[0]["y_normalised"] == pytest.approx(1.0)
    assert p.normalised_by == pytest.approx(p.points[0]["y"])


def test_flutter_margin_error_and_coverage_over_draws():
    rng = np.random.default_rng(20240611)
    err, covered = [], 0
    n = 200
    for _ in range(n):
        f, z = _noisy(rng)
        p = flutter_margin(Q_RUNS, f[:, 0], z[:, 0], f[:, 1], z[:, 1],
                           freq1_std_hz=0.002 * FREQ[:, 0], zeta1_std=0.03 * ZETA[:, 0],
                           freq2_std_hz=0.002 * FREQ[:, 1], zeta2_std=0.03 * ZETA[:, 1])
        assert p.found
        err.append(p.q / Q_F - 1)
        covered += p.q_low <= Q_F <= p.q_high
    err = np.abs(err)
    assert np.median(err) < 0.03             # measured: 1.8% (median bias -1.4%, early)
    assert 0.80 <= covered / n <= 0.97       # measured: 91.5%


def test_flutter_margin_warns_where_damping_extrapolation_cannot():
    # the pitch (flutter) mode is a hump mode: its damping peaks near 0.6 q_f, then drops
    # suddenly; extrapolating it (noiseless) is late by a quarter, the margin is not
    p = damping_extrapolation(Q_RUNS, ZETA[:, 1], 0.03 * ZETA[:, 1], mode="pitch")
    assert p.form == "quadratic" and p.q > 1.2 * Q_F and p.q_low > Q_F
    m = flutter_margin(Q_RUNS, FREQ[:, 0], ZETA[:, 0], FREQ[:, 1], ZETA[:, 1])
    assert abs(m.q / Q_F - 1) < 0.02


# ------------------------------------------------------------ (c) damping extrapolation

Q_LIN = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
Q0 = 10.0


def _zeta_linear(q):
    return 0.04 * (1 - q / Q0)


def test_damping_extrapolation_linear_recovers_root_with_coverage():
    rng = np.random.default_rng(7)
    truth = _zeta_linear(Q_LIN)
    sig = 0.03 * truth + 0.0005
    n, covered, err = 200, 0, []
    for _ in range(n):
        z = truth + sig * rng.standard_normal(truth.size)
        p = damping_extrapolation(Q_LIN, z, sig, mode="bending")
        assert p.found and p.mode == "bending"
        covered += p.q_low <= Q0 <= p.q_high
        err.append(p.q / Q0 - 1)
    assert 0.85 <= covered / n <= 0.99       # measured: 97% (the max(1, chi2) rule is conservative)
    assert np.median(np.abs(err)) < 0.05


def test_noiseless_line_and_the_decay_rate():
    f = np.full(Q_LIN.size, 3.0)
    p = damping_extrapolation(Q_LIN, _zeta_linear(Q_LIN), np.full(6, 1e-3))
    assert p.found and p.form == "linear" and p.q == pytest.approx(Q0, rel=1e-9)
    assert p.q_low < Q0 < p.q_high
    assert p.coefficients == pytest.approx([0.04, -0.004], rel=1e-9)
    d = damping_extrapolation(Q_LIN, _zeta_linear(Q_LIN), np.full(6, 1e-3), f,
                              quantity="decay_rate", freq_std_hz=np.full(6, 0.01))
    assert d.quantity == "decay_rate" and d.q == pytest.approx(Q0, rel=1e-9)
    assert d.points[0]["y"] == pytest.approx(_zeta_linear(1.0) * 2 * np.pi * 3.0)
    with pytest.raises(ParameterError, match="freq_hz"):
        damping_extrapolation(Q_LIN, _zeta_linear(Q_LIN), np.full(6, 1e-3), quantity="decay_rate")


def test_scatter_beyond_the_stds_scales_the_covariance():
    rng = np.random.default_rng(3)
    z = _zeta_linear(Q_LIN) + 0.002 * rng.standard_normal(6)
    tight = damping_extrapolation(Q_LIN, z, np.full(6, 2e-4))     # stds 10x too small
    assert tight.scaled and tight.chi2_red > 1 and "scaled by the reduced chi-square" in tight.note
    honest = damping_extrapolation(Q_LIN, z, np.full(6, 2e-3))
    # the same fit, the same interval: the scatter, not the stated stds, sets the width
    assert tight.q == pytest.approx(honest.q, rel=1e-9)
    assert tight.q_high - tight.q_low == pytest.approx(honest.q_high - honest.q_low, rel=0.5)


def test_tiny_std_is_floored():
    sig = np.full(6, 1e-3)
    sig[2] = 1e-9
    p = damping_extrapolation(Q_LIN, _zeta_linear(Q_LIN) + [0, 0, 5e-3, 0, 0, 0], sig)
    assert p.points[2]["y_std"] == pytest.approx(5e-5)
    assert "raised to 5% of the median" in p.note


# ------------------------------------------------------------ (d) no onset

def test_rising_damping_predicts_no_onset():
    z = 0.02 + 0.003 * Q_LIN
    p = damping_extrapolation(Q_LIN, z, np.full(6, 5e-4))
    assert not p.found and math.isnan(p.q)
    assert p.note.startswith("damping rises with q (slope")
    assert "at q=6" in p.note and "no onset predicted" in p.note
    s = p.summary()
    assert s["found"] is False and s["q"] is None
    json.dumps(s, allow_nan=False)


def test_margin_falling_but_not_reaching_zero():
    # a margin flattening out: the quadratic turns up before zero
    q = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    z1 = 0.05 - 0.004 * q + 0.0003 * q**2
    f1 = np.full(6, 2.0)
    p = flutter_margin(q, f1, z1, np.full(6, 5.0), np.full(6, 0.03),
                       zeta1_std=0.001, zeta2_std=0.001)
    assert not p.found and "no onset predicted" in p.note


def test_upper_band_may_never_cross():
    # a slope smaller than its uncertainty: the interval is open above
    z = 0.03 - 0.0005 * Q_LIN
    p = damping_extrapolation(Q_LIN, z, np.full(6, 0.003), q_max=200.0)
    assert p.found and p.q == pytest.approx(60.0) and math.isinf(p.q_high) and p.q_low < 60.0
    s = p.summary()
    assert s["q_high"] is None and s["q_high_unbounded"] is True
    json.dumps(s, allow_nan=False)


# ------------------------------------------------------------ (e) bad data, bad options

def test_two_q_values_are_not_enough():
    with pytest.raises(DataError, match="at least 3 distinct q"):
        damping_extrapolation([1.0, 2.0], [0.03, 0.02], [0.001, 0.001])
    with pytest.raises(DataError, match="at least 3 distinct q"):      # repeats do not count
        damping_extrapolation([1.0, 1.0, 2.0, 2.0], [0.03, 0.031, 0.02, 0.021], [0.001] * 4)
    with pytest.raises(DataError, match="at least 4 distinct q"):
        damping_extrapolation([1.0, 2.0, 3.0], [0.03, 0.02, 0.01], [0.001] * 3, forms=("quadratic",))
    with pytest.raises(DataError, match="at least 3"):
        flutter_margin([1.0, 2.0], [2, 2], [0.03, 0.02], [5, 5], [0.02, 0.02])


def test_bad_points_are_named():
    with pytest.raises(DataError, match=r"zeta is not finite at point 2 \(q=3\)"):
        damping_extrapolation(Q_LIN, [0.04, 0.035, np.nan, 0.025, 0.02, 0.015], 0.001)
    with pytest.raises(DataError, match=r"zeta_std must be positive, got 0 at point 1 \(q=2\)"):
        damping_extrapolation(Q_LIN, _zeta_linear(Q_LIN), [1e-3, 0, 1e-3, 1e-3, 1e-3, 1e-3])
    with pytest.raises(DataError, match="zeta has 5 values but q has 6"):
        damping_extrapolation(Q_LIN, _zeta_linear(Q_LIN)[:5], 0.001)
    with pytest.raises(DataError, match=r"freq2_hz is not finite at point 0"):
        flutter_margin(Q_RUNS, FREQ[:, 0], ZETA[:, 0], np.r_[np.nan, FREQ[1:, 1]], ZETA[:, 1])


def test_bad_options():
    z, s = _zeta_linear(Q_LIN), np.full(6, 1e-3)
    with pytest.raises(ParameterError, match="confidence"):
        damping_extrapolation(Q_LIN, z, s, confidence=90)
    with pytest.raises(ParameterError, match="forms"):
        damping_extrapolation(Q_LIN, z, s, forms=("cubic",))
    with pytest.raises(ParameterError, match="q_max must be above"):
        damping_extrapolation(Q_LIN, z, s, q_max=5.0)
    with pytest.raises(ParameterError, match="quantity"):
        damping_extrapolation(Q_LIN, z, s, quantity="zeta_percent")
    with pytest.raises(ParameterError, match="aicc_tolerance"):
        damping_extrapolation(Q_LIN, z, s, aicc_tolerance=-1)


# ------------------------------------------------------------ (f) the form chosen

def test_aicc_picks_quadratic_for_curved_and_linear_for_straight():
    rng = np.random.default_rng(5)
    q = np.linspace(1.0, 6.0, 6)
    sig = np.full(6, 5e-4)
    curved = 0.05 - 0.0005 * q - 0.0009 * q**2 + sig * rng.standard_normal(6)
    p = damping_extrapolation(q, curved, sig)
    assert p.form == "quadratic" and "lowest AICc" in p.note
    truth = brentq(lambda x: 0.05 - 0.0005 * x - 0.0009 * x**2, 6, 20)
    assert p.q == pytest.approx(truth, rel=0.05)
    assert p.q_low <= truth <= p.q_high
    straight = 0.05 - 0.004 * q + sig * rng.standard_normal(6)
    p = damping_extrapolation(q, straight, sig)
    assert p.form == "linear" and "lowest AICc" in p.note
    assert set(p.aicc) == {"linear", "quadratic"}


def test_four_points_allow_the_quadratic_margin():
    p = flutter_margin(Q_RUNS[2:], FREQ[2:, 0], ZETA[2:, 0], FREQ[2:, 1], ZETA[2:, 1],
                       zeta1_std=0.03 * ZETA[2:, 0], zeta2_std=0.03 * ZETA[2:, 1])
    assert p.form == "quadratic" and "undefined" in p.note and p.dof == 1
    p = flutter_margin(Q_RUNS[3:], FREQ[3:, 0], ZETA[3:, 0], FREQ[3:, 1], ZETA[3:, 1])
    assert p.form == "linear" and "only form 3 distinct q allow" in p.note


# ------------------------------------------------------------ the result object

def test_curve_summary_and_table():
    rng = np.random.default_rng(1)
    f, z = _noisy(rng)
    p = flutter_margin(Q_RUNS, f[:, 0], z[:, 0], f[:, 1], z[:, 1],
                       zeta1_std=0.03 * ZETA[:, 0], zeta2_std=0.03 * ZETA[:, 1],
                       freq1_std_hz=0.002 * FREQ[:, 0], freq2_std_hz=0.002 * FREQ[:, 1])
    assert isinstance(p, OnsetPrediction) and p.quantity == "flutter_margin"
    grid = np.linspace(0, 1.5 * Q_F, 50)
    fit, lo, hi = p.curve(grid)
    assert fit.shape == lo.shape == hi.shape == (50,)
    assert np.all(lo <= fit) and np.all(fit <= hi)
    # the interval ends are where the band crosses zero
    assert p.curve([p.q])[0][0] == pytest.approx(0.0, abs=1e-9 * p.normalised_by)
    assert p.curve([p.q_low])[1][0] == pytest.approx(0.0, abs=1e-6 * p.normalised_by)
    if math.isfinite(p.q_high):
        assert p.curve([p.q_high])[2][0] == pytest.approx(0.0, abs=1e-6 * p.normalised_by)
    s = p.summary()
    for key in ("q", "q_low", "q_high", "method", "found", "note", "form", "points",
                "coefficients", "covariance", "quantity", "mode", "confidence"):
        assert key in s
    json.dumps(s, allow_nan=False)
    df = p.to_pandas()
    assert list(df.columns[:3]) == ["q", "y", "y_std"] and "residual" in df
    assert "flutter margin" in p._repr_html_()
    assert "q=" in repr(p)
