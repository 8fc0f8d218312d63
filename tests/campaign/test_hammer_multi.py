"""The ``hammer-multi`` analysis: one multi-reference estimate over the selected runs."""

from __future__ import annotations

import json

import pytest
import tomli_w
from click.testing import CliRunner

from sysid.cli import cli
from sysid.io import csv

from ..conftest import MULTIREF_MODES


@pytest.fixture
def campaign(multiref_runs, tmp_path):
    folder = tmp_path / "experiments" / "gvt"
    (folder / "raw").mkdir(parents=True)
    runs = []
    for r in multiref_runs:
        csv.write(r, folder / "raw" / f"{r.id}.csv")
        runs.append({"id": r.id, "file": f"raw/{r.id}.csv", "kind": "impact",
                     "tags": {"reference": r.id}})
    analyses = [
        {"id": "gvt", "type": "hammer", "select": {"kind": "impact"}, "force": "F",
         "response": ["a1", "a2", "a3"]},
        {"id": "gvt-multi", "type": "hammer-multi", "select": {"kind": "impact"},
         "force": "F", "response": ["a1", "a2", "a3"]},
    ]
    (folder / "campaign.toml").write_text(tomli_w.dumps(
        {"name": "gvt", "runs": runs, "analyses": analyses}))
    return folder


def test_one_multi_reference_entry_beside_the_per_run_ones(campaign):
    res = CliRunner().invoke(cli, ["run", str(campaign), "--json"], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["failed"] == 0
    per_run = [a for a in out["analyses"] if a["id"] == "gvt"]
    assert sorted(a["run"] for a in per_run) == ["ref1", "ref2"]   # unchanged contract
    assert all(a["runs"] == [a["run"]] for a in per_run)
    [multi] = [a for a in out["analyses"] if a["id"] == "gvt-multi"]
    assert multi["type"] == "hammer-multi" and multi["runs"] == ["ref1", "ref2"]
    r = multi["result"]
    assert [x["reference"] for x in r["references"]] == ["ref1:F", "ref2:F"]
    assert len(r["modes"]) == 3
    for m, (fn, z) in zip(r["modes"], MULTIREF_MODES):
        assert m["freq_hz"] == pytest.approx(fn, rel=2e-3)
        assert m["zeta"] == pytest.approx(z, rel=0.10)
    # the per-run entry of the reference near the node misses the 102 Hz mode
    [near] = [a for a in per_run if a["run"] == "ref1"]
    assert len(near["result"]["modes"]) == 2
    assert (campaign / "results" / "gvt-multi" / "all" / "summary.json").is_file()
