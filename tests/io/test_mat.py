"""MATLAB reader: the real F-16 GVT file, MATLAB/Simulink layouts, v7.3, bad input."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
from scipy.io import savemat

import sysid
from sysid.errors import ChannelError, DataError, FormatError, ParameterError
from sysid.io import mat


def test_f16_real_file(shared_data):
    path = shared_data / "f16-gvt" / "F16Data_SineSw_Level1.mat"
    rec = sysid.read(path)
    assert rec.fs == 400.0
    assert rec.n_samples == 108477
    # variables in file order; the 3 x N Acceleration gives one channel per row
    assert rec.names == ["Voltage", "Force", "Acceleration_1", "Acceleration_2",
                         "Acceleration_3"]
    assert rec.provenance.reader == "mat"
    assert rec.provenance.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    assert rec.id == "F16Data_SineSw_Level1"
    from scipy.io import loadmat

    raw = loadmat(path)
    np.testing.assert_array_equal(rec["Acceleration_3"], raw["Acceleration"][2])
    np.testing.assert_array_equal(rec["Force"], raw["Force"][0])
    # the sweep excites 2..15 Hz with 4.8 N amplitude: force stays within a few newtons
    assert 2.0 < np.max(np.abs(rec["Force"])) < 20.0


def test_matlab_layout_uint16_rate_and_matrix(data_dir, truth):
    rec = mat.read(data_dir / "mat" / "gvt_like.mat")
    t = truth.time_vector()
    assert rec.fs == 200.0 and isinstance(rec.fs, float)
    assert rec.names == ["u", "y", "m_1", "m_2", "m_3"]
    np.testing.assert_array_equal(rec["u"], truth.signal_u(t))
    np.testing.assert_array_equal(rec["y"], truth.signal_y(t))
    for k in (1, 2, 3):
        np.testing.assert_allclose(rec[f"m_{k}"], k * t, rtol=0, atol=1e-15)


def test_time_vector_gives_rate_and_other_variables_are_skipped(data_dir, truth):
    rec = mat.read(data_dir / "mat" / "with_time.mat")
    assert rec.names == ["u", "y"]  # 't' is the time base; 'gain' and 'note' are not samples
    assert rec.fs == pytest.approx(200.0, rel=1e-12)
    assert rec.t0 == 0.0
    np.testing.assert_array_equal(rec["y"], truth.signal_y(truth.time_vector()))


def test_simulink_structure_with_time(data_dir, truth):
    rec = mat.read(data_dir / "mat" / "simulink.mat")
    t = truth.time_vector()
    assert rec.names == ["cmd", "acc_1", "acc_2"]
    assert [c.unit for c in rec.channels] == ["deg", "g", "g"]
    assert rec.fs == pytest.approx(200.0, rel=1e-12)
    np.testing.assert_array_equal(rec["cmd"], truth.signal_u(t))
    np.testing.assert_allclose(rec["acc_2"], 2 * t, atol=1e-15)


def test_v73_matlab_layout_is_transposed_back(data_dir, truth):
    rec = sysid.read(data_dir / "mat" / "v73_plain.mat")
    t = truth.time_vector()
    assert rec.provenance.reader == "mat"
    assert rec.fs == 200.0  # uint16 'fs' wins over the rounded rate of the time vector
    assert sorted(rec.names) == ["m_1", "m_2", "m_3", "u"]
    for k in (1, 2, 3):
        np.testing.assert_allclose(rec[f"m_{k}"], k * t, atol=1e-15)
    np.testing.assert_array_equal(rec["u"], truth.signal_u(t))


@pytest.mark.parametrize("version", ["5", "7.3"])
def test_write_read_round_trip_is_exact(tmp_path, version):
    rng = np.random.default_rng(7)
    rec = sysid.Record(rng.normal(size=(300, 3)), fs=512.0, t0=-0.125, id="run 7",
                       channels=[sysid.Channel("pos [deg]", "deg"), sysid.Channel("F", "N"),
                                 sysid.Channel("strain", "")])
    path = tmp_path / "out.mat"
    mat.write(rec, path, version=version)
    assert mat.mat_version(path) == version
    back = sysid.read(path)
    assert back.names == rec.names
    assert [c.unit for c in back.channels] == ["deg", "N", ""]
    assert back.fs == 512.0 and back.t0 == -0.125
    np.testing.assert_array_equal(back.data, rec.data)
    assert [p.name for p in tmp_path.iterdir()] == ["out.mat"]  # no temporary left


def test_write_refuses_unknown_version(tmp_path, sine_record):
    with pytest.raises(ParameterError, match="MAT version"):
        mat.write(sine_record, tmp_path / "x.mat", version="4")
    assert not (tmp_path / "x.mat").exists()


def test_sample_interval_variable(tmp_path, truth):
    t = truth.time_vector()
    savemat(tmp_path / "ts.mat", {"y": truth.signal_y(t), "Ts": 0.005})
    assert mat.read(tmp_path / "ts.mat").fs == 200.0


def test_fs_argument(data_dir):
    assert mat.read(data_dir / "mat" / "no_rate.mat", fs=200.0).fs == 200.0
    assert mat.read(data_dir / "mat" / "gvt_like.mat", fs=200.0).fs == 200.0
    with pytest.raises(DataError, match=r"gvt_like\.mat: --fs 1000 Hz contradicts the file's "
                                        r"time base \(200 Hz\)"):
        mat.read(data_dir / "mat" / "gvt_like.mat", fs=1000.0)


# -- bad input -----------------------------------------------------------------


def test_no_rate_says_pass_fs(data_dir):
    with pytest.raises(DataError, match=r"no_rate\.mat: no sample rate .* pass --fs"):
        mat.read(data_dir / "mat" / "no_rate.mat")


def test_nan_refused_unless_allowed(data_dir):
    with pytest.raises(DataError, match=r"nan\.mat: channel 'u', sample 18: sample is nan"):
        mat.read(data_dir / "mat" / "nan.mat")
    rec = mat.read(data_dir / "mat" / "nan.mat", allow_nan=True)
    assert np.isnan(rec["u"][17]) and np.isfinite(np.delete(rec["u"], 17)).all()


def test_time_going_backwards(data_dir):
    with pytest.raises(DataError, match=r"time_backwards\.mat: sample 51: time goes backwards"):
        mat.read(data_dir / "mat" / "time_backwards.mat")


def test_vector_of_other_length_names_the_variable(data_dir):
    with pytest.raises(DataError, match=r"variable 'y' has 150 samples but the time base 't' "
                                        r"has 200"):
        mat.read(data_dir / "mat" / "length_mismatch.mat")


def test_duplicate_channel_name(data_dir):
    with pytest.raises(ChannelError, match=r"duplicate channel name 'a_1' \(from 'a' and 'a_1'\)"):
        mat.read(data_dir / "mat" / "duplicate.mat")


def test_rate_variable_contradicting_time_vector(data_dir):
    with pytest.raises(DataError, match=r"variable 'fs' = 1000 Hz contradicts the time base 't'"):
        mat.read(data_dir / "mat" / "rate_contradicts_time.mat")


def test_truncated_and_garbage(data_dir, tmp_path):
    with pytest.raises(FormatError, match=r"truncated\.mat: corrupt or truncated MAT v5 file"):
        mat.read(data_dir / "mat" / "truncated.mat")
    with pytest.raises(FormatError, match=r"garbage\.mat: not a MAT file"):
        mat.read(data_dir / "mat" / "garbage.mat")
    with pytest.raises(FormatError, match=r"garbage\.mat: not a valid MAT file"):
        sysid.read(data_dir / "mat" / "garbage.mat")
    v73 = (data_dir / "mat" / "v73_plain.mat").read_bytes()
    (tmp_path / "cut.mat").write_bytes(v73[:4000])
    with pytest.raises(FormatError, match=r"cut\.mat: corrupt or truncated MAT v7\.3 file"):
        mat.read(tmp_path / "cut.mat")
    (tmp_path / "empty.mat").write_bytes(b"")
    with pytest.raises(FormatError, match=r"empty\.mat: file is empty"):
        mat.read(tmp_path / "empty.mat")


def test_complex_and_3d_variables_are_refused(tmp_path):
    savemat(tmp_path / "c.mat", {"H": np.ones(10) * (1 + 1j), "fs": 10.0})
    with pytest.raises(DataError, match=r"variable 'H' is complex"):
        mat.read(tmp_path / "c.mat")
    savemat(tmp_path / "cube.mat", {"X": np.ones((4, 5, 6)), "fs": 10.0})
    with pytest.raises(DataError, match=r"variable 'X' is a 3-D array"):
        mat.read(tmp_path / "cube.mat")


def test_only_text_variables(tmp_path):
    savemat(tmp_path / "txt.mat", {"note": "hello", "fs": 10.0})
    with pytest.raises(FormatError, match=r"no numeric signal variables found"):
        mat.read(tmp_path / "txt.mat")


def test_is_format_never_raises(tmp_path, data_dir):
    assert mat.is_format(data_dir / "mat" / "gvt_like.mat")
    assert mat.is_format(data_dir / "mat" / "v73_plain.mat")
    assert not mat.is_format(data_dir / "mat" / "garbage.mat")
    assert not mat.is_format(tmp_path)                 # a directory
    assert not mat.is_format(tmp_path / "missing.mat")


def test_damaged_tags_are_refused_before_scipy_sees_them(data_dir, tmp_path):
    """Damaged tags that crash scipy's reader (segfault) must become FormatErrors.

    Run in a child process so a regression shows as a failed test, not a
    crashed test run.
    """
    import subprocess
    import sys

    script = f"""
import sys
from pathlib import Path
import sysid
from sysid.errors import FormatError
raw = Path({str(data_dir / "mat" / "simulink.mat")!r}).read_bytes()
empty_name = bytes([1, 0, 0, 0, 0, 0, 0, 0])      # miINT8, 0 bytes: a struct field's name
spots = [i for i in range(128, len(raw), 8) if raw[i:i + 8] == empty_name]
assert len(spots) >= 4, spots
for i in spots:
    bad = bytearray(raw)
    bad[i + 4] = 2                                    # the name now swallows the data tag
    p = Path({str(tmp_path)!r}) / "bad.mat"
    p.write_bytes(bytes(bad))
    try:
        sysid.read(p)
    except FormatError as e:
        assert "corrupt or truncated MAT v5 file" in str(e), e
    else:
        sys.exit(f"no error for a damaged name at byte {{i}}")
print("ok", len(spots))
"""
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])
    assert r.stdout.startswith("ok")


def test_damaged_compressed_variable(tmp_path, truth):
    t = truth.time_vector()
    savemat(tmp_path / "z.mat", {"u": truth.signal_u(t), "fs": 200.0}, do_compression=True)
    raw = bytearray((tmp_path / "z.mat").read_bytes())
    assert mat.read(tmp_path / "z.mat").fs == 200.0
    raw[140:148] = b"\x00" * 8                         # inside the first zlib stream
    (tmp_path / "z.mat").write_bytes(bytes(raw))
    with pytest.raises(FormatError, match=r"z\.mat: corrupt or truncated MAT v5 file: "
                                          r"compressed variable does not decompress"):
        mat.read(tmp_path / "z.mat")


# -- v7.3: nothing from outside the file (issue 11) -------------------------------------------


def _v73_with(path, make) -> None:
    import h5py

    with h5py.File(path, "w", userblock_size=512) as f:
        d = f.create_dataset("fs", data=np.array([[100.0]]))
        d.attrs["MATLAB_class"] = np.bytes_("double")
        make(f)


@pytest.fixture
def other_h5(tmp_path):
    import h5py

    with h5py.File(tmp_path / "other.h5", "w") as f:
        f["u"] = np.arange(10.0)[None, :]
    return tmp_path / "other.h5"


def test_v73_external_link_is_refused(tmp_path, other_h5):
    import h5py

    def make(f):
        f["u"] = h5py.ExternalLink(str(other_h5), "/u")

    _v73_with(tmp_path / "link.mat", make)
    with pytest.raises(FormatError, match=r"link\.mat: variable 'u' is an HDF5 external link to "
                                          r".*other\.h5:/u; data outside the MAT file is refused"):
        sysid.read(tmp_path / "link.mat")


def test_v73_external_link_inside_a_struct_is_refused(tmp_path, other_h5):
    import h5py

    def make(f):
        g = f.create_group("S")
        g.attrs["MATLAB_class"] = np.bytes_("struct")
        g["v"] = h5py.ExternalLink(str(other_h5), "/u")

    _v73_with(tmp_path / "link.mat", make)
    with pytest.raises(FormatError, match=r"link\.mat: variable 'S\.v' is an HDF5 external link"):
        sysid.read(tmp_path / "link.mat")


def test_v73_virtual_and_external_storage_datasets_are_refused(tmp_path, other_h5):
    import h5py

    def virtual(f):
        layout = h5py.VirtualLayout(shape=(1, 10), dtype="f8")
        layout[:] = h5py.VirtualSource(str(other_h5), "u", shape=(1, 10))
        f.create_virtual_dataset("u", layout)

    def external(f):
        (tmp_path / "raw.bin").write_bytes(np.arange(10.0).tobytes())
        f.create_dataset("u", shape=(10, 1), dtype="<f8",
                         external=[(str(tmp_path / "raw.bin"), 0, 80)])

    _v73_with(tmp_path / "vds.mat", virtual)
    with pytest.raises(FormatError, match=r"vds\.mat: variable 'u' is a virtual dataset"):
        sysid.read(tmp_path / "vds.mat")
    _v73_with(tmp_path / "ext.mat", external)
    with pytest.raises(FormatError, match=r"ext\.mat: variable 'u' is stored in external raw files"):
        sysid.read(tmp_path / "ext.mat")


# -- v7.3: libhdf5 must not hang or crash the reader (issue 11) ------------------------------


@pytest.mark.parametrize("name", ["damaged_attribute_hang.mat", "damaged_attribute_crash.mat"])
def test_v73_damage_that_hangs_or_crashes_libhdf5_is_a_format_error(data_dir, monkeypatch, name):
    # the child's time limit makes a hang an error; how long that takes is not a test
    monkeypatch.setattr(mat, "V73_TIMEOUT_S", 2.0)
    with pytest.raises(FormatError, match=rf"{name.replace('.', '[.]')}: corrupt "):
        sysid.read(data_dir / "mat" / name)


# -- v5: a compressed variable is sized before it is inflated (issue 11) -----------------------


def test_compressed_variable_beyond_the_memory_budget_is_refused_before_inflating(
        tmp_path, monkeypatch):
    import zlib

    n = 5_000_000                                        # 40 MB of zeros, ~40 kB compressed
    savemat(tmp_path / "bomb.mat", {"u": np.zeros((n, 1)), "fs": 100.0}, do_compression=True)
    assert (tmp_path / "bomb.mat").stat().st_size < 200_000
    monkeypatch.setattr(mat, "_memory_budget", lambda: 4 * (16 << 20))   # 16 MiB for variables
    inflated = []
    real = zlib.decompressobj

    class Spy:
        def __init__(self):
            self.d = real()

        def decompress(self, data, max_length=0):
            out = self.d.decompress(data, max_length)
            inflated.append(len(out))
            return out

        def __getattr__(self, name):
            return getattr(self.d, name)

    monkeypatch.setattr(zlib, "decompressobj", Spy)
    with pytest.raises(FormatError, match=r"bomb\.mat: corrupt or truncated MAT v5 file: "
                                          r"compressed variable declares 40000\d+ bytes, beyond "
                                          r"the 16777216 this reader can hold"):
        sysid.read(tmp_path / "bomb.mat")
    assert sum(inflated) < 1 << 20                       # refused from its tag, not inflated


def test_compressed_tag_declaring_more_than_deflate_can_hold(tmp_path):
    import struct
    import zlib

    savemat(tmp_path / "ok.mat", {"u": np.arange(10.0), "fs": 100.0}, do_compression=True)
    raw = (tmp_path / "ok.mat").read_bytes()
    n = struct.unpack("<I", raw[132:136])[0]             # the first compressed element
    inner = bytearray(zlib.decompress(raw[136:136 + n]))
    inner[4:8] = struct.pack("<I", 3 << 30)              # its matrix claims 3 GiB
    blob = zlib.compress(bytes(inner))
    (tmp_path / "lie.mat").write_bytes(raw[:128] + struct.pack("<II", 15, len(blob)) + blob
                                       + raw[136 + n:])
    with pytest.raises(FormatError, match=r"lie\.mat: .*compressed variable declares 3221225480 "
                                          r"bytes, more than its \d+ compressed bytes can hold"):
        sysid.read(tmp_path / "lie.mat")


def test_v73_damaged_refs_group_name_is_refused(tmp_path):
    rec = sysid.Record(np.c_[np.arange(5.0), np.ones(5)], fs=10.0,
                       channels=[sysid.Channel("a"), sysid.Channel("b")], id="run")
    mat.write(rec, tmp_path / "ok.mat", version="7.3")
    raw = (tmp_path / "ok.mat").read_bytes()
    assert sysid.read(tmp_path / "ok.mat").names == ["a", "b"]
    (tmp_path / "bad.mat").write_bytes(raw.replace(b"#refs#", b"3refs#"))   # one bit
    with pytest.raises(FormatError, match=r"bad\.mat: corrupt MAT v7\.3 file: variable name "
                                          r"'3refs#' is not a MATLAB name"):
        sysid.read(tmp_path / "bad.mat")
