"""UFF 58/58b reader: time records, measured FRFs, header precision, bad input."""

from __future__ import annotations

import numpy as np
import pytest

import sysid
from sysid.errors import ChannelError, DataError, FormatError, ParameterError
from sysid.io import uff


@pytest.mark.parametrize("name, rtol", [("time_ascii.uff", 1e-11), ("time_binary.uff", 0.0)])
def test_time_records(data_dir, truth, name, rtol):
    rec = sysid.read(data_dir / "uff" / name)
    t = truth.time_vector()
    assert rec.provenance.reader == "uff"
    assert rec.names == ["force", "acc"]
    assert [c.unit for c in rec.channels] == ["N", "m/s^2"]
    assert rec.fs == 200.0 and rec.t0 == 0.0 and rec.n_samples == truth.N
    # ASCII data are E20.12 (12 significant digits); binary is float64-exact
    np.testing.assert_allclose(rec["force"], truth.signal_u(t), rtol=0, atol=rtol)
    np.testing.assert_allclose(rec["acc"], truth.signal_y(t), rtol=0, atol=rtol)


def test_colliding_id_lines_fall_back_to_entity_node_direction(data_dir):
    rec = uff.read(data_dir / "uff" / "same_id.uff")
    assert rec.names == ["PT:1+Z", "PT:2+Z"]


@pytest.mark.parametrize("increment, rate", [
    (3.33333e-01, 3.0),          # 3 Hz printed with six digits
    (1.95312e-05, 51200.0),      # 51.2 kHz: 1.953125e-05 rounded by E13.5
    (3.90625e-05, 25600.0),
    (2.5e-03, 400.0),
])
def test_rate_from_e13_increment(increment, rate):
    assert uff.rate_from_increment(increment, uff.E13_RTOL) == rate


def test_rate_from_increment_keeps_rates_the_digits_resolve():
    # 1234.57 Hz is the closest six-digit rate to an increment of 8.10000e-04 s
    fs = uff.rate_from_increment(8.1e-04, uff.E13_RTOL)
    assert abs(1 / fs - 8.1e-04) <= uff.E13_RTOL * 8.1e-04
    assert fs == pytest.approx(1234.5679, rel=5e-6)


@pytest.mark.parametrize("binary, atol", [(False, 1e-11), (True, 0.0)])
def test_write_read_round_trip(tmp_path, binary, atol):
    rng = np.random.default_rng(3)
    rec = sysid.Record(rng.uniform(-1, 1, size=(257, 3)), fs=51200.0, t0=0.5, id="hit3",
                       channels=[sysid.Channel("hammer", "N", "force"),
                                 sysid.Channel("tip acc", "m/s^2"), sysid.Channel("x", "")])
    path = tmp_path / "hit3.uff"
    uff.write(rec, path, binary=binary)
    back = sysid.read(path)
    assert back.names == rec.names
    assert [c.unit for c in back.channels] == ["N", "m/s^2", ""]
    assert back.channel("hammer").role == "force"
    assert back.fs == 51200.0 and back.t0 == 0.5
    np.testing.assert_allclose(back.data, rec.data, rtol=0, atol=atol)


def test_write_refuses_what_uff_cannot_hold(tmp_path):
    rec = sysid.Record(np.zeros((10, 1)), fs=1234.5678, channels=["a"])
    with pytest.raises(ParameterError, match=r"sample rate 1234\.5678 Hz cannot be stored"):
        uff.write(rec, tmp_path / "a.uff")
    data = np.zeros((10, 1))
    data[3] = np.nan
    with pytest.raises(DataError, match=r"channel 'a' has 1 non-finite samples"):
        uff.write(sysid.Record(data, fs=100.0, channels=["a"]), tmp_path / "a.uff")
    assert list(tmp_path.iterdir()) == []


# -- FRFs --------------------------------------------------------------------------


def test_read_frf_ascii_with_coherence(data_dir, truth):
    frf = uff.read_frf(data_dir / "uff" / "frf_ascii.uff")
    f = np.arange(truth.FRF_N) * truth.FRF_DF
    assert frf.estimator == "measured"
    assert frf.inputs == ["1+Z"] and frf.outputs == ["2+Z"]
    assert frf.input_units == ["N"] and frf.output_units == ["m"]
    np.testing.assert_allclose(frf.freq, f, rtol=0, atol=1e-9)
    h = frf.pair("2+Z")
    np.testing.assert_allclose(h, truth.sdof_receptance(f), rtol=1e-10)
    np.testing.assert_allclose(frf.coherence_of("2+Z"), truth.sdof_coherence(f), rtol=1e-10)
    # the peak of the receptance sits at the damped SDOF frequency, within one line
    fn = np.sqrt(truth.SDOF_K / truth.SDOF_M) / (2 * np.pi)
    assert abs(frf.freq[np.argmax(np.abs(h))] - fn) <= truth.FRF_DF
    assert frf.provenance.reader == "uff" and len(frf.provenance.sha256) == 64


def test_read_frf_binary_two_outputs(data_dir, truth):
    frf = uff.read_frf(data_dir / "uff" / "frf_binary.uff")
    f = np.arange(truth.FRF_N) * truth.FRF_DF
    assert frf.inputs == ["hammer"] and frf.outputs == ["tip", "root"]
    assert frf.coherence is None
    np.testing.assert_array_equal(frf.pair("tip"), truth.sdof_receptance(f))
    np.testing.assert_array_equal(frf.pair("root"), 2 * truth.sdof_receptance(f))


@pytest.mark.parametrize("binary", [False, True])
@pytest.mark.parametrize("grid", ["even", "log"])
def test_write_frf_round_trip(tmp_path, truth, binary, grid):
    f = np.arange(1, 101) * 0.25 if grid == "even" else np.geomspace(1.0, 100.0, 90)
    h = np.stack([truth.sdof_receptance(f), -3 * truth.sdof_receptance(f)])[:, None, :]
    coh = np.stack([truth.sdof_coherence(f), 0.5 * truth.sdof_coherence(f)])[:, None, :]
    frf = sysid.FRF(freq=f, data=h, inputs=["F"], outputs=["a1", "a2"], coherence=coh,
                    input_units=["N"], output_units=["g", "g"])
    path = tmp_path / "frf.uff"
    uff.write_frf(frf, path, binary=binary)
    back = uff.read_frf(path)
    assert back.inputs == ["F"] and back.outputs == ["a1", "a2"]
    assert back.output_units == ["g", "g"] and back.input_units == ["N"]
    rtol = 0.0 if binary else 1e-10
    # explicit frequencies are E13.5 in ASCII; exact as doubles in binary
    ftol = 0.0 if binary or grid == "even" else 5e-6
    np.testing.assert_allclose(back.freq, f, rtol=ftol)
    np.testing.assert_allclose(back.data, h, rtol=rtol)
    np.testing.assert_allclose(back.coherence, coh, rtol=rtol)


def test_read_of_frf_only_file_points_to_read_frf(data_dir):
    with pytest.raises(FormatError, match=r"frf_ascii\.uff: holds FRF records .*uff\.read_frf"):
        sysid.read(data_dir / "uff" / "frf_ascii.uff")
    with pytest.raises(FormatError, match=r"time_ascii\.uff: no FRF records.*sysid\.read"):
        uff.read_frf(data_dir / "uff" / "time_ascii.uff")


# -- bad input -----------------------------------------------------------------


def test_records_with_different_abscissa(data_dir):
    with pytest.raises(DataError, match=r"record 2 has 100 samples at 100 Hz .* share the abscissa"):
        uff.read(data_dir / "uff" / "mixed_abscissa.uff")


def test_nan_refused_unless_allowed(data_dir):
    with pytest.raises(DataError, match=r"nan\.uff: channel 'force', sample 34: sample is nan"):
        uff.read(data_dir / "uff" / "nan.uff")
    assert np.isnan(uff.read(data_dir / "uff" / "nan.uff", allow_nan=True)["force"][33])


def test_time_going_backwards(data_dir):
    with pytest.raises(DataError, match=r"record 1: sample 12: time goes backwards"):
        uff.read(data_dir / "uff" / "time_backwards.uff")


def test_duplicate_channel(data_dir):
    with pytest.raises(ChannelError, match=r"duplicate channel name 'A:1\+X' \(record 1 and record 2"):
        uff.read(data_dir / "uff" / "duplicate.uff")


@pytest.mark.parametrize("name", ["truncated_ascii.uff", "truncated_binary.uff"])
def test_truncated(data_dir, name):
    with pytest.raises(FormatError, match=rf"{name}: truncated UFF file: the block starting at "
                                          r"byte \d+ has no closing"):
        uff.read(data_dir / "uff" / name)


def test_binary_data_shorter_than_declared(data_dir, tmp_path):
    raw = (data_dir / "uff" / "time_binary.uff").read_bytes()
    # drop 16 bytes of the first record's data but keep its closing delimiter
    end = raw.index(b"    -1", 100)
    (tmp_path / "short.uff").write_bytes(raw[:end - 16] + raw[end:])
    with pytest.raises(FormatError, match=r"short\.uff: record 1 \('force'\) at byte 0: declares 200 "
                                          r"values but holds 198"):
        uff.read(tmp_path / "short.uff")


def test_corrupt_header_is_a_format_error(data_dir, tmp_path):
    lines = (data_dir / "uff" / "time_ascii.uff").read_text().splitlines(keepends=True)
    lines[8] = "   garbage" + lines[8][10:]   # record 7 (data form) of the first block
    (tmp_path / "bad.uff").write_text("".join(lines))
    with pytest.raises(FormatError, match=r"bad\.uff: corrupt UFF file"):
        uff.read(tmp_path / "bad.uff")


def test_garbage_empty_and_fs(data_dir, tmp_path):
    with pytest.raises(FormatError, match=r"garbage\.uff: not a UFF file"):
        uff.read(data_dir / "uff" / "garbage.uff")
    (tmp_path / "e.uff").write_bytes(b"")
    with pytest.raises(FormatError, match=r"e\.uff: file is empty"):
        uff.read(tmp_path / "e.uff")
    with pytest.raises(DataError, match=r"--fs 100 Hz contradicts the file's time base \(200 Hz\)"):
        uff.read(data_dir / "uff" / "time_ascii.uff", fs=100.0)
    assert uff.read(data_dir / "uff" / "time_ascii.uff", fs=200.0).fs == 200.0


def test_is_format(data_dir, tmp_path):
    assert uff.is_format(data_dir / "uff" / "time_ascii.uff")
    assert uff.is_format(data_dir / "uff" / "time_binary.uff")
    assert not uff.is_format(data_dir / "uff" / "garbage.uff")
    assert not uff.is_format(data_dir / "mat" / "gvt_like.mat")
    assert not uff.is_format(tmp_path)


# -- a record that cannot be read is an error, never a missing channel (issue 11) --------


def _damage_second_record(data_dir, tmp_path, line: int, text: str):
    raw = (data_dir / "uff" / "time_ascii.uff").read_bytes()
    start = raw.index(b"    -1\n    58", 10)   # the second record's opening delimiter
    lines = raw[start:].split(b"\n")
    lines[line] = text.encode() + lines[line][len(text):]
    (tmp_path / "bad.uff").write_bytes(raw[:start] + b"\n".join(lines))
    return tmp_path / "bad.uff", start


def test_damaged_dataset_line_names_the_record(data_dir, tmp_path):
    path, start = _damage_second_record(data_dir, tmp_path, 1, "    5X")
    with pytest.raises(FormatError, match=rf"bad\.uff: record 2 at byte {start}: unreadable "
                                          r"dataset number line '    5X'"):
        sysid.read(path)


def test_unknown_function_type_names_the_record(data_dir, tmp_path):
    path, start = _damage_second_record(data_dir, tmp_path, 7, "   77")
    with pytest.raises(FormatError, match=rf"bad\.uff: record 2 \('acc'\) at byte {start}: "
                                          r"function type 77 is not one of 0\.\.28"):
        sysid.read(path)


def test_damaged_dataset_number_on_a_58_record_is_refused(data_dir, tmp_path):
    path, start = _damage_second_record(data_dir, tmp_path, 1, "    59")
    with pytest.raises(FormatError, match=rf"bad\.uff: record 2 at byte {start}: dataset number "
                                          r"59 on a block laid out as dataset 58"):
        sysid.read(path)


def test_other_datasets_beside_58_are_skipped(data_dir, tmp_path):
    units = b"    -1\n   164\n         1  SI - mks (Newton)     2\n" \
            b"    1.00000000000000000E+00    1.00000000000000000E+00    1.00000000000000000E+00\n" \
            b"    2.73150000000000000E+02\n    -1\n"
    raw = (data_dir / "uff" / "time_ascii.uff").read_bytes()
    (tmp_path / "with_units.uff").write_bytes(units + raw)
    assert sysid.read(tmp_path / "with_units.uff").names == ["force", "acc"]


def test_function_type_that_contradicts_the_abscissa_is_refused(data_dir, tmp_path):
    # one bit: a time response (type 1) becomes a transmissibility (type 5) on a time axis
    path, start = _damage_second_record(data_dir, tmp_path, 7, "    5")
    with pytest.raises(FormatError, match=rf"bad\.uff: record 2 \('acc'\) at byte {start}: "
                                          r"function type 5 does not go with its time abscissa"):
        sysid.read(path)


def test_skip_bad_records_warns_with_each_record_left_out(data_dir, tmp_path):
    path, start = _damage_second_record(data_dir, tmp_path, 7, "   77")
    with pytest.warns(UserWarning, match=rf"bad\.uff: skipped 1 unreadable record\(s\) "
                                         rf"\(skip_bad_records=True\): record 2 \('acc'\) at byte "
                                         rf"{start}: function type 77"):
        rec = uff.read(path, skip_bad_records=True)
    assert rec.names == ["force"]
    with pytest.raises(FormatError, match=r"record 2 \('acc'\)"):
        uff.read(path)
