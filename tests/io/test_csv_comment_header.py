"""Text logs whose header line is a comment (``#t  u  y``, ``numpy.savetxt(header=...)``)."""

from __future__ import annotations

import numpy as np
import pytest

import sysid
from sysid.errors import DataError, FormatError
from sysid.io import describe

FS = 100.0


def _table(n=50):
    t = np.arange(n) / FS
    return np.c_[t, np.sin(2 * np.pi * 3 * t), np.cos(2 * np.pi * 5 * t), t ** 2]


@pytest.mark.parametrize("name, kwargs", [
    ("space.txt", {"header": "t n u v", "comments": "# "}),             # savetxt's defaults
    ("tab.tsv", {"header": "t\tn\tu\tv", "comments": "#", "delimiter": "\t"}),
    ("comma.csv", {"header": "t,n,u,v", "comments": "# ", "delimiter": ","}),
    ("preamble.csv", {"header": "rig 3, channel map v2\nrecorded by logger 1.4\nt,n,u,v",
                      "comments": "# ", "delimiter": ","}),
    ("fmt.dat", {"header": "t\tn\tu\tv", "comments": "# ", "delimiter": "\t", "fmt": "%.6f"}),
])
def test_savetxt_header_names_the_columns(tmp_path, name, kwargs):
    x = _table()
    p = tmp_path / name
    np.savetxt(p, x, **kwargs)
    rec = sysid.read(p)
    assert rec.names == ["n", "u", "v"]
    assert rec.fs == pytest.approx(FS, rel=1e-9) and rec.t0 == 0.0 and rec.n_samples == 50
    tol = 5e-7 if "fmt" in kwargs else 0.0
    np.testing.assert_allclose(rec.data, x[:, 1:], rtol=0, atol=tol)
    d = describe(p)   # the streaming pass of sysid info
    assert [c["name"] for c in d["channels"]] == ["n", "u", "v"] and d["n_samples"] == 50


def test_comment_header_with_units(tmp_path):
    p = tmp_path / "units.csv"
    p.write_text("# exported 2026-12-17\n#time_s,pos [deg],force (N)\n0.0,1,2\n0.01,3,4\n"
                 "0.02,5,6\n")
    rec = sysid.read(p)
    assert rec.names == ["pos", "force"] and [c.unit for c in rec.channels] == ["deg", "N"]
    assert rec.fs == pytest.approx(100.0)


def test_ordinary_header_after_comments_still_wins(tmp_path):
    p = tmp_path / "plain.csv"
    p.write_text("# t,a,b\n# rig 3\ntime,u,y\n0.0,1,2\n0.1,3,4\n")
    assert sysid.read(p).names == ["u", "y"]
    q = tmp_path / "space.txt"          # a space-separated header that is not a comment
    q.write_text("t u y\n0.0 1 2\n0.1 3 4\n")
    assert sysid.read(q).names == ["u", "y"]
    one = tmp_path / "one.csv"          # one column whose name has a space stays one column
    one.write_text("my signal\n1.5\n2.5\n")
    assert sysid.read(one, fs=10.0).names == ["my signal"]


def test_comment_that_does_not_fit_the_columns_is_not_a_header(tmp_path):
    p = tmp_path / "note.csv"
    p.write_text("# recorded on rig 3\n0.0,1,2\n0.1,3,4\n")
    with pytest.raises(FormatError, match=r"note\.csv: line 2: expected a header row of "
                                          r"channel names, found numbers"):
        sysid.read(p)


def test_rows_are_numbered_as_in_the_file(tmp_path):
    p = tmp_path / "bad.txt"
    p.write_text("# logger 2\n# t u y\n0.0 1 2\n0.01 3 4\n0.02 x 6\n")
    with pytest.raises(DataError, match=r"bad\.txt: channel 'u', row 3 \(line 5\): "
                                        r"non-numeric value 'x'"):
        sysid.read(p)
