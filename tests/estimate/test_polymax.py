"""Poly-reference LSCF (PolyMAX) and neighbour modes in the fit (issue 10, item 3)."""

import numpy as np
import pytest

from sysid.core import FRF
from sysid.errors import ParameterError
from sysid.estimate.correlate import mac
from sysid.estimate.modal import _pole, lscf, polymax

# two modes 2 % apart (one half-power bandwidth), a third well clear
MODES = [(100.0, 0.010), (102.0, 0.012), (150.0, 0.015)]
PSI = np.array([[1.0, 0.8, 0.5], [0.6, -1.0, 1.0], [0.3, 0.9, -0.7]])  # (response, mode)
PART = np.array([[1.0, 0.02, 0.8],    # reference F1 sits near a node of the 102 Hz mode
                 [0.7, 1.0, 0.6]])    # (reference, mode)


def accelerance(f, modes, psi, part):
    """Accelerance of a proportionally damped system, residues psi l^T / (2 j w_d)."""
    s = 2j * np.pi * f
    H = np.zeros((psi.shape[0], part.shape[0], f.size), complex)
    for r, (fn, z) in enumerate(modes):
        lam = _pole(fn, z)
        R = np.outer(psi[:, r], part[:, r]) / (2j * lam.imag)
        H += R[:, :, None] / (s - lam) + np.conj(R)[:, :, None] / (s - np.conj(lam))
    return H * s**2


def noisy(H, level, seed=0):
    rng = np.random.default_rng(seed)
    rms = np.sqrt(np.mean(np.abs(H) ** 2, axis=-1, keepdims=True))
    return H + level * rms * (rng.standard_normal(H.shape) + 1j * rng.standard_normal(H.shape)) / 2**0.5


@pytest.fixture(scope="module")
def two_reference_frf():
    f = np.arange(60.0, 200.0001, 0.1)
    H = noisy(accelerance(f, MODES, PSI, PART), 0.01)
    return FRF(f, H, ["F1", "F2"], ["a1", "a2", "a3"])


def test_polymax_separates_modes_2_percent_apart(two_reference_frf):
    """2 references x 3 responses, 1 % noise: measured 0.026 % / 1.3 % / MAC 0.99999
    on the close pair."""
    res = lscf(two_reference_frf)
    assert res.params["method"] == "PolyMAX" and res.inputs == ["F1", "F2"]
    assert res.n_modes == 3 and res.participation.shape == (2, 3)
    assert res.residues_by_input.shape == (3, 2, 3)
    for m, (fn, z) in enumerate(MODES):
        assert res.freq_hz[m] == pytest.approx(fn, rel=1e-3)
        assert res.zeta[m] == pytest.approx(z, rel=0.05)
        assert mac(PSI[:, m], res.residues[:, m])[0, 0] > 0.99
        # participation, scaled to 1 at the strongest reference
        want = PART[:, m] / PART[np.argmax(PART[:, m]), m]
        np.testing.assert_allclose(res.participation[:, m].real, want, atol=0.02)
    mode = res.modes()[1]
    assert set(mode["participation"]) == {"F1", "F2"}
    assert polymax(two_reference_frf).freq_hz == pytest.approx(res.freq_hz)


def test_single_reference_near_a_node_misses_one(two_reference_frf):
    """Why several references: from F1 alone the 102 Hz mode is hidden under
    the 100 Hz one (participation 2 %): single-reference LSCF finds two modes."""
    one = lscf(two_reference_frf, input="F1")
    assert one.params["method"] == "LSCF" and one.n_modes == 2
    assert np.min(np.abs(one.freq_hz - 102.0)) > 1.0
    # the good reference alone separates them, the pair does it better
    assert lscf(two_reference_frf, input="F2").n_modes == 3


def test_polymax_exact_without_noise():
    f = np.arange(60.0, 200.0001, 0.1)
    res = lscf(FRF(f, accelerance(f, MODES, PSI, PART), ["F1", "F2"], ["a1", "a2", "a3"]))
    np.testing.assert_allclose(res.freq_hz, [m[0] for m in MODES], rtol=1e-8)
    np.testing.assert_allclose(res.zeta, [m[1] for m in MODES], rtol=1e-6)


def test_polymax_bad_references(two_reference_frf):
    with pytest.raises(ParameterError, match="distinct names"):
        lscf(two_reference_frf, input=["F1", "F1"])
    with pytest.raises(Exception, match="no input 'F9'"):
        lscf(two_reference_frf, input=["F1", "F9"])


# -- neighbours just outside the band -------------------------------------------
MAIN, NEIGHBOUR = (1070.0, 0.034), (1255.0, 0.02)


@pytest.fixture(scope="module")
def skirt_frf():
    f = np.arange(2.0, 3000.0001, 2.0)
    H = accelerance(f, [(400.0, 0.02), MAIN, NEIGHBOUR], np.array([[0.3, 1.0, 1.2]]),
                    np.ones((1, 3)))
    return FRF(f, noisy(H, 0.003, seed=3), ["F"], ["a"])


def test_neighbour_outside_the_band_is_fitted(skirt_frf):
    """fmax 1200 cuts the skirt of the 1255 Hz mode. Fitted with it: 1070 Hz
    at +0.002 % / zeta +0.2 %; without it (neighbours=0): +0.03 % / zeta -21 %
    (0.027 against 0.034, what the tool-holder data showed)."""
    res = lscf(skirt_frf, 600.0, 1200.0)
    assert res.n_modes == 1 and np.all(res.freq_hz <= 1200.0)
    assert res.freq_hz[0] == pytest.approx(MAIN[0], rel=3e-3)
    assert res.zeta[0] == pytest.approx(MAIN[1], rel=0.05)
    nb = res.params["neighbours_fitted"]
    assert len(nb) == 1 and nb[0]["freq_hz"] == pytest.approx(NEIGHBOUR[0], rel=1e-3)
    assert any("neighbouring mode(s) just outside the band at 1255 Hz" in n for n in res.params["notes"])
    assert res.params["fit_band_hz"] == pytest.approx([480.0, 1320.0])
    bare = lscf(skirt_frf, 600.0, 1200.0, neighbours=0)
    assert bare.params["neighbours_fitted"] == [] and bare.n_modes == 1
    err, err_bare = abs(res.zeta[0] / MAIN[1] - 1), abs(bare.zeta[0] / MAIN[1] - 1)
    assert err_bare > 0.1 and err_bare > 10 * err
