"""CSV reader: header units, time column, streaming, and every bad input refused."""

from __future__ import annotations

import numpy as np
import pytest

import sysid
from sysid.errors import ChannelError, DataError, FormatError
from sysid.io import csv as csv_io


def _write(path, text):
    path.write_text(text)
    return path


def test_units_and_time_column_variants(tmp_path):
    p = _write(tmp_path / "log.csv", "# logger v1.2\n# started 12:00\nTime (s),cmd [deg],pos (deg),strain\n"
               + "".join(f"{k * 0.002:.3f},{k},{-k},{2 * k}\n" for k in range(50)))
    rec = sysid.read(p)
    assert rec.fs == pytest.approx(500.0, rel=1e-12)
    assert rec.names == ["cmd", "pos", "strain"]
    assert [c.unit for c in rec.channels] == ["deg", "deg", ""]
    np.testing.assert_array_equal(rec["pos"], -np.arange(50))
    assert rec.provenance.reader == "csv" and len(rec.provenance.sha256) == 64


@pytest.mark.parametrize("header,scale", [("t", 1.0), ("time_s", 1.0), ("time", 1.0),
                                          ("time_ms", 1e-3), ("Time [ms]", 1e-3)])
def test_time_column_names(tmp_path, header, scale):
    dt = 0.01 / scale
    p = _write(tmp_path / "x.csv", f"{header},y\n" + "".join(f"{5 + k * dt},{k}\n" for k in range(20)))
    rec = sysid.read(p)
    assert rec.fs == pytest.approx(100.0, rel=1e-9)
    assert rec.t0 == pytest.approx(5 * scale)
    assert rec.names == ["y"]


def test_tsv_and_semicolon(tmp_path):
    for name, d in (("a.tsv", "\t"), ("b.csv", ";")):
        p = _write(tmp_path / name, d.join(["t", "u", "y"]) + "\n"
                   + "".join(d.join([str(k / 10), str(k), str(k * k)]) + "\n" for k in range(10)))
        rec = sysid.read(p)
        assert rec.names == ["u", "y"] and rec.fs == pytest.approx(10.0)


def test_fs_without_time_column(tmp_path):
    p = _write(tmp_path / "x.csv", "u,y\n" + "1,2\n" * 30)
    with pytest.raises(DataError, match="no time column.*--fs"):
        sysid.read(p)
    rec = sysid.read(p, fs=250)
    assert rec.fs == 250 and rec.n_samples == 30


def test_streaming_in_small_blocks_matches_whole(tmp_path):
    rng = np.random.default_rng(0)
    x = rng.standard_normal((5000, 3))
    rec = sysid.Record(x, 1000.0, ["a", "b", "c"])
    p = tmp_path / "big.csv"
    csv_io.write(rec, p)
    whole = csv_io.read(p)
    s = csv_io.scan(p, block_size=4096)
    parts = [b.column(0).to_numpy() for b in s]
    assert len(parts) > 10
    np.testing.assert_array_equal(np.concatenate(parts), x[:, 0])
    np.testing.assert_array_equal(whole.data, x)  # float64 written with full precision
    assert s.fs == pytest.approx(1000.0) and s.sha256 == sysid.io.file_sha256(p)


def test_jitter_within_tolerance_is_accepted(tmp_path):
    rng = np.random.default_rng(1)
    t = np.arange(200) * 0.01 + rng.uniform(-0.001, 0.001, 200)
    p = _write(tmp_path / "j.csv", "t,y\n" + "".join(f"{v:.6f},1\n" for v in t))
    assert sysid.read(p).fs == pytest.approx(100.0, rel=1e-3)


BAD = {
    "empty": ("", FormatError, "empty"),
    "header_only": ("t,a,b\n", DataError, "header only"),
    "truncated_last_row": ("t,a,b\n0,1,2\n0.1,3,4\n0.2,5\n", FormatError,
                           r"row 3 \(line 4\): expected 3 fields, found 2"),
    "non_numeric": ("t,a,b\n0,1,2\n0.1,3,oops\n", DataError, r"channel 'b', row 2.*'oops'"),
    "nan": ("t,a,b\n0,1,2\n0.1,nan,4\n0.2,1,1\n", DataError, r"channel 'a', row 2.*--allow-nan"),
    "empty_cell": ("t,a,b\n0,1,2\n0.1,,4\n0.2,1,1\n", DataError, r"channel 'a', row 2.*empty cell"),
    "time_backwards": ("t,a\n0,1\n0.2,1\n0.1,1\n", DataError, r"row 3.*time goes backwards"),
    "time_repeats": ("t,a\n0,1\n0.1,1\n0.1,1\n", DataError, r"row 3.*time repeats"),
    "duplicate_names": ("t,a [V],a [V]\n0,1,2\n", ChannelError, "duplicate channel name 'a'"),
    "numbers_no_header": ("0,1,2\n1,2,3\n", FormatError, "expected a header row"),
    "nonuniform": ("t,a\n0,1\n0.1,1\n0.2,1\n0.9,1\n1.0,1\n", DataError, "not uniformly sampled"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_refused_with_location(tmp_path, case):
    text, exc, match = BAD[case]
    p = _write(tmp_path / f"{case}.csv", text)
    with pytest.raises(exc, match=match) as info:
        sysid.read(p)
    assert str(p) in str(info.value)


def test_allow_nan(tmp_path):
    p = _write(tmp_path / "n.csv", "t,a\n0,1\n0.1,\n0.2,nan\n")
    rec = sysid.read(p, allow_nan=True)
    assert np.isnan(rec["a"][1:]).all()


def test_fs_contradicting_time_base(tmp_path):
    p = _write(tmp_path / "x.csv", "t,a\n" + "".join(f"{k / 100},1\n" for k in range(10)))
    with pytest.raises(DataError, match=r"--fs 50 Hz contradicts the file's time base \(100 Hz\)"):
        sysid.read(p, fs=50)
    assert sysid.read(p, fs=100).fs == pytest.approx(100)


def test_binary_garbage_named_csv(tmp_path):
    p = tmp_path / "g.csv"
    p.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(FormatError, match="g.csv"):
        sysid.read(p)


# -- row and line numbers when the data has blank lines (pyarrow skips them) -------

BLANK_LINES = {
    # text, expected message; data row 3 is on line 5 because of the blank line 3
    "non_numeric": ("t,a\n0,1\n\n0.1,1\n0.2,x\n", r"channel 'a', row 3 \(line 5\): non-numeric"),
    "backwards": ("t,a\n0,1\n\n0.1,1\n0.05,1\n", r"row 3 \(line 5\): time goes backwards"),
    "empty_cell": ("t,a\n0,1\n\n0.1,1\n0.2,\n", r"channel 'a', row 3 \(line 5\): empty cell"),
    "truncated": ("t,a,b\n0,1,2\n\n\n0.1,1,2\n0.2,1\n",
                  r"row 3 \(line 6\): expected 3 fields, found 2"),
    "crlf_preamble": ("# log\r\n\r\nt,a\r\n0,1\r\n\r\n0.1,1\r\n0.2,oops\r\n",
                      r"channel 'a', row 3 \(line 7\): non-numeric value 'oops'"),
}


@pytest.mark.parametrize("case", sorted(BLANK_LINES))
def test_messages_count_rows_and_lines_across_blank_lines(tmp_path, case):
    text, match = BLANK_LINES[case]
    p = tmp_path / f"{case}.csv"
    p.write_bytes(text.encode())
    with pytest.raises(sysid.SysidError, match=match):
        sysid.read(p)


def test_blank_lines_do_not_change_the_samples(tmp_path):
    p = _write(tmp_path / "b.csv", "t,a\n0,1\n\n0.01,2\n\n\n0.02,3\n")
    rec = sysid.read(p)
    assert rec.fs == pytest.approx(100.0, rel=1e-12)
    np.testing.assert_array_equal(rec["a"], [1.0, 2.0, 3.0])


@pytest.mark.parametrize("marker", ["nan", "NaN", "NA", "null", ""])
def test_nan_markers_are_refused_with_an_accurate_message(tmp_path, marker):
    p = _write(tmp_path / "m.csv", f"t,a\n0,1\n0.1,{marker}\n0.2,1\n")
    with pytest.raises(DataError, match=r"channel 'a', row 2 \(line 3\): empty cell or "
                       r"NaN/NA marker; pass --allow-nan"):
        sysid.read(p)
    assert np.isnan(sysid.read(p, allow_nan=True)["a"][1])


# -- a delimiter at the end of every line (loggers printing "value," per field) --------


def test_trailing_delimiter_on_every_line_is_an_unnamed_empty_column(tmp_path):
    p = _write(tmp_path / "ard.csv", "time,cmd [deg],pos [deg],\n"
               + "".join(f"{k / 100},{k},{-2 * k},\n" for k in range(20)))
    rec = sysid.read(p)
    assert rec.names == ["cmd", "pos"] and rec.unit("pos") == "deg"
    assert rec.fs == pytest.approx(100.0, rel=1e-12)
    np.testing.assert_array_equal(rec["pos"], -2.0 * np.arange(20))
    tsv = tmp_path / "ard.tsv"
    tsv.write_text("t\tx\t\n0\t1\t\n0.5\t2\t\n1.0\t3\t\n")
    assert sysid.read(tsv).fs == pytest.approx(2.0) and sysid.read(tsv).names == ["x"]


@pytest.mark.parametrize("text,exc,match", [
    ("t,a,\n0,1,\n0.1,1,7\n0.2,1,\n", FormatError, r"row 2 \(line 3\): value 7.0 in column 3, "
                                                    "which has no header"),
    ("t,a,\n0,1,\n0.1,1,x\n0.2,1,\n", FormatError, r"row 2 \(line 3\): value 'x' in column 3"),
    ("t,a,\n0,1,\n0.1,1\n0.2,1,\n", FormatError, r"row 2 \(line 3\): expected 3 fields, found 2"),
    ("t,,a\n0,1,2\n", FormatError, r"line 1: column 2 has an empty header"),
])
def test_unnamed_columns_that_hold_data_are_refused(tmp_path, text, exc, match):
    p = _write(tmp_path / "u.csv", text)
    with pytest.raises(exc, match=match):
        sysid.read(p)


# -- headers longer than the format probe (issue 11) ---------------------------------------


def test_preamble_longer_than_the_probe(tmp_path):
    pre = "".join(f"# logger line {i:05d} " + "x" * 60 + "\n" for i in range(1200))  # ~96 KiB
    (tmp_path / "long.csv").write_text(pre + "time,u [V]\n0,1\n0.1,2\n0.2,3\n")
    rec = csv_io.read(tmp_path / "long.csv")
    assert rec.names == ["u"] and rec.fs == 10.0 and rec.n_samples == 3


def test_header_row_longer_than_the_probe(tmp_path):
    n = 6000   # ~84 KiB of header
    cols = ",".join(f"channel_{i:05d}" for i in range(n))
    rows = "".join(f"{t}," + ",".join([str(t)] * n) + "\n" for t in (0.0, 0.5, 1.0))
    (tmp_path / "wide.csv").write_text("time," + cols + "\n" + rows)
    rec = csv_io.read(tmp_path / "wide.csv")
    assert rec.n_channels == n and rec.names[-1] == f"channel_{n - 1:05d}" and rec.fs == 2.0


def test_preamble_longer_than_the_limit_says_so(tmp_path):
    from sysid.io.csv import MAX_HEADER_BYTES

    line = "# " + "x" * 98 + "\n"
    (tmp_path / "huge.csv").write_text(line * (MAX_HEADER_BYTES // 100 + 10) + "time,u\n0,1\n1,2\n")
    with pytest.raises(FormatError, match=rf"huge\.csv: no complete header row in the first "
                                          rf"{MAX_HEADER_BYTES} bytes"):
        sysid.read(tmp_path / "huge.csv")
