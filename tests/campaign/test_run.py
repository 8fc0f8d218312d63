"""``sysid run``: the same numbers as the single-file commands, a content-hash cache,
incremental recomputation, isolated failures, local and Dask executors, bad input."""

from __future__ import annotations

import json
import shutil
import tomllib

import numpy as np
import pytest
import tomli_w
from click.testing import CliRunner

from sysid.campaign import runner
from sysid.cli import cli

from .conftest import ANALYSES, make_campaign


def sysid(*args):
    res = CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
    return res


def run_json(folder, *extra):
    res = sysid("run", folder, "--json", *extra)
    assert res.exit_code in (0, 1), res.output
    return res.exit_code, json.loads(res.stdout)


def entry(out, analysis, run=None):
    [e] = [a for a in out["analyses"] if a["id"] == analysis and a["run"] == run]
    return e


def command_json(*args) -> dict:
    res = sysid(*args, "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    for k in ("file", "model_file", "out"):
        out.pop(k, None)
    return out


def test_run_gives_the_single_file_commands_numbers(small, truth):
    code, out = run_json(small)
    assert code == 0 and out["failed"] == 0
    assert {"runs", "analyses", "report", "failed"} <= set(out)
    assert len(out["runs"]) == 7
    store = small / "store"
    # per-run analyses: one entry per run, each exactly the command's JSON
    for rid in ("dwell-q00", "dwell-q04", "dwell-q08"):
        e = entry(out, "dwell-damping", rid)
        assert e["runs"] == [rid] and e["cached"] is False
        assert e["result"] == command_json("logdec", store / f"{rid}.parquet", "--channel",
                                           "strain", "--start", 16, "--fmin", 0.8,
                                           "--fmax", 2.5)
        true_zeta = truth["runs"][rid]["first_bending"]["zeta"] if "first_bending" in \
            truth["runs"][rid] else None
        if true_zeta:
            assert e["result"]["zeta"] == pytest.approx(true_zeta, rel=0.05)
    for rid in ("hammer-nofoam-notip", "hammer-foam-notip"):
        assert entry(out, "gvt", rid)["result"] == command_json(
            "hammer", store / f"{rid}.parquet", "--force", "force", "--response", "acc_tip")
    tf = entry(out, "servo-tf", "servo-sweep")["result"]
    assert tf == command_json("tfest", store / "servo-sweep.parquet", "--input", "cmd",
                              "--output", "pos", "--poles", 2, "--zeros", 0, "--fmin", 0.5,
                              "--fmax", 8, "--delay", "auto", "--validate",
                              store / "servo-step.parquet", "--compare", "with zero=2/1")
    bench = truth["servos"]["bench"]
    assert tf["den"] == pytest.approx(bench["den"], rel=5e-3)
    assert tf["validation"]["time_fit_percent"] > 95
    assert tf["comparison"]["preferred"] in ("2p0z", "with zero")
    # analyses that combine runs: one entry each, DESIGN.md keys and a statement
    trend = entry(out, "damping-trend")["result"]
    assert {p["run"] for p in trend["points"]} == {"dwell-q00", "dwell-q04", "dwell-q08"}
    assert [p["x"] for p in sorted(trend["points"], key=lambda p: p["x"])] == [0.0, 0.4, 0.8]
    for p in trend["points"]:
        assert p["y"] == entry(out, "dwell-damping", p["run"])["result"]["zeta"]
    assert {"slope", "slope_ci", "significant", "statement"} <= set(trend)
    assert trend["slope_ci"][0] < trend["slope"] < trend["slope_ci"][1]
    foam = entry(out, "foam")["result"]
    assert set(foam["groups"]) == {"no foam", "foam"} and 0 <= foam["p_value"] <= 1
    assert "foam" in foam["statement"] and "p = " in foam["statement"]
    rows = entry(out, "handbook")["result"]["rows"]
    assert rows and all("handbook" in r["statement"] for r in rows[:1])
    f0 = entry(out, "dwell-damping", "dwell-q00")["result"]["freq_natural_hz"]
    first = next(r for r in rows if r["reference"] == 1.45)
    assert first["difference_percent"] == pytest.approx(100 * (1.45 - first["test"]) /
                                                        first["test"])
    assert min(abs(r["test"] - f0) for r in rows) < 0.05
    # the results layout
    res_dir = small / "results"
    s = json.loads((res_dir / "dwell-damping" / "dwell-q04" / "summary.json").read_text())
    assert s["key"] == entry(out, "dwell-damping", "dwell-q04")["key"]
    assert (res_dir / "dwell-damping" / "dwell-q04" / "figure.png").stat().st_size > 1000
    assert (res_dir / "damping-trend" / "all" / "summary.json").is_file()
    assert (res_dir / "gvt" / "hammer-foam-notip" / "table.parquet").is_file()
    assert not list(res_dir.rglob(".*.tmp"))
    for k in ("html", "pdf"):
        assert (small.parent.parent / "reports" / "small" / f"report.{k}").is_file()
    html = (small.parent.parent / "reports" / "small" / "report.html").read_text()
    assert "&lt;GVT&gt; &#34;subset&#34;" in html and "<GVT>" not in html   # escaped


def test_unchanged_rerun_recomputes_nothing(small, monkeypatch):
    # how much faster the rerun is: tests/benchmarks/bench_campaign.py ("unchanged rerun")
    first = runner.run(small)
    assert not first.failed
    from sysid.campaign import executors

    def no_compute(*args, **kwargs):
        raise AssertionError("an unchanged rerun ran an analysis")
    monkeypatch.setattr(executors, "execute_task", no_compute)
    report = small.parents[1] / "reports" / "small"
    stamps = {p.name: p.stat().st_mtime_ns for p in report.iterdir()}
    store = {p.name: p.stat().st_mtime_ns for p in (small / "store").iterdir()}
    second = runner.run(small)
    assert not second.failed
    assert all(o["cached"] for o in second.outcomes)
    assert all(e.cached for e in second.runs) and second.report_cached
    for a, b in zip(first.outcomes, second.outcomes):
        assert a["key"] == b["key"] and a["result"] == b["result"]
    # nothing rewritten: the store, the report
    assert {p.name: p.stat().st_mtime_ns for p in (small / "store").iterdir()} == store
    assert {p.name: p.stat().st_mtime_ns for p in report.iterdir()} == stamps


def test_changed_raw_file_recomputes_only_what_depends_on_it(small):
    first = runner.run(small, report=False)
    f = small / "raw" / "dwell_q04.csv"
    lines = f.read_text().splitlines(keepends=True)
    k = len(lines) // 2
    cells = lines[k].rstrip("\n").split(",")
    cells[-1] = repr(float(cells[-1]) + 1e-3)          # one sample of one channel
    lines[k] = ",".join(cells) + "\n"
    f.write_text("".join(lines))
    second = runner.run(small, report=False)
    redone = {(o["analysis"], o["run"]) for o in second.outcomes if not o["cached"]}
    assert redone == {("dwell-damping", "dwell-q04"), ("damping-trend", None),
                      ("handbook", None)}
    assert [e.id for e in second.runs if not e.cached] == ["dwell-q04"]
    old = {(o["analysis"], o["run"]): o["key"] for o in first.outcomes}
    for o in second.outcomes:
        assert (o["key"] == old[(o["analysis"], o["run"])]) == o["cached"]


def test_failure_on_one_run_is_isolated(demo_folder, tmp_path):
    folder = make_campaign(demo_folder, tmp_path)
    src = (folder / "raw" / "dwell_q00.csv").read_text().splitlines()
    head = src[0].split(",")
    j = next(i for i, h in enumerate(head) if h.strip().startswith("strain"))
    flat = [src[0]] + [",".join("0.0" if i == j else c for i, c in enumerate(r.split(",")))
                       for r in src[1:]]
    (folder / "raw" / "dwell_flat.csv").write_text("\n".join(flat) + "\n")
    doc = tomllib.loads((folder / "campaign.toml").read_text())
    extra = json.loads(json.dumps(next(r for r in doc["runs"] if r["id"] == "dwell-q00")))
    extra.update(id="dwell-flat", file="raw/dwell_flat.csv", tags={"q_frac": 0.2})
    doc["runs"].append(extra)
    (folder / "campaign.toml").write_text(tomli_w.dumps(doc))
    res = sysid("run", folder, "--json")
    assert res.exit_code == 1
    out = json.loads(res.stdout)
    assert out["failed"] == 1
    bad = entry(out, "dwell-damping", "dwell-flat")
    assert "error" in bad and "result" not in bad and bad["error"]
    assert res.stderr.strip().splitlines()[-1].startswith("error: 1 of ")
    trend = entry(out, "damping-trend")["result"]   # the others go on
    assert len(trend["points"]) == 3 and trend["skipped"] == ["dwell-flat (dwell-damping failed)"]
    assert not (folder / "results" / "dwell-damping" / "dwell-flat").exists()
    html = (tmp_path / "reports" / "small" / "report.html").read_text()
    assert "FAILED" in html and "dwell-flat" in html


def _edit(folder, fn):
    doc = tomllib.loads((folder / "campaign.toml").read_text())
    fn(doc)
    (folder / "campaign.toml").write_text(tomli_w.dumps(doc))


def _analysis(doc, aid):
    return next(a for a in doc["analyses"] if a["id"] == aid)


BAD = [
    (lambda d: _analysis(d, "dwell-damping").update(select=None) or
     _analysis(d, "dwell-damping").pop("select") or
     _analysis(d, "dwell-damping").update(runs=["dwell-q00", "dwell-q99"]),
     r"analysis 'dwell-damping': key 'runs' names unknown run 'dwell-q99'"),
    (lambda d: _analysis(d, "gvt").update(bogus=1),
     r"analysis 'gvt': unknown key 'bogus' for hammer"),
    (lambda d: _analysis(d, "gvt").update(response="acc_root"),
     r"analysis 'gvt': key 'response' names channel 'acc_root', which run "
     r"'hammer-nofoam-notip' does not have"),
    (lambda d: _analysis(d, "damping-trend").update(of="damping-trend"),
     r"analysis 'damping-trend': key 'of' names 'damping-trend', a trends analysis"),
    (lambda d: d["analyses"].append({"id": "gb", "type": "greybox", "runs": ["servo-sweep"],
                                     "model": "models/nowhere.toml"}),
     r"analysis 'gb': key 'model': file 'models/nowhere.toml' not found"),
    (lambda d: _analysis(d, "gvt").update(modes="three"),
     r"analysis 'gvt': key 'modes' \(--modes\) must be int"),
    (lambda d: _analysis(d, "damping-trend").update(of="nothing"),
     r"analysis 'damping-trend': key 'of' names unknown analysis 'nothing'"),
    (lambda d: d["runs"][0].update(id="catalog"), r"id 'catalog' is reserved"),
    (lambda d: d["runs"][0].update(file="../../../../etc/passwd"),
     r"resolves outside the campaign folder"),
    (lambda d: d["runs"][0]["tags"].update(when={"a": 1}), r"tags.when must be"),
    (lambda d: d["runs"][0].update(allow_nan="false"), r"allow_nan must be bool"),
]


@pytest.mark.parametrize("edit, match", BAD)
def test_bad_manifests_are_refused_before_anything_is_written(small, edit, match):
    import re

    _edit(small, edit)
    res = sysid("run", small)
    assert res.exit_code == 2, res.output
    errors = [ln for ln in res.stderr.strip().splitlines() if ln.startswith("error")]
    assert len(errors) == 1 and res.stderr.strip().splitlines()[-1] == errors[0]
    assert re.search(match, errors[0]), errors[0]
    assert "root:" not in errors[0]  # never quotes the file it refused
    # nothing in results/ or reports/ (the store is a cache of the raw files)
    assert not (small / "results").exists()
    assert not (small.parent.parent / "reports").exists()


def test_raw_file_deleted_since_the_last_run(small):
    assert runner.run(small, report=False).failed == []
    before = sorted(p.relative_to(small) for p in (small / "results").rglob("*"))
    (small / "raw" / "dwell_q04.csv").unlink()
    res = sysid("run", small)
    assert res.exit_code == 2
    assert "run 'dwell-q04': file raw/dwell_q04.csv not found" in res.stderr
    assert sorted(p.relative_to(small) for p in (small / "results").rglob("*")) == before


def test_report_folder_that_cannot_be_written(small):
    reports = small.parent.parent / "reports"
    reports.mkdir()
    (reports / "small").write_text("a file where the report folder should be")
    res = sysid("run", small)
    assert res.exit_code == 2
    assert res.stderr.startswith("error: ") and "reports/small" in res.stderr
    assert not (small / "results").exists()


def _results(out):
    return {(a["id"], a["run"]): a["result"] for a in out["analyses"]}


@pytest.mark.slow
def test_jobs_and_dask_local_give_identical_results(demo_folder, tmp_path):
    pytest.importorskip("distributed")
    outs = {}
    for name, extra in (("one", ()), ("two", ("--jobs", 2)),
                        ("dask", ("--jobs", 2, "--scheduler", "local"))):
        folder = make_campaign(demo_folder, tmp_path / name)
        code, outs[name] = run_json(folder, "--no-report", *extra)
        assert code == 0
    assert _results(outs["one"]) == _results(outs["two"]) == _results(outs["dask"])


def test_scheduler_without_dask_says_which_extra(small, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)
    res = sysid("run", small, "--scheduler", "local")
    assert res.exit_code == 2
    assert "pip install 'sysid[dask]'" in res.stderr


def test_removed_analysis_and_run_leave_nothing_behind(small):
    runner.run(small, report=False)
    _edit(small, lambda d: (d.__setitem__("analyses", [a for a in d["analyses"]
                                                       if a["id"] not in ("foam", "gvt")]),
                            d.__setitem__("runs", [r for r in d["runs"]
                                                   if r["id"] != "hammer-foam-notip"])))
    res = runner.run(small, report=False)
    assert not (small / "results" / "gvt").exists() and not (small / "results" / "foam").exists()
    assert not (small / "store" / "hammer-foam-notip.parquet").exists()
    from sysid import store

    assert sorted(store.catalog(small / "store")["id"]) == sorted(e.id for e in res.runs)


def test_analysis_defaults_are_numbered_and_options_checked(small):
    from sysid.campaign import load, options
    from sysid.errors import ManifestError

    _edit(small, lambda d: d["analyses"].extend([
        {"type": "peaks", "select": {"kind": "dwell"}, "channel": "strain"},
        {"type": "peaks", "runs": ["dwell-q00"], "channel": "strain", "count": 2}]))
    camp = load(small)
    ids = [a.id for a in camp.analyses]
    assert ids[-2:] == ["peaks", "peaks-2"]
    assert camp.analysis("peaks-2").params["count"] == 2
    assert camp.analysis("peaks").params["count"] == 5           # the CLI's default
    with pytest.raises(ManifestError, match=r"key 'band' must be \[fmin, fmax\]"):
        options("psd", {"band": [1.0]})
    with pytest.raises(ManifestError, match="0 <= fmin < fmax"):
        options("psd", {"band": [5.0, 1.0]})
    with pytest.raises(ManifestError, match=r"key 'overlap' \(--overlap\) must be a number"):
        options("psd", {"overlap": True})
    assert np.isclose(options("frf", {"input": "u", "output": "y"})["overlap"], 0.5)
