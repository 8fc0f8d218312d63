"""The campaign's report: sections built from its results, handed to :mod:`sysid.report`.

Each analysis type says what its results contribute (its rows, its summary
lines, its captions, its own section): this module asks the registry and never
branches on a type's name. Numbers come from the results as stored (each
outcome's summary loaded back through its type) and figures are the PNGs the
workers drew; nothing is recomputed.
"""

from __future__ import annotations

import datetime as _dt
import os
import platform
from pathlib import Path
from typing import Any, Mapping, Sequence

from ..core import format_uncertain, warning_sentences
from ..report import Section, table, write_report

__all__ = ["campaign_sections", "build_campaign_report", "store_report"]


def _num(v: Any, fmt: str = ".4g") -> str:
    from ..analyses.base import format_num

    return format_num(v, fmt)


def _tags(run: str | None, tags: Mapping, among: Sequence[str] | None = None) -> str:
    """The run's conditions; with ``among`` (the runs compared), only those that vary."""
    t = tags.get(run, {}) if run else {}
    if among and len(among) > 1:
        vary = {k for k in t if len({repr(tags.get(r, {}).get(k)) for r in among}) > 1}
        t = {k: v for k, v in t.items() if k in vary}
    return ", ".join(f"{k} = {v}" for k, v in t.items())


def _varying(run: str | None, tags: Mapping, among: Sequence[str]) -> str:
    """The run's conditions that vary among ``among`` (none when it is one run)."""
    t = tags.get(run, {}) if run else {}
    t = {k: v for k, v in t.items() if len({repr(tags.get(x, {}).get(k)) for x in among}) > 1}
    return ", ".join(f"{k} = {v}" for k, v in t.items())


def _loaded(outcomes: Sequence[Mapping]) -> list:
    """Each outcome's result object (None where it failed), loaded through its type."""
    from ..analyses import get

    return [None if o["error"] is not None else get(o["type"]).load(o["result"])
            for o in outcomes]


# --------------------------------------------------------------------------
# sections
# --------------------------------------------------------------------------
def _warning_rows(outcomes: Sequence[Mapping], analysis: str | None = None) -> list[dict]:
    """One row per warning of the completed outcomes (of one analysis, or all)."""
    return [{"analysis": o["analysis"], "run": o["run"] or "all", "warning": w}
            for o in outcomes if o["error"] is None
            and (analysis is None or o["analysis"] == analysis)
            for w in warning_sentences(o["result"])]


def _add_warnings(sec: Section, outcomes: Sequence[Mapping]) -> None:
    """The warnings of a section's outcomes, as a table beside its numbers."""
    rows = [{k: v for k, v in r.items() if k != "analysis"} for r in _warning_rows(outcomes)]
    if rows:
        sec.tables.append(table(rows, "Warnings"))


def _verdict_section(camp, outcomes: list, results: list, checks: Sequence[Mapping]) -> Section:
    """The box the report opens with: go or stop for the next step (the types that judge
    one, the flutter envelope), what the others flag (a damping trend that turns over),
    then what failed and how many warnings were given."""
    from ..analyses import get

    verdicts = [v for o, r in zip(outcomes, results) if r is not None
                for v in [get(o["type"]).verdict(o, r)] if v]
    n_failed = sum(o["error"] is not None for o in outcomes)
    n_warn = len(_warning_rows(outcomes)) + sum("warning" in c for c in checks)
    stop = any(v["stop"] for v in verdicts)
    heads = [v["headline"] for v in verdicts if v["headline"]]  # a flag alone has none
    head = ("; ".join(heads) if heads else
            "No analysis of this campaign judges a next step (a flutter analysis does).")
    sec = Section("Verdict", head, kind="verdict stop" if stop else "verdict")
    for v in verdicts:
        sec.paragraphs.extend(v["lines"])
        if v["rows"]:
            sec.tables.append(table(v["rows"], "Predicted flutter onset: the three predictors "
                                               "(90% intervals); 'decides': the lowest lower "
                                               "bound"))
    damping = _damping_trend_rows(outcomes, results)
    if damping:
        sec.tables.append(table(damping, "Damping against the test condition: every damping "
                                         "trend of the campaign (actuator-driven and "
                                         "output-only), slope with its σ"))
    n_disagree = sum(c.get("agrees") is False for c in checks)
    sec.paragraphs.append(
        f"{n_failed} of {len(outcomes)} analysis tasks failed; {n_warn} warning(s)"
        + (f", {n_disagree} of {len(checks)} cross-checks between analyses disagree"
           if checks else "") + " (listed in the Summary and beside each analysis).")
    return sec


def _params_text(params: Mapping[str, Any]) -> str:
    """An analysis's parameters as the manifest spells them (``band = [0.2, 4]``,
    ``channel = acc_fwd, acc_aft``), not a JSON object."""
    def value(v):
        if isinstance(v, bool):
            return str(v).lower()
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, Mapping):
            return "{" + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + "}"
        return f"{v:g}" if isinstance(v, float) else str(v)

    return "; ".join(f"{k} = {value(v)}" for k, v in params.items()) or "defaults"


def _damping_trend_rows(outcomes: list, results: list) -> list[dict]:
    """One row per damping trend (``trends`` of ``zeta``): what it follows, the slope and
    what the slope says, so a mode whose damping falls is in the first box."""
    rows = []
    for o, r in zip(outcomes, results):
        if r is None or o["type"] != "trends":
            continue
        s = r.summary()
        if s.get("quantity") != "zeta" or s.get("slope") is None:
            continue
        reading = ("no significant trend" if not s.get("significant")
                   else "rises" if s["slope"] > 0 else "FALLS")
        turn = s.get("turnover")
        if turn and turn.get("precedes_flutter"):
            reading = (f"TURNS OVER at {s.get('against', 'x')} ≈ "
                       f"{format_uncertain(turn['x'], turn.get('x_std'))}")
        f = s.get("freq_hz")
        rows.append({"trend": o["analysis"], "of": s.get("of", ""),
                     "mode": "" if f is None else f"{f:.4g} Hz",
                     "against": s.get("against", ""),
                     "slope": format_uncertain(s["slope"], s.get("slope_std")),
                     "shape": s.get("model", "linear"),
                     "reading": reading, "runs": s.get("n", "")})
    return rows


def _check_rows(checks: Sequence[Mapping]) -> list[dict]:
    return [{"check": c["check"], "quantity": c["quantity"],
             "value": format_uncertain(c["value"], c["std"]),
             "other": format_uncertain(c["other"], c["other_std"]),
             "agrees": {True: "yes", False: "NO", None: "no σ"}[c["agrees"]]} for c in checks]


def _summary_section(camp, outcomes: list, results: list, tags: dict,
                     checks: Sequence[Mapping] = ()) -> Section:
    from ..analyses import get

    n_failed = sum(o["error"] is not None for o in outcomes)
    sec = Section("Summary", f"{len(camp.runs)} runs, {len(camp.analyses)} analyses in "
                             f"{len(outcomes)} tasks (an analysis on one run, or on all its "
                             f"runs), {n_failed} failed.")
    # the analyses a type shows in its own section (the modal fits feeding the Envelope)
    claimed = {up for a in camp.analyses if get(a.type).claims_upstream for up in a.of}
    tables: dict[tuple, tuple[str, list]] = {}
    statements = []
    for k, (o, res) in enumerate(zip(outcomes, results)):
        if res is None:
            continue
        atype = get(o["type"])
        if o["analysis"] not in claimed:
            where = _tags(o["run"], tags, camp.analysis(o["analysis"]).runs) if o["run"] else ""
            for order, caption, rows in atype.summary_rows(res, o, where):
                tables.setdefault((order, caption), (caption, []))[1].extend(rows)
        if atype.statement_label:
            statements.append(((atype.summary_order, k),
                               f"{atype.statement_label} ({o['analysis']}): "
                               f"{atype.statement(res)}."))
    for key in sorted(tables):
        caption, rows = tables[key]
        if rows:
            sec.tables.append(table(rows, caption))
    sec.paragraphs.extend(s for _, s in sorted(statements))
    warned = _warning_rows(outcomes) + [
        {"analysis": " vs ".join(c["analyses"]), "run": " vs ".join(c["runs"]),
         "warning": c["warning"]} for c in checks if "warning" in c]
    if warned:
        n_an = len({w["analysis"] for w in warned})
        sec.paragraphs.append(f"{len(warned)} warning(s) in {n_an} analyses: an estimate that "
                              "disagrees with its cross-check, a default that was a guess, an "
                              "interval left open (listed below and beside each analysis).")
        sec.tables.append(table(warned, "Warnings"))
    else:
        sec.paragraphs.append("No analysis gave a warning.")
    if checks:
        sec.tables.append(table(_check_rows(checks), "Cross-checks between analyses: the same "
                                "mode's damping from a free decay and a modal fit at one "
                                "condition (±1σ; they agree within 1.96 σ combined)"))
    failed = [{"analysis": o["analysis"], "run": o["run"] or "all", "error": o["error"]}
              for o in outcomes if o["error"] is not None]
    if failed:
        sec.tables.append(table(failed, "Failed analyses"))
    else:
        sec.paragraphs.append("Every analysis completed.")
    return sec


def _own_sections(camp, outcomes: list, results: list) -> list[Section]:
    """The sections of the types that have one of their own (the Envelope)."""
    from ..analyses import registry

    out = []
    for atype in registry().values():
        if not atype.section_title:
            continue
        mine = [(o, r) for o, r in zip(outcomes, results) if o["type"] == atype.name]
        if mine:
            sec = atype.section([o for o, _ in mine], [r for _, r in mine])
            if sec is not None:
                _add_warnings(sec, [o for o, _ in mine])
                out.append(sec)
    return out


def _analysis_sections(camp, outcomes: list, results: list, tags: dict) -> list[Section]:
    from ..analyses import get

    out = []
    for a in camp.analyses:
        atype = get(a.type)
        if atype.section_title:
            continue
        mine = [(o, r) for o, r in zip(outcomes, results) if o["analysis"] == a.id]
        params = {k: v for k, v in a.params.items() if v is not None}
        text = (f"{a.description + ' ' if a.description else ''}{a.type} on "
                f"{', '.join(a.runs) if a.runs else 'the results of ' + ', '.join(a.of)}; "
                f"parameters: {_params_text(params)}.")
        sec = Section(f"{a.id} ({a.type})", text)
        rows = [row for o, r in mine if r is not None
                for row in atype.rows(r, o["run"], _varying(o["run"], tags, a.runs))]
        if rows:
            sec.tables.append(table(rows))
        _add_warnings(sec, [o for o, _ in mine])
        for o, r in mine:
            statement = atype.statement(r) if r is not None else ""
            if statement:
                sec.paragraphs.append(statement + ".")
            if o["error"] is not None:
                sec.paragraphs.append(f"FAILED on {o['run'] or 'all'}: {o['error']}")
            for name, png in o.get("figure_png", {}).items():
                sec.figures.append(png)
                sec.vectors.append(o.get("figure_svg", {}).get(name))
                sec.captions.append(f"{a.id}, {o['run'] or 'all runs'}: "
                                    f"{atype.captions.get(name, name)}")
        if any(o["error"] is not None for o, _ in mine):
            sec.error = f"{sum(o['error'] is not None for o, _ in mine)} of {len(mine)} failed"
        out.append(sec)
    return out


def _runs_section(camp, runs: list) -> Section:
    order = {r.id: k for k, r in enumerate(camp.runs)}
    rows = []
    for e in sorted(runs, key=lambda e: order.get(e.id, 1 << 30)):
        spec = camp.run(e.id)
        rows.append({"id": e.id, "kind": e.kind, "fs Hz": _num(e.fs), "duration s":
                     _num(e.duration_s), "channels": ", ".join(c["name"] for c in e.channels),
                     "conditions": _tags(e.id, {e.id: e.tags}),
                     "description": spec.description})
    return Section("Runs", f"{len(runs)} runs ingested into {camp.store_dir}.", [table(rows)])


def _provenance_section(camp, runs: list, outcomes: list) -> Section:
    from importlib import metadata

    from .. import __version__

    files = [{"run": e.id, "raw file": str(Path(e.source).name), "sha256": e.sha256,
              "store file": Path(e.path).name} for e in runs]
    keys = [{"analysis": o["analysis"], "run": o["run"] or "all", "cache key": o["key"][:20],
             "cached": o["cached"]} for o in outcomes]
    params = [{"analysis": a.id, "type": a.type,
               "parameters": _params_text({k: v for k, v in a.params.items()
                                           if v is not None})} for a in camp.analyses]
    vers = [{"package": "sysid", "version": __version__},
            {"package": "python", "version": platform.python_version()}]
    for pkg in ("numpy", "scipy", "pandas", "pyarrow", "matplotlib", "control", "jinja2"):
        try:
            vers.append({"package": pkg, "version": metadata.version(pkg)})
        except metadata.PackageNotFoundError:
            pass
    return Section("Provenance", "Every number above can be traced to these raw files "
                   "(sha256), parameters, cache keys and package versions; everything in "
                   "results/ and reports/ is rebuilt from raw files and the manifest.",
                   # a campaign of runs only has no parameters nor keys: no empty table
                   [table(rows, caption) for rows, caption in (
                       (files, "Raw files"), (params, "Analysis parameters"),
                       (keys, "Cache keys"), (vers, "Package versions")) if rows])


def snapshot(camp, result) -> dict:
    """What the next report compares with (kept beside the report): the runs, every
    estimated number with its σ (``{label: [value, std]}``) and the warnings."""
    from ..analyses import get

    values: dict[str, list] = {}
    for o, r in zip(result.outcomes, _loaded(result.outcomes)):
        if r is None:
            continue
        where = f"{o['analysis']} {o['run'] or 'all'}"
        s = r.summary()
        for k, m in enumerate(get(o["type"]).modes(r)):
            for q, sq in (("freq_hz", "freq_std_hz"), ("zeta", "zeta_std")):
                if m.get(q) is not None:
                    values[f"{where} mode {k + 1} {q}"] = [m[q], m.get(sq)]
        if s.get("slope") is not None:
            values[f"{where} slope"] = [s["slope"], s.get("slope_std")]
        for name, on in (s.get("onset") or {}).items():
            if on and on.get("found") and on.get("q_low") is not None:
                half = (on["q_high"] - on["q_low"]) / (2 * 1.645)
                values[f"{where} onset ({name})"] = [on["q"], half]
    return {"generated": _meta(camp)["generated"], "runs": sorted(e.id for e in result.runs),
            "values": values,
            "warnings": sorted({f"{w['analysis']}/{w['run']}: {w['warning']}"
                                for w in _warning_rows(result.outcomes)})}


#: how far a number must move, in its combined σ, to be listed as changed
MOVED_SIGMA = 1.96


def _changes_section(prev: Mapping | None, now: Mapping) -> Section:
    """What an engineer reads after a test day: new or removed runs, the numbers that
    moved by more than MOVED_SIGMA combined σ, the warnings that are new."""
    import math

    if not prev:
        return Section("Since the last report",
                       "This is the first report of this campaign in this folder: the next "
                       "one lists the runs added, the numbers that moved beyond their σ and "
                       "the new warnings.")
    new_runs = [r for r in now["runs"] if r not in prev.get("runs", [])]
    gone = [r for r in prev.get("runs", []) if r not in now["runs"]]
    moved = []
    for label, (v, sd) in now["values"].items():
        old = (prev.get("values") or {}).get(label)
        if old is None or old[0] is None or v is None:
            continue
        comb = math.hypot(sd or 0.0, old[1] or 0.0)
        if comb > 0 and abs(v - old[0]) > MOVED_SIGMA * comb:
            moved.append({"quantity": label, "before": format_uncertain(old[0], old[1]),
                          "now": format_uncertain(v, sd),
                          "change (combined σ)": f"{(v - old[0]) / comb:+.1f}"})
    new_warn = [w for w in now["warnings"] if w not in prev.get("warnings", [])]
    n_gone_warn = sum(w not in now["warnings"] for w in prev.get("warnings", []))
    head = (f"Against the report of {prev.get('generated') or 'the last run'}: "
            f"{len(new_runs)} new run(s), {len(gone)} removed, {len(moved)} number(s) moved "
            f"beyond {MOVED_SIGMA:g} combined σ, {len(new_warn)} new warning(s), "
            f"{n_gone_warn} warning(s) no longer given.")
    sec = Section("Since the last report", head)
    if new_runs:
        sec.paragraphs.append("New runs: " + ", ".join(new_runs) + ".")
    if gone:
        sec.paragraphs.append("Runs no longer in the campaign: " + ", ".join(gone) + ".")
    if moved:
        sec.tables.append(table(moved, "Numbers that moved beyond their combined σ"))
    if new_warn:
        sec.tables.append(table([{"warning": w} for w in new_warn], "New warnings"))
    return sec


def campaign_sections(camp, result, previous: Mapping | None = None,
                      current: Mapping | None = None) -> list[Section]:
    """Verdict, what changed since the last report (with ``current``, the snapshot of
    this run, and ``previous``, the last report's), summary, the types' own sections,
    one section per analysis, the runs, provenance."""
    tags = {r.id: dict(r.tags) for r in camp.runs}
    outcomes = result.outcomes
    results = _loaded(outcomes)
    checks = result.checks
    changes = [] if current is None else [_changes_section(previous, current)]
    return [_verdict_section(camp, outcomes, results, checks), *changes,
            _summary_section(camp, outcomes, results, tags, checks),
            *_own_sections(camp, outcomes, results),
            *_analysis_sections(camp, outcomes, results, tags),
            _runs_section(camp, result.runs), _provenance_section(camp, result.runs, outcomes)]


def _meta(camp) -> dict:
    from .. import __version__

    return {"name": camp.name, "description": camp.description,
            "generated": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "version": __version__, "manifest": str(camp.manifest)}


def build_campaign_report(camp, result, out_dir: str | os.PathLike, *,
                          progress: Any = None, previous: Mapping | None = None,
                          current: Mapping | None = None) -> dict[str, Path]:
    """Write ``out_dir/report.html`` and ``out_dir/report.pdf`` for a campaign run.

    ``result`` is a :class:`~sysid.campaign.runner.CampaignResult` whose
    outcomes carry their figures as PNG bytes (``figure_png``); ``previous`` and
    ``current`` (see :func:`snapshot`) give the "Since the last report" section.
    """
    meta = _meta(camp)
    return write_report(campaign_sections(camp, result, previous, current), out_dir, meta,
                        progress=progress)


# --------------------------------------------------------------------------
# a report of the store alone: the run catalog and each run's time history
# --------------------------------------------------------------------------
def _catalog_section(camp) -> Section:
    from .. import store

    cat = store.catalog(camp.store_dir)
    order = {r.id: k for k, r in enumerate(camp.runs)}  # manifest order, not file order
    cat = cat.assign(_o=cat["id"].map(order)).sort_values("_o", na_position="last")
    tab = cat[["id", "kind", "fs", "duration_s", "channels", "tags", "sha256"]].copy()
    tab["channels"] = tab["channels"].map(lambda c: ", ".join(c))
    tab["sha256"] = tab["sha256"].str[:12]
    tab = tab.rename(columns={"fs": "fs [Hz]", "duration_s": "duration [s]",
                              "sha256": "sha256 (raw)"})
    return Section("Runs", f"{len(cat)} runs ingested into {camp.store_dir}.", [tab])


def _run_sections(camp) -> list[Section]:
    from ..io import read
    from ..plot.record import plot_record
    from ..store import run_path

    out = []
    for spec in camp.runs:
        # a run the manifest ingested with allow_nan holds NaN on purpose: draw it with its gaps
        rec = read(run_path(camp.store_dir, spec.id), allow_nan=spec.allow_nan)
        fig = plot_record(rec, title=f"{rec.id} ({rec.kind})").figure
        tags = ", ".join(f"{k} = {v}" for k, v in rec.tags.items()) or "none"
        out.append(Section(
            f"Run {rec.id}",
            f"{spec.description + ' ' if spec.description else ''}{rec.kind}, "
            f"{rec.n_samples} samples at {rec.fs:g} Hz; conditions: {tags}; "
            f"source {Path(rec.provenance.source).name} (reader {rec.provenance.reader}).",
            figures=[fig],
        ))
    return out


def store_report(camp, out_dir: str | os.PathLike, *,
                 sections: Sequence[Section] = ()) -> dict[str, Path]:
    """Write ``out_dir/report.{html,pdf}`` of an ingested campaign's store: the run
    catalog, ``sections`` (from analyses), and one time-history figure per run."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    with plt.rc_context({"figure.max_open_warning": 0}):  # one open figure per run, closed below
        all_sections = [_catalog_section(camp), *sections, *_run_sections(camp)]
    meta = {**_meta(camp), "manifest": str(camp.root / "campaign.toml")}
    try:
        return write_report(all_sections, out_dir, meta)
    finally:
        for s in all_sections:
            for f in s.figures:
                plt.close(f)
