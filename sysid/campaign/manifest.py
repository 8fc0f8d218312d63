"""The campaign manifest (``experiments/<name>/campaign.toml``): runs and analyses.

The manifest lists the runs (raw file, kind, channel units and roles, test
conditions) and the analyses to make of them; see ``DESIGN.md``. Loading
validates everything before any file is written: an unknown key, a value of
the wrong type, a missing file, a duplicate run id, an analysis naming an
unknown run, analysis or model file, or a dependency cycle is a
:class:`~sysid.errors.ManifestError` naming the analysis or run and the key.
The campaign ``name`` names ``reports/NAME/`` and is checked like a run id;
ids are at most 100 bytes in UTF-8 (they name files), a ``description`` at
most 10 kB.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

from ..core import KINDS, ROLES
from ..errors import ManifestError

__all__ = ["Campaign", "RunSpec", "AnalysisSpec", "load", "ingest", "MANIFEST", "STORE",
           "RESULTS", "check_run_id", "check_channels"]

MANIFEST = "campaign.toml"
STORE = "store"
RESULTS = "results"

_TOP_KEYS = {"name", "description", "runs", "analyses", "reference"}
_RUN_KEYS = {"id", "file", "kind", "fs", "channels", "tags", "description", "format",
             "allow_nan", "allow_outside", "variables"}
_CHANNEL_KEYS = {"unit", "role", "rename", "description"}


#: Largest free text (a ``description``) in UTF-8 bytes: it is shown in the
#: report, and a paragraph is what it is for.
MAX_TEXT_BYTES = 10_000


def _text(value: Any, what: str, src: Path) -> str:
    """A free-text field (``description``): a string of at most MAX_TEXT_BYTES."""
    value = _typed(value, (str,), what, src)
    size = len(value.encode("utf-8", "surrogatepass"))
    if size > MAX_TEXT_BYTES:
        raise ManifestError(f"{src}: {what} is {size} bytes; at most {MAX_TEXT_BYTES} "
                            "(a paragraph; put longer notes in a file beside the manifest)")
    return value


def check_name(name: Any, src: Path, given: bool = True) -> str:
    """The campaign ``name`` if it is a plain name (it names ``reports/NAME/``), like a run id.

    ``given=False``: the name is the folder's, the manifest has no ``name``.
    """
    where = "key 'name'" if given else "key 'name' (not given: the folder's name)"
    try:
        return check_run_id(name, f"{src}: {where}")
    except ManifestError as exc:
        raise ManifestError(str(exc).replace(": id ", ": campaign name ", 1)) from None


def check_run_id(rid: Any, where: str) -> str:
    """``rid`` if it is a usable run or analysis id (the store's rule), else ManifestError."""
    from ..errors import ParameterError
    from ..store import check_run_id as store_check

    try:
        return store_check(rid, where)
    except ParameterError as exc:
        raise ManifestError(str(exc).replace("run id", "id", 1)) from None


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
    variables: Any = None          # MAT variables / struct paths to read (``--var``)


@dataclass(frozen=True)
class AnalysisSpec:
    """One ``[[analyses]]`` entry, checked against its type's key table.

    ``params`` holds the type's options with defaults filled in and
    ``band`` spelled ``fmin``/``fmax``; ``runs`` the run ids it applies to
    (resolved from ``runs`` or ``select``); ``of`` the analyses it uses.
    """

    id: str
    type: str
    runs: tuple
    params: dict
    description: str = ""
    of: tuple = ()
    files: tuple = ()          # extra input files (model, reference tables), absolute


@dataclass
class Campaign:
    """A loaded, validated campaign manifest."""

    root: Path
    name: str
    runs: list[RunSpec]
    analyses: list[AnalysisSpec]
    description: str = ""
    reference: dict = field(default_factory=dict)
    #: sha256 of the manifest bytes this object was parsed from (the report's stamp uses it)
    manifest_sha256: str = ""

    @property
    def store_dir(self) -> Path:
        return self.root / STORE

    @property
    def results_dir(self) -> Path:
        return self.root / RESULTS

    @property
    def manifest(self) -> Path:
        return self.root / MANIFEST

    def run(self, run_id: str) -> RunSpec:
        for r in self.runs:
            if r.id == run_id:
                return r
        raise ManifestError(
            f"{self.manifest}: no run {run_id!r}; runs: {', '.join(r.id for r in self.runs)}"
        )

    def analysis(self, analysis_id: str) -> AnalysisSpec:
        for a in self.analyses:
            if a.id == analysis_id:
                return a
        raise ManifestError(f"{self.manifest}: no analysis {analysis_id!r}; analyses: "
                            f"{', '.join(a.id for a in self.analyses)}")

    def select(self, **criteria: Any) -> list[RunSpec]:
        """Runs whose kind/tags match all ``criteria`` (``select = { kind = "dwell" }``).

        A criterion's value may be a list: any of its values matches.
        """
        from ..estimate.trends import tag_matches

        out = []
        for r in self.runs:
            attrs = {"kind": r.kind, "id": r.id, **r.tags}
            if all(tag_matches(attrs.get(k), v) for k, v in criteria.items()):
                out.append(r)
        return out


def _unknown(keys: Iterable[str], allowed: set[str], where: str, src: Path) -> None:
    extra = sorted(set(keys) - allowed)
    if extra:
        raise ManifestError(
            f"{src}: unknown key {extra[0]!r} in {where}; allowed: {', '.join(sorted(allowed))}"
        )


def _typed(value: Any, types: tuple, what: str, src: Path) -> Any:
    """``value`` if it is of ``types`` (bool is never a number), else ManifestError."""
    ok = isinstance(value, types) and not (isinstance(value, bool) and bool not in types)
    if not ok:
        names = " or ".join(t.__name__ for t in types)
        raise ManifestError(f"{src}: {what} must be {names}, got {type(value).__name__} "
                            f"{str(value)[:40]!r}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ManifestError(f"{src}: {what} must be finite, got {value!r}")
    return value


def _tag_value(v: Any, what: str, src: Path) -> Any:
    if isinstance(v, (str, int, float, bool)):
        return _typed(v, (str, int, float, bool), what, src)
    if isinstance(v, list) and all(isinstance(x, (str, int, float)) and not isinstance(x, bool)
                                   for x in v):
        return v
    raise ManifestError(f"{src}: {what} must be a string, number, boolean or a list of "
                        f"them, got {type(v).__name__}")


def _within(root: Path, file: Path, where: str, src: Path, raw: str) -> None:
    try:
        file.relative_to(root.resolve())
    except ValueError:
        raise ManifestError(
            f"{src}: {where}: file {raw[:80]!r} resolves outside the campaign folder "
            f"({root}); set allow_outside = true in that run to read it anyway") from None


def _load_run(r: Any, k: int, root: Path, src: Path, seen: set[str]) -> RunSpec:
    where = f"[[runs]] #{k + 1}"
    if not isinstance(r, dict):
        raise ManifestError(f"{src}: {where} is not a table")
    if "id" in r and isinstance(r["id"], str):
        where = f"run {r['id'][:40]!r}"
    _unknown(r, _RUN_KEYS, where, src)
    for req in ("id", "file"):
        if req not in r:
            raise ManifestError(f"{src}: {where} has no {req!r}")
    rid = check_run_id(r["id"], f"{src}: {where}")
    where = f"run {rid!r}"
    if rid in seen:
        raise ManifestError(f"{src}: duplicate run id {rid!r}")
    seen.add(rid)
    kind = _typed(r.get("kind", "other"), (str,), f"{where}: kind", src)
    if kind not in KINDS:
        raise ManifestError(f"{src}: {where}: kind {kind!r} is not one of {', '.join(KINDS)}")
    raw = _typed(r["file"], (str,), f"{where}: file", src)
    if "\x00" in raw:
        raise ManifestError(f"{src}: {where}: file name holds a NUL character")
    allow_outside = _typed(r.get("allow_outside", False), (bool,), f"{where}: allow_outside",
                           src)
    try:
        file = (root / raw).resolve(strict=False)
    except (OSError, RuntimeError) as exc:  # a symlink loop
        raise ManifestError(f"{src}: {where}: file {raw!r} cannot be resolved ({exc})") from exc
    if not allow_outside:
        _within(root, file, where, src, raw)
    if not file.is_file():
        raise ManifestError(f"{src}: {where}: file {raw} not found ({file})")
    chans = _typed(r.get("channels", {}), (dict,), f"{where}: channels", src)
    clean: dict = {}
    for cname, cmeta in chans.items():
        what = f"{where} channels.{cname}"
        _typed(cmeta, (dict,), what, src)
        _unknown(cmeta, _CHANNEL_KEYS, what, src)
        for key in ("unit", "role", "rename"):
            if key in cmeta:
                _typed(cmeta[key], (str,), f"{what}.{key}", src)
        if "description" in cmeta:
            _text(cmeta["description"], f"{what}.description", src)
        if "role" in cmeta and cmeta["role"] not in ROLES:
            raise ManifestError(f"{src}: {what}.role {cmeta['role']!r} is not one of "
                                f"{', '.join(ROLES)}")
        if "rename" in cmeta and not cmeta["rename"].strip():
            raise ManifestError(f"{src}: {what}.rename must not be empty")
        clean[cname] = {k2: v for k2, v in cmeta.items() if k2 != "description"}
    fs = r.get("fs")
    if fs is not None:
        _typed(fs, (int, float), f"{where}: fs", src)
        if fs <= 0 or fs < 1e-6 or fs > 1e9:
            raise ManifestError(f"{src}: {where}: fs must be a positive rate in Hz "
                                f"(1e-6..1e9), got {fs!r}")
    tags = _typed(r.get("tags", {}), (dict,), f"{where}: tags", src)
    tags = {str(t): _tag_value(v, f"{where}: tags.{t}", src) for t, v in tags.items()}
    fmt = r.get("format")
    if fmt is not None:
        from ..io import FORMATS

        _typed(fmt, (str,), f"{where}: format", src)
        if fmt not in FORMATS:
            raise ManifestError(f"{src}: {where}: format {fmt!r} is not one of "
                                f"{', '.join(FORMATS)}")
    variables = r.get("variables")
    if variables is not None and not (
            isinstance(variables, str) or (isinstance(variables, list) and variables
                                           and all(isinstance(v, str) for v in variables))):
        raise ManifestError(f"{src}: {where}: variables must be a name or a list of names "
                            f"(MAT variables or struct paths such as \"Fe.Out\"), got "
                            f"{str(variables)[:40]!r}")
    return RunSpec(rid, file, kind, None if fs is None else float(fs), clean, tags,
                   _text(r.get("description", ""), f"{where}: description", src),
                   fmt, _typed(r.get("allow_nan", False), (bool,), f"{where}: allow_nan", src),
                   variables)


def load(path: str | os.PathLike) -> Campaign:
    """Load and validate a campaign manifest (a folder or its ``campaign.toml``).

    Checks every run and every analysis (keys, types, run ids, the analyses
    and files they use, dependency cycles) before returning; nothing is
    read but the manifest and nothing is written.
    """
    p = Path(path)
    src = p / MANIFEST if p.is_dir() else p
    if not src.is_file():
        raise ManifestError(f"{src}: no campaign manifest ({MANIFEST}) found")
    root = src.parent.resolve()
    data = src.read_bytes()  # read once: the stamp hashes what was parsed, not a later edit
    try:
        doc = tomllib.loads(data.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ManifestError(f"{src}: not valid TOML ({exc})") from exc
    except RecursionError:
        raise ManifestError(f"{src}: not valid TOML (arrays or tables nested too deep)") from None
    _unknown(doc, _TOP_KEYS, "the manifest's top level", src)
    runs_doc = doc.get("runs", [])
    if not isinstance(runs_doc, list) or not runs_doc:
        raise ManifestError(f"{src}: no [[runs]] entries")
    seen: set[str] = set()
    runs = [_load_run(r, k, root, src, seen) for k, r in enumerate(runs_doc)]
    name = check_name(doc.get("name", root.name), src, "name" in doc)
    camp = Campaign(root, name, runs, [],
                    _text(doc.get("description", ""), "description", src),
                    dict(_typed(doc.get("reference", {}), (dict,), "reference", src)))
    analyses_doc = doc.get("analyses", [])
    if not isinstance(analyses_doc, list):
        raise ManifestError(f"{src}: analyses must be an array of tables ([[analyses]])")
    camp.analyses = resolve_analyses(camp, analyses_doc, src)
    camp.manifest_sha256 = hashlib.sha256(data).hexdigest()
    return camp


def ingest(path: str | os.PathLike | Campaign, *,
           progress: Callable[[Iterable], Iterable] | None = None) -> list:
    """Ingest every run of the campaign at ``path`` into its ``store/`` folder.

    Returns the :class:`~sysid.store.RunEntry` list; unchanged runs are not
    rewritten (``cached=True``). Runs the manifest no longer lists are
    removed from the store, and the catalog is rebuilt, so it describes
    exactly the manifest's runs.
    """
    from ..store import ingest_file, prune, write_catalog

    from ..store import CATALOG

    camp = path if isinstance(path, Campaign) else load(path)
    runs = progress(camp.runs) if progress else camp.runs
    entries: list = []
    removed: list = []
    try:
        for r in runs:
            entries.append(ingest_file(r.file, camp.store_dir, id=r.id, fs=r.fs, kind=r.kind,
                                       tags=r.tags, channels=r.channels,
                                       allow_nan=r.allow_nan, format=r.format, replace=True,
                                       variables=r.variables))
        removed = prune(camp.store_dir, keep={r.id for r in camp.runs})
    finally:
        # the runs before a bad one are complete and stay; the catalog must list them.
        # An unchanged store keeps its catalog (rebuilding it costs more than the rest).
        cat = camp.store_dir / CATALOG
        unchanged = (len(entries) == len(camp.runs) and all(e.cached for e in entries)
                     and not removed and cat.is_file()
                     and all(cat.stat().st_mtime >= e.path.stat().st_mtime for e in entries))
        if (entries or camp.store_dir.is_dir()) and not unchanged:
            write_catalog(camp.store_dir)
    return entries


# --------------------------------------------------------------------------
# the [[analyses]] entries: each checked by its type (sysid.analyses)
# --------------------------------------------------------------------------
def resolve_analyses(camp: Campaign, docs: Any, src: Path) -> list[AnalysisSpec]:
    """Check every ``[[analyses]]`` entry and resolve its runs, upstream analyses and files."""
    from .. import analyses

    run_ids = [r.id for r in camp.runs]
    ids: list[str] = []
    counts: dict[str, int] = {}
    raw: list[tuple[str, dict, str]] = []
    for k, a in enumerate(docs):
        where = f"{src}: [[analyses]] #{k + 1}"
        if not isinstance(a, dict):
            raise ManifestError(f"{where} is not a table")
        t = analyses.get(a.get("type"), where).name
        counts[t] = counts.get(t, 0) + 1
        aid = a.get("id", t if counts[t] == 1 else f"{t}-{counts[t]}")
        check_run_id(aid, where)
        if aid in ids:
            raise ManifestError(f"{where}: duplicate analysis id {aid!r}")
        ids.append(aid)
        raw.append((aid, a, f"{src}: analysis {aid!r}"))
    types = {aid: a["type"] for aid, a, _ in raw}
    specs = []
    for aid, a, where in raw:
        t = a["type"]
        atype = analyses.get(t)
        given = {k: v for k, v in a.items() if k not in ("id", "type", "runs", "select",
                                                          "description")}
        params = analyses.options(t, given, where=where)
        of: tuple = ()
        # a type on runs may read one other analysis's result too (its optional 'of')
        if atype.uses == "results" or params.get("of") is not None:
            of = tuple(params["of"]) if isinstance(params["of"], list) else (params["of"],)
            for up in of:
                if up not in ids:
                    raise ManifestError(f"{where}: key 'of' names unknown analysis "
                                        f"{up!r}; analyses: {', '.join(ids)}")
                if types[up] not in atype.of_types:
                    raise ManifestError(f"{where}: key 'of' names {up!r}, a {types[up]} "
                                        f"analysis; {t} uses one of {', '.join(atype.of_types)}")
        runs = _resolve_runs(camp, a, where, run_ids, required=atype.uses == "runs")
        atype.check_resolved(params, runs, where)
        for key in atype.keys:
            if key.kind == "run" and params[key.name] is not None \
                    and params[key.name] not in run_ids:
                raise ManifestError(f"{where}: key {key.name!r} names unknown run "
                                    f"{params[key.name]!r}")
        files = tuple(_resolve_file(camp, params[key.name], where, key.name)
                      for key in atype.keys if key.kind == "file" and params[key.name] is not None)
        specs.append(AnalysisSpec(aid, t, tuple(runs), params,
                                  _text(a.get("description", ""),
                                        f"analysis {aid!r}: description", src), of, files))
    _check_cycles(specs, src)
    # analyses of results apply to the runs of what they use (unless they select)
    by_id = {s.id: s for s in specs}
    out = []
    for s in specs:
        if s.of and not s.runs:
            union = [r for up in s.of for r in by_id[up].runs]
            s = dataclasses.replace(s, runs=tuple(dict.fromkeys(union)))
        out.append(s)
    return out


def _resolve_runs(camp: Campaign, a: dict, where: str, run_ids: list,
                  required: bool) -> list[str]:
    if "runs" in a and "select" in a:
        raise ManifestError(f"{where}: give 'runs' or 'select', not both")
    if "runs" in a:
        runs = a["runs"]
        if not isinstance(runs, list) or not runs or not all(isinstance(r, str) for r in runs):
            raise ManifestError(f"{where}: key 'runs' must be a non-empty list of run ids")
        for r in runs:
            if r not in run_ids:
                raise ManifestError(f"{where}: key 'runs' names unknown run {r!r}; runs: "
                                    f"{', '.join(run_ids)}")
        if len(set(runs)) != len(runs):
            raise ManifestError(f"{where}: key 'runs' lists a run twice")
        return list(runs)
    if "select" in a:
        sel = a["select"]
        if not isinstance(sel, dict) or not sel:
            raise ManifestError(f"{where}: key 'select' must be a table such as "
                                "{ kind = \"dwell\" }")
        runs = [r.id for r in camp.select(**sel)]
        if not runs:
            raise ManifestError(f"{where}: key 'select' {sel!r} matches no run")
        return runs
    if required:
        raise ManifestError(f"{where}: needs 'runs' (a list of run ids) or 'select'")
    return []


def _resolve_file(camp: Campaign, rel: str, where: str, key: str) -> Path:
    p = (camp.root / rel).resolve()
    try:
        p.relative_to(camp.root.resolve())
    except ValueError:
        raise ManifestError(f"{where}: key {key!r}: file {rel!r} is outside the campaign "
                            "folder") from None
    if not p.is_file():
        raise ManifestError(f"{where}: key {key!r}: file {rel!r} not found ({p})")
    return p


def _check_cycles(specs: list, src: Path) -> None:
    deps = {s.id: list(s.of) for s in specs}
    state: dict[str, int] = {}

    def visit(n: str, path: list[str]) -> None:
        if state.get(n) == 2:
            return
        if state.get(n) == 1:
            cyc = path[path.index(n):] + [n]
            raise ManifestError(f"{src}: analysis {n!r}: key 'of' makes a dependency cycle "
                                f"({' -> '.join(cyc)})")
        state[n] = 1
        for d in deps[n]:
            visit(d, path + [n])
        state[n] = 2

    for s in specs:
        visit(s.id, [])


def check_channels(camp: Campaign, entries: Mapping[str, Any]) -> None:
    """Every channel an analysis names exists in each of its runs (after ingest).

    ``entries`` maps run id to its :class:`~sysid.store.RunEntry`.
    """
    from .. import analyses

    def channels_of(rid: str) -> list[str]:
        return [c["name"] for c in entries[rid].channels]

    for a in camp.analyses:
        analyses.get(a.type).check_channels(a.params, a.runs, channels_of,
                                            f"{camp.manifest}: analysis {a.id!r}")
