"""Test-vs-model correlation tables and handbook cantilever predictions."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from sysid.errors import DataError, ParameterError
from sysid.reference.beam import (
    G_IN_PER_S2,
    cantilever_bending_frequency,
    cantilever_f1_weight_form,
    cantilever_predictions,
    cantilever_tip_mass_frequency,
    cantilever_tip_weight_frequency,
    cantilever_torsion_frequency,
    rectangular_section,
)
from sysid.estimate.correlate import correlate, mac, modes_table

# steel cantilever of /work/shared/data/cantilever-ds4-fft (README.txt)
B, H, L = 0.05066, 0.00514, 0.759
E, RHO = 200e9, 7850.0


def test_wording_of_the_issue_example():
    r = correlate({"wing bending": 1.39}, {"wing bending": 1.45})
    row = r.rows[0]
    assert row["diff_hz"] == pytest.approx(0.06, abs=1e-12)
    assert row["diff_percent"] == pytest.approx(100 * 0.06 / 1.39, rel=1e-12)
    assert row["verdict"] == "model over-predicts by 4.3%"
    r2 = correlate([1.50], {"m": 1.45}, reference_name="FEM")
    assert r2.rows[0]["verdict"] == "FEM under-predicts by 3.3%"


def test_nearest_frequency_matching_one_to_one():
    measured = pd.DataFrame({"freq_hz": [5.21, 7.34, 12.9], "zeta": [0.021, 0.015, 0.03]})
    model = pd.DataFrame({"mode": ["torsion", "bending", "fin", "aileron"],
                          "freq_hz": [7.0, 5.4, 30.0, 13.5], "zeta": [0.02, 0.02, 0.02, 0.02]})
    r = correlate(measured, model)
    df = r.to_pandas().set_index("mode")
    assert df.loc["bending", "freq_measured_hz"] == 5.21
    assert df.loc["torsion", "freq_measured_hz"] == 7.34
    assert df.loc["aileron", "freq_measured_hz"] == 12.9
    assert df.loc["fin", "verdict"] == "no measured mode"     # 30 Hz: nothing within 1.5x
    assert df.loc["bending", "diff_percent"] == pytest.approx(100 * (5.4 - 5.21) / 5.21)
    assert df.loc["torsion", "zeta_diff_percent"] == pytest.approx(100 * (0.02 - 0.015) / 0.015)
    assert r.unmatched_measured == []
    art = r.plot().artists
    assert art["modes"].get_xdata().size == 3


def test_mac_pairs_close_modes_by_shape():
    phi = np.array([[1.0, 0.0], [0.8, 0.3], [0.2, 1.0], [0.0, 0.7]])
    M = mac(phi, phi)
    np.testing.assert_allclose(np.diag(M), 1.0)
    assert M[0, 1] == pytest.approx(M[1, 0])
    assert 0 <= M[0, 1] < 1
    # two close modes whose frequencies swap order between test and model
    measured = {"a": 10.0, "b": 10.4}
    model = {"A": 10.5, "B": 9.9}
    by_freq = correlate(measured, model).to_pandas().set_index("mode")
    assert by_freq.loc["A", "measured_mode"] == "b"
    by_shape = correlate(measured, model, shapes_measured=phi,
                         shapes_reference=phi[:, ::-1] * 2.0).to_pandas().set_index("mode")
    assert by_shape.loc["A", "measured_mode"] == "b" and by_shape.loc["B", "measured_mode"] == "a"
    assert by_shape.loc["A", "mac"] == pytest.approx(1.0)
    shapes = correlate(measured, model, shapes_measured=phi, shapes_reference=phi)
    assert shapes.to_pandas().set_index("mode").loc["A", "measured_mode"] == "a"


def test_modes_table_inputs_and_errors():
    t = modes_table({"m1": {"freq_hz": 2.0, "zeta": 0.01}, "m2": 3.0})
    assert list(t["mode"]) == ["m1", "m2"] and t["zeta"].isna().tolist() == [False, True]
    with pytest.raises(DataError, match="reference row 1 \\('mode 2'\\): frequency must be a positive"):
        correlate([1.0], [1.0, -2.0])
    with pytest.raises(DataError, match="no 'freq_hz' column"):
        correlate(pd.DataFrame({"f": [1.0]}), [1.0])
    with pytest.raises(DataError, match="mode shapes have 3 and 4 degrees of freedom"):
        mac(np.ones((3, 1)), np.ones((4, 1)))
    with pytest.raises(ParameterError, match="max_ratio"):
        correlate([1.0], [1.0], max_ratio=0.5)


# -- handbook predictions ----------------------------------------------------

def test_section_properties():
    s = rectangular_section(B, H)
    assert s["I"] == pytest.approx(B * H**3 / 12)
    # thin strip: J -> b h^3 / 3 (1 - 0.63 h/b)
    assert s["J"] == pytest.approx(B * H**3 / 3 * (1 - 0.63 * H / B), rel=2e-3)
    sq = rectangular_section(1.0, 1.0)
    assert sq["J"] == pytest.approx(0.1406, rel=0.005)     # square: 0.1406 a^4


def test_uniform_cantilever_forms_agree():
    s = rectangular_section(B, H)
    m = RHO * s["area"]
    f1 = cantilever_bending_frequency(E, s["I"], L, m)
    assert f1 == pytest.approx(3.516 / (2 * math.pi) * math.sqrt(E * s["I"] / (m * L**4)), rel=1e-4)
    # handbook weight form with SI weights and g: same beam, 3.52 vs 3.516
    fw = cantilever_f1_weight_form(E, s["I"], L, m * 9.80665, g=9.80665)
    assert fw == pytest.approx(f1 * 3.52 / 3.516, rel=1e-3)
    # Rayleigh tip-mass form with no tip mass: 1.4% above the exact value
    assert cantilever_tip_mass_frequency(E, s["I"], L, m, 0.0) == pytest.approx(
        f1 * math.sqrt(3 / 0.236) / 1.8751**2, rel=1e-4)
    # overtone ratios of the clamped-free beam
    f2 = cantilever_bending_frequency(E, s["I"], L, m, 2)
    f3 = cantilever_bending_frequency(E, s["I"], L, m, 3)
    assert f2 / f1 == pytest.approx(6.2669, rel=1e-4)
    assert f3 / f1 == pytest.approx(17.5475, rel=1e-4)


def test_inch_pound_tip_weight_example():
    # 1 in x 0.125 in steel strip, 20 in long, 0.5 lbf tip weight (hand-worked)
    E_psi, w = 29.0e6, 0.283 * 1.0 * 0.125      # lbf/in
    I = 1.0 * 0.125**3 / 12
    f = cantilever_tip_weight_frequency(E_psi, I, 20.0, w, 0.5)
    k = 3 * E_psi * I / 20.0**3                   # lbf/in
    m_eff = (0.5 + 0.236 * w * 20.0) / G_IN_PER_S2
    assert f == pytest.approx(math.sqrt(k / m_eff) / (2 * math.pi), rel=1e-12)
    # by hand: k = 1.770 lbf/in, W + 0.236 w L = 0.6670 lbf -> 5.09 Hz
    assert f == pytest.approx(5.09, abs=0.01)
    # the same beam in SI through the mass form
    inch, lbm = 0.0254, 0.45359237
    f_si = cantilever_tip_mass_frequency(
        E_psi * 4.4482216 / inch**2, 1.0 * 0.125**3 / 12 * inch**4, 20.0 * inch,
        0.283 * 0.125 * lbm / inch, 0.5 * lbm)
    assert f_si == pytest.approx(f, rel=1e-5)
    f_bare = cantilever_f1_weight_form(E_psi, I, 20.0, w)
    assert f_bare > f


def test_torsion_rayleigh_limits():
    # a tip disc dominating: the torsional pendulum sqrt(k_t / I_tip)
    f = cantilever_torsion_frequency(80e9, 1e-8, 0.5, 0.2, 1e-9)
    assert f == pytest.approx(math.sqrt(80e9 * 1e-8 / 0.5 / 0.2) / (2 * math.pi), rel=1e-8)
    # no tip: 10.3% above the exact uniform shaft sqrt(GJ/(I_s L))/4
    exact = math.sqrt(80e9 * 1e-8 / (1e-3 * 0.5)) / 4
    assert cantilever_torsion_frequency(80e9, 1e-8, 0.5, 0.0, 1e-3) / exact == pytest.approx(
        2 * math.sqrt(3) / math.pi, rel=1e-9)
    with pytest.raises(ParameterError, match="E must be a positive number"):
        cantilever_bending_frequency(-1.0, 1.0, 1.0, 1.0)


def read_lvm_spectrum(path):
    """freq [Hz], amplitude [dB] columns after the 23-line LabVIEW header."""
    df = pd.read_csv(path, sep="\t", skiprows=23, header=None, usecols=[0, 1],
                     names=["freq_hz", "db"])
    return df["freq_hz"].to_numpy(), df["db"].to_numpy()


def test_handbook_vs_real_cantilever_spectrum(shared_data):
    f, db = read_lvm_spectrum(shared_data / "cantilever-ds4-fft" / "FFT_data.lvm")
    peaks = []
    for lo, hi in ((3, 10), (30, 50), (100, 130)):
        sel = np.flatnonzero((f > lo) & (f < hi))
        peaks.append(f[sel[np.argmax(db[sel])]])
    # the spectrum peaks are the published modes 6.62, 41.4, 117.5 Hz (df = 0.085 Hz)
    np.testing.assert_allclose(peaks, [6.62, 41.4, 117.5], atol=0.5)
    pred = cantilever_predictions(E=E, rho=RHO, b=B, h=H, L=L, G=79.3e9)
    assert pred["freq_hz"].iloc[0] == pytest.approx(7.275, abs=0.005)
    r = correlate(pd.DataFrame({"mode": ["1", "2", "3"], "freq_hz": peaks}),
                  pred, reference_name="handbook")
    df = r.to_pandas().set_index("mode")
    d = df.loc[["bending 1", "bending 2", "bending 3"], "diff_percent"].to_numpy(dtype=float)
    # Euler-Bernoulli on nominal dimensions over-predicts all three modes by
    # 9-11%: one common factor (clamp compliance / effective length), since
    # the measured overtone ratios follow the beam theory within 2.5%
    assert np.all((d > 8.0) & (d < 12.0)) and np.ptp(d) < 2.5
    assert peaks[1] / peaks[0] == pytest.approx(6.2669, rel=0.025)
    assert peaks[2] / peaks[0] == pytest.approx(17.5475, rel=0.025)
    assert df.loc["bending 1", "verdict"].startswith("handbook over-predicts by 10.")
    assert df.loc["torsion 1", "verdict"] == "no measured mode"


def test_decay_results_against_model():
    import sysid
    from sysid.estimate.decay import log_decrement

    fs, z, f = 100.0, 0.03, 1.39
    t = np.arange(int(25 * fs)) / fs
    y = np.exp(-z * 2 * np.pi * f * t) * np.cos(2 * np.pi * f * np.sqrt(1 - z**2) * t)
    dec = log_decrement(sysid.Record(y, fs, ["strain"], id="dwell-1"), "strain", start=0.0)
    r = correlate([dec], pd.DataFrame({"mode": ["wing bending"], "freq_hz": [1.45],
                                       "zeta": [0.02]}))
    row = r.rows[0]
    assert row["measured_mode"] == "dwell-1:strain"
    assert row["freq_measured_hz"] == pytest.approx(1.39, rel=1e-4)
    assert row["verdict"] == "model over-predicts by 4.3%"
    assert row["zeta_diff_percent"] == pytest.approx(100 * (0.02 - 0.03) / 0.03, rel=1e-3)
