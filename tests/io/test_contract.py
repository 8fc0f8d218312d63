"""The contract every reader keeps (ObsPy-style, parametrized over all formats).

- a Record written by ``sysid.io.<fmt>.write`` reads back through
  ``sysid.read`` with its channels, units, fs and t0, to the precision the
  format stores (float64-exact for binary formats);
- detection works by extension and, with no or a misleading extension, by content;
- the Record round-trips through Parquet keeping the raw file's sha256;
- empty, garbage and truncated files raise SysidError and leave nothing behind;
- random bytes, and random damage to valid files, raise nothing but SysidError.
"""

from __future__ import annotations

import hashlib
import importlib
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import sysid
from sysid.errors import FormatError, SysidError
from sysid.io import detect_format, file_sha256

# (param id, format, writer options, extension, data tolerance (abs), exact time base)
CASES = [
    ("csv", "csv", {}, ".csv", 0.0, False),
    ("mat-v5", "mat", {"version": "5"}, ".mat", 0.0, True),
    ("mat-v7.3", "mat", {"version": "7.3"}, ".mat", 0.0, True),
    ("uff-ascii", "uff", {"binary": False}, ".uff", 1e-11, True),   # E20.12 text
    ("uff-binary", "uff", {"binary": True}, ".uff", 0.0, True),
    ("tdms", "tdms", {}, ".tdms", 0.0, True),
    ("parquet", "parquet", {}, ".parquet", 0.0, True),
    ("lvm", "lvm", {}, ".lvm", 0.0, True),
    ("wav-float64", "wav", {"dtype": "float64"}, ".wav", 0.0, True),
    ("wav-float32", "wav", {"dtype": "float32"}, ".wav", 1e-6, True),  # float32 samples
]
IDS = [c[0] for c in CASES]
FS, T0, N = 256.0, 0.5, 300


def _module(fmt: str):
    # every reader is part of the package: one that does not import is broken, not skipped
    return importlib.import_module(f"sysid.io.{fmt}")


def _record() -> sysid.Record:
    t = T0 + np.arange(N) / FS
    rng = np.random.default_rng(42)
    data = np.c_[np.sin(2 * np.pi * 3.0 * t), rng.normal(size=N), 1e-3 * rng.uniform(size=N),
                 np.full(N, -7.25)]
    chans = [sysid.Channel("cmd", "deg"), sysid.Channel("pos", "mm"),
             sysid.Channel("F", "N"), sysid.Channel("bias", "")]
    return sysid.Record(data, fs=FS, channels=chans, t0=T0, id="contract")


def _write(case, path: Path) -> sysid.Record:
    _, fmt, opts, *_ = case
    rec = _record()
    _module(fmt).write(rec, path, **opts)
    return rec


@pytest.fixture(params=CASES, ids=IDS)
def case(request):
    return request.param


@pytest.fixture
def written(case, tmp_path):
    """(case, path of a freshly written file, the Record written)."""
    path = tmp_path / f"contract{case[3]}"
    rec = _write(case, path)
    return case, path, rec


def _assert_same(back: sysid.Record, rec: sysid.Record, tol: float, exact_time: bool) -> None:
    assert back.names == rec.names
    assert [c.unit for c in back.channels] == [c.unit for c in rec.channels]
    assert back.n_samples == rec.n_samples
    if exact_time:
        assert back.fs == rec.fs and back.t0 == rec.t0
    else:  # a time column: the rate is the reciprocal of the mean interval
        assert back.fs == pytest.approx(rec.fs, rel=1e-9)
        assert back.t0 == pytest.approx(rec.t0, abs=1e-12)
    if tol == 0.0:
        np.testing.assert_array_equal(back.data, rec.data)
    else:
        np.testing.assert_allclose(back.data, rec.data, rtol=0, atol=tol)


def _assert_provenance(back: sysid.Record, rec: sysid.Record, fmt: str, path: Path) -> None:
    if fmt == "parquet":
        # a stored run keeps the provenance of the raw file it was made from
        assert back.provenance == rec.provenance
    else:
        assert back.provenance.reader == fmt and back.provenance.source == str(path)
        assert back.provenance.sha256 == file_sha256(path)


def test_round_trip_through_own_writer(written):
    (pid, fmt, _, _, tol, exact), path, rec = written
    back = sysid.read(path)
    assert detect_format(path) == fmt
    _assert_provenance(back, rec, fmt, path)
    assert back.id == "contract"
    _assert_same(back, rec, tol, exact)
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # no temporary left


@pytest.mark.parametrize("name", ["contract", "contract.bin", "contract.misleading"])
def test_detected_by_content(written, name):
    (pid, fmt, _, ext, tol, exact), path, rec = written
    if name == "contract.misleading":
        # another reader's extension: that reader's probe says no, the content decides
        name = "contract" + (".tdms" if fmt != "tdms" else ".uff")
    other = path.parent / name
    other.write_bytes(path.read_bytes())
    if fmt == "csv" and name.endswith(".tdms"):
        # text is only read as CSV when no other format claims its extension
        with pytest.raises(FormatError, match=r"contract\.tdms: not a valid TDMS file .*it is text"):
            detect_format(other)
        return
    assert detect_format(other) == fmt
    back = sysid.read(other)
    _assert_provenance(back, rec, fmt, other)
    _assert_same(back, rec, tol, exact)


@pytest.mark.parametrize("ext", [".mat", ".uff", ".tdms", ".parquet", ".lvm",
                                 ".wav"])
def test_text_named_like_another_format_is_refused(tmp_path, ext):
    bad = tmp_path / f"log{ext}"
    bad.write_text("time,u,y\n0.0,1,2\n0.1,3,4\n")
    name = ext[1:].upper()
    with pytest.raises(FormatError, match=rf"log\{ext}: not a valid {name} file \(content does "
                                          r"not match its extension: it is text, starting "
                                          r"'time,u,y'\)"):
        sysid.read(bad)


def test_parquet_round_trip_keeps_provenance(written, tmp_path):
    from sysid.io import parquet

    (pid, fmt, _, _, tol, exact), path, rec = written
    first = sysid.read(path)
    pq_path = tmp_path / "stored" / "run.parquet"
    parquet.write(first, pq_path)
    back = sysid.read(pq_path)
    assert back == first   # samples, fs, t0, channels (unit and role), kind, tags
    assert back.provenance == first.provenance
    if fmt != "parquet":  # the raw file's hash, not the stored file's
        assert back.provenance.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
        assert back.provenance.reader == fmt and back.provenance.source == str(path)


def test_ingest_into_store(written, tmp_path):
    from sysid.store import ingest_file

    (pid, fmt, _, _, tol, exact), path, rec = written
    entry = ingest_file(path, tmp_path / "store")
    back = sysid.read(entry.path)
    _assert_same(back, rec, tol, exact)
    if fmt != "parquet":
        assert back.provenance.sha256 == file_sha256(path)


# -- the bad-input contract ------------------------------------------------------


def _bad_file(kind: str, case, tmp_path: Path) -> Path:
    ext = case[3]
    bad = tmp_path / f"bad{ext}"
    if kind == "empty":
        bad.write_bytes(b"")
    elif kind == "garbage":
        bad.write_bytes(np.random.default_rng(5).bytes(4096))
    else:  # truncated: the first 60 % of a valid file
        good = tmp_path / f"good{ext}"
        _write(case, good)
        raw = good.read_bytes()
        good.unlink()
        bad.write_bytes(raw[: int(len(raw) * 0.6)])
    return bad


@pytest.mark.parametrize("kind", ["empty", "garbage", "truncated"])
def test_bad_input_raises_and_writes_nothing(case, kind, tmp_path):
    from sysid.store import ingest_file

    _module(case[1])
    bad = _bad_file(kind, case, tmp_path)
    with pytest.raises(SysidError, match=r"bad\.\w+"):   # the message names the file
        sysid.read(bad)
    with pytest.raises(SysidError, match=r"bad\.\w+"):
        _module(case[1]).read(bad)
    out = tmp_path / "store"
    with pytest.raises(SysidError):
        ingest_file(bad, out)
    assert not out.exists() or not any(out.rglob("*"))


# -- property tests: nothing but SysidError ----------------------------------------

_EXTENSIONS = sorted({c[3] for c in CASES} | {".unv", ".58", ".tsv", ""})


def _read_or_refuse(path: Path, fmt: str | None = None) -> None:
    try:
        if fmt is None:
            sysid.read(path)
        else:
            _module(fmt).read(path)
    except SysidError as e:
        assert str(e)   # a message, one line
        assert "\n" not in str(e)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.binary(min_size=0, max_size=2048), ext=st.sampled_from(_EXTENSIONS))
def test_random_bytes_raise_only_sysid_errors(data, ext):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / f"random{ext}"
        p.write_bytes(data)
        _read_or_refuse(p)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.binary(min_size=1, max_size=256))
@pytest.mark.parametrize("fmt", ["mat", "uff", "tdms", "lvm", "wav"])
def test_random_bytes_given_to_a_reader_raise_only_sysid_errors(fmt, data):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "random.bin"
        p.write_bytes(data)
        _read_or_refuse(p, fmt)


_VALID: dict[str, bytes] = {}


def _valid_bytes(case) -> bytes:
    if case[0] not in _VALID:
        with tempfile.TemporaryDirectory() as d:
            p = Path(d) / f"v{case[3]}"
            _write(case, p)
            _VALID[case[0]] = p.read_bytes()
    return _VALID[case[0]]


DAMAGE_CASES = [pytest.param(c, id=c[0]) for c in CASES]


@settings(max_examples=30, deadline=None, report_multiple_bugs=False,
          suppress_health_check=[HealthCheck.too_slow])
@given(cut=st.floats(0.0, 1.0), flips=st.lists(
    st.tuples(st.floats(0.0, 1.0, exclude_max=True), st.integers(0, 255)), max_size=8))
@pytest.mark.parametrize("case_", DAMAGE_CASES)
def test_damaged_files_raise_only_sysid_errors(case_, cut, flips):
    raw = bytearray(_valid_bytes(case_))
    for where, value in flips:
        raw[int(where * len(raw))] = value
    raw = raw[: max(1, int(cut * len(raw)))] if cut < 1.0 else raw
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / f"damaged{case_[3]}"
        p.write_bytes(bytes(raw))
        _read_or_refuse(p)
        _read_or_refuse(p, case_[1])


@pytest.mark.parametrize("kind", ["garbage", "truncated"])
def test_cli_reports_bad_files_in_one_line(case, kind, tmp_path):
    from click.testing import CliRunner

    from sysid.cli import cli

    _module(case[1])
    bad = _bad_file(kind, case, tmp_path)
    r = CliRunner().invoke(cli, ["info", str(bad), "--json"])
    assert r.exit_code == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and str(bad) in lines[0]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.binary(min_size=0, max_size=1024), ext=st.sampled_from(_EXTENSIONS))
def test_random_bytes_never_leave_a_partial_run_file(data, ext):
    from sysid.store import ingest_file

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / f"random{ext}"
        p.write_bytes(data)
        out = Path(d) / "store"
        try:
            entry = ingest_file(p, out)
        except SysidError as e:
            assert "\n" not in str(e)
            assert not out.exists() or not any(out.iterdir())  # no run file, no temp file
        else:  # random bytes that happen to be a valid log: a complete, readable run
            assert sysid.read(entry.path).n_samples == entry.n_samples
            assert [f.name for f in out.iterdir()] == [entry.path.name]
