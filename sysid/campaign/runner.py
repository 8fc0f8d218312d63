"""``sysid run``: ingest what changed, run every analysis not in the cache, report.

:func:`run` is the whole pipeline of a campaign; the CLI only calls it and
prints :meth:`CampaignResult.summary`.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from ..core import Result, warning_sentences
from ..errors import ManifestError

__all__ = ["run", "CampaignResult", "Progress"]


class Progress:
    """Receives the pipeline's progress; the default says nothing.

    ``stage(name, total)`` opens a stage (``"ingest"``, ``"analyses"``,
    ``"report"``), ``tick(label)`` advances it by one, ``done()`` closes it.
    """

    def stage(self, name: str, total: int) -> None:
        pass

    def tick(self, label: str = "") -> None:
        pass

    def done(self) -> None:
        pass


@dataclass
class CampaignResult(Result):
    """What :func:`run` did: the runs, every analysis outcome, the report."""

    campaign: Any
    runs: list
    outcomes: list                      # one dict per task (see executors.execute_task)
    report: dict = field(default_factory=dict)
    report_cached: bool = False
    seconds: float = 0.0

    @property
    def checks(self) -> list[dict]:
        """Cross-checks between analyses (:func:`sysid.campaign.checks.campaign_checks`)."""
        from .checks import campaign_checks

        return campaign_checks({r.id: dict(r.tags) for r in self.campaign.runs}, self.outcomes)

    @property
    def failed(self) -> list:
        return [o for o in self.outcomes if o["error"] is not None]

    def summary(self) -> dict:
        """The ``sysid run --json`` object: ``runs``, ``analyses``, ``report``, ``failed``."""
        analyses = []
        for o in self.outcomes:
            entry = {"id": o["analysis"], "type": o["type"], "run": o["run"],
                     "runs": list(o["runs"]), "cached": o["cached"], "key": o["key"],
                     "folder": o["folder"]}
            if o["error"] is None:
                entry["result"] = o["result"]
            else:
                entry["error"] = o["error"]
            analyses.append(entry)
        return {
            "campaign": str(self.campaign.root), "name": self.campaign.name,
            "runs": [{"id": e.id, "path": str(e.path), "fs": e.fs, "n_samples": e.n_samples,
                      "kind": e.kind, "sha256": e.sha256, "cached": e.cached}
                     for e in self.runs],
            "analyses": analyses,
            "report": {k: str(v) for k, v in self.report.items()},
            "report_cached": self.report_cached,
            "failed": len(self.failed),
            "warnings": sum(len(warning_sentences(o["result"])) for o in self.outcomes
                            if o["error"] is None)
                        + sum("warning" in c for c in self.checks),
            "checks": self.checks,
            "seconds": self.seconds,
        }

    def outcome(self, analysis: str, run: str | None = None) -> dict:
        for o in self.outcomes:
            if o["analysis"] == analysis and o["run"] == run:
                return o
        raise KeyError((analysis, run))

    def to_pandas(self):
        """One row per analysis outcome."""
        import pandas as pd

        return pd.DataFrame([{"id": o["analysis"], "type": o["type"], "run": o["run"],
                              "cached": o["cached"], "error": o["error"],
                              "seconds": o.get("seconds")} for o in self.outcomes])


def _check_writable(folder: Path, what: str) -> None:
    from ..files import check_output

    try:
        check_output(folder / ".probe", f"{what} folder")
    except OSError as exc:
        raise ManifestError(f"{folder}: the {what} folder cannot be written ({exc})") from None


def _check_results_writable(results: Path) -> None:
    """``results/`` and the analysis folders in it, whose result folders are renamed in."""
    _check_writable(results, "results")
    if results.is_dir():
        for sub in sorted(results.iterdir()):
            if sub.is_dir() and not sub.name.startswith("."):
                _check_writable(sub, "results")


@contextlib.contextmanager
def _stage(name: str, folder: Path):
    """A full or read-only disk says in which stage of the run it struck, and the file
    it was writing (the stage's ``folder`` where a writer did not say)."""
    from ..files import WriteFault, writing

    try:
        with writing(folder):
            yield
    except WriteFault as exc:
        if exc.stage is None:
            exc.stage = name
        raise


def run(path: str | os.PathLike, *, jobs: int = 1, scheduler: str | None = None,
        progress: Progress | None = None, report: bool = True,
        reports_dir: str | os.PathLike | None = None,
        on_ingested: Callable[[], Any] | None = None) -> CampaignResult:
    """Run the campaign at ``path``: ingest, analyses (cached by content), report.

    Parameters
    ----------
    path : path-like
        The campaign folder (or its ``campaign.toml``).
    jobs : int
        Worker processes on this machine (1: in this process).
    scheduler : str, optional
        A Dask scheduler address, or ``"local"`` for a ``LocalCluster``
        of ``jobs`` workers (needs the ``dask`` extra).
    progress : Progress, optional
    report : bool
        Build ``reports/<name>/report.{html,pdf}`` (default True).
    reports_dir : path-like, optional
        Default: ``<project>/reports/<name>``, where the project is the folder
        holding ``experiments/``.
    on_ingested : callable, optional
        Called once the run files are read, before any analysis; what it raises
        ends the run there (the watch does when a file changed while it was read).

    Returns
    -------
    CampaignResult
        Analyses that fail on a run are in ``failed``; the rest complete.
    """
    from ..io.parquet import read_metadata
    from .cache import prune_results, read_summary
    from .executors import execute_task, make_executor
    from .manifest import check_channels, ingest, load
    from .planner import plan

    t0 = time.perf_counter()
    progress = progress or Progress()
    camp = load(path)                              # checks the whole manifest first
    out_dir = Path(reports_dir) if reports_dir else _reports_dir(camp)
    _check_writable(camp.root, "campaign")
    _check_results_writable(camp.results_dir)
    if report:
        _check_writable(out_dir, "report")
    executor, close = make_executor(jobs, scheduler)   # an unusable scheduler fails early
    try:
        progress.stage("ingest", len(camp.runs))
        with _stage("ingest", camp.store_dir):
            entries = ingest(camp, progress=lambda runs: _ticking(runs, progress))
        progress.done()
        if on_ingested is not None:
            on_ingested()
        by_id = {e.id: e for e in entries}
        check_channels(camp, by_id)
        metas = {e.id: read_metadata(e.path) for e in entries}
        tasks = plan(camp, metas)
        prune_results(camp.results_dir, {Path(t.folder) for t in tasks})
        with _stage("analyses", camp.results_dir):
            outcomes = _execute(tasks, executor, progress, execute_task, read_summary)
    finally:
        close()
    result = CampaignResult(camp, entries, outcomes)
    if report:
        with _stage("report", out_dir):
            result.report, result.report_cached = _report(camp, result, out_dir, progress)
    result.seconds = time.perf_counter() - t0
    return result


def _ticking(items, progress: Progress):
    for it in items:
        yield it
        progress.tick(getattr(it, "id", ""))


def _reports_dir(camp) -> Path:
    root = camp.root
    base = root.parent.parent if root.parent.name == "experiments" else root.parent
    return base / "reports" / camp.name


def _execute(tasks: Sequence, executor, progress: Progress, execute_task, read_summary) -> list:
    """Run tasks, upstream first; cached ones are read, not run; order follows the plan."""
    import concurrent.futures as cf

    progress.stage("analyses", len(tasks))
    done: dict[str, dict] = {}
    waiting = list(tasks)
    running: dict = {}
    order = {t.key + t.folder: k for k, t in enumerate(tasks)}
    results: list = [None] * len(tasks)

    def finish(t, o: dict) -> None:
        done[t.key] = o
        results[order[t.key + t.folder]] = o
        progress.tick(t.label)

    while waiting or running:
        still = []
        for t in waiting:
            if any(d not in done for d in t.deps):
                still.append(t)
                continue
            stored = read_summary(t.folder)
            if stored is not None and stored.get("key") == t.key and "result" in stored:
                finish(t, {"analysis": t.analysis, "type": t.type, "run": t.run,
                           "runs": list(t.runs), "key": t.key, "folder": t.folder,
                           "cached": True, "result": stored["result"], "error": None,
                           "figures": stored.get("figures", []),
                           "tables": stored.get("tables", []), "seconds": 0.0})
                continue
            failed_up = [d for d in t.deps if done[d]["error"] is not None]
            if failed_up and len(failed_up) == len(t.deps):
                finish(t, {"analysis": t.analysis, "type": t.type, "run": t.run,
                           "runs": list(t.runs), "key": t.key, "folder": t.folder,
                           "cached": False, "result": None, "figures": [], "tables": [],
                           "error": f"every run of {done[failed_up[0]]['analysis']!r} "
                                    "failed; nothing to combine", "seconds": 0.0})
                continue
            running[executor.submit(execute_task, t.to_dict())] = t
        waiting = still
        if not running:
            if waiting:  # cannot happen with a checked manifest (no cycles)
                raise ManifestError(f"analyses wait on each other: "
                                    f"{', '.join(t.label for t in waiting)}")
            break
        finished, _ = cf.wait(list(running), return_when=cf.FIRST_COMPLETED)
        for fut in finished:
            t = running.pop(fut)
            finish(t, fut.result())
    progress.done()
    return results


def _report(camp, result: CampaignResult, out_dir: Path, progress: Progress):
    """Build the report unless its inputs (every outcome's key and state) are unchanged."""
    from .report import build_campaign_report

    state = {"keys": [[o["folder"], o["key"], o["error"]] for o in result.outcomes],
             "runs": [[e.id, e.sha256] for e in result.runs],
             # the manifest as loaded at the start: an edit during the run is the next
             # run's to report, so its stamp must not claim the edited text
             "manifest": camp.manifest_sha256
             or hashlib.sha256(camp.manifest.read_bytes()).hexdigest()}
    from .. import __version__

    state["sysid"] = __version__
    state["pdf"] = "typst"  # how the PDF is laid out: a report laid out otherwise is redone
    key = hashlib.sha256(json.dumps(state, sort_keys=True).encode()).hexdigest()
    stamp = out_dir / ".sysid-report.json"
    paths = {"html": out_dir / "report.html", "pdf": out_dir / "report.pdf"}
    previous = None
    try:
        last = json.loads(stamp.read_text())
        if last.get("key") == key and all(p.is_file() for p in paths.values()):
            return paths, True
        previous = last.get("snapshot")
    except (OSError, ValueError, AttributeError):
        pass
    progress.stage("report", 2)
    for o in result.outcomes:  # the workers drew the figures; the report only lays them out
        folder = Path(o["folder"])
        o["figure_png"] = {Path(f).stem: (folder / f).read_bytes() for f in o.get("figures", [])
                           if (folder / f).is_file()}
        o["figure_svg"] = {stem: (folder / f"{stem}.svg").read_bytes() for stem in o["figure_png"]
                           if (folder / f"{stem}.svg").is_file()}
    from .report import snapshot

    current = snapshot(camp, result)
    paths = build_campaign_report(camp, result, out_dir, progress=progress,
                                  previous=previous, current=current)
    from ..files import atomic_path

    with atomic_path(stamp) as tmp:
        tmp.write_text(json.dumps({"key": key, "snapshot": current}, default=str),
                       encoding="utf-8")
    progress.done()
    return paths, False
