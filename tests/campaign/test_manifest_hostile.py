"""Hostile and careless manifests (issue 19, items 1, 3, 4, 5 and 6): refused at load
with one ``error:`` line naming the key, or run in a consistent way."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from click.testing import CliRunner

from sysid import campaign
from sysid.campaign.planner import dependency_order
from sysid.cli import cli
from sysid.errors import ManifestError

from .conftest import make_campaign

RUN = '[[runs]]\nid = "r"\nfile = "raw/r.csv"\n'
PSD = '[[analyses]]\ntype = "psd"\nruns = ["r"]\nchannel = "y"\n'


@pytest.fixture
def root(tmp_path):
    r = tmp_path / "experiments" / "camp"
    (r / "raw").mkdir(parents=True)
    t = np.arange(200) / 100
    (r / "raw" / "r.csv").write_text("time,y\n" + "".join(f"{a:.2f},{np.sin(a):.5f}\n"
                                                          for a in t))
    return r


def refused(root: Path, manifest: str, match: str) -> str:
    """Load and ``sysid run`` both refuse ``manifest``: one error line, exit 2, nothing written."""
    (root / "campaign.toml").write_text(manifest, encoding="utf-8")
    with pytest.raises(ManifestError, match=match):
        campaign.load(root)
    res = CliRunner().invoke(cli, ["run", str(root)])
    assert res.exit_code == 2, res.output
    assert res.stderr.startswith("error: ") and res.stderr.count("\n") == 1
    assert "internal error" not in res.stderr and "Traceback" not in res.stderr
    assert not (root / "results").exists() and not (root / "store").exists()
    assert not (root.parent.parent / "reports").exists()
    assert sorted(p.name for p in root.parent.parent.iterdir()) == ["experiments"]
    return res.stderr


# ---- item 1: the campaign name names reports/NAME/ ------------------------
@pytest.mark.parametrize("name", ["../../R", "..", ".", "", "a/b", "/tmp/abs", "a\\b",
                                  "a\x00b", "a\nb", " pad", "x" * 101, "é" * 51])
def test_a_campaign_name_that_is_not_a_plain_name_is_refused(root, name):
    err = refused(root, f"name = {json.dumps(name)}\n" + RUN, r"key 'name'")
    assert "key 'name'" in err and "campaign name" in err


def test_a_plain_campaign_name_of_100_bytes_is_fine(root):
    (root / "campaign.toml").write_text(f'name = "{"é" * 50}"\n' + RUN, encoding="utf-8")
    assert campaign.load(root).name == "é" * 50


# ---- item 6: ids and text fields limited in size -------------------------
@pytest.mark.parametrize("manifest, match", [
    (f'[[runs]]\nid = "{"r" * 300}"\nfile = "raw/r.csv"\n', r"300 bytes in UTF-8; at most 100"),
    (f'[[runs]]\nid = "{"ü" * 150}"\nfile = "raw/r.csv"\n', r"300 bytes in UTF-8; at most 100"),
    (RUN + f'[[analyses]]\nid = "{"a" * 101}"\ntype = "psd"\nruns = ["r"]\nchannel = "y"\n',
     r"\[\[analyses\]\] #1: id .* 101 bytes"),
    (f'description = "{"d" * 10_001}"\n' + RUN, r"description is 10001 bytes; at most 10000"),
    (RUN + f'description = "{"d" * 20_000}"\n', r"run 'r': description is 20000 bytes"),
    (RUN + f'[runs.channels.y]\ndescription = "{"d" * 10_001}"\n',
     r"channels.y.description is 10001 bytes"),
    (RUN + PSD + f'description = "{"d" * 10_001}"\n',
     r"analysis 'psd': description is 10001 bytes"),
    (RUN + PSD + 'description = 3\n', r"analysis 'psd': description must be str"),
])
def test_ids_and_texts_are_limited_in_size(root, manifest, match):
    refused(root, manifest, match)


# ---- item 6: spectral options checked at load ----------------------------
@pytest.mark.parametrize("extra, match", [
    ('window = "bogus"', r"analysis 'psd': key 'window' .*: invalid window 'bogus': scipy"),
    ('window = ""', r"key 'window' .*: invalid window '': scipy.signal.get_window does not"),
    ('resolution = 0', r"key 'resolution' .* must be 1e-06 <= value < 2.5e\+08, got 0"),
    ('resolution = 1e-12', r"key 'resolution' .* got 1e-12"),
    ('resolution = 1e12', r"key 'resolution' .* got 1000000000000.0"),
    ('nperseg = 1099511627776', r"key 'nperseg' .* must be 4 <= value < 2.14748e\+09"),
    ('nperseg = 64\nresolution = 1.0', r"keys 'nperseg' and 'resolution' both given"),
    ('fmax = 0.0', r"band \[unset, 0\] Hz must satisfy"),
])
def test_spectral_options_are_checked_at_load(root, extra, match):
    refused(root, RUN + PSD + extra + "\n", match)


def test_scipy_windows_beyond_a_hand_list_are_accepted(root):
    (root / "campaign.toml").write_text(RUN + PSD + 'window = "nuttall"\n')
    assert campaign.load(root).analyses[0].params["window"] == "nuttall"


@pytest.mark.parametrize("extra, key", [("resolution = 0.01", "resolution"),
                                        ("resolution = 1000.0", "resolution"),
                                        ("nperseg = 4096", "nperseg")])
def test_a_segment_the_run_cannot_give_names_the_key_set(root, extra, key):
    """200 samples at 100 Hz: 0.01 Hz needs 10000 samples, 1 kHz fewer than 4."""
    (root / "campaign.toml").write_text(RUN + PSD + extra + "\n")
    res = CliRunner().invoke(cli, ["run", str(root), "--no-report", "--json"])
    assert res.exit_code == 1, res.output
    [entry] = json.loads(res.stdout)["analyses"]
    assert f"key '{key}'" in entry["error"] and "(200 samples, 2 s)" in entry["error"]
    if key == "resolution":
        assert "nperseg" not in entry["error"]


# ---- item 5 (part): --fmax 0 on the command line -------------------------
@pytest.mark.parametrize("flags, says", [
    (["--fmax", "0"], "[unset, 0] Hz must satisfy 0 <= fmin < fmax"),
    (["--fmin", "5", "--fmax", "2"], "[5, 2] Hz must satisfy 0 <= fmin < fmax"),
    (["--fmin", "-1"], "key 'fmin' (--fmin) must not be negative"),
])
def test_a_bad_band_on_the_command_line(root, flags, says):
    res = CliRunner().invoke(cli, ["peaks", str(root / "raw" / "r.csv"), "--channel", "y",
                                   *flags])
    assert res.exit_code == 2, res.output
    assert res.stderr.startswith("error: ") and res.stderr.count("\n") == 1
    assert says in res.stderr and "internal" not in res.stderr


# ---- item 4: analyses listed before what their `of` names ----------------
def test_dependency_order_keeps_the_manifest_order_where_it_can():
    from types import SimpleNamespace as A

    specs = [A(id="trend", of=("damping",)), A(id="psd", of=()), A(id="damping", of=()),
             A(id="both", of=("trend", "psd"))]
    assert [s.id for s in dependency_order(specs)] == ["psd", "damping", "trend", "both"]
    ordered = [A(id="a", of=()), A(id="t", of=("a",)), A(id="b", of=())]
    assert [s.id for s in dependency_order(ordered)] == ["a", "t", "b"]


REVERSED = [
    {"id": "handbook", "type": "correlate", "of": "dwell-damping",
     "reference": {"first_bending": 1.45}, "reference_name": "handbook"},
    {"id": "damping-trend", "type": "trends", "of": "dwell-damping", "quantity": "zeta",
     "against": "q_frac"},
    {"id": "dwell-damping", "type": "logdec", "select": {"kind": "dwell"},
     "channel": "strain", "start": 16.0, "band": [0.8, 2.5]},
]


def test_an_analysis_listed_before_the_one_it_uses(demo_folder, tmp_path):
    folder = make_campaign(demo_folder, tmp_path, analyses=REVERSED,
                           runs=["dwell-q00", "dwell-q04", "dwell-q08"])
    res = CliRunner().invoke(cli, ["run", str(folder), "--no-report", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    [trend] = [a for a in out["analyses"] if a["id"] == "damping-trend"]
    assert len(trend["result"]["points"]) == 3
    # the same manifest in the usual order gives the same numbers, from the cache
    doc = tomllib.loads((folder / "campaign.toml").read_text())
    doc["analyses"] = doc["analyses"][::-1]
    (folder / "campaign.toml").write_text(tomli_w.dumps(doc))
    res = CliRunner().invoke(cli, ["run", str(folder), "--no-report", "--json"])
    again = json.loads(res.stdout)
    assert all(a["cached"] for a in again["analyses"])
    [trend2] = [a for a in again["analyses"] if a["id"] == "damping-trend"]
    assert trend2["result"]["slope"] == trend["result"]["slope"]


@pytest.fixture
def chain():
    """A results type that may use its own type (none of the built-in ones can)."""
    from sysid import analyses
    from sysid.analyses.base import OF, AnalysisType

    class Chain(AnalysisType):
        name, uses, per_run, of_types, keys = "chain", "results", False, ("chain", "psd"), (OF,)

    yield analyses.register(Chain())
    analyses._REGISTRY.pop("chain", None)


@pytest.mark.parametrize("of, cycle", [
    ({"c1": "c1"}, "c1 -> c1"),
    ({"c1": "c2", "c2": "c1"}, "c1 -> c2 -> c1"),
    ({"c1": "c2", "c2": "c3", "c3": "c1"}, "c1 -> c2 -> c3 -> c1"),
])
def test_a_true_cycle_is_one_error_naming_it(root, chain, of, cycle):
    text = RUN + "".join(f'[[analyses]]\nid = "{a}"\ntype = "chain"\nof = "{b}"\n'
                         for a, b in of.items())
    err = refused(root, text, "dependency cycle")
    assert cycle in err


def test_a_chain_listed_backwards_is_planned_upstream_first(root, chain):
    from sysid.campaign.planner import plan

    text = RUN + ('[[analyses]]\nid = "c2"\ntype = "chain"\nof = "c1"\n'
                  '[[analyses]]\nid = "c1"\ntype = "chain"\nof = "spectrum"\n'
                  '[[analyses]]\nid = "spectrum"\ntype = "psd"\nruns = ["r"]\nchannel = "y"\n')
    (root / "campaign.toml").write_text(text)
    camp = campaign.load(root)
    tasks = plan(camp, {"r": {"id": "r"}})
    assert [t.analysis for t in tasks] == ["spectrum", "c1", "c2"]
    assert tasks[2].deps == (tasks[1].key,) and tasks[1].deps == (tasks[0].key,)
    assert [a.id for a in camp.analyses] == ["c2", "c1", "spectrum"]  # the report's order


# ---- item 3: a campaign of runs with no analysis -------------------------
@pytest.mark.parametrize("analyses", [[], None])
def test_a_campaign_with_no_analysis_gives_a_consistent_report(demo_folder, tmp_path,
                                                               analyses):
    folder = make_campaign(demo_folder, tmp_path, analyses=[],
                           runs=["dwell-q00", "dwell-q04"])
    doc = tomllib.loads((folder / "campaign.toml").read_text())
    if analyses is None:
        doc.pop("analyses", None)
    (folder / "campaign.toml").write_text(tomli_w.dumps(doc))
    res = CliRunner().invoke(cli, ["run", str(folder), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["analyses"] == [] and out["failed"] == 0 and len(out["runs"]) == 2
    html, pdf = Path(out["report"]["html"]), Path(out["report"]["pdf"])
    assert html.is_file() and pdf.is_file() and pdf.read_bytes().startswith(b"%PDF")
    assert "dwell-q04" in html.read_text()
    res = CliRunner().invoke(cli, ["run", str(folder), "--json"])
    assert res.exit_code == 0
    again = json.loads(res.stdout)
    assert again.get("report_cached", True)  # the stamp matches: nothing rebuilt
    assert html.stat().st_mtime_ns == Path(again["report"]["html"]).stat().st_mtime_ns
