"""``sysid run`` under careless input and a hostile machine: a manifest edited during
the run, a results folder that cannot be written, a full disk, a killed parent, a run
file that changes while a ``--watch`` cycle reads it."""

from __future__ import annotations

import errno
import os
import re
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest
import tomli_w
from click.testing import CliRunner

from sysid.campaign import manifest as manifest_mod
from sysid.campaign import planner, runner
from sysid.campaign import report as report_mod
from sysid.campaign.watch import watch
from sysid.cli import cli

from .conftest import make_campaign

ROOT = Path(__file__).resolve().parents[2]

#: Two dwells and a trend over them: small, but with a task that uses another's result.
ANALYSES = [
    {"id": "dwell-damping", "type": "logdec", "select": {"kind": "dwell"},
     "channel": "strain", "start": 16.0, "band": [0.8, 2.5]},
    {"id": "damping-trend", "type": "trends", "of": "dwell-damping", "quantity": "zeta",
     "against": "q_frac"},
]


@pytest.fixture
def dwells(demo_folder, tmp_path) -> Path:
    return make_campaign(demo_folder, tmp_path, analyses=ANALYSES,
                         runs=["dwell-q00", "dwell-q04", "dwell-q06"])


@pytest.fixture
def built(monkeypatch) -> list:
    """The report builder replaced by one that records the description it rendered and
    writes two small files (the stamp logic is the runner's, not the renderer's)."""
    seen: list = []

    def fake_build(camp, result, out_dir, progress=None, previous=None, current=None):
        out_dir.mkdir(parents=True, exist_ok=True)
        seen.append(camp.description)
        paths = {"html": out_dir / "report.html", "pdf": out_dir / "report.pdf"}
        for p in paths.values():
            p.write_text(camp.description)
        return paths

    monkeypatch.setattr(report_mod, "build_campaign_report", fake_build)
    return seen


def sysid(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def one_error_line(res) -> str:
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    assert "Traceback" not in res.output
    return lines[0]


def edit_description_once(monkeypatch, folder: Path, text: str) -> None:
    """Edit the manifest's description while the run is at work (after it was loaded)."""
    original = planner.plan
    done = []

    def plan_then_edit(camp, metas):
        tasks = original(camp, metas)
        if not done:
            done.append(True)
            m = folder / "campaign.toml"
            doc = tomllib.loads(m.read_text())
            doc["description"] = text
            m.write_text(tomli_w.dumps(doc))
        return tasks

    monkeypatch.setattr(planner, "plan", plan_then_edit)


# -- item 2: the stamp hashes the manifest as loaded --------------------------------------
def test_manifest_edited_during_the_run_makes_the_next_run_rebuild_the_report(
        dwells, built, monkeypatch):
    edit_description_once(monkeypatch, dwells, "edited during the run")
    first = runner.run(dwells)
    assert not first.report_cached and built[-1] != "edited during the run"
    second = runner.run(dwells)
    assert not second.report_cached, "the report of the old manifest was called current"
    assert built[-1] == "edited during the run"
    assert runner.run(dwells).report_cached


def test_manifest_edited_during_a_watch_cycle_rebuilds_the_report_next_cycle(
        dwells, built, monkeypatch):
    edit_description_once(monkeypatch, dwells, "edited while watching")
    cycles = []
    watch(dwells, interval=0.1, settle=0, max_cycles=2, on_cycle=cycles.append)
    assert [c.message for c in cycles] == [None, None]
    assert "campaign.toml changed" in cycles[1].changes
    assert not cycles[1].result.report_cached
    assert built[-1] == "edited while watching"


# -- item 7: faults --------------------------------------------------------------------------
def test_results_path_that_is_a_file_is_refused_before_any_analysis(dwells):
    (dwells / "results").write_text("a file where the results folder should be")
    res = sysid("run", dwells, "--json")
    assert res.exit_code == 2
    line = one_error_line(res)
    assert "results" in line and "cannot be written" in line
    assert not (dwells / "store").exists()                     # nothing ingested either


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_results_folder_is_refused_up_front(dwells):
    assert sysid("run", dwells, "--no-report").exit_code == 0
    analysis = dwells / "results" / "dwell-damping"
    analysis.chmod(0o555)
    try:
        (dwells / "raw" / "dwell_q04.csv").write_text(
            (dwells / "raw" / "dwell_q04.csv").read_text() + "\n")
        res = sysid("run", dwells, "--no-report", "--json")
    finally:
        analysis.chmod(0o755)
    assert res.exit_code == 2
    assert "dwell-damping" in one_error_line(res)


def test_results_folder_the_system_refuses_is_refused_up_front(dwells, monkeypatch):
    """As the read-only case, for any user (root writes into read-only folders)."""
    assert sysid("run", dwells, "--no-report", "--json").exit_code == 0
    analysis = dwells / "results" / "dwell-damping"
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: Path(p) != analysis
                        and real_access(p, mode, **kw))
    (dwells / "raw" / "dwell_q04.csv").write_text(
        (dwells / "raw" / "dwell_q04.csv").read_text() + "\n")
    res = sysid("run", dwells, "--no-report", "--json")
    assert res.exit_code == 2
    line = one_error_line(res)
    assert f"{analysis}: the results folder cannot be written" in line
    assert (analysis / "dwell-q04" / "summary.json").is_file()   # the old result, untouched


def test_full_disk_names_the_file_and_the_stage(dwells, monkeypatch):
    from sysid.io import results as results_io

    def full(result, path):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(results_io, "write_table", full)
    res = sysid("run", dwells, "--json")
    assert res.exit_code == 2
    line = one_error_line(res)
    analysis = dwells / "results" / "dwell-damping"
    assert re.fullmatch(re.escape(f"error: writing {analysis}/") + r"dwell-q0[046]"
                        + re.escape("/table.parquet (analyses): no space left on device"),
                        line), line
    assert not list(analysis.glob("*/summary.json"))            # nothing half-written
    assert not list((dwells / "results").rglob("*.tmp"))
    assert not (dwells.parent.parent / "reports" / "small" / "report.html").exists()


def test_full_disk_while_ingesting_names_the_run_file_being_written(dwells, monkeypatch):
    import pyarrow.parquet as pq

    class Full:
        def __init__(self, *args, **kwargs):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(pq, "ParquetWriter", Full)
    res = sysid("run", dwells, "--json")
    assert res.exit_code == 2
    line = one_error_line(res)
    assert line.startswith(f"error: writing {dwells / 'store'}/")
    assert line.endswith(".parquet (ingest): no space left on device")


def test_full_disk_in_the_report_stage_names_the_report_folder(dwells, monkeypatch):
    def full(camp, result, out_dir, progress=None, **_):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))  # a writer that names nothing

    monkeypatch.setattr(report_mod, "build_campaign_report", full)
    res = sysid("run", dwells, "--json")
    assert res.exit_code == 2
    reports = dwells.parent.parent / "reports" / "small"
    assert one_error_line(res) == f"error: writing {reports} (report): no space left on device"
    assert not (reports / ".sysid-report.json").exists()


# -- item 9: pool workers die with the run ------------------------------------------------------
def _children(pid: int) -> list[int]:
    """Every descendant of ``pid`` (psutil where installed, else /proc)."""
    try:
        import psutil
    except ImportError:
        parents: dict[int, list[int]] = {}
        for stat in Path("/proc").glob("[0-9]*/stat"):
            try:
                fields = stat.read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            parents.setdefault(int(fields[1]), []).append(int(stat.parent.name))
        out, todo = [], [pid]
        while todo:
            kids = parents.get(todo.pop(), [])
            out += kids
            todo += kids
        return out
    try:
        return [p.pid for p in psutil.Process(pid).children(recursive=True)]
    except psutil.NoSuchProcess:
        return []


def _running(pid: int) -> bool:
    """Alive and not a zombie (an orphan's zombie waits for init, which may be slow)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_pool_workers_die_with_a_killed_run(demo_folder, tmp_path):
    folder = make_campaign(demo_folder, tmp_path, analyses=ANALYSES,
                           runs=["dwell-q00", "dwell-q04", "dwell-q06", "dwell-q08"])
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "sysid", "run", str(folder), "--jobs", "2",
                             "--no-report"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env=env, start_new_session=True)
    try:
        workers: list[int] = []
        deadline = time.monotonic() + 300  # a bound for the loop, not a timing assertion
        # the pool's workers are the fork server's children, the run's grandchildren
        while proc.poll() is None and time.monotonic() < deadline:
            kids = _children(proc.pid)
            grand = [k for k in kids if k not in _direct_children(proc.pid)]
            if grand:
                workers = kids
                break
            time.sleep(0.02)
        assert workers, "the run ended before its workers could be seen"
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait() == -signal.SIGKILL
        deadline = time.monotonic() + 60
        while any(_running(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        left = [w for w in workers if _running(w)]
        assert not left, f"processes of the killed run still running: {left}"
    finally:
        if proc.poll() is None:
            proc.kill()
        with _suppress():
            os.killpg(proc.pid, signal.SIGKILL)  # whatever the test leaves, not the next's


def _direct_children(pid: int) -> set[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return set()
    return {int(x) for x in text.split()}


def _suppress():
    import contextlib

    return contextlib.suppress(OSError)


# -- item 10: --watch redoes a cycle that read a file mid-write -------------------------------
def test_watch_redoes_a_cycle_whose_run_file_changed_while_it_was_read(dwells, monkeypatch):
    raw = dwells / "raw" / "dwell_q04.csv"
    whole = raw.read_text()
    lines = whole.splitlines(keepends=True)
    raw.write_text("".join(lines[: len(lines) // 2]))         # cut on a line boundary
    original = manifest_mod.ingest
    reads = []

    def ingest_then_finish_the_copy(camp, **kwargs):
        entries = original(camp, **kwargs)
        reads.append({e.id: e.n_samples for e in entries})
        if len(reads) == 1:
            raw.write_text(whole)                               # the writer resumes
        return entries

    monkeypatch.setattr(manifest_mod, "ingest", ingest_then_finish_the_copy)
    cycles = []
    watch(dwells, interval=0.1, settle=0, max_cycles=1, report=False,
          on_cycle=cycles.append)
    assert len(reads) == 2 and reads[0]["dwell-q04"] < reads[1]["dwell-q04"]
    [cycle] = cycles
    assert cycle.message is None
    [entry] = [e for e in cycle.result.runs if e.id == "dwell-q04"]
    assert entry.n_samples == reads[1]["dwell-q04"]            # the whole file, not half
    assert not cycle.changed_while_read


def test_settle_help_says_what_it_guarantees():
    res = sysid("run", "--help")
    text = " ".join(res.output.split())
    assert "kept their size" in text and "pausing longer than S" in text
    assert "redone" in text
