"""Turn a checked manifest into tasks: one per (analysis, run), or one per combined
analysis, each with its cache key and the tasks it waits for.

A task carries paths and parameters, never arrays, so it can be sent to a
worker process or a Dask cluster. Its key (see :func:`sysid.campaign.cache.task_key`)
covers everything its result depends on, so it is known before anything runs.
"""

from __future__ import annotations

import graphlib
import heapq
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from .. import analyses
from .cache import ALL, file_digest, result_folder, task_key

__all__ = ["Task", "plan", "dependency_order"]


@dataclass(frozen=True)
class Task:
    """One unit of work: an analysis on one run (``run``) or on all its runs (``run=None``)."""

    analysis: str
    type: str
    run: str | None
    runs: tuple                     # run ids it is about
    params: dict
    key: str
    folder: str                     # results/<analysis>/<run or all>
    run_paths: dict                 # run id -> Parquet path (inputs, validate run)
    allow_nan: dict                 # run id -> bool
    tags: dict                      # run id -> tags
    files: dict                     # manifest-relative path -> absolute path
    upstream: tuple = ()            # (run, folder) of the results it reads
    deps: tuple = ()                # keys of the tasks it waits for
    root: str = ""

    @property
    def label(self) -> str:
        return f"{self.analysis}/{self.run or ALL}"

    def to_dict(self) -> dict:
        """Plain data, for pickling to any executor."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def plan(camp, runs: Mapping[str, Mapping[str, Any]]) -> list[Task]:
    """Tasks of every analysis of ``camp``, upstream first.

    ``runs`` maps run id to its stored metadata (the Parquet footer: raw
    sha256 and ingest settings), so planning reads no samples.
    """
    tasks: list[Task] = []
    by_analysis: dict[str, list[Task]] = {}
    digests = {}
    for a in dependency_order(camp.analyses):
        spec = analyses.get(a.type)
        files = {}
        for f in a.files:
            rel = str(f.relative_to(camp.root))
            files[rel] = str(f)
            if str(f) not in digests:  # a model file named by several analyses is hashed once
                digests[str(f)] = file_digest(f)
        file_keys = {rel: digests[p] for rel, p in files.items()}
        out: list[Task] = []
        if spec.uses == "results":
            ups = [u for up in a.of for u in by_analysis[up]]
            if len(a.of) == 1:
                ups = [u for u in ups if u.run is None or u.run in a.runs]
            inputs = sorted({r for u in ups for r in u.runs} | set(a.runs))
            key = task_key(a.type, a.params, [runs[r] for r in inputs], file_keys,
                           [u.key for u in ups])
            out.append(_task(camp, a, None, inputs, key, runs, files,
                             upstream=tuple((u.run or ALL, u.folder) for u in ups),
                             deps=tuple(u.key for u in ups)))
        elif spec.per_run:
            for rid in a.runs:
                inputs = [rid] + spec.extra_runs(a.params)
                key = task_key(a.type, a.params, [runs[r] for r in inputs], file_keys, [])
                out.append(_task(camp, a, rid, inputs, key, runs, files))
        else:
            ups = [u for up in a.of for u in by_analysis[up]]   # an optional 'of'
            inputs = list(dict.fromkeys([*a.runs, *spec.extra_runs(a.params)]))
            key = task_key(a.type, a.params, [runs[r] for r in inputs], file_keys,
                           [u.key for u in ups])
            out.append(_task(camp, a, None, inputs, key, runs, files,
                             upstream=tuple((u.run or ALL, u.folder) for u in ups),
                             deps=tuple(u.key for u in ups)))
        by_analysis[a.id] = out
        tasks.extend(out)
    return tasks


def dependency_order(specs: Sequence[Any]) -> list:
    """``specs`` (analyses) with each after the analyses its ``of`` names, otherwise in
    manifest order; a manifest may list a ``trends`` before what it uses.

    The manifest refuses a cycle at load, naming it; here one is a bug.
    """
    sorter = graphlib.TopologicalSorter({s.id: s.of for s in specs})
    by_id = {s.id: s for s in specs}
    order = {s.id: k for k, s in enumerate(specs)}
    sorter.prepare()
    ready: list[int] = []
    out: list = []
    while sorter.is_active():
        for n in sorter.get_ready():
            heapq.heappush(ready, order[n])
        # the earliest ready one first: a manifest already in order keeps it
        n = specs[heapq.heappop(ready)].id
        out.append(by_id[n])
        sorter.done(n)
    return out


def _task(camp, a, rid, inputs, key, runs, files, upstream=(), deps=()) -> Task:
    from ..store import run_path

    return Task(
        analysis=a.id, type=a.type, run=rid, runs=tuple([rid] if rid else a.runs),
        params=dict(a.params), key=key,
        folder=str(result_folder(camp.results_dir, a.id, rid)),
        run_paths={r: str(run_path(camp.store_dir, r)) for r in inputs},
        allow_nan={r: camp.run(r).allow_nan for r in inputs},
        tags={r: dict(camp.run(r).tags) for r in set(inputs) | set(a.runs)},
        files=files, upstream=tuple(upstream), deps=tuple(deps), root=str(camp.root),
    )
