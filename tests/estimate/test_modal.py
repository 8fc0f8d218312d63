"""Modal parameter estimators against analytic FRFs of known SDOF/MDOF systems."""

from __future__ import annotations

import numpy as np
import pytest

from sysid.core import FRF
from sysid.errors import EstimationError, ParameterError
from sysid.estimate.modal import (
    circle_fit,
    half_power_bandwidth,
    lscf,
    lsfd,
    remove_window_damping,
)

# (natural frequency Hz, damping ratio, modal constant at response 1, at response 2)
MODES = [(40.0, 0.01, 1.0, 0.8), (95.0, 0.02, -0.7, 0.35), (170.0, 0.005, 0.5, -0.6)]


def accelerance(f, modes, shift=0.0, col=2):
    """Sum of modal accelerances s^2 A / (s^2 + 2 zeta wn s + wn^2).

    ``shift`` moves every pole left by that many 1/s (an exponential window
    exp(-t * shift) on the impulse response)."""
    s = 2j * np.pi * np.asarray(f, dtype=float)
    h = np.zeros(s.shape, dtype=complex)
    for m in modes:
        fn, z, A = m[0], m[1], m[col]
        wn = 2 * np.pi * fn
        lam = complex(-z * wn - shift, wn * np.sqrt(1 - z**2))
        r = A / (2j * lam.imag)  # receptance residue of A / ((s - l)(s - conj l))
        h += s**2 * (r / (s - lam) + np.conj(r) / (s - np.conj(lam)))
    return h


def mdof_frf(f, modes=MODES, shift=0.0):
    data = np.array([[accelerance(f, modes, shift, 2)], [accelerance(f, modes, shift, 3)]])
    return FRF(f, data, ["F"], ["a1", "a2"])


# -- half-power bandwidth ------------------------------------------------------
@pytest.mark.parametrize("zeta", [0.005, 0.01, 0.03])
@pytest.mark.parametrize("df", [0.05, 0.25])
def test_half_power_sdof_receptance(zeta, df):
    f = np.arange(0, 100, df)
    s = 2j * np.pi * f
    wn = 2 * np.pi * 40.0
    H = 1 / (s**2 + 2 * zeta * wn * s + wn**2)
    r = half_power_bandwidth(f, H, 20, 60)
    # the receptance peak sits at wn sqrt(1 - 2 zeta^2)
    assert r["freq_hz"] == pytest.approx(40 * np.sqrt(1 - 2 * zeta**2), rel=2e-4)
    assert r["zeta"] == pytest.approx(zeta, rel=0.01)
    assert r["f_lower_hz"] < r["freq_hz"] < r["f_upper_hz"]
    assert r["peak"] == pytest.approx(1 / (2 * zeta * wn**2 * np.sqrt(1 - zeta**2)), rel=0.01)


def test_half_power_on_psd_matches_magnitude():
    f = np.arange(0, 100, 0.1)
    s = 2j * np.pi * f
    wn = 2 * np.pi * 25.0
    H = 1 / (s**2 + 2 * 0.02 * wn * s + wn**2)
    a = half_power_bandwidth(f, H)
    b = half_power_bandwidth(f, np.abs(H) ** 2 * 3.0, power=True)
    assert b["zeta"] == pytest.approx(a["zeta"], rel=1e-9)
    assert b["zeta"] == pytest.approx(0.02, rel=0.01)
    assert b["peak"] == pytest.approx(3.0 * a["peak"] ** 2, rel=1e-9)


def test_half_power_flags_coarse_resolution():
    f = np.arange(0, 100, 1.0)
    s = 2j * np.pi * f
    wn = 2 * np.pi * 40.3
    r = half_power_bandwidth(f, 1 / (s**2 + 2 * 0.005 * wn * s + wn**2), 20, 60)
    assert r["resolution_limited"] and r["n_lines"] < 3


def test_half_power_bad_inputs():
    f = np.linspace(0, 10, 101)
    with pytest.raises(EstimationError, match="band edge"):
        half_power_bandwidth(f, 1 / (1 + f))
    with pytest.raises(EstimationError, match="holds 2 lines"):
        half_power_bandwidth(f, np.ones_like(f), 1.0, 1.15)
    with pytest.raises(ParameterError, match="equal length"):
        half_power_bandwidth(f, np.ones(5))
    s = 2j * np.pi * f
    wn = 2 * np.pi * 5
    H = 1 / (s**2 + 2 * 0.2 * wn * s + wn**2)
    with pytest.raises(EstimationError, match="-3 dB points"):
        half_power_bandwidth(f, H, 4.5, 5.5)


# -- circle fit ------------------------------------------------------------------
@pytest.mark.parametrize("frf_type", ["accelerance", "mobility", "receptance"])
def test_circle_fit_sdof(frf_type):
    f = np.arange(0, 100, 0.05)
    s = 2j * np.pi * f
    wn = 2 * np.pi * 40.0
    zeta = 0.01
    rec = 2.0 / (s**2 + 2 * zeta * wn * s + wn**2)
    H = rec * s ** {"receptance": 0, "mobility": 1, "accelerance": 2}[frf_type]
    r = circle_fit(f, H, 39.2, 40.8, frf_type=frf_type)
    assert r["freq_hz"] == pytest.approx(40.0, rel=2e-4)
    assert r["zeta"] == pytest.approx(zeta, rel=0.01)
    # modal constant 2 (receptance numerator): diameter of the mobility circle * 2 zeta wn
    assert r["modal_constant"] == pytest.approx(2.0, rel=0.02)


def test_circle_fit_needs_points():
    f = np.arange(0, 100, 1.0)
    with pytest.raises(EstimationError, match="need at least 5"):
        circle_fit(f, np.ones_like(f, dtype=complex), 40, 42)


# -- LSCF -------------------------------------------------------------------------
def test_lscf_mdof_exact():
    f = np.arange(0, 300, 0.25)
    res = lscf(mdof_frf(f))
    assert res.n_modes == 3
    for m, (fn, z, a1, a2) in enumerate(MODES):
        assert res.freq_hz[m] == pytest.approx(fn, rel=1e-5)
        assert res.zeta[m] == pytest.approx(z, rel=1e-3)
        # receptance residues A / (2 j wd) per response: the mode shapes
        wd = 2 * np.pi * fn * np.sqrt(1 - z**2)
        assert res.residues[0, m] == pytest.approx(a1 / (2j * wd), rel=1e-3)
        assert res.residues[1, m] / res.residues[0, m] == pytest.approx(a2 / a1, rel=1e-3)
        # cross-checks agree with the truth
        assert res.half_power[m]["zeta"] == pytest.approx(z, rel=0.05)
        assert res.circle[m]["zeta"] == pytest.approx(z, rel=0.05)
        assert res.circle[m]["freq_hz"] == pytest.approx(fn, rel=1e-3)
    assert np.all(res.n_stable >= 10)
    # exact data: the fit's own sigma is computed and ~0 (was NaN before issue 18)
    assert np.all(np.isfinite(res.zeta_std)) and np.all(res.zeta_std < 1e-6 * res.zeta)
    assert res.summary()["warnings"] == []
    assert all(c["agrees"] for c in res.summary()["checks"])
    assert len(res.summary()["checks"]) == 6
    # the LSFD synthesis reproduces the measurement
    err = np.abs(res.synthesis - res.frf) / np.abs(res.frf).max()
    assert err.max() < 1e-3


@pytest.mark.parametrize("band", [(30.0, 250.0), (80.0, 200.0), (20.0, 290.0)])
def test_lscf_band_above_zero_keeps_frequencies(band):
    """A band that does not start at 0 Hz must not shift the poles."""
    f = np.arange(0, 300, 0.25)
    frf = mdof_frf(f)
    full = lscf(frf)
    part = lscf(frf, *band)
    inside = [m for m, md in enumerate(MODES) if band[0] < md[0] < band[1]]
    assert part.n_modes == len(inside)
    for k, m in enumerate(inside):
        assert part.freq_hz[k] == pytest.approx(MODES[m][0], rel=1e-5)
        assert part.freq_hz[k] == pytest.approx(full.freq_hz[m], rel=1e-5)
        assert part.zeta[k] == pytest.approx(MODES[m][1], rel=2e-3)


def test_lscf_noisy_frf():
    f = np.arange(0, 250, 0.25)
    frf = mdof_frf(f)
    rng = np.random.default_rng(3)
    noise = 0.01 * np.abs(frf.data).mean()
    frf.data = frf.data + noise * (rng.standard_normal(frf.data.shape)
                                   + 1j * rng.standard_normal(frf.data.shape))
    res = lscf(frf)
    assert res.n_modes == 3
    for m, (fn, z, *_) in enumerate(MODES):
        assert res.freq_hz[m] == pytest.approx(fn, rel=1e-3)
        assert res.zeta[m] == pytest.approx(z, rel=0.03)


def test_exponential_window_correction():
    """Poles moved left by 1/tau: corrected damping is the truth, uncorrected is biased."""
    tau = 0.4
    f = np.arange(0, 300, 0.25)
    frf = mdof_frf(f, shift=1 / tau)
    raw = lscf(frf)
    fixed = lscf(frf, tau=tau)
    for m, (fn, z, *_) in enumerate(MODES):
        added = 1 / (tau * 2 * np.pi * fn)
        assert raw.zeta[m] == pytest.approx(z + added, rel=0.01)  # biased by 1/(tau w)
        assert raw.zeta[m] > 1.2 * z
        assert fixed.zeta[m] == pytest.approx(z, rel=2e-3)
        assert fixed.freq_hz[m] == pytest.approx(fn, rel=1e-5)
        assert fixed.half_power[m]["zeta"] == pytest.approx(z, rel=0.1)
        assert fixed.circle[m]["zeta"] == pytest.approx(z, rel=0.1)
    # residues are not changed by the window
    ref = lscf(mdof_frf(f))
    np.testing.assert_allclose(fixed.residues, ref.residues, rtol=2e-3)


def test_remove_window_damping_is_exact_pole_shift():
    fn, z, tau = 12.0, 0.03, 0.25
    wn = 2 * np.pi * fn
    wd = wn * np.sqrt(1 - z**2)
    s_meas = z * wn + 1 / tau
    wn_meas = np.hypot(s_meas, wd)
    f2, z2 = remove_window_damping(wn_meas / (2 * np.pi), s_meas / wn_meas, tau)
    assert float(f2) == pytest.approx(fn, rel=1e-12)
    assert float(z2) == pytest.approx(z, rel=1e-12)
    f3, z3 = remove_window_damping(fn, z, None)
    assert float(z3) == z
    with pytest.raises(ParameterError, match="time constant"):
        remove_window_damping(fn, z, -1.0)


def test_lsfd_residues_with_residual_terms():
    """Modes outside the band show up as residuals, not in the residues."""
    f = np.arange(60, 130, 0.1)
    h = accelerance(f, MODES)[None, :]
    wn = 2 * np.pi * 95.0
    lam = complex(-0.02 * wn, wn * np.sqrt(1 - 0.02**2))
    res, lower, upper, syn = lsfd(f, h, [lam])
    assert res[0, 0] == pytest.approx(-0.7 / (2j * lam.imag), rel=0.02)
    assert np.abs(syn - h).max() / np.abs(h).max() < 0.02


def test_stabilization_table_and_views():
    f = np.arange(0, 300, 0.5)
    res = lscf(mdof_frf(f), max_order=20)
    st = res.stabilization_table()
    assert set(st.columns) == {"order", "freq_hz", "zeta", "status"}
    assert set(st.status) <= set("ofdvs") and (st.status == "s").sum() > 20
    assert st.order.min() >= 2 and st.order.max() == 20
    df = res.to_pandas()
    assert list(df.freq_hz.round(3)) == [40.0, 95.0, 170.0]
    assert {"zeta", "zeta_std", "half_power_zeta", "circle_zeta", "residue_a1", "residue_a2"} \
        <= set(df.columns)
    modes = res.modes()
    assert modes[1]["shape"]["a2"]["re"] == pytest.approx(res.residues[1, 1].real)
    drawn = res.plot()
    assert drawn.artists["points"]["s"] is not None and len(drawn.artists["mode_lines"]) == 3
    import matplotlib.pyplot as plt

    plt.close(drawn.figure)


def test_lscf_bad_inputs():
    f = np.arange(0, 100, 0.5)
    frf = mdof_frf(f)
    with pytest.raises(ParameterError, match="not inside the FRF's lines"):
        lscf(frf, 10, 500)
    with pytest.raises(EstimationError, match="too few for model order"):
        lscf(frf, 30, 40, max_order=40)
    with pytest.raises(ParameterError, match="model orders"):
        lscf(frf, max_order=1, min_order=4)
    rng = np.random.default_rng(0)
    noise = FRF(f, rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size), ["F"], ["a"])
    with pytest.raises(EstimationError, match="no pole stable|no resonance"):
        lscf(noise)
    bad = mdof_frf(f)
    bad.data[0, 0, 50] = np.nan
    with pytest.raises(EstimationError, match="NaN"):
        lscf(bad)


def test_lscf_weights_and_unrefined():
    f = np.arange(0, 300, 0.25)
    frf = mdof_frf(f)
    w = 1 / np.maximum(np.abs(frf.data[:, 0]), 1e-9)  # relative-error weighting per line
    res = lscf(frf, weights=w, refine=False)
    assert res.params["weighting"] == "given per line" and not res.params["refined"]
    for m, (fn, z, *_) in enumerate(MODES):
        assert res.freq_hz[m] == pytest.approx(fn, rel=1e-5)
        assert res.zeta[m] == pytest.approx(z, rel=1e-3)
    with pytest.raises(ParameterError, match="weights"):
        lscf(frf, weights=-np.ones(f.size))


@pytest.mark.parametrize("df, zeta", [(0.12, 0.005), (0.287, 0.027), (0.1, 0.002), (0.25, 0.01)])
def test_cross_checks_on_coarse_lines_are_flagged_or_dropped(df, zeta):
    """A few lines across a light mode: LSCF is exact, the cross-checks are not.

    They must be flagged resolution-limited, and a non-physical circle-fit or
    half-power damping (a circle through 1-2 lines gave 0.75..4.5 here) is
    dropped with its reason instead of being reported as an estimate."""
    f = np.arange(0, 13, df)
    modes = [(1.42, zeta, 1.0, 1.0), (10.3, 0.01, 1.0, 1.0)]
    res = lscf(FRF(f, accelerance(f, modes)[None, None], ["F"], ["a"]), max_order=20)
    assert res.freq_hz == pytest.approx([1.42, 10.3], rel=1e-6)
    assert res.zeta == pytest.approx([zeta, 0.01], rel=1e-4)
    n_hp = 2 * zeta * 1.42 / df  # lines in the first mode's half-power band
    assert n_hp < 1
    for m, d in enumerate(res.modes()):
        for est, key in ((res.half_power[m], "half_power"), (res.circle[m], "circle")):
            if est:
                assert 0 < est["zeta"] <= 0.2
                assert est["resolution_limited"] is True
                assert d[f"{key}_zeta"] == est["zeta"]
            else:
                assert np.isnan(d[f"{key}_zeta"])
    assert res.circle[0] == {} and np.isnan(res.modes()[0]["circle_zeta"])
    rejected = res.params["cross_checks_rejected"]
    assert [(r["mode"], r["method"]) for r in rejected] == [(0, "circle fit")]
    assert "not physical" in rejected[0]["reason"]


def test_cross_checks_on_fine_lines_are_not_flagged():
    f = np.arange(0, 300, 0.05)
    res = lscf(mdof_frf(f), 20, 250, max_order=20)
    for m, (fn, z, *_) in enumerate(MODES):
        assert res.half_power[m]["resolution_limited"] is False
        assert res.circle[m]["resolution_limited"] is False
        assert res.half_power[m]["zeta"] == pytest.approx(z, rel=0.05)
        assert res.circle[m]["zeta"] == pytest.approx(z, rel=0.05)
    assert res.params["cross_checks_rejected"] == []
