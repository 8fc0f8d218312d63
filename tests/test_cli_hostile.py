"""``sysid run`` options and manifests that used to end in an internal error: a
manifest nested thousands deep, a scheduler address that is not one. Each is one
``error:`` line naming what was wrong, exit 2, nothing written."""

from __future__ import annotations

import json
import threading

import numpy as np
import pytest
from click.testing import CliRunner

from sysid.campaign.watch import watch
from sysid.cli import cli

MANIFEST = """name = "tiny"
[[runs]]
id = "r1"
file = "raw/r1.csv"
kind = "random"
[[analyses]]
type = "psd"
runs = ["r1"]
channel = "y"
"""


@pytest.fixture
def tiny(tmp_path):
    """A campaign of one random-input run and one PSD."""
    folder = tmp_path / "experiments" / "tiny"
    (folder / "raw").mkdir(parents=True)
    rng = np.random.default_rng(0)
    t = np.arange(2000) / 100.0
    u = rng.standard_normal(t.size)
    y = np.convolve(u, [0.5, 0.3, 0.2], "same")
    lines = ["t,u,y"] + [f"{a:.2f},{b:.6f},{c:.6f}" for a, b, c in zip(t, u, y)]
    (folder / "raw" / "r1.csv").write_text("\n".join(lines) + "\n")
    (folder / "campaign.toml").write_text(MANIFEST)
    return folder


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def error_line(res) -> str:
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    assert "internal error" not in lines[0] and "Traceback" not in res.output
    return lines[0]


def nothing_written(folder) -> bool:
    return not any((folder / d).exists() for d in ("store", "results")) and not (
        folder.parent.parent / "reports").exists()


DEEP = 5000


@pytest.mark.parametrize("where, text", [
    ("arrays at the top level", "x = " + "[" * DEEP + "]" * DEEP + "\n" + MANIFEST),
    ("inline tables at the top level", "x = " + "{a = " * DEEP + "1" + "}" * DEEP + "\n"
     + MANIFEST),
    ("inline tables in an analysis key", MANIFEST + "band = " + "{a = " * DEEP + "1"
     + "}" * DEEP + "\n"),
    ("arrays in a run's tags", MANIFEST.replace(
        'kind = "random"\n', 'kind = "random"\ntags = { q = ' + "[" * DEEP + "]" * DEEP
        + " }\n")),
])
def test_a_manifest_nested_thousands_deep_is_one_error_line(tiny, where, text):
    (tiny / "campaign.toml").write_text(text)
    line = error_line(run("run", tiny, "--json"))
    assert "campaign.toml" in line and "nested too deep" in line
    assert nothing_written(tiny)


def test_a_manifest_nested_thousands_deep_under_watch_is_a_cycle_error(tiny):
    (tiny / "campaign.toml").write_text("x = " + "[" * DEEP + "]" * DEEP + "\n" + MANIFEST)
    cycles = []
    stop = threading.Event()
    watch(tiny, interval=0.1, settle=0, max_cycles=1, stop=stop, on_cycle=cycles.append)
    [cycle] = cycles
    assert cycle.result is None and "nested too deep" in cycle.message


@pytest.mark.parametrize("address, says", [
    ("bogus://x", "unknown scheme 'bogus'"),
    ("notanaddress", "not an address with a port number"),
    ("tcp://127.0.0.1:99999", "port 99999 is not in 1..65535"),
    ("tcp://127.0.0.1:0", "port 0 is not in 1..65535"),
    ("tcp://:8786", "no host"),
    ("inproc://x", "unknown scheme 'inproc'"),
])
def test_a_scheduler_address_that_is_not_one_is_refused_before_connecting(
        tiny, address, says):
    pytest.importorskip("distributed")          # the 'dask' extra
    line = error_line(run("run", tiny, "--scheduler", address, "--json"))
    assert line.startswith(f"error: --scheduler {address}: ") and says in line
    assert nothing_written(tiny)


def test_a_valid_looking_address_still_goes_on_to_connect(tiny, monkeypatch):
    distributed = pytest.importorskip("distributed")
    tried = []

    def client(address, timeout=None):
        tried.append(address)
        raise OSError("Timed out trying to connect")

    monkeypatch.setattr(distributed, "Client", client)
    line = error_line(run("run", tiny, "--scheduler", "tcp://127.0.0.1:8786", "--json"))
    assert tried == ["tcp://127.0.0.1:8786"] and "cannot connect" in line


def test_the_tiny_campaign_itself_runs(tiny):
    res = run("run", tiny, "--no-report", "--json")
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["failed"] == 0


def test_a_model_file_nested_too_deep_is_one_error_line(tmp_path):
    """A grey-box or transfer-function model file nested 5000 deep: exit 2, one line (was an
    internal RecursionError)."""
    from sysid.cli import cli

    deep = "x = " + "[" * 5000 + "]" * 5000 + "\n"
    run = tmp_path / "run.csv"
    run.write_text("time,u,y\n" + "".join(f"{k / 100},{k % 7},{k % 5}\n" for k in range(200)))
    for name, args in (("m.toml", ["greybox", "{m}", str(run)]),
                       ("m.json", None)):
        m = tmp_path / name
        m.write_text(deep if name.endswith(".toml") else "[" * 100000 + "]" * 100000)
        if args is None:
            from sysid.errors import FormatError
            from sysid.io import read_model

            with pytest.raises(FormatError, match="m.json: not a valid model file"):
                read_model(m)
            continue
        r = CliRunner().invoke(cli, [a.format(m=m) for a in args])
        assert r.exit_code == 2, r.output
        assert r.stderr.startswith(f"error: {m}: not a valid TOML model file (arrays or tables "
                                   "nested too deep)") and r.stderr.count("\n") == 1
