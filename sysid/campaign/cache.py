"""The results folder as a content-addressed cache.

A task's key is the sha256 of canonical JSON over the analysis type and its
resolved parameters, each input run's raw sha256 and ingest settings (from
the Parquet footer: nothing is re-read), the sha256 of extra files (a
grey-box model, a reference table), the keys of the tasks it uses and the
package version. ``results/<analysis>/<run>/summary.json`` holds the key
beside the result: an unchanged rerun finds every key and recomputes
nothing; a changed raw file changes only the keys that depend on it.

A result folder is written whole into a hidden temporary folder beside it
and renamed into place, so a crash leaves the previous result or none,
never half of one.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

from ..core import json_default

__all__ = ["ALL", "SUMMARY", "task_key", "file_digest", "result_folder", "read_summary",
           "atomic_folder", "prune_results"]

#: Folder name of a result that combines runs.
ALL = "all"
SUMMARY = "summary.json"


def canonical_json(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=json_default,
                      allow_nan=True)


def file_digest(path: str | os.PathLike) -> str:
    from ..io import file_sha256

    return file_sha256(path)


def task_key(type_: str, params: Mapping[str, Any], runs: Sequence[Mapping[str, Any]],
             files: Mapping[str, str], upstream: Sequence[str]) -> str:
    """The cache key of one task (see the module docstring)."""
    from .. import __version__

    doc = {
        "type": type_, "params": dict(params),
        "runs": [{"id": m.get("id"), "sha256": m.get("provenance", {}).get("sha256"),
                  "ingest": (m.get("provenance", {}).get("history") or [None])[0]}
                 for m in runs],
        "files": dict(files), "upstream": list(upstream), "sysid": __version__,
    }
    return hashlib.sha256(canonical_json(doc).encode()).hexdigest()


def result_folder(results_dir: str | os.PathLike, analysis: str, run: str | None) -> Path:
    return Path(results_dir) / analysis / (run or ALL)


def read_summary(folder: str | os.PathLike) -> dict | None:
    """The stored ``summary.json`` of a result folder, or None if absent or unreadable."""
    p = Path(folder) / SUMMARY
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


@contextlib.contextmanager
def atomic_folder(folder: str | os.PathLike) -> Iterator[Path]:
    """Yield an empty temporary folder; on success it replaces ``folder`` whole."""
    target = Path(folder)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent))
    old = None
    try:
        yield tmp
        if target.exists():
            old = target.parent / f".{target.name}.{os.getpid()}.old"
            shutil.rmtree(old, ignore_errors=True)
            os.replace(target, old)
        os.replace(tmp, target)
    except BaseException:
        # interrupted between the two renames (Ctrl-C): the previous result goes back
        if old is not None and old.exists() and not target.exists():
            with contextlib.suppress(OSError):
                os.replace(old, target)
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def prune_results(results_dir: str | os.PathLike, keep: set[Path]) -> list[Path]:
    """Remove result folders (and leftover temporaries) that no planned task owns."""
    root = Path(results_dir)
    removed = []
    if not root.is_dir():
        return removed
    keep = {Path(k) for k in keep}
    keep_parents = {k.parent for k in keep}
    for a in sorted(root.iterdir()):
        if not a.is_dir():
            continue
        if a not in keep_parents:
            shutil.rmtree(a, ignore_errors=True)
            removed.append(a)
            continue
        for r in sorted(a.iterdir()):
            if r not in keep:
                if r.is_dir():
                    shutil.rmtree(r, ignore_errors=True)
                else:
                    r.unlink(missing_ok=True)
                removed.append(r)
    return removed
