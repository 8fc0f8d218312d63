"""`sysid hammer` on simulated impact tests written to files."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from scipy import signal

import sysid
from sysid.cli import cli

MODES = [(40.0, 0.01, 1.0), (95.0, 0.02, -0.7)]
FS = 2048.0


def impact_record(double_hit=2, clip_all=False, hits=(0.2, 2.2, 4.2, 6.2, 8.2)):
    """Five 1 ms half-sine hits on a 2-mode structure; one double hit 25 ms later."""
    rng = np.random.default_rng(7)
    t = np.arange(int((hits[-1] + 2.0) * FS)) / FS
    f = np.zeros_like(t)
    for k, th in enumerate(hits):
        for t0, amp in [(th, 100.0)] + ([(th + 0.025, 35.0)] if k == double_hit else []):
            m = (t >= t0) & (t <= t0 + 1e-3)
            f[m] += amp * np.sin(np.pi * (t[m] - t0) / 1e-3)
    y = np.zeros_like(t)
    for fn, z, a in MODES:
        wn = 2 * np.pi * fn
        b, den, _ = signal.cont2discrete(([a, 0, 0], [1, 2 * z * wn, wn**2]), 1 / FS, method="foh")
        y += signal.lfilter(np.ravel(b), np.ravel(den), f)
    f = f + 0.1 * rng.standard_normal(t.size)
    y = y + 1e-3 * np.abs(y).max() * rng.standard_normal(t.size)
    if clip_all:
        y = np.clip(y, -0.5 * np.abs(y).max(), 0.5 * np.abs(y).max())
    return sysid.Record(np.c_[f, y], FS, [sysid.Channel("hammer", "N", "force"),
                                          sysid.Channel("acc", "m/s^2", "response")])


@pytest.fixture(scope="module")
def impact_file(tmp_path_factory):
    from sysid.io.parquet import write

    path = tmp_path_factory.mktemp("hammer") / "impact.parquet"
    write(impact_record(), path)
    return path


def test_hammer_json(impact_file):
    r = CliRunner().invoke(cli, ["hammer", str(impact_file), "--force", "hammer",
                                 "--response", "acc", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["hits_detected"] == 5 and out["hits_used"] == 4
    assert [x["hit"] for x in out["rejected"]] == [2]
    assert "double hit" in out["rejected"][0]["reason"]
    assert len(out["modes"]) == 2
    for m, (fn, z, _) in zip(out["modes"], MODES):
        assert m["freq_hz"] == pytest.approx(fn, rel=5e-3)
        assert m["zeta"] == pytest.approx(z, rel=0.05)
        assert 0 < m["zeta_std"] < 0.1 * z
        assert m["half_power_zeta"] == pytest.approx(z, rel=0.2)
        assert m["circle_zeta"] == pytest.approx(z, rel=0.2)
    assert {"tau_s", "exponential", "damping_correction"} <= set(out["window"])
    assert len(out["hits"]) == 5 and out["estimator"] == "H1"


def test_hammer_band_modes_and_window(impact_file):
    r = CliRunner().invoke(cli, ["hammer", str(impact_file), "--force", "hammer",
                                 "--response", "acc", "--fmin", "60", "--fmax", "200",
                                 "--modes", "1", "--record-length", "0.5", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert len(out["modes"]) == 1
    assert out["modes"][0]["freq_hz"] == pytest.approx(95.0, rel=5e-3)
    assert out["modes"][0]["zeta"] == pytest.approx(0.02, rel=0.05)
    assert out["window"]["exponential"] and out["window"]["tau_s"] > 0
    assert out["record_length_s"] == pytest.approx(0.5, abs=1e-3)


def test_hammer_table_from_csv(tmp_path):
    from sysid.io.csv import write

    path = tmp_path / "impact.csv"
    write(impact_record(), path)
    r = CliRunner().invoke(cli, ["hammer", str(path), "--force", "hammer", "--response", "acc"])
    assert r.exit_code == 0, r.output
    assert "5 hits detected, 4 used" in r.stdout
    assert "double hit" in r.stdout
    assert "40" in r.stdout and "95" in r.stdout


def test_hammer_no_hit(tmp_path):
    from sysid.io.parquet import write

    rng = np.random.default_rng(0)
    path = tmp_path / "quiet.parquet"
    write(sysid.Record(rng.standard_normal((4096, 2)), FS, ["hammer", "acc"]), path)
    r = CliRunner().invoke(cli, ["hammer", str(path), "--force", "hammer", "--response", "acc",
                                 "--json"])
    assert r.exit_code == 2
    assert r.stderr.startswith("error: ") and "no hit above the noise" in r.stderr
    assert "'hammer'" in r.stderr and "quiet" in r.stderr  # names the channel and the run
    assert "Traceback" not in r.output and r.stdout == ""


def test_hammer_all_rejected(tmp_path):
    from sysid.io.parquet import write

    path = tmp_path / "clipped.parquet"
    write(impact_record(double_hit=-1, clip_all=True), path)
    r = CliRunner().invoke(cli, ["hammer", str(path), "--force", "hammer", "--response", "acc"])
    assert r.exit_code == 2
    assert "all 5 hits rejected" in r.stderr and "overload" in r.stderr
    assert r.stdout == ""


def test_hammer_unknown_channel(impact_file):
    r = CliRunner().invoke(cli, ["hammer", str(impact_file), "--force", "hammer",
                                 "--response", "accel"])
    assert r.exit_code == 2
    assert "no channel 'accel'" in r.stderr and "available: hammer, acc" in r.stderr


def test_hammer_help_has_example():
    r = CliRunner().invoke(cli, ["hammer", "--help"])
    assert r.exit_code == 0 and "Example: sysid hammer" in r.output


@pytest.mark.parametrize("extra, msg", [
    (["--fmin", "5", "--fmax", "5000"], "band 5..5000 Hz must lie inside"),
    (["--tau", "-1"], "key 'tau' (--tau) must not be negative"),
    (["--record-length", "100"], "longer than the hits allow"),
])
def test_hammer_errors_name_the_file(impact_file, extra, msg):
    r = CliRunner().invoke(cli, ["hammer", str(impact_file), "--force", "hammer",
                                 "--response", "acc", *extra, "--json"])
    assert r.exit_code == 2 and r.stdout == ""
    assert r.stderr.startswith("error: ") and r.stderr.count("\n") == 1
    assert str(impact_file) in r.stderr and msg in r.stderr


def test_hammer_coarse_cross_checks_are_null_or_flagged(tmp_path):
    """A 0.2 %-damped mode on 0.12 Hz lines: no negative or >0.2 cross-check damping
    is printed as an estimate; the coarse ones are flagged (JSON) and starred (table)."""
    from sysid.io.parquet import write

    fs = 500.0
    t = np.arange(int(25 * fs)) / fs
    f = np.zeros_like(t)
    for th in (0.5, 8.5, 16.5):
        m = (t >= th) & (t <= th + 4e-3)
        f[m] += 100 * np.sin(np.pi * (t[m] - th) / 4e-3)
    y = np.zeros_like(t)
    for fn, z in ((1.42, 0.002), (10.3, 0.01)):
        wn = 2 * np.pi * fn
        b, den, _ = signal.cont2discrete(([1.0, 0, 0], [1, 2 * z * wn, wn**2]), 1 / fs, method="foh")
        y += signal.lfilter(np.ravel(b), np.ravel(den), f)
    rng = np.random.default_rng(3)
    data = np.c_[f + 0.05 * rng.standard_normal(t.size), y + 1e-4 * rng.standard_normal(t.size)]
    path = tmp_path / "coarse.parquet"
    write(sysid.Record(data, fs, ["hammer", "acc"]), path)
    r = CliRunner().invoke(cli, ["hammer", str(path), "--force", "hammer", "--response", "acc",
                                 "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert [round(m["freq_hz"], 2) for m in out["modes"]] == [1.42, 10.3]
    for m in out["modes"]:
        for key in ("half_power", "circle"):
            z = m[f"{key}_zeta"]
            assert z is None or 0 < z <= 0.2
            if z is not None:
                assert isinstance(m[f"{key}_resolution_limited"], bool)
    text = CliRunner().invoke(cli, ["hammer", str(path), "--force", "hammer", "--response", "acc"])
    assert text.exit_code == 0
    if any(m["half_power_resolution_limited"] or m["circle_resolution_limited"] for m in out["modes"]):
        assert "* fewer than 3 lines in the half-power band" in text.output
