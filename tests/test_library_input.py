"""Notebook input: careless arguments give clear SysidErrors, never a silent number (issue 19)."""

from __future__ import annotations

import numpy as np
import pytest

import sysid
from sysid.analyses import analyse
from sysid.errors import DataError, ManifestError, ParameterError, SysidError
from sysid.estimate import correlate, frf, lscf, mac, psd, welch_test


@pytest.fixture(scope="module")
def rec():
    rng = np.random.default_rng(3)
    u = rng.standard_normal(4096)
    return sysid.Record(np.c_[u, 0.5 * u], fs=100.0, channels=["u", "y"])


# -- mac: undefined is NaN or refused, never 0 ----------------------------------------------


def test_mac_refuses_a_shape_with_nan():
    with pytest.raises(DataError, match=r"mode shape 2 of phi_b \(1-based column\) has NaN"):
        mac(np.eye(3), np.c_[[1.0, 0, 0], [np.nan, 1, 0]])


def test_mac_of_a_zero_shape_is_nan_not_zero():
    m = mac(np.c_[[1.0, 0, 0], [0.0, 0, 0]], np.eye(3))
    assert np.isnan(m[1]).all()
    np.testing.assert_allclose(m[0], [1, 0, 0])


def test_correlate_by_shape_refuses_a_zero_shape():
    with pytest.raises(DataError, match="reference shape 2 is all zeros"):
        correlate({"a": 1.0, "b": 2.0}, {"a": 1.0, "b": 2.1},
                  shapes_measured=np.eye(2), shapes_reference=np.c_[[1.0, 0], [0.0, 0]])


# -- Record ---------------------------------------------------------------------------------


@pytest.mark.parametrize("t0", [np.nan, np.inf, "soon"])
def test_record_refuses_a_start_time_that_is_not_a_finite_number(t0):
    with pytest.raises(DataError, match=r"t0 \(the time of the first sample, s\) must be a "
                                        r"finite number"):
        sysid.Record(np.zeros((3, 1)), 10.0, ["a"], t0=t0)


def test_record_refuses_zero_samples():
    with pytest.raises(DataError, match=r"record has no samples \(0 rows of data\)"):
        sysid.Record(np.zeros((0, 2)), 10.0, ["a", "b"])


def test_record_refuses_a_sample_rate_that_is_not_a_number():
    with pytest.raises(DataError, match="sample rate \\(Hz\\) must be a finite number, got 'fast'"):
        sysid.Record(np.zeros((3, 1)), "fast", ["a"])


# -- estimators given arrays where a Record or FRF belongs ---------------------------------


@pytest.mark.parametrize("call", [lambda x: frf(x, "u", "y"), lambda x: psd(x)])
def test_spectra_of_an_ndarray_say_a_record_is_expected(call):
    with pytest.raises(TypeError, match=r"record must be a Record, got ndarray; wrap arrays in "
                                        r"sysid.Record\(data, fs, channels\)") as e:
        call(np.zeros((100, 2)))
    assert isinstance(e.value, SysidError)


def test_lscf_of_an_ndarray_says_an_frf_is_expected():
    with pytest.raises(TypeError, match=r"lscf\(frf, ...\): frf must be a FRF, got ndarray; "
                                        r"estimate one with sysid.frf") as e:
        lscf(np.zeros((3, 100), dtype=complex))
    assert isinstance(e.value, SysidError)


def test_frf_refuses_the_input_as_an_output_as_the_manifest_does(rec):
    with pytest.raises(ParameterError, match="channel 'u' is both the input and an output"):
        frf(rec, "u", "u")
    with pytest.raises(ParameterError, match="channel 'u' is both the input and an output"):
        frf(rec, "u", ["y", "u"])
    with pytest.raises(ManifestError, match="channel 'u' is both the input and an output"):
        analyse("frf", rec, {"input": "u", "output": "u"})


# -- the analysis registry ----------------------------------------------------------------


def test_analyse_of_an_unknown_type_names_the_known_ones(rec):
    with pytest.raises(ManifestError, match=r"type 'nosuch' is not one of frf, psd, .*logdec"):
        analyse("nosuch", rec)


# -- welch_test: NaNs are said, not silently dropped ----------------------------------------


def test_welch_test_says_how_many_values_it_left_out():
    r = welch_test([0.020, np.nan, 0.021, 0.019], [0.030, 0.031, np.inf, np.nan, 0.029],
                   labels=("foam", "nofoam"))
    assert (r.n_a, r.n_b) == (3, 3)
    assert r.warnings == [
        "group 'foam': 1 of 4 zeta values are NaN or infinite and were left out of the test",
        "group 'nofoam': 2 of 5 zeta values are NaN or infinite and were left out of the test"]
    assert r.summary()["warnings"] == r.warnings
    assert welch_test([0.020, 0.021, 0.019], [0.030, 0.031, 0.029]).warnings == []
