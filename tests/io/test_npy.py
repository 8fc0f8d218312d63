"""The .npy reader: rows/columns, the time base, and what it refuses (issue 17 item 7)."""

from __future__ import annotations

import numpy as np
import pytest

import sysid
from sysid.errors import DataError, FormatError
from sysid.io import detect_format, npy


def _hits(n=2560, fs=25600.0):
    t = np.arange(n) / fs
    rng = np.random.default_rng(0)
    return t, rng.standard_normal(n), rng.standard_normal(n)


def test_rows_with_a_time_row(tmp_path):
    t, f, y = _hits()
    p = tmp_path / "hit.npy"
    np.save(p, np.vstack([t + 0.5, f, y]))
    assert detect_format(p) == "npy"
    rec = sysid.read(p)
    assert rec.fs == pytest.approx(25600.0) and rec.t0 == pytest.approx(0.5)
    assert rec.names == ["ch_1", "ch_2"]
    np.testing.assert_array_equal(rec["ch_1"], f)
    np.testing.assert_array_equal(rec["ch_2"], y)
    assert rec.provenance.reader == "npy" and rec.id == "hit"


def test_columns_and_names_and_fs_without_time(tmp_path):
    _, f, y = _hits()
    p = tmp_path / "cols.npy"
    np.save(p, np.c_[f, y])                     # samples x channels
    with pytest.raises(DataError, match="cols.npy.*no time row"):
        sysid.read(p)
    rec = sysid.read(p, fs=1000.0, name="acc")
    assert rec.fs == 1000.0 and rec.names == ["acc_1", "acc_2"]
    np.testing.assert_array_equal(rec["acc_2"], y)
    t, _, _ = _hits()
    np.save(p, np.c_[t, f])
    with pytest.raises(DataError, match="cols.npy"):
        sysid.read(p, fs=1000.0)                # contradicts the time column's 25.6 kHz


@pytest.mark.parametrize("arr, match", [
    (np.array([{"a": 1}, None], dtype=object), "not plain real numbers"),
    (np.ones((2, 8), complex), "not plain real numbers"),
    (np.array(["a", "b"]), "not plain real numbers"),
    (np.ones((2, 2, 2)), "expected 1-D or 2-D"),
])
def test_refused_arrays(tmp_path, arr, match):
    p = tmp_path / "bad.npy"
    np.save(p, arr, allow_pickle=True)
    with pytest.raises((FormatError, DataError), match=f"bad.npy.*{match}"):
        npy.read(p, fs=1.0)


def test_truncated_and_oversized(tmp_path, monkeypatch):
    p = tmp_path / "cut.npy"
    np.save(p, np.ones((3, 1000)))
    raw = p.read_bytes()
    p.write_bytes(raw[:-100])
    with pytest.raises(FormatError, match="cut.npy: truncated"):
        sysid.read(p)
    p.write_bytes(raw)
    monkeypatch.setattr(npy, "MAX_ARRAY_BYTES", 1000)
    with pytest.raises(FormatError, match="over the 1000-byte limit"):
        sysid.read(p)


def test_nan_refused_naming_channel(tmp_path):
    t, f, y = _hits()
    y[7] = np.nan
    p = tmp_path / "nan.npy"
    np.save(p, np.vstack([t, f, y]))
    with pytest.raises(DataError, match="ch_2"):
        sysid.read(p)
    assert np.isnan(sysid.read(p, allow_nan=True)["ch_2"][7])


def test_pyfrf_hits_read_and_hammer(shared_data):
    """The pyFRF hit arrays: (3, 25600) rows time, force, response at 25.6 kHz; the
    hammer modes land on the README's H1 check (810, 900, 2640, 3669 Hz)."""
    from sysid.estimate.hammer import hammer_test

    path = shared_data / "pyfrf-impact" / "measurements_1.npy"
    rec = sysid.read(path)
    assert rec.fs == pytest.approx(25600.0) and rec.n_samples == 25600
    assert rec.names == ["ch_1", "ch_2"]
    assert 60 < rec["ch_1"].max() < 95            # force peak 68-89 (README)
    res = hammer_test(rec, "ch_1", "ch_2")
    f = np.array([m["freq_hz"] for m in res.summary()["modes"]])
    for ref in (810.0, 900.0, 2640.0, 3669.0):
        assert np.min(np.abs(f - ref)) / ref < 0.01
