"""CLI contract of ``sysid logdec``: JSON keys and values, exit 2 with one-line errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from sysid.cli import cli

FS = 100.0


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def write_dwell_csv(path, z1=0.04, f1=1.4, *, stop=6.0, duration=30.0, noise=0.003,
                    grow=False, input_stops=True):
    """Dwell at f1 until ``stop``, then free decay of mode 1 plus a ringing
    10.3 Hz mode, offset 120 ue, white noise; ``time`` column in s."""
    rng = np.random.default_rng(0)
    t = np.arange(int(duration * FS)) / FS
    tau = t - stop
    free = tau >= 0
    s = -1.0 if grow else 1.0
    wd = 2 * math.pi * f1 * math.sqrt(1 - z1**2)
    y = np.where(free, np.exp(-s * z1 * 2 * math.pi * f1 * tau), 1.0) * np.cos(wd * tau)
    y += np.where(free, 0.1 * np.exp(-0.003 * 2 * math.pi * 10.3 * tau)
                  * np.sin(2 * math.pi * 10.3 * tau), 0.0)
    y = 50.0 * y + 120.0 + 50.0 * noise * rng.standard_normal(t.size)
    u = np.sin(wd * tau)
    if input_stops:
        u = np.where(free, 0.0, u)
    lines = ["time,cmd [V],strain [ue]"]
    lines += [f"{a:.4f},{b:.6f},{c:.6f}" for a, b, c in zip(t, u, y)]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_logdec_json(tmp_path):
    p = write_dwell_csv(tmp_path / "dwell.csv")
    r = run("logdec", p, "--channel", "strain", "--input", "cmd", "--json")
    assert r.exit_code == 0, r.output + r.stderr
    out = json.loads(r.stdout)
    for key in ("zeta", "zeta_std", "zeta_each", "freq_hz", "n_peaks", "t_start",
                "freq_natural_hz", "zeta_fit", "zeta_unfiltered", "band"):
        assert key in out
    assert out["zeta"] == pytest.approx(0.04, rel=0.015)
    assert out["zeta_fit"] == pytest.approx(0.04, rel=0.015)
    assert out["freq_natural_hz"] == pytest.approx(1.4, rel=0.005)
    assert out["freq_hz"] == pytest.approx(1.4 * math.sqrt(1 - 0.04**2), rel=0.005)
    assert out["n_peaks"] == len(out["peaks"]) >= 6
    assert len(out["zeta_each"]) >= out["n_peaks"] - 3
    assert 6.0 < out["t_start"] < 7.5 and out["t_stop"] == pytest.approx(6.0, abs=0.02)
    assert out["band"] == [None, pytest.approx(3.5, rel=0.01)]
    assert out["offset"] == pytest.approx(120.0, abs=0.2)
    assert out["zeta_std"] > 0


def test_logdec_envelope_start_and_band(tmp_path):
    p = write_dwell_csv(tmp_path / "dwell.csv")
    r = run("logdec", p, "--channel", "strain", "--fmin", "0.5", "--fmax", "4", "--json")
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["band"] == [0.5, 4.0]
    assert out["params"]["stop_from"] == "envelope"
    assert out["zeta"] == pytest.approx(0.04, rel=0.02)
    r = run("logdec", p, "--channel", "strain", "--start", "8.0", "--json")
    out = json.loads(r.stdout)
    assert r.exit_code == 0 and out["t_start"] == pytest.approx(8.0, abs=0.02)
    assert out["zeta"] == pytest.approx(0.04, rel=0.02)


def test_logdec_human_table(tmp_path):
    p = write_dwell_csv(tmp_path / "dwell.csv")
    r = run("logdec", p, "--channel", "strain", "--input", "cmd")
    assert r.exit_code == 0, r.stderr
    assert "zeta (log decrement)" in r.stdout and "natural frequency" in r.stdout
    assert "1.4" in r.stdout


def test_logdec_negative_damping_reported(tmp_path):
    p = write_dwell_csv(tmp_path / "flutter.csv", z1=0.01, duration=16.0, grow=True)
    r = run("logdec", p, "--channel", "strain", "--input", "cmd", "--json")
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["zeta"] == pytest.approx(-0.01, rel=0.05)
    assert out["stable"] is False


@pytest.mark.parametrize("args, message", [
    (["--channel", "nope"], "no channel 'nope'"),
    (["--channel", "strain", "--fmax", "80"], r"band 0..80 Hz must lie inside 0..50 Hz \(the Nyquist"),
    (["--channel", "strain", "--fmin", "3", "--fmax", "2"], r"band \[3, 2\] Hz"),
    (["--channel", "strain", "--start", "15"], r"no decay above the noise floor in channel 'strain'"),
    (["--channel", "strain", "--start", "20"], r"no decay above the noise floor in channel 'strain'"),
    (["--channel", "strain", "--start", "29.5"], r"decay of channel 'strain' of \S*dwell.csv too short"),
])
def test_logdec_bad_input_exit_2(tmp_path, args, message):
    import re

    p = write_dwell_csv(tmp_path / "dwell.csv")
    r = run("logdec", p, *args, "--json")
    assert r.exit_code == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and "Traceback" not in r.stderr
    assert re.search(message, lines[0])


def test_logdec_input_never_stops(tmp_path):
    p = write_dwell_csv(tmp_path / "steady.csv", input_stops=False)
    r = run("logdec", p, "--channel", "strain", "--input", "cmd")
    assert r.exit_code == 2
    assert "input channel 'cmd' of " in r.stderr and "steady.csv is still active" in r.stderr


def test_logdec_missing_file(tmp_path):
    r = run("logdec", tmp_path / "nope.csv", "--channel", "strain")
    assert r.exit_code == 2 and "nope.csv" in r.stderr


def test_logdec_help_has_example():
    r = run("logdec", "--help")
    assert r.exit_code == 0 and "Example: sysid logdec" in r.stdout


def test_logdec_no_filter_is_the_plain_decrement(tmp_path):
    p = write_dwell_csv(tmp_path / "dwell.csv")
    r = run("logdec", p, "--channel", "strain", "--input", "cmd", "--no-filter", "--json")
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["band"] is None and out["zeta_unfiltered"] == out["zeta"]
    filtered = json.loads(run("logdec", p, "--channel", "strain", "--input", "cmd",
                              "--json").stdout)
    assert out["zeta"] == pytest.approx(filtered["zeta_unfiltered"], rel=0.05)
    assert abs(out["zeta"] / 0.04 - 1) > abs(filtered["zeta"] / 0.04 - 1)


def test_logdec_picks_the_stopping_surface_of_four_inputs(tmp_path):
    """The demo's dwell runs log four surface inputs; only aileron_out dwells
    and stops. Without --input, logdec used to take the idle elevator and
    refuse the run ("still active at the end")."""
    import sysid
    from sysid.io.parquet import write

    rng = np.random.default_rng(1)
    z1, f1, stop = 0.03, 1.4, 6.0
    t = np.arange(int(30 * FS)) / FS
    tau = t - stop
    free = tau >= 0
    wd = 2 * math.pi * f1 * math.sqrt(1 - z1**2)
    y = 50.0 * np.where(free, np.exp(-z1 * 2 * math.pi * f1 * tau), 1.0) * np.cos(wd * tau)
    y += 120.0 + 0.15 * rng.standard_normal(t.size)
    names = ["elevator", "aileron_in", "aileron_out", "gust_vane"]
    cols = [4.0 * np.where(free, 0.0, np.sin(wd * tau)) if n == "aileron_out"
            else 0.04 * rng.standard_normal(t.size) for n in names]
    rec = sysid.Record(np.column_stack(cols + [y]), FS,
                       [sysid.Channel(n, "deg", "input") for n in names]
                       + [sysid.Channel("strain", "ustrain", "output")], kind="dwell", id="dwell")
    p = tmp_path / "dwell.parquet"
    write(rec, p)
    r = run("logdec", p, "--channel", "strain", "--json")
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["params"]["stop_from"] == "input:aileron_out"
    assert out["t_stop"] == pytest.approx(stop, abs=0.02)
    assert out["zeta"] == pytest.approx(z1, rel=0.01)
    assert out["freq_natural_hz"] == pytest.approx(f1, rel=0.005)
    assert out["params"]["zeta_std_from"] in ("regression", "disturbance propagation")


def test_logdec_constant_channel_exit_2(tmp_path):
    p = tmp_path / "flat.csv"
    p.write_text("time,strain\n" + "".join(f"{k / FS:.2f},3.0\n" for k in range(2000)))
    r = run("logdec", p, "--channel", "strain", "--json")
    assert r.exit_code == 2 and r.stdout == ""
    assert r.stderr.startswith("error:") and "flat.csv is constant" in r.stderr


def test_logdec_json_names_damped_frequency_and_estimate_count(tmp_path):
    p = write_dwell_csv(tmp_path / "dwell.csv")
    out = json.loads(run("logdec", p, "--channel", "strain", "--input", "cmd", "--json").stdout)
    assert out["freq_damped_hz"] == out["freq_hz"]
    assert out["freq_damped_hz"] == pytest.approx(1.4 * math.sqrt(1 - 0.04**2), rel=0.002)
    assert out["n_each"] == len(out["zeta_each"]) >= 3
    assert out["zeta_each_mean"] == pytest.approx(np.mean(out["zeta_each"]), rel=1e-12)
    assert out["zeta_each_std"] == pytest.approx(np.std(out["zeta_each"], ddof=1), rel=1e-12)
