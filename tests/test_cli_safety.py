"""Command-line safety (issue 11): one set of parameter checks for every command,
outputs checked before any work, a closed pipe, the demo never overwrites edits."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from sysid.cli import cli


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    import scipy.signal as sig

    fs, T = 200.0, 20.0
    t = np.arange(int(fs * T)) / fs
    u = sig.chirp(t, 0.5, T, 20.0)
    dn, dd, _ = sig.cont2discrete(([400.0], [1.0, 20.0, 400.0]), 1 / fs, method="foh")
    y = sig.lfilter(np.ravel(dn), dd, u) + 1e-3 * np.random.default_rng(0).standard_normal(t.size)
    p = tmp_path_factory.mktemp("cli") / "sweep.csv"
    p.write_text("time,cmd,pos\n" + "".join(f"{a:.4f},{b:.6f},{c:.6f}\n"
                                            for a, b, c in zip(t, u, y)))
    return p


def one_error(res, *needles):
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    for n in needles:
        assert n in lines[0], lines[0]


def test_band_above_nyquist_is_refused_alike_by_every_command(sweep, tmp_path):
    msg = "band 0..150 Hz must lie inside 0..100 Hz"
    one_error(run("frf", sweep, "--input", "cmd", "--output", "pos", "--fmax", 150), msg,
              str(sweep))
    one_error(run("tfest", sweep, "--input", "cmd", "--output", "pos", "--poles", 2,
                  "--zeros", 0, "--fmax", 150), msg, str(sweep))
    one_error(run("psd", sweep, "--fmax", 150), msg, str(sweep))


def test_channel_both_input_and_output_and_repeated_outputs(sweep):
    one_error(run("frf", sweep, "--input", "cmd", "--output", "cmd"),
              "'cmd' is both the input and an output")
    one_error(run("frf", sweep, "--input", "cmd", "--output", "pos", "--output", "pos"),
              "repeats a value")


def test_delay_longer_than_the_run(sweep):
    one_error(run("tfest", sweep, "--input", "cmd", "--output", "pos", "--poles", 2,
                  "--zeros", 0, "--delay", "1e9"), "delay 1e+09 s is not shorter than the run")


def test_sample_rate_bounds_are_the_same_everywhere(sweep):
    for cmd in (["info", sweep], ["ingest", sweep, "--out", sweep.parent / "st"]):
        res = run(*cmd, "--fs", "1e-320")
        assert res.exit_code == 2 and "--fs" in res.stderr and "1e-06" in res.stderr


def test_outputs_are_checked_before_anything_is_written(sweep, tmp_path):
    table = tmp_path / "a.csv"
    one_error(run("psd", sweep, "--out", table, "--plot", "/dev/null/p.png"),
              "/dev/null is not a folder")
    assert not table.exists()                             # all outputs or none
    one_error(run("greybox", tmp_path / "m.toml", sweep, "--out", tmp_path / "x.xyz"),
              "--out model must end in .toml")
    one_error(run("tfest", sweep, "--input", "cmd", "--output", "pos", "--poles", 2,
                  "--zeros", 0, "--save", tmp_path / "m.xyz"), "--save model must end in")
    assert not list(tmp_path.iterdir())


def test_a_closed_pipe_ends_quietly(sweep):
    proc = subprocess.run(f"{sys.executable} -m sysid info {sweep} --json | head -c 1",
                          shell=True, capture_output=True, text=True)
    assert "Broken pipe" not in proc.stderr and "error" not in proc.stderr
    code = subprocess.run([sys.executable, "-c", "import sys, subprocess; "
                           f"p = subprocess.Popen([sys.executable, '-m', 'sysid', 'info', "
                           f"{str(sweep)!r}], stdout=subprocess.PIPE, stderr=subprocess.PIPE); "
                           "p.stdout.close(); err = p.stderr.read(); "
                           "sys.exit(0 if p.wait() == 0 and not err else 1)"])
    assert code.returncode == 0


def test_demo_refuses_to_overwrite_edited_files(tmp_path):
    from sysid.demo import write_demo
    from sysid.errors import ParameterError

    folder = write_demo(tmp_path)
    manifest = folder / "campaign.toml"
    raw = folder / "raw" / "servo_step.csv"
    manifest.write_text(manifest.read_text() + "\n# my notes\n")
    raw_bytes = raw.read_bytes()
    raw.write_bytes(raw_bytes.replace(b"\n", b"\r\n", 1))
    with pytest.raises(ParameterError,
                       match=r"differs from the demo's own file \(and 1 more: raw/servo_step.csv\)"):
        write_demo(tmp_path)
    assert manifest.read_text().endswith("# my notes\n")        # nothing was overwritten
    assert not list(folder.parent.glob(".demo.*"))             # nor half-written
    write_demo(tmp_path, force=True)
    assert not manifest.read_text().endswith("# my notes\n") and raw.read_bytes() == raw_bytes
    write_demo(tmp_path)                                      # unchanged: nothing to refuse


def test_hammer_on_a_record_without_hits_is_a_clear_error(tmp_path):
    t = np.arange(4000) / 200.0
    (tmp_path / "dwell.csv").write_text("time,cmd,strain\n" + "".join(
        f"{a:.4f},{np.sin(2 * np.pi * 1.4 * a):.6f},{0.5 * np.sin(2 * np.pi * 1.4 * a - 1):.6f}\n"
        for a in t))
    res = run("hammer", tmp_path / "dwell.csv", "--force", "cmd", "--response", "strain")
    one_error(res, str(tmp_path / "dwell.csv"))
    assert "internal error" not in res.stderr
