"""Output-only modal analysis against simulated truth: SSI-cov, FDD/EFDD, their checks,
the Toeplitz construction, MAC tracking and the bad inputs."""

from __future__ import annotations

import numpy as np
import pytest

from sysid.core import Record
from sysid.errors import DataError, ParameterError
from sysid.estimate.oma import (_correlations, _mpc, _toeplitz, mac_track, oma,
                                simulate_modes, ssi_cov)

F = [1.4, 3.9, 7.2]
Z = [0.01, 0.025, 0.04]
PHI = np.array([[1, 0.8, 0.5], [0.7, -0.4, -0.9], [0.4, -0.9, 0.8], [0.2, -0.5, 1.0]])


def turbulence_run(seed=0, duration=1000.0, fs=50.0, channels=4, amplitudes=(1, 1, 0.15)):
    y = simulate_modes(F, Z, PHI[:channels], fs=fs, duration=duration, amplitudes=amplitudes,
                       snr_db=35, seed=seed)
    return Record(y, fs, [f"acc{k + 1}" for k in range(channels)], id="gust")


@pytest.fixture(scope="module")
def clean():
    return oma(turbulence_run(seed=2))


def test_every_mode_found_with_frequency_damping_and_shape(clean):
    assert len(clean.modes) == 3
    for m, f, z, k in zip(clean.modes, F, Z, range(3)):
        assert m["freq_hz"] == pytest.approx(f, rel=0.005)
        # within 3 σ of truth, and the σ itself sensible (5..40 % of ζ)
        assert abs(m["zeta"] - z) < 3 * m["zeta_std"]
        assert 0.05 * z < m["zeta_std"] < 0.4 * z
        assert abs(m["freq_hz"] - f) < 4 * m["freq_std_hz"]
        phi = PHI[:, k] / PHI[np.argmax(np.abs(PHI[:, k])), k]
        assert np.allclose(m["shape"].real, phi, atol=0.05)
        assert m["mpc"] > 0.99


def test_clean_case_gives_no_warning_and_checks_agree(clean):
    s = clean.summary()
    assert s["warnings"] == []
    assert len(s["checks"]) == 6 and all(c["agrees"] for c in s["checks"])
    assert {c["check"] for c in s["checks"]} == {"ssi-cov vs efdd"}
    assert any("noise floor" in n for n in s["notes"])      # the default band is a note
    lo, hi = s["band"]
    assert lo < F[0] and hi > F[-1]


def test_summary_mode_rows_carry_shapes_per_channel(clean):
    s = clean.summary()
    for m in s["modes"]:
        assert {"freq_hz", "freq_std_hz", "zeta", "zeta_std"} <= set(m)
        assert len(m["shape"]) == 4 and all(len(c) == 2 for c in m["shape"])
        assert max(abs(complex(*c)) for c in m["shape"]) == pytest.approx(1.0)
    assert s["method"] == "ssi-cov"
    import json

    json.dumps(s)


def test_fdd_method_finds_the_strong_modes_and_is_checked_by_ssi():
    r = oma(turbulence_run(seed=4), method="fdd")
    got = [m["freq_hz"] for m in r.modes]
    for f in F[:2]:
        assert min(abs(g / f - 1) for g in got) < 0.005
    assert r.checks and r.checks[0]["check"] == "efdd vs ssi-cov"


def test_warning_fires_when_close_modes_split_ssi_and_efdd():
    """Two modes 4 % apart at 2 % damping share one FDD peak: EFDD cannot see both, SSI
    can; the check must say so."""
    f, z = [2.0, 2.08, 5.0], [0.02] * 3
    phi = np.array([[1, 0.9, 0.5], [0.8, -0.9, -0.9], [0.5, -1, 0.8]])
    y = simulate_modes(f, z, phi, fs=40, duration=1000, snr_db=35, seed=0)
    r = oma(Record(y, 40, ["a", "b", "c"], id="split"), fmin=1, fmax=8)
    assert [round(m["freq_hz"], 2) for m in r.modes] == [2.0, 2.08, 5.0]
    assert any("disagree" in w and "efdd" in w for w in r.warnings)
    assert any(c["agrees"] is False for c in r.checks)


def test_toeplitz_is_the_block_matrix_of_correlations():
    rng = np.random.default_rng(0)
    y = rng.standard_normal((4000, 3))
    refs = np.array([0, 2])
    r = _correlations(y, refs, 9, 2)
    lb = 2000
    for b in range(2):
        blk = y[b * lb:(b + 1) * lb]
        for k in (0, 3, 8):
            direct = blk[k:].T @ blk[:lb - k, refs] / (lb - k)
            assert np.allclose(r[b, k], direct, atol=1e-12)
    t = _toeplitz(r[0], 4)
    assert t.shape == (12, 8)
    for a in range(4):
        for c in range(4):
            assert np.allclose(t[3 * a:3 * a + 3, 2 * c:2 * c + 2], r[0, 4 + a - c])


def test_mpc_of_real_and_complex_shapes():
    real = np.array([[1.0], [-0.5], [0.3]]) * np.exp(0.7j)
    assert _mpc(real)[0] == pytest.approx(1.0)
    rotating = np.array([[1.0], [1j], [-1.0]])
    assert _mpc(rotating)[0] < 0.5


def test_ssi_cov_single_channel_finds_the_mode():
    y = simulate_modes([2.0], [0.02], [[1.0]], fs=20, duration=600, seed=1)
    r = ssi_cov(y, 20.0, band=(1, 4))
    assert len(r.modes) == 1 and r.modes[0]["freq_hz"] == pytest.approx(2.0, rel=0.005)


def test_mac_track_follows_a_mode_whose_frequency_and_order_change():
    a = [{"freq_hz": 1.4, "shape": [1, 0.7, 0.4]}, {"freq_hz": 3.9, "shape": [1, -0.5, -1]}]
    # next q: the modes come in the other order, the first bending has dropped 5 %
    b = [{"freq_hz": 3.8, "shape": [[1, 0], [-0.52, 0.01], [-0.98, 0]]},
         {"freq_hz": 1.33, "shape": [[1, 0], [0.72, 0], [0.38, 0]]}]
    c = [{"freq_hz": 2.5, "shape": [0, 1, 0]}]          # nothing like it
    assert mac_track([a, b, c], 0) == [0, 1, None]
    assert mac_track([a, b], 1) == [1, 0]


def test_record_too_short_says_how_long_it_needs():
    with pytest.raises(DataError, match=r"needs at least 100 cycles \(71\.43 s\)"):
        oma(turbulence_run(duration=40), fmin=1.4, fmax=9)


def test_one_channel_for_fdd_is_an_error_saying_so():
    rec = turbulence_run(duration=300, channels=1)
    with pytest.raises(ParameterError, match="alone gives no singular vectors"):
        oma(rec, method="fdd")


def test_constant_channel_is_named():
    rec = turbulence_run(duration=300)
    rec.data[:, 2] = 3.0
    with pytest.raises(DataError, match="channel 'acc3' is constant"):
        oma(rec)


def test_band_with_only_noise_is_an_empty_result_with_its_warning():
    rng = np.random.default_rng(3)
    rec = Record(rng.standard_normal((30000, 3)), 50.0, ["a", "b", "c"], id="noise")
    r = oma(rec, fmin=2, fmax=8)
    assert r.modes == [] and r.summary()["modes"] == []
    assert any("no mode found in 2..8 Hz" in w for w in r.warnings)
    r = oma(rec)           # no band given: the spectra have no peak above the floor
    assert r.modes == []
    assert any("noise floor" in w for w in r.warnings)
