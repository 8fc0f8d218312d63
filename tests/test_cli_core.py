"""CLI contract for info and ingest: JSON keys, exit codes, one-line errors, no partial files."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sysid.cli import cli

F16 = "f16-gvt/F16Data_SineSw_Level1.mat"


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], prog_name="sysid")


def _csv(path, n=100):
    path.write_text("time,cmd [deg],pos [deg]\n"
                    + "".join(f"{k / 200:.5f},{k % 7},{np.sin(k):.5f}\n" for k in range(n)))
    return path


def test_info_json_on_real_f16_file(shared_data):
    r = run("info", shared_data / F16, "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["format"] == "mat" and out["fs"] == 400.0 and out["n_samples"] == 108477
    assert out["duration_s"] == pytest.approx(108477 / 400)
    names = [c["name"] for c in out["channels"]]  # in the file's variable order
    assert sorted(names) == sorted(
        ["Force", "Voltage", "Acceleration_1", "Acceleration_2", "Acceleration_3"])
    assert names.index("Acceleration_1") < names.index("Acceleration_2") < names.index(
        "Acceleration_3")
    assert all("unit" in c for c in out["channels"])


def test_info_text_and_json(tmp_path):
    p = _csv(tmp_path / "s.csv")
    r = run("info", p)
    assert r.exit_code == 0 and "200 Hz" in r.output and "cmd" in r.output
    out = json.loads(run("info", p, "--json").stdout)
    assert out["fs"] == pytest.approx(200.0) and out["channels"][0] == {
        "name": "cmd", "unit": "deg", "role": "other"}


def test_ingest_files_json(tmp_path):
    a, b = _csv(tmp_path / "a.csv"), _csv(tmp_path / "b.csv", 300)
    r = run("ingest", a, b, "--out", tmp_path / "store", "--kind", "sweep", "--json")
    assert r.exit_code == 0, r.output
    runs = json.loads(r.stdout)["runs"]
    assert [(x["id"], x["n_samples"]) for x in runs] == [("a", 100), ("b", 300)]
    assert all(set(x) >= {"id", "path", "fs", "n_samples"} for x in runs)
    again = json.loads(run("ingest", a, b, "--out", tmp_path / "store", "--kind", "sweep",
                           "--json").stdout)
    assert all(x["cached"] for x in again["runs"])


@pytest.mark.parametrize("content,match", [
    ("t,a\n0,1\n0.1,x\n", r"^error: .*bad.csv: channel 'a', row 2"),
    ("", r"^error: .*bad.csv: file is empty"),
    ("t,a\n0,1\n0.1,2\n0.05,3\n", r"^error: .*bad.csv: row 3 .*time goes backwards"),
])
def test_bad_input_exit_2_one_line(tmp_path, content, match):
    p = tmp_path / "bad.csv"
    p.write_text(content)
    for args in (("info", p), ("ingest", p, "--out", tmp_path / "st")):
        r = run(*args)
        assert r.exit_code == 2
        assert r.stdout == ""
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in r.stderr
        assert __import__("re").search(match, lines[0]), lines[0]
    assert not any((tmp_path / "st").glob("*")) if (tmp_path / "st").exists() else True


def test_fs_contradiction_and_missing_file(tmp_path):
    p = _csv(tmp_path / "s.csv")
    r = run("info", p, "--fs", 1000)
    assert r.exit_code == 2 and "contradicts" in r.stderr
    r = run("info", tmp_path / "nope.csv")
    assert r.exit_code == 2 and "nope.csv" in r.stderr


def test_ingest_requires_out_for_files(tmp_path):
    r = run("ingest", _csv(tmp_path / "s.csv"))
    assert r.exit_code == 2 and "--out" in r.stderr


def test_every_command_is_documented():
    for name, cmd in cli.commands.items():
        assert cmd.help and "Example" in cmd.help, f"sysid {name} has no example in its help"


_GOOD = "time,a [V],b\n" + "".join(f"{k / 10},{k},{k * 2}\n" for k in range(12))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(pos=st.integers(0, len(_GOOD) - 1), junk=st.text(max_size=5),
       cut=st.booleans())
def test_random_csv_mutations_never_traceback_or_partial(tmp_path, pos, junk, cut):
    text = _GOOD[:pos] if cut else _GOOD[:pos] + junk + _GOOD[pos + 1:]
    p = tmp_path / "m.csv"
    p.write_text(text, encoding="utf-8")
    out = tmp_path / "mstore"
    r = run("ingest", p, "--out", out, "--json")
    assert r.exit_code in (0, 2), r.output
    if r.exit_code == 2:
        assert r.stderr.startswith("error: ") and "Traceback" not in r.stderr
        assert r.stdout == ""
        assert not (out / "m.parquet").exists()
        assert not [f for f in out.glob(".*tmp")] if out.exists() else True
    else:
        json.loads(r.stdout)
        assert (out / "m.parquet").exists()
        (out / "m.parquet").unlink()


# -- info on a UFF file of measured FRFs (no time records) -------------------------

_UFF = __import__("pathlib").Path(__file__).resolve().parent / "data" / "uff"


def test_info_describes_a_measured_frf_file():
    # tests/data/make_files.py: 161 lines, 0..80 Hz every 0.5 Hz, input 1+Z [N],
    # output 2+Z [m], with coherence records
    r = run("info", _UFF / "frf_ascii.uff", "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["format"] == "uff" and out["content"] == "frf"
    assert out["fs"] is None and out["n_samples"] is None and out["duration_s"] is None
    assert out["channels"] == [{"name": "1+Z", "unit": "N", "role": "input"},
                               {"name": "2+Z", "unit": "m", "role": "output"}]
    f = out["frf"]
    assert f["inputs"] == ["1+Z"] and f["outputs"] == ["2+Z"] and f["n_lines"] == 161
    assert f["fmin_hz"] == pytest.approx(0.0, abs=1e-9)
    assert f["fmax_hz"] == pytest.approx(80.0, rel=1e-9)
    assert f["df_hz"] == pytest.approx(0.5, rel=1e-9) and f["coherence"] is True
    text = run("info", _UFF / "frf_binary.uff")
    assert text.exit_code == 0, text.output
    assert "measured FRF, 161 lines 0..80 Hz, hammer -> tip, root" in text.output


def test_info_of_a_time_record_file_says_record():
    out = json.loads(run("info", _UFF / "time_ascii.uff", "--json").stdout)
    assert out["content"] == "record" and out["fs"] == 200.0 and out["n_samples"] == 200


def test_allow_nan_says_how_many_samples_were_let_through(tmp_path):
    p = tmp_path / "gap.csv"
    p.write_text("time,a,b\n0,1,2\n0.01,,2\n0.02,nan,3\n0.03,1,4\n")
    r = run("ingest", p, "--out", tmp_path / "st", "--allow-nan")
    assert r.exit_code == 0, r.output
    assert "note: " in r.stderr and "a 2" in r.stderr and "--allow-nan" in r.stderr
    out = json.loads(run("ingest", p, "--out", tmp_path / "st", "--allow-nan", "--json").stdout)
    assert out["runs"][0]["nan_samples"] == {"a": 2}
    info = json.loads(run("info", p, "--allow-nan", "--json").stdout)
    assert info["nan_samples"] == {"a": 2} and info["n_samples"] == 4
    assert "a 2" in run("info", p, "--allow-nan").stdout


def test_info_on_a_csv_streams_without_building_the_record(tmp_path, monkeypatch):
    from sysid.io import csv as csv_io

    def no_whole_file(*a, **k):
        raise AssertionError("info must not hold a whole CSV log in memory")

    monkeypatch.setattr(csv_io, "read", no_whole_file)
    p = _csv(tmp_path / "long.csv", n=5000)
    r = run("info", p, "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["fs"] == pytest.approx(200.0, rel=1e-9) and out["n_samples"] == 5000
    assert out["duration_s"] == pytest.approx(25.0, rel=1e-9)
    import hashlib

    assert out["sha256"] == hashlib.sha256(p.read_bytes()).hexdigest()


def test_info_describes_an_frf_table_and_ingest_refuses_it(tmp_path):
    import sysid

    f = np.linspace(0.5, 20.0, 40)
    h = 1.0 / (1.0 + 1j * f / 5.0)  # first-order low pass, 5 Hz corner
    frf = sysid.FRF(f, h, inputs=["cmd"], outputs=["pos"], coherence=np.full(40, 0.99),
                    estimator="H1", input_units=["deg"], output_units=["deg"])
    p = tmp_path / "h.parquet"
    sysid.io.write(frf, p)
    r = run("info", p, "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["content"] == "frf" and out["format"] == "parquet" and out["fs"] is None
    assert out["frf"]["estimator"] == "H1" and out["frf"]["n_lines"] == 40
    assert out["frf"]["fmin_hz"] == 0.5 and out["frf"]["fmax_hz"] == 20.0
    assert out["frf"]["df_hz"] == pytest.approx(0.5, rel=1e-12)
    assert out["channels"] == [{"name": "cmd", "unit": "deg", "role": "input"},
                               {"name": "pos", "unit": "deg", "role": "output"}]
    assert "H1-estimated FRF, 40 lines 0.5..20 Hz, cmd -> pos" in run("info", p).stdout
    bad = run("ingest", p, "--out", tmp_path / "st")
    assert bad.exit_code == 2 and bad.stdout == ""
    assert bad.stderr.startswith("error: ") and "h.parquet: holds an FRF table" in bad.stderr
    assert not (tmp_path / "st").exists() or not any((tmp_path / "st").iterdir())


@pytest.mark.parametrize("args,match", [
    (("info",), r"^error: sysid info: Missing argument 'FILE'\.$"),
    (("info", "x.csv", "--fs", "abc"), r"^error: sysid info: Invalid value for '--fs'"),
    (("nosuchcommand",), r"^error: sysid: No such command 'nosuchcommand'"),
    (("ingest", "--kind", "sweeep", "x.csv"), r"^error: sysid ingest: Invalid value for '--kind'"),
])
def test_usage_errors_are_one_error_line_exit_2(args, match):
    r = run(*args)
    assert r.exit_code == 2 and r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and __import__("re").match(match, lines[0]), r.stderr
