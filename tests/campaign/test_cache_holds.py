"""What the cache key holds (issue 19): each test breaks when one ingredient of
:func:`sysid.campaign.cache.task_key` or the planner's choice of inputs is dropped.

A stale result is a plausible wrong number: these tests change one thing a result
depends on (a manifest unit, an upstream parameter, a validation run's file) and
check that exactly the dependent results are recomputed, and that a result that
does not depend on a change stays cached.
"""

from __future__ import annotations

import tomllib

import pytest
import tomli_w

from sysid.campaign import runner

from .conftest import make_campaign

DWELLS = ["dwell-q00", "dwell-q04", "dwell-q08"]

DWELL_ANALYSES = [
    {"id": "dwell-damping", "type": "logdec", "select": {"kind": "dwell"},
     "channel": "strain", "start": 16.0, "band": [0.8, 2.5]},
    {"id": "damping-trend", "type": "trends", "of": "dwell-damping", "quantity": "zeta",
     "against": "q_frac"},
    {"id": "handbook", "type": "correlate", "of": "dwell-damping",
     "reference": {"first_bending": 1.45}, "reference_name": "handbook"},
    # uses the damping of one run only: another run's file is none of its business
    {"id": "q00-handbook", "type": "correlate", "of": "dwell-damping", "runs": ["dwell-q00"],
     "reference": {"first_bending": 1.45}, "reference_name": "handbook"},
]


@pytest.fixture
def dwells(demo_folder, tmp_path):
    return make_campaign(demo_folder, tmp_path, analyses=DWELL_ANALYSES, runs=DWELLS)


def edit_manifest(folder, change) -> None:
    path = folder / "campaign.toml"
    doc = tomllib.loads(path.read_text())
    change(doc)
    path.write_text(tomli_w.dumps(doc))


def edit_one_sample(path) -> None:
    """Add 1e-3 to the last cell of the middle line of a CSV file."""
    lines = path.read_text().splitlines(keepends=True)
    k = len(lines) // 2
    cells = lines[k].rstrip("\n").split(",")
    cells[-1] = repr(float(cells[-1]) + 1e-3)
    lines[k] = ",".join(cells) + "\n"
    path.write_text("".join(lines))


def recomputed(first, second) -> set:
    """(analysis, run) of the outcomes of ``second`` not cached, checked against the keys."""
    old = {(o["analysis"], o["run"]): o["key"] for o in first.outcomes}
    for o in second.outcomes:
        assert (o["key"] == old[(o["analysis"], o["run"])]) == o["cached"], o["analysis"]
    assert not second.failed
    return {(o["analysis"], o["run"]) for o in second.outcomes if not o["cached"]}


def run_of(doc, rid) -> dict:
    return next(r for r in doc["runs"] if r["id"] == rid)


def test_a_unit_changed_in_the_manifest_recomputes_that_run_and_what_uses_it(dwells):
    first = runner.run(dwells, report=False)
    assert not first.failed

    def unit(doc):
        run_of(doc, "dwell-q04")["channels"]["strain"]["unit"] = "mV"   # raw file untouched
    edit_manifest(dwells, unit)
    second = runner.run(dwells, report=False)
    assert [e.id for e in second.runs if not e.cached] == ["dwell-q04"]
    assert recomputed(first, second) == {("dwell-damping", "dwell-q04"),
                                         ("damping-trend", None), ("handbook", None)}


def test_a_channel_renamed_in_the_manifest_recomputes_that_run_and_what_uses_it(dwells):
    first = runner.run(dwells, report=False)
    doc = tomllib.loads((dwells / "campaign.toml").read_text())
    other = next(c for c in run_of(doc, "dwell-q08")["channels"] if c != "strain")

    def rename(doc):
        run_of(doc, "dwell-q08")["channels"][other]["rename"] = f"{other}_renamed"
    edit_manifest(dwells, rename)
    second = runner.run(dwells, report=False)
    assert [e.id for e in second.runs if not e.cached] == ["dwell-q08"]
    assert recomputed(first, second) == {("dwell-damping", "dwell-q08"),
                                         ("damping-trend", None), ("handbook", None)}


def test_an_upstream_parameter_recomputes_the_trends_and_correlations_using_it(dwells):
    first = runner.run(dwells, report=False)

    def start(doc):
        next(a for a in doc["analyses"] if a["id"] == "dwell-damping")["start"] = 17.0
    edit_manifest(dwells, start)
    second = runner.run(dwells, report=False)
    assert all(e.cached for e in second.runs)                       # no raw file changed
    assert recomputed(first, second) == (
        {("dwell-damping", r) for r in DWELLS}
        | {("damping-trend", None), ("handbook", None), ("q00-handbook", None)})


def test_a_correlate_over_one_run_stays_cached_when_another_runs_file_changes(dwells):
    first = runner.run(dwells, report=False)
    edit_one_sample(dwells / "raw" / "dwell_q04.csv")
    second = runner.run(dwells, report=False)
    assert [e.id for e in second.runs if not e.cached] == ["dwell-q04"]
    redone = recomputed(first, second)
    assert redone == {("dwell-damping", "dwell-q04"), ("damping-trend", None),
                      ("handbook", None)}
    assert ("q00-handbook", None) not in redone


def test_editing_the_validation_runs_file_recomputes_the_servo_fit(demo_folder, tmp_path):
    analyses = [{"id": "servo-tf", "type": "tfest", "runs": ["servo-sweep"], "input": "cmd",
                 "output": "pos", "poles": 2, "zeros": 0, "band": [0.5, 8.0],
                 "validate": "servo-step"}]
    folder = make_campaign(demo_folder, tmp_path, analyses=analyses,
                           runs=["servo-sweep", "servo-step"])
    first = runner.run(folder, report=False)
    assert not first.failed
    edit_one_sample(folder / "raw" / "servo_step.csv")          # not the fitted sweep
    second = runner.run(folder, report=False)
    assert [e.id for e in second.runs if not e.cached] == ["servo-step"]
    assert recomputed(first, second) == {("servo-tf", "servo-sweep")}
    before, after = first.outcomes[0]["result"], second.outcomes[0]["result"]
    assert after["num"] == before["num"]                        # the same fit ...
    assert after["validation"] != before["validation"]           # ... checked on the new step
