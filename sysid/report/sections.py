"""Report sections from a campaign's results: summary, one per analysis, provenance.

Everything here lays out numbers that are already in the results (the
``summary.json`` of each analysis) and figures already drawn by the workers;
nothing is computed or read from disk.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import platform
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

__all__ = ["Section", "campaign_sections", "build_campaign_report"]


@dataclass
class Section:
    """One report section: a title, text, tables (DataFrames) and figures.

    ``figures`` are matplotlib figures or PNG bytes; ``captions`` one per
    figure; ``paragraphs`` further text (statements); ``error`` a failure
    to show; ``level`` 2 for a section, 3 for a subsection.
    """

    title: str
    text: str = ""
    tables: list = field(default_factory=list)
    figures: list = field(default_factory=list)
    paragraphs: list = field(default_factory=list)
    captions: list = field(default_factory=list)
    error: str = ""
    level: int = 2


def _df(rows: Sequence[dict], caption: str = ""):
    import pandas as pd

    df = pd.DataFrame(list(rows))
    df.attrs["caption"] = caption
    return df


def _num(v: Any, fmt: str = ".4g") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return format(v, fmt)


def _pm(v: Any, s: Any, fmt: str = ".4g", sfmt: str = ".2g") -> str:
    if s is None or (isinstance(s, float) and not math.isfinite(s)):
        return _num(v, fmt)
    return f"{_num(v, fmt)} ± {_num(s, sfmt)}"


def _poly(c: Sequence[float], s: Sequence[float] | None = None) -> str:
    deg = len(c) - 1
    terms = []
    for k, v in enumerate(c):
        p = deg - k
        coef = _pm(v, s[k] if s and s[k] else None, ".5g", ".2g")
        terms.append(coef + ("" if p == 0 else " s" if p == 1 else f" s^{p}"))
    return " + ".join(terms)


# --------------------------------------------------------------------------
# per-type rows: the headline numbers of one outcome, straight from its JSON
# --------------------------------------------------------------------------
def _tags(run: str | None, tags: dict, among: Sequence[str] | None = None) -> str:
    """The run's conditions; with ``among`` (the runs compared), only those that vary."""
    t = tags.get(run, {}) if run else {}
    if among and len(among) > 1:
        vary = {k for k in t if len({repr(tags.get(r, {}).get(k)) for r in among}) > 1}
        t = {k: v for k, v in t.items() if k in vary}
    return ", ".join(f"{k} = {v}" for k, v in t.items())


def _rows(type_: str, o: dict, tags: dict) -> list[dict]:
    r = o["result"]
    run = o["run"]
    tags = {k: v for k, v in tags.items()}
    among = o.get("runs_of_analysis")
    if among:
        tags = {run: {k: v for k, v in tags.get(run, {}).items()
                      if len({repr(tags.get(x, {}).get(k)) for x in among}) > 1}}
    if type_ == "frf":
        p = r.get("params", {})
        return [{"run": run, "input": r.get("input"), "outputs": ", ".join(r.get("outputs", {})),
                 "estimator": r.get("estimator"), "lines": len(r.get("freq", [])),
                 "resolution Hz": _num(p.get("resolution_hz")),
                 "averages": p.get("n_averages"), "conditions": _tags(run, tags)}]
    if type_ == "psd":
        p = r.get("params", {})
        return [{"run": run, "channels": ", ".join(r.get("channels", [])),
                 "resolution Hz": _num(p.get("resolution_hz")), "averages": p.get("n_averages"),
                 "conditions": _tags(run, tags)}]
    if type_ == "peaks":
        return [{"run": run, "channel": r.get("channel"), "peak": k + 1,
                 "freq Hz": _pm(pk.get("freq_hz"), pk.get("freq_std_hz"), ".5g"),
                 f"PSD ({r.get('unit') or '1'})^2/Hz": _num(pk.get("psd")),
                 "conditions": _tags(run, tags)} for k, pk in enumerate(r.get("peaks", []))]
    if type_ == "logdec":
        return [{"run": run, "channel": r.get("channel"),
                 "zeta": _pm(r.get("zeta"), r.get("zeta_std")),
                 "freq Hz (damped)": _pm(r.get("freq_hz"), r.get("freq_std_hz"), ".5g"),
                 "peaks": r.get("n_peaks"),
                 "segment s": f"{_num(r.get('t_start'))}..{_num(r.get('t_end'))}",
                 "damped-sine zeta": _pm(r.get("zeta_fit"), r.get("zeta_fit_std")),
                 "conditions": _tags(run, tags)}]
    if type_ == "hammer":
        rows = []
        for k, m in enumerate(r.get("modes", [])):
            rows.append({"run": run, "conditions": _tags(run, tags),
                         "hits used": f"{r.get('hits_used')}/{r.get('hits_detected')}",
                         "mode": k + 1, "freq Hz": _pm(m["freq_hz"], m.get("freq_std_hz"), ".5g"),
                         "zeta": _pm(m.get("zeta"), m.get("zeta_std"))})
        return rows or [{"run": run, "conditions": _tags(run, tags), "mode": "none found"}]
    if type_ == "hammer-multi":
        refs = ", ".join(x["reference"] for x in r.get("references", []))
        part = r.get("participation", [])
        return [{"references": refs, "hits used": f"{r.get('hits_used')}/{r.get('hits_detected')}",
                 "mode": k + 1, "freq Hz": _pm(m["freq_hz"], m.get("freq_std_hz"), ".5g"),
                 "zeta": _pm(m.get("zeta"), m.get("zeta_std")),
                 "participation": ", ".join(f"{n} {v:.2f}" for n, v in
                                            (part[k] if k < len(part) else {}).items())}
                for k, m in enumerate(r.get("modes", []))] or [{"references": refs,
                                                                "mode": "none found"}]
    if type_ == "tfest":
        v = r.get("validation") or {}
        c = r.get("comparison") or {}
        return [{"run": run, "pair": f"{r['input']} -> {r['output']}",
                 "num": _poly(r["num"], r.get("num_std")),
                 "den": _poly(r["den"], r.get("den_std")),
                 "delay ms": _pm(1e3 * r["delay_s"], 1e3 * r["delay_std_s"]),
                 "fit %": _num(r.get("fit_percent"), ".2f"),
                 "validation time fit %": _num(v.get("time_fit_percent"), ".2f") if v else "—",
                 "preferred": c.get("preferred", "—")}]
    if type_ == "greybox":
        rows = []
        prior = r.get("modes_prior", [])
        for k, m in enumerate(r.get("modes", [])):
            pm = prior[k] if k < len(prior) else {}
            rows.append({"mode": k + 1, "prior Hz": _num(pm.get("freq_hz")),
                         "prior zeta": _num(pm.get("zeta")),
                         "fitted Hz": _pm(m["freq_hz"], m.get("freq_std"), ".5g"),
                         "fitted zeta": _pm(m.get("zeta"), m.get("zeta_std"))})
        return rows
    if type_ == "trends":
        return [{"run": p["run"], r["against"]: _num(p["x"]),
                 r["quantity"]: _pm(p["y"], p["y_std"])} for p in r.get("points", [])]
    if type_ == "compare":
        return [{"group": k, "mean": _num(g["mean"]), "std": _num(g["std"]), "n": g["n"],
                 "runs": ", ".join(g.get("runs", []))} for k, g in r.get("groups", {}).items()]
    if type_ == "linearity":
        return [{"run": p["run"], r["against"]: _num(p["x"]),
                 "peak Hz": _num(p["peak_freq_hz"], ".5g"), "peak |H|": _num(p["peak_mag"])}
                for p in r.get("points", [])]
    if type_ == "flutter":
        return _onset_rows(r)
    if type_ == "correlate":
        return [{"quantity": x["quantity"], "test": _num(x["test"], ".5g"),
                 "reference": _num(x["reference"], ".5g"),
                 "difference %": _num(x["difference_percent"], "+.1f"),
                 "statement": x["statement"]} for x in r.get("rows", [])]
    return []


def _g3(v: Any) -> str:
    """Three significant digits, trailing zeros kept (1.30, 0.950)."""
    if v is None or not math.isfinite(v):
        return "—"
    return format(v, "#.3g").rstrip(".")


def _interval(v: dict) -> str:
    lo, hi = v.get("q_low"), v.get("q_high")
    if lo is None:
        return "—"
    return f"{_g3(lo)} – {'∞' if hi is None else _g3(hi)}"


def _onset_rows(r: dict) -> list[dict]:
    """The three predictions side by side."""
    names = {"model": "model-based (A(q) fitted jointly)", "margin": "flutter margin (Z-W)",
             "damping": "damping extrapolation"}
    rows = []
    for k in ("model", "margin", "damping"):
        v = (r.get("onset") or {}).get(k)
        if v is None:
            continue
        rows.append({"predictor": names[k] + (f": {v['method'].split('(')[-1].rstrip(')')}"
                                              if k == "damping" and "(" in v["method"] else ""),
                     "onset": _g3(v.get("q")) if v.get("found") else "none predicted",
                     "90% interval": _interval(v),
                     "basis": v.get("note", "")})
    return rows


#: What each figure the workers draw shows, by (analysis type, figure name).
_CAPTIONS = {
    ("frf", "figure"): "FRF magnitude, phase and coherence",
    ("psd", "figure"): "power spectral density",
    ("peaks", "figure"): "PSD with the peaks found",
    ("logdec", "figure"): "free decay, the peaks used and their envelope",
    ("hammer", "figure"): "hits (used and rejected), force and response",
    ("hammer", "stabilization"): "stabilization diagram with the modes kept",
    ("hammer-multi", "figure"): "FRFs of every response to every reference",
    ("hammer-multi", "stabilization"): "poly-reference stabilization diagram with the modes kept",
    ("tfest", "figure"): "measured FRF with the fitted model(s), and the time fit",
    ("tfest", "validation"): "validation run: measured and simulated output",
    ("greybox", "figure"): "measured, prior and adjusted FRFs",
    ("trends", "figure"): "quantity against the tag, with its line and confidence band",
    ("compare", "figure"): "group means with ±1σ and the values",
    ("linearity", "figure"): "FRF magnitude at each amplitude, peaks marked",
    ("correlate", "figure"): "test against reference",
    ("flutter", "figure"): "damping against the dynamic pressure with the extrapolations "
                           "(90% bands), the flutter margin, and the root locus of the "
                           "identified A(q); dotted red: the next step",
}


def _statement(o: dict) -> str:
    r = o.get("result") or {}
    return r.get("statement", "")


# --------------------------------------------------------------------------
# sections
# --------------------------------------------------------------------------
def _summary_section(camp, outcomes: list, tags: dict) -> Section:
    n_failed = sum(o["error"] is not None for o in outcomes)
    sec = Section("Summary", f"{len(camp.runs)} runs, {len(camp.analyses)} analyses in "
                             f"{len(outcomes)} tasks (an analysis on one run, or on all its "
                             f"runs), {n_failed} failed.")
    ok = [o for o in outcomes if o["error"] is None]
    # tfest analyses that feed a flutter analysis are modal fits, not actuator models:
    # their pair of modes is in the Envelope section
    modal_fits = {up for a in camp.analyses if a.type == "flutter" for up in a.of}
    servo = []
    for o in ok:
        if o["type"] == "tfest" and o["analysis"] not in modal_fits:
            r = o["result"]
            servo.append({"analysis": o["analysis"], "run": o["run"],
                          "model": f"({_poly(r['num'], r.get('num_std'))}) / "
                                   f"({_poly(r['den'], r.get('den_std'))})",
                          "delay ms": _pm(1e3 * r["delay_s"], 1e3 * r["delay_std_s"]),
                          "fit %": _num(r["fit_percent"], ".2f"),
                          "validation time fit %": _num(
                              (r.get("validation") or {}).get("time_fit_percent"), ".2f")})
    if servo:
        sec.tables.append(_df(servo, "Servo models (±1σ), fit in MATLAB's sense"))
    modes = []
    for o in ok:
        if o["type"] in ("hammer", "hammer-multi", "greybox"):
            runs_of = camp.analysis(o["analysis"]).runs
            where = (_tags(o["run"], tags, runs_of) if o["run"] else "multi-reference"
                     if o["type"] == "hammer-multi" else "model adjustment")
            for k, m in enumerate(o["result"].get("modes", [])):
                modes.append({"analysis": o["analysis"], "run": o["run"] or "all",
                              "configuration": where, "mode": k + 1,
                              "freq Hz": _pm(m["freq_hz"], m.get("freq_std_hz", m.get("freq_std")),
                                             ".5g"),
                              "zeta": _pm(m.get("zeta"), m.get("zeta_std"))})
        elif o["type"] == "logdec":
            r = o["result"]
            modes.append({"analysis": o["analysis"], "run": o["run"],
                          "configuration": _tags(o["run"], tags,
                                                 camp.analysis(o["analysis"]).runs),
                          "mode": "decay",
                          "freq Hz": _pm(r.get("freq_natural_hz"), r.get("freq_std_hz"), ".5g"),
                          "zeta": _pm(r.get("zeta"), r.get("zeta_std"))})
    if modes:
        sec.tables.append(_df(modes, "Modal frequencies and damping (±1σ) per configuration"))
    for kind, label in (("trends", "Trend"), ("compare", "Comparison"),
                        ("linearity", "Linearity")):
        for o in ok:
            if o["type"] == kind:
                sec.paragraphs.append(f"{label} ({o['analysis']}): {_statement(o)}.")
    corr = []
    for o in ok:
        if o["type"] == "correlate":
            for x in o["result"].get("rows", []):
                corr.append({"analysis": o["analysis"], "quantity": x["quantity"],
                             "test": _num(x["test"], ".5g"), "reference": _num(x["reference"], ".5g"),
                             "difference %": _num(x["difference_percent"], "+.1f"),
                             "statement": x["statement"]})
    if corr:
        sec.tables.append(_df(corr, "Test against model"))
    for o in ok:
        if o["type"] == "flutter":
            r = o["result"]
            sec.tables.append(_df(_onset_rows(r), f"Envelope ({o['analysis']}): predicted "
                                                  f"flutter onset in {r['against']}"))
            sec.paragraphs.append(f"Envelope ({o['analysis']}): {r['statement']}.")
    failed = [{"analysis": o["analysis"], "run": o["run"] or "all", "error": o["error"]}
              for o in outcomes if o["error"] is not None]
    if failed:
        sec.tables.append(_df(failed, "Failed analyses"))
    else:
        sec.paragraphs.append("Every analysis completed.")
    return sec


def _analysis_sections(camp, outcomes: list, tags: dict) -> list[Section]:
    out = []
    for a in camp.analyses:
        if a.type == "flutter":      # in the Envelope section
            continue
        mine = [o for o in outcomes if o["analysis"] == a.id]
        params = {k: v for k, v in a.params.items() if v is not None}
        text = (f"{a.description + ' ' if a.description else ''}{a.type} on "
                f"{', '.join(a.runs) if a.runs else 'the results of ' + ', '.join(a.of)}; "
                f"parameters: {json.dumps(params, default=str)}.")
        sec = Section(f"{a.id} ({a.type})", text)
        rows = [row for o in mine if o["error"] is None
                for row in _rows(a.type, {**o, "runs_of_analysis": a.runs}, tags)]
        if rows:
            sec.tables.append(_df(rows))
        for o in mine:
            if _statement(o):
                sec.paragraphs.append(_statement(o) + ".")
            if o["error"] is not None:
                sec.paragraphs.append(f"FAILED on {o['run'] or 'all'}: {o['error']}")
            for name, png in o.get("figure_png", {}).items():
                sec.figures.append(png)
                sec.captions.append(f"{a.id}, {o['run'] or 'all runs'}: "
                                    f"{_CAPTIONS.get((a.type, name), name)}")
        if any(o["error"] is not None for o in mine):
            sec.error = f"{sum(o['error'] is not None for o in mine)} of {len(mine)} failed"
        out.append(sec)
    return out


def _envelope_section(camp, outcomes: list) -> Section | None:
    """Envelope expansion: the flutter analyses' predictions, statement and figures."""
    mine = [o for o in outcomes if o["type"] == "flutter"]
    if not mine:
        return None
    sec = Section("Envelope", "Is the next dynamic pressure safe? Three predictions of the "
                  "flutter onset from the subcritical runs, each with its 90% interval: the "
                  "damping of each mode extrapolated to zero, the Zimmerman-Weissenburger "
                  "flutter margin of the mode pair, and the model file's structure fitted "
                  "jointly as A(q) with its eigenvalues followed to the first zero crossing. "
                  "A next step at or beyond the lowest lower bound is inside a 90% interval.")
    for o in mine:
        if o["error"] is not None:
            sec.paragraphs.append(f"FAILED ({o['analysis']}): {o['error']}")
            sec.error = "failed"
            continue
        r = o["result"]
        sec.paragraphs.append(f"{o['analysis']}: {r['statement']}.")
        sec.tables.append(_df(_onset_rows(r), f"{o['analysis']}: predicted onset "
                                              f"({r['against']})"))
        pts = []
        for name, track in (r.get("tracks") or {}).items():
            for p in track:
                pts.append({"mode": name, r["against"]: _num(p["q"]), "run": p["run"],
                            "freq Hz": _pm(p["freq_hz"], p.get("freq_std"), ".4g"),
                            "zeta": _pm(p["zeta"], p.get("zeta_std"))})
        if pts:
            sec.tables.append(_df(pts, "The mode pair across the runs (±1σ)"))
        for note in r.get("notes", []):
            sec.paragraphs.append(note + ".")
        for name, png in o.get("figure_png", {}).items():
            sec.figures.append(png)
            sec.captions.append(f"{o['analysis']}: {_CAPTIONS.get(('flutter', name), name)}")
    return sec


def _runs_section(camp, runs: list) -> Section:
    order = {r.id: k for k, r in enumerate(camp.runs)}
    rows = []
    for e in sorted(runs, key=lambda e: order.get(e.id, 1 << 30)):
        spec = camp.run(e.id)
        rows.append({"id": e.id, "kind": e.kind, "fs Hz": _num(e.fs), "duration s":
                     _num(e.duration_s), "channels": ", ".join(c["name"] for c in e.channels),
                     "conditions": _tags(e.id, {e.id: e.tags}),
                     "description": spec.description})
    return Section("Runs", f"{len(runs)} runs ingested into {camp.store_dir}.", [_df(rows)])


def _provenance_section(camp, runs: list, outcomes: list) -> Section:
    from importlib import metadata

    from .. import __version__

    files = [{"run": e.id, "raw file": str(Path(e.source).name), "sha256": e.sha256,
              "store file": Path(e.path).name} for e in runs]
    keys = [{"analysis": o["analysis"], "run": o["run"] or "all", "cache key": o["key"][:20],
             "cached": o["cached"]} for o in outcomes]
    params = [{"analysis": a.id, "type": a.type,
               "parameters": json.dumps({k: v for k, v in a.params.items() if v is not None},
                                        default=str)} for a in camp.analyses]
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
                   [_df(files, "Raw files"), _df(params, "Analysis parameters"),
                    _df(keys, "Cache keys"), _df(vers, "Package versions")])


def campaign_sections(camp, result) -> list[Section]:
    """Summary, one section per analysis, the runs, and a provenance appendix."""
    tags = {r.id: dict(r.tags) for r in camp.runs}
    outcomes = result.outcomes
    envelope = _envelope_section(camp, outcomes)
    return [_summary_section(camp, outcomes, tags), *([envelope] if envelope else []),
            *_analysis_sections(camp, outcomes, tags),
            _runs_section(camp, result.runs), _provenance_section(camp, result.runs, outcomes)]


def build_campaign_report(camp, result, out_dir: str | os.PathLike, *,
                          progress: Any = None) -> dict[str, Path]:
    """Write ``out_dir/report.html`` and ``out_dir/report.pdf`` for a campaign run.

    ``result`` is a :class:`~sysid.campaign.runner.CampaignResult` whose
    outcomes carry their figures as PNG bytes (``figure_png``).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from .. import __version__
    from .render import render_html, render_pdf

    sections = campaign_sections(camp, result)
    meta = {"name": camp.name, "description": camp.description,
            "generated": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "version": __version__, "manifest": str(camp.manifest)}
    out = Path(out_dir)
    html = render_html(sections, out / "report.html", meta)
    if progress is not None:
        progress.tick("report.html")
    pdf = render_pdf(sections, out / "report.pdf", meta)
    if progress is not None:
        progress.tick("report.pdf")
    return {"html": html, "pdf": pdf}
