"""Test campaigns: the manifest (``experiments/<name>/campaign.toml``) and its store.

The manifest lists the runs (raw file, kind, channel units and roles, test
conditions) and the analyses to make of them; see ``DESIGN.md``. Loading
validates everything before any file is written: an unknown key, a missing
file, a duplicate run id or an analysis naming an unknown run is a
:class:`~sysid.errors.ManifestError` naming the key or file.
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

from .core import KINDS, ROLES
from .errors import ManifestError

__all__ = ["Campaign", "RunSpec", "load", "ingest", "MANIFEST", "ANALYSIS_TYPES"]

MANIFEST = "campaign.toml"
STORE = "store"

#: Analysis types the manifest may name (see DESIGN.md).
ANALYSIS_TYPES = ("frf", "peaks", "logdec", "hammer", "tfest", "greybox", "correlate", "trends")

_TOP_KEYS = {"name", "description", "runs", "analyses", "reference"}
_RUN_KEYS = {"id", "file", "kind", "fs", "channels", "tags", "description", "format",
             "allow_nan"}
_CHANNEL_KEYS = {"unit", "role", "rename", "description"}


@dataclass(frozen=True)
class RunSpec:
    """One ``[[runs]]`` entry of a manifest."""

    id: str
    file: Path
    kind: str = "other"
    fs: float | None = None
    channels: dict = field(default_factory=dict)
    tags: dict = field(default_factory=dict)
    description: str = ""
    format: str | None = None
    allow_nan: bool = False


@dataclass
class Campaign:
    """A loaded, validated campaign manifest."""

    root: Path
    name: str
    runs: list[RunSpec]
    analyses: list[dict]
    description: str = ""
    reference: dict = field(default_factory=dict)

    @property
    def store_dir(self) -> Path:
        return self.root / STORE

    def run(self, run_id: str) -> RunSpec:
        for r in self.runs:
            if r.id == run_id:
                return r
        raise ManifestError(
            f"{self.root / MANIFEST}: no run {run_id!r}; runs: {', '.join(r.id for r in self.runs)}"
        )

    def select(self, **criteria: Any) -> list[RunSpec]:
        """Runs whose kind/tags match all ``criteria`` (``select = { kind = "dwell" }``)."""
        out = []
        for r in self.runs:
            attrs = {"kind": r.kind, "id": r.id, **r.tags}
            if all(attrs.get(k) == v for k, v in criteria.items()):
                out.append(r)
        return out


def _unknown(keys: Iterable[str], allowed: set[str], where: str, src: Path) -> None:
    extra = sorted(set(keys) - allowed)
    if extra:
        raise ManifestError(
            f"{src}: unknown key {extra[0]!r} in {where}; allowed: {', '.join(sorted(allowed))}"
        )


def load(path: str | os.PathLike) -> Campaign:
    """Load and validate a campaign manifest (a folder or its ``campaign.toml``)."""
    p = Path(path)
    src = p / MANIFEST if p.is_dir() else p
    if not src.exists():
        raise ManifestError(f"{src}: no campaign manifest ({MANIFEST}) found")
    root = src.parent
    try:
        doc = tomllib.loads(src.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ManifestError(f"{src}: not valid TOML ({exc})") from exc
    _unknown(doc, _TOP_KEYS, "the manifest's top level", src)
    runs_doc = doc.get("runs", [])
    if not isinstance(runs_doc, list) or not runs_doc:
        raise ManifestError(f"{src}: no [[runs]] entries")
    runs: list[RunSpec] = []
    seen: set[str] = set()
    for k, r in enumerate(runs_doc):
        where = f"[[runs]] #{k + 1}"
        if not isinstance(r, dict):
            raise ManifestError(f"{src}: {where} is not a table")
        if "id" in r:
            where = f"run {str(r['id'])!r}"
        _unknown(r, _RUN_KEYS, where, src)
        for req in ("id", "file"):
            if req not in r:
                raise ManifestError(f"{src}: {where} has no {req!r}")
        rid = str(r["id"])
        where = f"run {rid!r}"
        if rid in seen:
            raise ManifestError(f"{src}: duplicate run id {rid!r}")
        seen.add(rid)
        if not rid or any(ch in rid for ch in "/\\") or rid.startswith("."):
            raise ManifestError(f"{src}: {where}: id must be a plain name (no slashes)")
        kind = r.get("kind", "other")
        if kind not in KINDS:
            raise ManifestError(
                f"{src}: {where}: kind {kind!r} is not one of {', '.join(KINDS)}"
            )
        file = (root / r["file"]).resolve()
        if not file.is_file():
            raise ManifestError(f"{src}: {where}: file {r['file']} not found ({file})")
        chans = r.get("channels", {})
        if not isinstance(chans, dict):
            raise ManifestError(f"{src}: {where}: channels must be a table")
        for cname, cmeta in chans.items():
            if not isinstance(cmeta, dict):
                raise ManifestError(f"{src}: {where}: channels.{cname} must be a table")
            _unknown(cmeta, _CHANNEL_KEYS, f"{where} channels.{cname}", src)
            if "role" in cmeta and cmeta["role"] not in ROLES:
                raise ManifestError(
                    f"{src}: {where}: channels.{cname}.role {cmeta['role']!r} is not one of "
                    f"{', '.join(ROLES)}"
                )
        fs = r.get("fs")
        if fs is not None and (not isinstance(fs, (int, float)) or fs <= 0):
            raise ManifestError(f"{src}: {where}: fs must be a positive number, got {fs!r}")
        tags = r.get("tags", {})
        if not isinstance(tags, dict):
            raise ManifestError(f"{src}: {where}: tags must be a table")
        runs.append(RunSpec(rid, file, kind, None if fs is None else float(fs),
                            {c: {k2: v for k2, v in m.items() if k2 != "description"}
                             for c, m in chans.items()},
                            dict(tags), str(r.get("description", "")), r.get("format"),
                            bool(r.get("allow_nan", False))))
    analyses = doc.get("analyses", [])
    for k, a in enumerate(analyses):
        where = f"[[analyses]] #{k + 1}"
        if not isinstance(a, dict) or "type" not in a:
            raise ManifestError(f"{src}: {where} has no 'type'")
        if a["type"] not in ANALYSIS_TYPES:
            raise ManifestError(
                f"{src}: {where}: type {a['type']!r} is not one of {', '.join(ANALYSIS_TYPES)}"
            )
        for rid in a.get("runs", []):
            if rid not in seen:
                raise ManifestError(f"{src}: {where}: names unknown run {rid!r}")
    return Campaign(root, str(doc.get("name", root.name)), runs, list(analyses),
                    str(doc.get("description", "")), dict(doc.get("reference", {})))


def ingest(path: str | os.PathLike, *,
           progress: Callable[[Iterable], Iterable] | None = None) -> list:
    """Ingest every run of the campaign at ``path`` into its ``store/`` folder.

    Returns the :class:`~sysid.store.RunEntry` list; unchanged runs are not
    rewritten (``cached=True``). The catalog table is rebuilt at the end.
    """
    from .store import ingest_file, write_catalog

    camp = load(path)
    runs = progress(camp.runs) if progress else camp.runs
    entries: list = []
    try:
        for r in runs:
            entries.append(ingest_file(r.file, camp.store_dir, id=r.id, fs=r.fs, kind=r.kind,
                                       tags=r.tags, channels=r.channels,
                                       allow_nan=r.allow_nan, format=r.format))
    finally:
        # the runs before a bad one are complete and stay; the catalog must list them
        if entries:
            write_catalog(camp.store_dir)
    return entries


def run_demo(root: str | os.PathLike = ".", *, seed: int = 2026,
             progress: Callable[[Iterable], Iterable] | None = None) -> dict:
    """Write the embedded demo campaign under ``root``, ingest it and build its report.

    Writes ``root/experiments/demo/`` (raw files, ``campaign.toml``,
    ``truth.json``, ``store/``) and ``root/reports/demo/report.{html,pdf}``.
    Returns a JSON-ready summary (campaign folder, runs, report paths).
    """
    from .demo import write_demo
    from .report import build_report

    root = Path(root)
    folder = write_demo(root, seed=seed)
    entries = ingest(folder, progress=progress)
    report = build_report(load(folder), root / "reports" / load(folder).name)
    return {
        "campaign": str(folder),
        "runs": [{"id": e.id, "path": str(e.path), "fs": e.fs, "n_samples": e.n_samples,
                  "cached": e.cached} for e in entries],
        "report": {k: str(v) for k, v in report.items()},
    }
