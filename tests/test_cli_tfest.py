"""CLI contract of ``sysid tfest``: JSON keys and values against the simulated
servo, --validate on a step run, --save round trip, exit 2 with one-line errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.signal as sig
from click.testing import CliRunner

from sysid.cli import cli
from sysid.io.model import read_tf_model as load_model

FS = 500.0
NUM, DEN = [1394.0], [1.0, 62.2, 1461.0]


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def _servo(u_fine, up):
    dn, dd, _ = sig.cont2discrete((NUM, DEN), 1 / (FS * up), method="foh")
    return sig.lfilter(np.ravel(dn), dd, u_fine)[::up]


def _write(path, u, y):
    t = np.arange(u.size) / FS
    lines = ["time,cmd [deg],pos [deg],other [V]"]
    lines += [f"{a:.4f},{b:.5f},{c:.5f},0" for a, b, c in zip(t, u, y)]
    path.write_text("\n".join(lines) + "\n")
    return path


def write_sweep(path, T=30.0, tail=2.0, up=4, unrelated=False):
    rng = np.random.default_rng(0)
    fu = FS * up
    t = np.arange(int(round(fu * (T + tail)))) / fu
    fade = np.clip(np.minimum(t, T - t) / 0.5, 0, 1) ** 2 * (t < T)
    u = 15.0 * sig.chirp(t, 0.1, T, 10.0, method="logarithmic") * fade
    y = _servo(u, up) + 0.05 * rng.standard_normal(u[::up].size)
    if unrelated:
        y = rng.standard_normal(y.size)
    return _write(path, u[::up], y)


def write_step(path, up=10):
    rng = np.random.default_rng(1)
    t = np.arange(int(FS * up * 3.0)) / (FS * up)
    u = 10.0 * (t >= 1.0)
    y = _servo(u, up) + 0.05 * rng.standard_normal(u[::up].size)
    return _write(path, u[::up], y)


@pytest.fixture(scope="module")
def sweep_csv(tmp_path_factory):
    return write_sweep(tmp_path_factory.mktemp("tfest") / "sweep.csv")


@pytest.fixture(scope="module")
def step_csv(tmp_path_factory):
    return write_step(tmp_path_factory.mktemp("tfest") / "step.csv")


def test_json_keys_and_values(sweep_csv):
    res = run("tfest", sweep_csv, "--input", "cmd", "--output", "pos", "--poles", 2,
              "--zeros", 0, "--fmin", 0.5, "--fmax", 8, "--json")
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    for key in ("num", "den", "fit_percent", "num_std", "den_std", "poles", "zeros", "modes",
                "dc_gain", "delay_s", "band", "converged", "validation"):
        assert key in d, key
    assert d["den"][0] == 1.0 and len(d["den"]) == 3 and len(d["num"]) == 1
    np.testing.assert_allclose(d["num"] + d["den"][1:], [1394, 62.2, 1461], rtol=3e-3)
    assert d["fit_percent"] > 95
    assert d["converged"] is True and d["validation"] is None
    assert 0.5 <= d["band"][0] < d["band"][1] <= 8.0
    (mode,) = d["modes"]
    assert mode["freq_hz"] == pytest.approx(np.sqrt(1461) / (2 * np.pi), rel=2e-3)
    assert mode["zeta"] == pytest.approx(62.2 / (2 * np.sqrt(1461)), rel=3e-3)
    assert d["dc_gain"] == pytest.approx(1394 / 1461, rel=2e-3)
    assert len(d["poles"]) == 2 and d["zeros"] == []


def test_validate_and_save(sweep_csv, step_csv, tmp_path):
    model = tmp_path / "models" / "servo.toml"
    res = run("tfest", sweep_csv, "--input", "cmd", "--output", "pos", "--poles", 2,
              "--zeros", 0, "--fmin", 0.5, "--fmax", 8, "--validate", step_csv,
              "--save", model, "--json")
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    v = d["validation"]
    assert v["time_fit_percent"] > 97
    assert v["step"]["measured"]["overshoot_percent"] == pytest.approx(
        v["step"]["model"]["overshoot_percent"], abs=0.5)
    assert v["step"]["measured"]["rise_time_s"] == pytest.approx(0.0659, rel=0.05)
    m = load_model(model)
    assert list(m.num) == d["num"] and list(m.den) == d["den"]
    assert m.input == "cmd" and m.output == "pos" and m.input_unit == "deg"
    assert m.source["path"] == str(sweep_csv)


def test_table_output_and_delay(sweep_csv):
    res = run("tfest", sweep_csv, "--input", "cmd", "--output", "pos", "--poles", 2,
              "--zeros", 1, "--fmin", 0.5, "--fmax", 8, "--delay", "auto")
    assert res.exit_code == 0, res.output
    assert "den s^1:" in res.output and "num s^1:" in res.output
    assert "delay:" in res.output and "fit:" in res.output and "converged" in res.output


def test_help_has_an_example():
    res = run("tfest", "--help")
    assert res.exit_code == 0 and "Example: sysid tfest" in res.output


@pytest.mark.parametrize("args,pattern", [
    (["--poles", 2, "--zeros", 3], "more zeros (3) than poles (2)"),
    (["--poles", 2, "--zeros", 0, "--delay", "soon"], "invalid delay 'soon'"),
    (["--poles", 2, "--zeros", 0, "--fmin", 300, "--fmax", 400], "band 300..400 Hz must lie inside 0..250 Hz"),
])
def test_bad_options_exit_2(sweep_csv, tmp_path, args, pattern):
    model = tmp_path / "m.toml"
    res = run("tfest", sweep_csv, "--input", "cmd", "--output", "pos", *args, "--save", model)
    assert res.exit_code == 2
    assert res.stderr.startswith("error: ") and pattern in res.stderr
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not model.exists()
    assert res.stdout == ""


def test_missing_channel_and_file(sweep_csv, tmp_path):
    res = run("tfest", sweep_csv, "--input", "cmd", "--output", "nope", "--poles", 2,
              "--zeros", 0)
    assert res.exit_code == 2 and "no channel 'nope'" in res.stderr and "sweep.csv" in res.stderr
    res = run("tfest", tmp_path / "absent.csv", "--input", "cmd", "--output", "pos",
              "--poles", 2, "--zeros", 0)
    assert res.exit_code == 2 and "absent.csv" in res.stderr


def test_no_coherent_data_is_an_error(tmp_path):
    f = write_sweep(tmp_path / "noise.csv", T=10.0, unrelated=True)
    res = run("tfest", f, "--input", "cmd", "--output", "pos", "--poles", 2, "--zeros", 0,
              "--fmin", 0.5, "--fmax", 8, "--json")
    assert res.exit_code == 2
    assert "no coherent data" in res.stderr and "noise.csv" in res.stderr
    assert res.stdout == ""


def test_validate_run_without_step_reports_time_fit_only(sweep_csv):
    res = run("tfest", sweep_csv, "--input", "cmd", "--output", "pos", "--poles", 2,
              "--zeros", 0, "--fmin", 0.5, "--fmax", 8, "--validate", sweep_csv, "--json")
    assert res.exit_code == 0, res.output
    v = json.loads(res.stdout)["validation"]
    assert v["time_fit_percent"] > 97 and v["step"] is None
    assert "no step found" in v["step_note"]


def test_validation_run_without_time_base_needs_fs(sweep_csv, step_csv, tmp_path):
    lines = step_csv.read_text().splitlines()
    no_time = tmp_path / "step_no_time.csv"
    no_time.write_text("\n".join(",".join(ln.split(",")[1:]) for ln in lines) + "\n")
    args = ["tfest", sweep_csv, "--input", "cmd", "--output", "pos", "--poles", 2, "--zeros", 0,
            "--fmin", 0.5, "--fmax", 8, "--validate", no_time, "--json"]
    res = run(*args)
    assert res.exit_code == 2 and "step_no_time.csv" in res.stderr and "--fs" in res.stderr
    res = run(*args, "--fs", FS)
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["validation"]["time_fit_percent"] > 97


# --------------------------------------------------------------------------
# model comparison from the command line (--compare)
# --------------------------------------------------------------------------
def test_compare_candidates_table_and_preference(sweep_csv, step_csv):
    res = run("tfest", sweep_csv, "--input", "cmd", "--output", "pos", "--poles", 2,
              "--zeros", 0, "--fmin", 0.5, "--fmax", 8, "--compare", "with zero=2/1",
              "--validate", step_csv, "--json")
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    # top-level keys stay those of the --poles/--zeros model
    assert len(d["num"]) == 1 and len(d["den"]) == 3
    np.testing.assert_allclose(d["num"] + d["den"][1:], [1394, 62.2, 1461], rtol=3e-3)
    c = d["comparison"]
    assert c["preferred"] == "2p0z"                  # the true servo has no zero
    assert "rule: prefer the simpler model" in c["reason"] and "validation run" in c["reason"]
    names = [r["name"] for r in c["table"]]
    assert names == ["2p0z", "with zero", "measured (validation run)"]
    rows = {r["name"]: r for r in c["table"]}
    assert (rows["with zero"]["poles"], rows["with zero"]["zeros"]) == (2, 1)
    assert len(rows["with zero"]["num"]) == 2
    for name in ("2p0z", "with zero"):
        for key in ("frf_fit_percent", "sweep_time_fit_percent", "validation_time_fit_percent",
                    "overshoot_percent", "rise_time_s", "settling_time_s"):
            assert isinstance(rows[name][key], float), (name, key)
        assert rows[name]["validation_time_fit_percent"] > 97
    assert rows["2p0z"]["preferred"] is True and rows["with zero"]["preferred"] is False
    assert rows["measured (validation run)"]["rise_time_s"] == pytest.approx(0.0659, rel=0.05)
    assert d["validation"]["time_fit_percent"] == rows["2p0z"]["validation_time_fit_percent"]
    assert [m["name"] for m in c["models"]] == ["2p0z", "with zero"]


def test_compare_text_output(sweep_csv):
    res = run("tfest", sweep_csv, "--input", "cmd", "--output", "pos", "--poles", 2,
              "--zeros", 0, "--fmin", 0.5, "--fmax", 8, "--compare", "2/1")
    assert res.exit_code == 0, res.output
    assert "model comparison:" in res.output and "name 2p1z" in res.output
    assert "2p0z preferred" in res.output and "lowest AICc" in res.output   # was the sweep fit


@pytest.mark.parametrize("spec", ["2", "two/1", "2/x", "=/"])
def test_compare_bad_spec_exit_2(sweep_csv, spec):
    res = run("tfest", sweep_csv, "--input", "cmd", "--output", "pos", "--poles", 2,
              "--zeros", 0, "--compare", spec, "--json")
    assert res.exit_code == 2 and res.stdout == ""
    assert res.stderr.startswith("error: invalid --compare") and "POLES/ZEROS" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_compare_candidate_with_more_zeros_than_poles_exit_2(sweep_csv, tmp_path):
    model = tmp_path / "m.toml"
    res = run("tfest", sweep_csv, "--input", "cmd", "--output", "pos", "--poles", 2,
              "--zeros", 0, "--compare", "2/3", "--save", model)
    assert res.exit_code == 2 and "more zeros (3) than poles (2)" in res.stderr
    assert not model.exists() and res.stdout == ""


def test_compare_on_incoherent_data_exit_2(tmp_path):
    f = write_sweep(tmp_path / "noise.csv", T=10.0, unrelated=True)
    res = run("tfest", f, "--input", "cmd", "--output", "pos", "--poles", 2, "--zeros", 0,
              "--fmin", 0.5, "--fmax", 8, "--compare", "2/1", "--json")
    assert res.exit_code == 2 and "no coherent data" in res.stderr and res.stdout == ""


def test_constant_output_error_names_the_file(tmp_path):
    t = np.arange(5000) / FS
    u = 15.0 * np.sin(2 * np.pi * 2.0 * t)
    f = _write(tmp_path / "stuck.csv", u, np.ones_like(u))
    res = run("tfest", f, "--input", "cmd", "--output", "pos", "--poles", 2, "--zeros", 0,
              "--json")
    assert res.exit_code == 2 and res.stdout == ""
    assert res.stderr.startswith("error: ") and "stuck.csv" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_a_bad_validation_file_is_named_alone(sweep_csv, tmp_path):
    """An error in the --validate file names that file, not 'sweep.csv: step.csv: ...'."""
    step = tmp_path / "step_no_time.csv"
    step.write_text("cmd [deg],pos [deg]\n" + "".join(f"{k % 2},{k % 2}\n" for k in range(200)))
    res = run("tfest", sweep_csv, "--input", "cmd", "--output", "pos", "--poles", 2,
              "--zeros", 0, "--validate", step)
    assert res.exit_code == 2
    line = res.stderr.strip()
    assert line.count("\n") == 0 and line.startswith(f"error: {step}: no time column"), line
    assert str(sweep_csv) not in line
