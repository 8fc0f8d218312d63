"""LabVIEW measurement files: LabVIEW's own layouts, the real cantilever spectrum, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

import sysid
from sysid.errors import DataError, FormatError
from sysid.io import SpectrumFileError, describe, detect_format, lvm
from sysid.estimate.peaks import psd_peaks

FILE_HEADER = ("LabVIEW Measurement\t\nWriter_Version\t2\nReader_Version\t2\nSeparator\t{sep}\n"
               "Decimal_Separator\t{dec}\nMulti_Headings\tYes\nX_Columns\t{xcols}\n"
               "Time_Pref\tRelative\nOperator\tlab\nDate\t2022/05/18\n"
               "Time\t15:22:14.1118097305297851562\n***End_of_Header***\t\n\t\n")


def _segment(x0, dx, names, units, rows, *, xcols="One", samples=None, sep="\t"):
    n = len(names)
    samples = samples or [len(rows)] * n

    def tag(name, vals):
        return name + sep + sep.join(str(v) for v in vals) + sep + "\n"

    cols = {"One": ["X_Value"] + names,
            "Multi": [c for nm in names for c in ("X_Value", nm)],
            "No": names}[xcols]
    out = (tag("Channels", [n]) + tag("Samples", samples) + tag("Date", ["2022/05/18"] * n)
           + tag("Time", ["15:22:14.11"] * n) + tag("Y_Unit_Label", units)
           + tag("X_Dimension", ["Time"] * n) + tag("X0", [x0] * n) + tag("Delta_X", [dx] * n)
           + "***End_of_Header***" + sep + sep + "\n" + sep.join(cols + ["Comment"]) + "\n")
    return out + "".join(sep.join(r) + "\n" for r in rows)


def _rows(t, ys, xcols="One", fmt="{:.6f}", dec="."):
    out = []
    for k, tk in enumerate(t):
        vals = [fmt.format(y[k]) for y in ys]
        if xcols == "One":
            r = [fmt.format(tk)] + vals
        elif xcols == "Multi":
            r = [c for v in vals for c in (fmt.format(tk), v)]
        else:
            r = vals
        out.append([c.replace(".", dec) for c in r])
    return out


def _file(tmp_path, body, *, sep="Tab", dec=".", xcols="One", name="run.lvm"):
    p = tmp_path / name
    p.write_text(FILE_HEADER.format(sep=sep, dec=dec, xcols=xcols) + body)
    return p


FS = 1000.0


def _signals(n, t0=0.0):
    t = t0 + np.arange(n) / FS
    return t, [np.sin(2 * np.pi * 7.0 * t), 0.25 * np.cos(2 * np.pi * 31.0 * t)]


# -- LabVIEW's layouts ------------------------------------------------------------------


@pytest.mark.parametrize("xcols", ["One", "Multi", "No"])
def test_single_segment_labview_layouts(tmp_path, xcols):
    t, ys = _signals(200)
    p = _file(tmp_path, _segment("0.0000000000000000E+0", "0.001000", ["cmd", "acc"],
                                 ["V", "g"], _rows(t, ys, xcols), xcols=xcols), xcols=xcols)
    assert detect_format(p) == "lvm"
    rec = sysid.read(p)
    assert rec.names == ["cmd", "acc"] and [c.unit for c in rec.channels] == ["V", "g"]
    assert rec.fs == 1000.0 and rec.t0 == 0.0 and rec.n_samples == 200
    np.testing.assert_allclose(rec.data, np.c_[ys[0], ys[1]], atol=5e-7)  # 6 decimals
    assert rec.provenance.reader == "lvm"


def test_multiple_segments_are_joined_in_time(tmp_path):
    t, ys = _signals(300)
    body = "".join(
        _segment(f"{t[s]:.6f}", "0.001000", ["cmd", "acc"], ["V", "g"],
                 _rows(t[s:s + 100], [y[s:s + 100] for y in ys]))
        for s in (0, 100, 200))
    rec = sysid.read(_file(tmp_path, body))
    assert rec.n_samples == 300 and rec.fs == 1000.0
    np.testing.assert_allclose(rec["acc"], ys[1], atol=5e-7)
    one = lvm.read(tmp_path / "run.lvm", segment=2)
    assert one.n_samples == 100 and one.t0 == pytest.approx(0.1)
    with pytest.raises(FormatError, match=r"run\.lvm: no segment 4; the file has segments 1\.\.3"):
        lvm.read(tmp_path / "run.lvm", segment=4)


def test_comma_separator_and_decimal_comma(tmp_path):
    t, ys = _signals(50)
    body = _segment("0", "0,001000", ["cmd", "acc"], ["V", "g"],
                    _rows(t, ys, dec=","), sep=";").replace(";", "\t")
    rec = sysid.read(_file(tmp_path, body, dec=","))
    assert rec.fs == 1000.0
    np.testing.assert_allclose(rec["cmd"], ys[0], atol=5e-7)
    # comma-separated with a decimal point
    body = _segment("0", "0.001000", ["cmd", "acc"], ["V", "g"], _rows(t, ys), sep=",")
    p = tmp_path / "comma.lvm"
    p.write_text(FILE_HEADER.format(sep="Comma", dec=".", xcols="One").replace("\t", ",")
                 + body)
    rec = sysid.read(p)
    assert rec.names == ["cmd", "acc"] and rec.n_samples == 50


def test_rate_from_the_x_column_without_delta_x(tmp_path):
    t, ys = _signals(100)
    body = _segment("0", "0.001000", ["cmd", "acc"], ["V", "g"], _rows(t, ys))
    body = "\n".join(ln for ln in body.split("\n") if not ln.startswith(("Delta_X", "X0")))
    rec = sysid.read(_file(tmp_path, body))
    assert rec.fs == 1000.0 and rec.n_samples == 100


def test_own_writer_round_trip_is_exact(tmp_path):
    t = 0.25 + np.arange(64) / 3.0
    rec = sysid.Record(np.c_[np.sin(t), t ** 2], fs=3.0,
                       channels=[sysid.Channel("u", "N"), sysid.Channel("y", "")], t0=0.25)
    lvm.write(rec, tmp_path / "own.lvm")
    back = sysid.read(tmp_path / "own.lvm")
    assert back.fs == 3.0 and back.t0 == 0.25 and back.names == ["u", "y"]
    np.testing.assert_array_equal(back.data, rec.data)


# -- the real cantilever spectrum ---------------------------------------------------------


@pytest.fixture(scope="module")
def cantilever(request):
    shared = request.getfixturevalue("shared_data")
    return shared / "cantilever-ds4-fft" / "FFT_data.lvm"


def test_cantilever_spectrum_shows_the_published_modes(cantilever):
    spec = lvm.read_spectrum(cantilever)
    assert spec.freq.size == 150000 and spec.params["scale"] == "dB"
    assert spec.params["df_hz"] == pytest.approx(0.085333)
    assert spec.units == ["g"]
    # one peak per band, as the README's sanity check
    found = [psd_peaks(spec, count=1, fmin=lo, fmax=hi).freq_hz[0]
             for lo, hi in ((3, 10), (30, 50), (100, 130))]
    np.testing.assert_allclose(found, [6.62, 41.4, 117.5], rtol=0.005)
    # and the three most prominent peaks of 2-200 Hz are those modes
    three = psd_peaks(spec, count=3, fmin=2, fmax=200).freq_hz
    np.testing.assert_allclose(three, found, rtol=1e-9)


def test_cantilever_spectrum_is_described_not_read_as_time_data(cantilever):
    with pytest.raises(SpectrumFileError, match=r"FFT_data\.lvm: holds a spectrum"):
        sysid.read(cantilever)
    from sysid.cli import cli

    r = CliRunner().invoke(cli, ["info", str(cantilever), "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["format"] == "lvm" and out["content"] == "spectrum" and out["fs"] is None
    assert out["channels"] == [{"name": "Acceleration (FFT - (RMS))", "unit": "g",
                                "role": "output"}]
    s = out["spectrum"]
    assert s["n_lines"] == 150000 and s["fmax_hz"] == pytest.approx(12799.914667)
    assert describe(cantilever)["spectrum"] == s


# -- bad input -----------------------------------------------------------------------------


def _good(tmp_path, n=20, **kw):
    t, ys = _signals(n)
    return _segment("0", "0.001000", ["cmd", "acc"], ["V", "g"], _rows(t, ys), **kw)


def test_truncated_file_names_the_segment(tmp_path):
    body = _good(tmp_path)
    p = _file(tmp_path, body[: body.rfind("\n", 0, len(body) - 200)])
    with pytest.raises(FormatError, match=r"run\.lvm: segment 1 \(line 14\): declares 20 "
                                          r"samples but has \d+ rows, the last at line \d+ "
                                          r"\(truncated file\?\)"):
        sysid.read(p)
    cut = _file(tmp_path, body[:150], name="cut.lvm")   # inside the segment header
    with pytest.raises(FormatError, match=r"cut\.lvm: truncated LVM file: the header of "
                                          r"segment 1 \(line 14\) has no \*\*\*End_of_Header"):
        sysid.read(cut)
    head = tmp_path / "head.lvm"
    head.write_text(FILE_HEADER.format(sep="Tab", dec=".", xcols="One")[:120])
    with pytest.raises(FormatError, match=r"head\.lvm: truncated LVM file: the file header"):
        sysid.read(head)


def test_no_data(tmp_path):
    body = _good(tmp_path)
    p = _file(tmp_path, body[: body.index("Comment\n") + 8])
    with pytest.raises(FormatError, match=r"run\.lvm: segment 1 \(line 14\): no data rows"):
        sysid.read(p)
    only = tmp_path / "only.lvm"
    only.write_text(FILE_HEADER.format(sep="Tab", dec=".", xcols="One"))
    with pytest.raises(FormatError, match=r"only\.lvm: no segments"):
        sysid.read(only)


def test_channels_of_mixed_lengths(tmp_path):
    p = _file(tmp_path, _good(tmp_path, samples=[20, 12]))
    with pytest.raises(FormatError, match=r"run\.lvm: segment 1 \(line 14\): channels of "
                                          r"different lengths \(Samples 20, 12\)"):
        sysid.read(p)
    rows = _good(tmp_path).split("\n")
    rows[20] = rows[20].rsplit("\t", 1)[0]         # one row with a value missing
    p = _file(tmp_path, "\n".join(rows), name="short.lvm")
    with pytest.raises(FormatError, match=r"short\.lvm: line 34: segment 1 \(line 14\): "
                                          r"expected 3 values, found 2"):
        sysid.read(p)


def test_segments_that_do_not_fit_together(tmp_path):
    t, ys = _signals(20)
    a = _segment("0", "0.001000", ["cmd", "acc"], ["V", "g"], _rows(t, ys))
    b = _segment("0", "0.001000", ["cmd", "acc"], ["V", "g"], _rows(t, ys))
    with pytest.raises(DataError, match=r"run\.lvm: segment 2 \(line \d+\) starts at 0 s, not "
                                        r"where the segment before ends \(0\.02 s\)"):
        sysid.read(_file(tmp_path, a + b))
    c = _segment("0.020000", "0.001000", ["cmd", "pos"], ["V", "g"], _rows(t, ys))
    with pytest.raises(FormatError, match=r"mixed\.lvm: segment 2 \(line \d+\) has channels "
                                          r"cmd, pos, but segment 1 has cmd, acc"):
        sysid.read(_file(tmp_path, a + c, name="mixed.lvm"))


def test_non_numeric_value_names_line_and_column(tmp_path):
    rows = _good(tmp_path).split("\n")
    rows[25] = rows[25].replace("0.", "O.", 1)
    with pytest.raises(FormatError, match=r"run\.lvm: line 39: segment 1 \(line 14\), "
                                          r"column 1: non-numeric value"):
        sysid.read(_file(tmp_path, "\n".join(rows)))
