"""``sysid run --watch``: a run file added while watching is analysed once it is complete
(never half-written), an invalid manifest is reported and recovered from, Ctrl-C stops
the command cleanly."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
import tomllib
from pathlib import Path

import pytest
import tomli_w
from click.testing import CliRunner

from sysid.campaign.watch import named_files, watch
from sysid.cli import cli

from .conftest import make_campaign

#: Two dwells and the damping trend over them: the "prediction" a new dwell updates.
ANALYSES = [
    {"id": "dwell-damping", "type": "logdec", "select": {"kind": "dwell"},
     "channel": "strain", "start": 16.0, "band": [0.8, 2.5]},
    {"id": "damping-trend", "type": "trends", "of": "dwell-damping", "quantity": "zeta",
     "against": "q_frac"},
]
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def dwells(demo_folder, tmp_path) -> Path:
    return make_campaign(demo_folder, tmp_path, analyses=ANALYSES,
                         runs=["dwell-q00", "dwell-q04", "dwell-q06"])


def demo_run(demo_folder, run_id: str) -> dict:
    doc = tomllib.loads((demo_folder / "campaign.toml").read_text())
    [r] = [r for r in doc["runs"] if r["id"] == run_id]
    return r


def add_run(folder: Path, run: dict) -> None:
    doc = tomllib.loads((folder / "campaign.toml").read_text())
    doc["runs"].append(run)
    (folder / "campaign.toml").write_text(tomli_w.dumps(doc))


class Watcher:
    """:func:`watch` in a thread, its cycles collected with the time each arrived."""

    def __init__(self, folder: Path, **kwargs) -> None:
        self.cycles: list = []
        self.waits: list = []
        self.stop = threading.Event()
        self.thread = threading.Thread(
            target=watch, args=(folder,), daemon=True,
            kwargs=dict(interval=0.2, stop=self.stop,
                        on_cycle=lambda c: self.cycles.append((time.time(), c)),
                        on_wait=self.waits.append, **kwargs))

    def __enter__(self) -> Watcher:
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        self.thread.join(30)
        assert not self.thread.is_alive()

    def until(self, test, timeout: float = 600.0):
        """The first cycle (in order) that passes ``test`` (``timeout``: a hang guard only)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for t, c in list(self.cycles):
                if test(c):
                    return t, c
            time.sleep(0.05)
        raise AssertionError(f"no such cycle within {timeout} s: "
                             f"{[(c.number, c.changes, c.message) for _, c in self.cycles]}")


def ok(cycle) -> bool:
    return cycle.result is not None


def has_run(run_id: str):
    return lambda c: ok(c) and any(e.id == run_id for e in c.result.runs)


def test_a_run_file_added_while_watching_is_analysed_once_complete(dwells, demo_folder):
    import sysid

    source = demo_folder / "raw" / "dwell_q08.csv"
    data = source.read_bytes()
    n_final = sysid.read(source).n_samples
    with Watcher(dwells) as w:
        w.until(ok)                                       # the run at the start
        t_manifest = time.time()
        add_run(dwells, demo_run(demo_folder, "dwell-q08"))  # names a file not there yet
        target = dwells / "raw" / "dwell_q08.csv"
        chunks = 10                                        # ~2 s, cut mid-line
        with open(target, "wb") as f:
            for k in range(chunks):
                f.write(data[k * len(data) // chunks:(k + 1) * len(data) // chunks])
                f.flush()
                time.sleep(0.2)
        t_complete = time.time()
        _, cycle = w.until(has_run("dwell-q08"))
    # nothing ran between the manifest's change and the file's completion
    assert not [c.number for _, c in w.cycles if t_manifest <= c.started < t_complete]
    assert "raw/dwell_q08.csv" in w.waits[-1]
    assert set(cycle.changes) >= {"campaign.toml changed", "raw/dwell_q08.csv added"}
    # ... so every cycle that ingested the run saw the whole file
    for _, c in w.cycles:
        for e in (c.result.runs if ok(c) else []):
            if e.id == "dwell-q08":
                assert e.n_samples == n_final
    # analysed after the file was complete (how soon: tests/benchmarks/bench_watch.py),
    # and the report shows it
    summary = dwells / "results" / "dwell-damping" / "dwell-q08" / "summary.json"
    assert summary.stat().st_mtime > t_complete
    out = cycle.result.summary()
    assert out["failed"] == 0 and not out["report_cached"]
    new = cycle.result.outcome("dwell-damping", "dwell-q08")
    assert new["cached"] is False and new["result"]["zeta"] > 0
    assert cycle.result.outcome("dwell-damping", "dwell-q00")["cached"] is True
    trend = cycle.result.outcome("damping-trend")["result"]
    assert sorted(p["x"] for p in trend["points"]) == [0.0, 0.4, 0.6, 0.8]
    before = w.cycles[0][1].result.outcome("damping-trend")["result"]
    assert len(before["points"]) == 3 and before["slope"] != trend["slope"]
    html = (dwells.parents[1] / "reports" / "small" / "report.html").read_text()
    assert "dwell-q08" in html and trend["statement"] in html


def test_an_invalid_manifest_is_reported_and_the_watch_goes_on(dwells, demo_folder):
    manifest = dwells / "campaign.toml"
    good = manifest.read_text()
    with Watcher(dwells, settle=0.3) as w:
        w.until(ok)
        manifest.write_text(good + "\n[[runs]\nid = ")        # half-saved by an editor
        _, bad = w.until(lambda c: c.error is not None)
        assert "not valid TOML" in bad.message and bad.changes == ["campaign.toml changed"]
        assert str(manifest) in bad.message and "\n" not in bad.message
        assert bad.summary()["error"] == bad.message
        # valid again, but naming a file that is not there yet: reported, not fatal
        manifest.write_text(good)
        add_run(dwells, demo_run(demo_folder, "dwell-q08"))
        _, missing = w.until(lambda c: c.number > bad.number and c.error is not None)
        assert "not found" in missing.message and "dwell_q08.csv" in missing.message
        assert named_files(manifest) >= {(dwells / "raw" / "dwell_q08.csv").resolve()}
        shutil.copy(demo_folder / "raw" / "dwell_q08.csv", dwells / "raw")
        _, back = w.until(has_run("dwell-q08"))
        assert back.changes == ["raw/dwell_q08.csv added"]
        assert back.result.summary()["failed"] == 0
        n = len(w.cycles)
        time.sleep(1.0)                                      # nothing changed: no cycle
        (dwells / "raw" / "notes.txt").write_text("not a run")  # nor for a file not named
        time.sleep(1.0)
        assert len(w.cycles) == n


def _descendants(pid: int) -> set[int]:
    """Processes below ``pid`` (from /proc)."""
    parents = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            parents[int(d.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        kids = {c for c, pp in parents.items() if pp == p}
        todo += list(kids - out)
        out |= kids
    return out


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


class _Lines:
    """Lines of a pipe, read in a thread (so waiting for one can time out)."""

    def __init__(self, pipe) -> None:
        self.lines: list[str] = []
        self.thread = threading.Thread(target=lambda: self.lines.extend(iter(pipe.readline, "")),
                                       daemon=True)
        self.thread.start()

    def wait_for(self, text: str, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while not any(text in ln for ln in self.lines):
            assert time.monotonic() < deadline, f"no {text!r} in {self.lines}"
            time.sleep(0.05)


def _start(folder: Path, *args: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-m", "sysid", "run", str(folder), "--watch",
                             "--interval", "0.2", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=folder.parent,
                            start_new_session=True)


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_ctrl_c_stops_the_command_cleanly_mid_run(dwells, demo_folder, tmp_path):
    proc = _start(dwells, "--jobs", "2", "--settle", "0.3")
    err = _Lines(proc.stderr)
    try:
        err.wait_for("#1", timeout=600)                     # hang guards, not time limits
        shutil.copy(demo_folder / "raw" / "dwell_q02.csv", dwells / "raw" / "dwell_q00.csv")
        # Ctrl-C while a worker writes its result folder (the worst moment)
        deadline = time.monotonic() + 600
        while not list((dwells / "results").glob("*/.*.tmp")):
            assert time.monotonic() < deadline and not any("#2" in ln for ln in err.lines)
            time.sleep(0.005)
        children = _descendants(proc.pid)
        os.killpg(proc.pid, signal.SIGINT)                  # a terminal's Ctrl-C: the group
        proc.wait(timeout=600)
        out = proc.stdout.read()
    finally:
        if proc.poll() is None:
            proc.kill()
    err.thread.join(5)
    text = "".join(err.lines)
    assert proc.returncode == 0, text
    assert "Traceback" not in text and "error" not in text, text
    assert err.lines[-1].strip() == f"stopped watching {dwells}"
    assert out == ""                                        # status lines go to stderr
    assert children, "the pool's workers were not running"
    deadline = time.monotonic() + 60                        # they exit with the command
    while any(_running(p) for p in children) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [p for p in children if _running(p)]
    root = dwells.parents[1]
    assert not [p for p in root.rglob("*") if p.name.endswith((".tmp", ".old"))]
    for folder in (dwells / "results").glob("*/*"):
        assert (folder / "summary.json").is_file(), folder  # whole result folders only
    # the next run finds a consistent campaign and finishes what was interrupted
    res = CliRunner().invoke(cli, ["run", str(dwells), "--json"], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["failed"] == 0


def test_watch_json_gives_one_object_per_cycle_per_line(dwells):
    proc = _start(dwells, "--json")
    err = _Lines(proc.stderr)
    out = _Lines(proc.stdout)
    try:
        out.wait_for('"cycle": 1', timeout=600)                # hang guards only
        (dwells / "campaign.toml").write_text("runs = 3\n")
        out.wait_for('"cycle": 2', timeout=600)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
    out.thread.join(5)
    err.thread.join(5)
    assert proc.returncode == 0
    first, second = (json.loads(ln) for ln in out.lines)
    assert first["cycle"] == 1 and first["changes"] == [] and first["failed"] == 0
    assert {"runs", "analyses", "report"} <= set(first)
    assert second["changes"] == ["campaign.toml changed"] and "[[runs]]" in second["error"]
    assert [ln.strip() for ln in err.lines] == [f"watching {dwells} (Ctrl-C stops)",
                                                f"stopped watching {dwells}"]


def test_watch_options_are_checked(dwells, tmp_path):
    res = CliRunner().invoke(cli, ["run", str(dwells), "--interval", "1"])
    assert res.exit_code == 2 and "--interval and --settle need --watch" in res.output
    res = CliRunner().invoke(cli, ["run", str(tmp_path / "nowhere"), "--watch"])
    assert res.exit_code == 2 and "no campaign manifest" in res.output
    with pytest.raises(ValueError, match="--settle must be a non-negative"):
        watch(dwells, settle=-1)
    res = CliRunner().invoke(cli, ["run", "--help"])
    assert "--watch" in res.output and "JSON Lines" in res.output


def test_watch_updates_the_flutter_prediction_with_a_new_dynamic_pressure(demo_folder,
                                                                          tmp_path):
    """The tunnel adds the q_frac 0.8 sweeps while the campaign is watched: they are picked
    up once complete and the report's Envelope then shows the prediction from five dynamic
    pressures instead of four (issue 12)."""
    keep = (0, 2, 4, 6)
    analyses = [
        {"id": "pitch-modes", "type": "tfest", "select": {"surface": "elevator"},
         "input": "elevator", "output": "pitch", "poles": 4, "zeros": 2, "band": [0.2, 4.0]},
        {"id": "bending-modes", "type": "tfest", "select": {"surface": "aileron_out"},
         "input": "aileron_out", "output": "strain", "poles": 4, "zeros": 2,
         "band": [0.2, 4.0]},
        {"id": "envelope", "type": "flutter", "of": ["pitch-modes", "bending-modes"],
         "against": "q_frac", "pair": {"pitch": 0.3, "bending1": 1.42}},
    ]
    runs = [f"{s}-sweep-q{k:02d}" for k in keep for s in ("elev", "ail")]
    folder = make_campaign(demo_folder, tmp_path, analyses=analyses, runs=runs)
    report = folder.parent.parent / "reports" / "small" / "report.html"

    def envelope(cycle) -> dict:
        return next(o for o in cycle.result.outcomes if o["type"] == "flutter")["result"]

    with Watcher(folder) as w:
        _, first = w.until(ok)
        before = envelope(first)
        assert before["next_q"] == pytest.approx(0.8)
        for s, fn in (("elev", "elevator_sweep"), ("ail", "aileron_sweep")):
            add_run(folder, demo_run(demo_folder, f"{s}-sweep-q08"))
        for fn in ("elevator_sweep_q08.mat", "aileron_sweep_q08.mat"):
            shutil.copy2(demo_folder / "raw" / fn, folder / "raw" / fn)
        _, cycle = w.until(has_run("ail-sweep-q08"))
    after = envelope(cycle)
    assert [p["q"] for p in after["tracks"]["bending1"]] == [0.0, 0.2, 0.4, 0.6, 0.8]
    assert after["next_q"] == pytest.approx(1.0) and after["statement"] != before["statement"]
    html = report.read_text()
    assert after["statement"].split(";")[0].split(":")[0] in html
