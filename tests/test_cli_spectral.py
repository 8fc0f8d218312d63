"""CLI contract for frf, psd and peaks: JSON keys, numbers against truth,
exit code 2 with one-line errors, no partial output files."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.signal as ss
from click.testing import CliRunner

import sysid
from sysid.cli import cli

FS = 100.0


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def _write_csv(path, t, columns: dict) -> None:
    header = "time," + ",".join(columns)
    data = np.column_stack([t, *columns.values()])
    np.savetxt(path, data, delimiter=",", header=header, comments="", fmt="%.10g")


@pytest.fixture(scope="module")
def filter_csv(tmp_path_factory):
    """White noise through y[k] = 0.9 y[k-1] + 0.1 u[k] (known discrete FRF)."""
    rng = np.random.default_rng(0)
    n = 8192
    u = rng.standard_normal(n)
    y = ss.lfilter([0.1], [1.0, -0.9], u)
    y2 = ss.lfilter([0.05, 0.05], [1.0], u)
    path = tmp_path_factory.mktemp("cli") / "noise.csv"
    _write_csv(path, np.arange(n) / FS, {"u [N]": u, "y [m]": y, "y2 [m]": y2})
    return path


@pytest.fixture(scope="module")
def sweep_csv(tmp_path_factory):
    """A 120 s linear sweep through modes at 3.0 and 7.5 Hz (zeta 2%, 3%)."""
    t = np.arange(int(120 * FS)) / FS
    u = ss.chirp(t, 0.5, 120.0, 15.0)
    y = np.zeros_like(u)
    for fn, z in [(3.0, 0.02), (7.5, 0.03)]:
        w = 2 * np.pi * fn
        b, a, _ = ss.cont2discrete(([w * w], [1.0, 2 * z * w, w * w]), 1 / FS, method="foh")
        y += ss.lfilter(np.ravel(b), a, u)
    path = tmp_path_factory.mktemp("cli") / "sweep.csv"
    _write_csv(path, t, {"force [N]": u, "disp [mm]": y})
    return path


def test_frf_json_keys_and_values(filter_csv):
    r = run("frf", filter_csv, "--input", "u", "--output", "y", "--output", "y2",
            "--nperseg", "512", "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["estimator"] == "H1" and out["input"] == "u"
    assert set(out["outputs"]) == {"y", "y2"}
    for key in ("re", "im", "coherence", "mag_std"):
        assert len(out["outputs"]["y"][key]) == len(out["freq"])
    p = out["params"]
    assert p["nperseg"] == 512 and p["n_averages"] == (8192 - 512) // 256 + 1
    assert p["resolution_hz"] == pytest.approx(FS / 512) and p["nperseg_rule"] == "given"
    f = np.array(out["freq"])
    h = np.array(out["outputs"]["y"]["re"]) + 1j * np.array(out["outputs"]["y"]["im"])
    _, ht = ss.freqz([0.1], [1.0, -0.9], worN=f, fs=FS)
    coh = np.array(out["outputs"]["y"]["coherence"])
    ok = coh > 0.95
    assert ok.mean() > 0.9
    assert np.max(np.abs(np.abs(h[ok]) / np.abs(ht[ok]) - 1)) < 0.03
    assert np.max(np.degrees(np.abs(np.angle(h[ok] / ht[ok])))) < 3.0
    assert out["units"] == {"input": "N", "outputs": {"y": "m", "y2": "m"}}


def test_frf_default_nperseg_reported(filter_csv):
    out = json.loads(run("frf", filter_csv, "--input", "u", "--output", "y", "--json").stdout)
    p = out["params"]
    assert p["nperseg"] == 1024 and p["n_averages"] >= 8
    assert ">= 8 averages" in p["nperseg_rule"]
    out = json.loads(run("frf", filter_csv, "--input", "u", "--output", "y", "--kind", "sweep",
                         "--json").stdout)
    assert out["params"]["nperseg"] == 4096 and out["params"]["nperseg_rule"].startswith("sweep")


def test_frf_out_parquet_and_csv(filter_csv, tmp_path):
    out_pq = tmp_path / "h.parquet"
    r = run("frf", filter_csv, "--input", "u", "--output", "y", "--estimator", "H2",
            "--nperseg", "512", "--fmin", "1", "--fmax", "20", "--out", out_pq, "--json")
    assert r.exit_code == 0, r.output
    js = json.loads(r.stdout)
    back = sysid.io.read_frf(out_pq)
    assert back.estimator == "H2" and back.params["nperseg"] == 512
    np.testing.assert_allclose(back.pair("y").real, js["outputs"]["y"]["re"], rtol=1e-12)
    assert back.freq[0] >= 1.0 and back.freq[-1] <= 20.0
    out_csv = tmp_path / "h.csv"
    r = run("frf", filter_csv, "--input", "u", "--output", "y", "--out", out_csv)
    assert r.exit_code == 0, r.output
    assert "table written to" in r.output and "nperseg 1024" in r.output
    import pandas as pd

    df = pd.read_csv(out_csv)
    assert {"freq_hz", "re", "im", "coherence"} <= set(df.columns)


def test_frf_errors_exit_2_without_partial_output(filter_csv, tmp_path):
    out = tmp_path / "never.parquet"
    cases = [
        (["--output", "zz"], r"no channel 'zz' in .*noise.csv; available: u, y, y2"),
        (["--output", "y", "--nperseg", "100000"], r"nperseg 100000 .* longer than the record"),
        (["--output", "y", "--fmax", "80"], r"band 0..80 Hz must lie inside 0..50 Hz"),
        (["--output", "y", "--window", "nosuch"], r"invalid window 'nosuch'"),
    ]
    for extra, msg in cases:
        r = run("frf", filter_csv, "--input", "u", *extra, "--out", out, "--json")
        assert r.exit_code == 2, (extra, r.output)
        assert r.stdout == ""
        assert r.stderr.startswith("error: ") and r.stderr.count("\n") == 1
        assert "Traceback" not in r.stderr
        import re

        assert re.search(msg, r.stderr), r.stderr
        assert not out.exists()
        assert not list(tmp_path.iterdir())


def test_frf_missing_file():
    r = run("frf", "/nonexistent/run.csv", "--input", "u", "--output", "y")
    assert r.exit_code == 2 and "error: /nonexistent/run.csv" in r.stderr


def test_psd_json_table_and_plot(filter_csv, tmp_path):
    table, png = tmp_path / "p.csv", tmp_path / "p.png"
    r = run("psd", filter_csv, "--channel", "u", "--nperseg", "256", "--out", table,
            "--plot", png, "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["channels"] == ["u"] and out["units"] == {"u": "N^2/Hz"}
    p = np.array(out["psd"]["u"])
    assert p.size == len(out["freq"]) == 129
    # unit-variance white noise: 2 sigma^2 / fs per Hz
    assert np.median(p[1:-1]) == pytest.approx(2 / FS, rel=0.1)
    assert out["params"]["nperseg"] == 256
    import pandas as pd

    df = pd.read_csv(table)
    np.testing.assert_allclose(df["u"], p, rtol=1e-12)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    r = run("psd", filter_csv)
    assert r.exit_code == 0 and "u " in r.output and "rms" in r.output


def test_psd_bad_plot_name(filter_csv, tmp_path):
    r = run("psd", filter_csv, "--plot", tmp_path / "p.jpg", "--out", tmp_path / "p.csv")
    assert r.exit_code == 2 and r.stderr.startswith("error: ") and "--plot figure must end in .png" in r.stderr
    assert not list(tmp_path.iterdir())


def test_peaks_json_on_sweep(sweep_csv):
    r = run("peaks", sweep_csv, "--channel", "disp", "--count", "2", "--fmin", "1",
            "--fmax", "12", "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["channel"] == "disp" and out["which"] == "resonant (PSD peak)"
    freqs = [pk["freq_hz"] for pk in out["peaks"]]
    assert freqs == sorted(freqs)
    np.testing.assert_allclose(freqs, [3.0, 7.5], rtol=0.01)
    assert all({"freq_hz", "psd", "prominence", "which"} <= set(pk) for pk in out["peaks"])
    assert out["params"]["psd"]["nperseg_rule"].startswith("other")   # CSV has no kind
    r = run("peaks", sweep_csv, "--channel", "disp", "--count", "2", "--fmin", "1",
            "--fmax", "12", "--kind", "sweep")
    assert r.exit_code == 0 and "resonant (PSD peak)" in r.output


def test_peaks_errors(sweep_csv):
    r = run("peaks", sweep_csv, "--channel", "acc")
    assert r.exit_code == 2 and "no channel 'acc'" in r.stderr and "available: force, disp" in r.stderr
    r = run("peaks", sweep_csv, "--channel", "disp", "--fmin", "60")
    assert r.exit_code == 2 and "must lie inside 0..50 Hz" in r.stderr
    r = run("peaks", sweep_csv, "--channel", "disp", "--count", "0")
    assert r.exit_code == 2 and "key 'count' (--count) must be >= 1" in r.stderr


@pytest.mark.parametrize("command", ["frf", "psd", "peaks"])
def test_help_has_example(command):
    r = run(command, "--help")
    assert r.exit_code == 0 and "Example: sysid " + command in r.output


def test_frf_out_uff_round_trip(filter_csv, tmp_path):
    from sysid.io.uff import read_frf

    out = tmp_path / "h.uff"
    r = run("frf", filter_csv, "--input", "u", "--output", "y", "--nperseg", "512",
            "--out", out, "--json")
    assert r.exit_code == 0, r.output
    js = json.loads(r.stdout)
    back = read_frf(out)
    h = js["outputs"]["y"]
    np.testing.assert_allclose(back.freq, js["freq"], rtol=1e-5)
    np.testing.assert_allclose(back.data[0, 0].real, h["re"], rtol=1e-5, atol=1e-6 * max(h["re"]))
    np.testing.assert_allclose(back.data[0, 0].imag, h["im"], rtol=1e-5,
                               atol=1e-6 * max(np.abs(h["im"])))


@pytest.mark.parametrize("command, extra", [
    ("frf", ["--input", "force", "--output", "disp", "--nperseg", "100000"]),
    ("frf", ["--input", "force", "--output", "disp", "--fmax", "80"]),
    ("frf", ["--input", "force", "--output", "disp", "--overlap", "1.5"]),
    ("psd", ["--channel", "disp", "--window", "nosuch"]),
    ("peaks", ["--channel", "disp", "--fmin", "60"]),
    ("peaks", ["--channel", "disp", "--count", "0"]),
])
def test_every_error_names_the_file(sweep_csv, command, extra):
    """DESIGN.md: the one-line error names the file, also for parameter errors."""
    r = run(command, sweep_csv, *extra, "--json")
    assert r.exit_code == 2 and r.stdout == ""
    assert r.stderr.startswith(f"error: {sweep_csv}: ") and r.stderr.count("\n") == 1
    assert r.stderr.count(str(sweep_csv)) == 1   # named once, not twice
