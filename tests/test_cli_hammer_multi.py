"""`sysid hammer A B ...`: one file per reference of a roving-hammer test."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from sysid import Record
from sysid.cli import cli
from sysid.io import csv

from .conftest import MULTIREF_MODES, multiref_run

ARGS = ["--force", "F", "--response", "a1", "--response", "a2", "--response", "a3"]


def hammer(*args):
    return CliRunner().invoke(cli, ["hammer", *map(str, args)])


@pytest.fixture(scope="module")
def two_files(multiref_runs, tmp_path_factory):
    d = tmp_path_factory.mktemp("multiref")
    paths = [d / "ref1.csv", d / "ref2.csv"]
    for r, p in zip(multiref_runs, paths):
        csv.write(r, p)
    return paths


def test_two_files_two_references_three_modes(two_files, tmp_path):
    out = tmp_path / "frf.csv"
    r = hammer(*two_files, *ARGS, "--out", out, "--json")
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert [x["reference"] for x in s["references"]] == ["ref1:F", "ref2:F"]
    assert s["hits_detected"] == s["hits_used"] == 6 and s["rejected"] == []
    assert len(s["modes"]) == 3 and out.is_file()
    for m, (fn, z) in zip(s["modes"], MULTIREF_MODES):
        assert m["freq_hz"] == pytest.approx(fn, rel=2e-3)
        assert m["zeta"] == pytest.approx(z, rel=0.10)
    assert s["participation"][1]["ref1:F"] < 0.05    # the node
    text = hammer(*two_files, *ARGS)
    assert text.exit_code == 0
    assert text.stdout.startswith("2 references: ref1:F")
    assert "ref1:F alone: 2 modes" in text.stdout


@pytest.mark.parametrize("bad, match", [
    ("fs", "sampled at 2048 Hz"),
    ("force", "no channel 'F'"),
])
def test_bad_second_file_is_named_and_nothing_written(two_files, tmp_path, bad, match):
    r = multiref_run(1, 2, fs=2048.0) if bad == "fs" else None
    if bad == "force":
        good = multiref_run(1, 2)
        r = Record(good.data, good.fs, ["hammer", "a1", "a2", "a3"], kind="impact")
    other = tmp_path / "other.csv"
    csv.write(r, other)
    out = tmp_path / "frf.csv"
    res = hammer(two_files[0], other, *ARGS, "--out", out, "--json")
    assert res.exit_code == 2 and res.stdout == ""
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert str(other) in lines[0] and match in lines[0]
    assert not out.exists()
