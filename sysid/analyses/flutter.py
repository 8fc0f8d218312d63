"""``flutter``: the flutter onset predicted from subcritical runs, and whether the next
dynamic pressure is safe. Its results make the report's Envelope section."""

from __future__ import annotations

from ..errors import ManifestError
from .base import BAND, NUM, AnalysisType, Key, format_num, format_pm
from . import register

_PREDICTORS = {"model": "model-based (A(q) fitted jointly)", "margin": "flutter margin (Z-W)",
               "damping": "damping extrapolation"}


def _g3(v) -> str:
    from ..envelope.predict import format_g3  # imported when a report is built, not at start-up

    return format_g3(v)


def _interval(v: dict) -> str:
    lo, hi = v.get("q_low"), v.get("q_high")
    if lo is None:
        return "—"
    return f"{_g3(lo)} – {'∞' if hi is None else _g3(hi)}"


def onset_rows(r: dict) -> list[dict]:
    """The three predictions side by side."""
    rows = []
    for k in ("model", "margin", "damping"):
        v = (r.get("onset") or {}).get(k)
        if v is None:
            continue
        rows.append({"predictor": _PREDICTORS[k] + (f": {v['method'].split('(')[-1].rstrip(')')}"
                                                    if k == "damping" and "(" in v["method"]
                                                    else ""),
                     "onset": _g3(v.get("q")) if v.get("found") else "none predicted",
                     "90% interval": _interval(v),
                     "basis": v.get("note", "")})
    return rows


class FlutterAnalysis(AnalysisType):
    name = "flutter"
    doc = ("flutter onset from subcritical runs: damping extrapolation, flutter margin, "
           "model-based; is the next step safe?")
    keys = (
        Key("of", (str,), required=True, kind="analysis", many=True,
            doc="the analyses giving modes per run (tfest, logdec, hammer)"),
        Key("against", (str,), required=True, doc="the tag that is the dynamic pressure"),
        Key("pair", (dict,), required=True,
            doc="the two modes, {name = frequency at the lowest q (Hz)}"),
        Key("model", (str,), kind="file",
            doc="grey-box model file: its structure as A(q) for the model-based predictor"),
        Key("order", (int,), 2, choices=(1, 2), doc="degree of A(q) in q"),
        Key("next", NUM, doc="the next step's dynamic pressure (default: last + last step)"),
        Key("q_max", NUM, doc="search limit of the onset (default: 3x the highest q)"),
        Key("draws", (int,), 400, bounds=(50, 100001), doc="Monte Carlo draws (model-based)"),
        Key("margin_points", (int,), 3, bounds=(3, None),
            doc="the flutter margin is extrapolated from the last N dynamic pressures"),
        Key("confidence", NUM, 0.9, bounds=(0.5, 1.0)), *BAND)
    per_run = False
    uses = "results"
    of_types = ("tfest", "logdec", "hammer", "oma")
    captions = {"figure": "damping against the dynamic pressure with the extrapolations "
                          "(90% bands), the flutter margin, and the root locus of the "
                          "identified A(q); dotted red: the next step"}
    section_title = "Envelope"
    claims_upstream = True
    summary_order = 6
    statement_label = "Envelope"

    def check(self, p, where):
        pair = p["pair"]
        if len(pair) != 2 or not all(isinstance(v, NUM) and not isinstance(v, bool)
                                     and v > 0 for v in pair.values()):
            raise ManifestError(f"{where}: key 'pair' must name two modes with their "
                                "frequency at the lowest q in Hz, e.g. "
                                "{ pitch = 0.3, bending1 = 1.42 }")

    def check_resolved(self, p, runs, where):
        if p["model"] and not runs:
            raise ManifestError(f"{where}: a 'model' needs 'runs' (or 'select'): the sweeps "
                                "its A(q) is fitted to")

    def compute(self, upstream, p, ctx):
        from ..envelope import flutter

        model, records = None, []
        if p["model"]:
            model = ctx.model(p["model"])
            records = ctx.run_records()
        return flutter(upstream, ctx.tags, against=p["against"], pair=p["pair"],
                       records=records, model=model, params=p)

    def rows(self, res, run, where):
        return onset_rows(res.summary())

    def verdict(self, outcome, res):
        """Go or stop for the next step, the three onsets and which one decided (the lowest
        90 % lower bound among the found onsets), and the margin the step keeps to it."""
        r = res.summary()
        onsets = r.get("onset") or {}
        found = {k: v for k, v in onsets.items()
                 if v and v.get("found") and v.get("q_low") is not None}
        decided = min(found, key=lambda k: found[k]["q_low"]) if found else None
        rows = [dict(row, decides="yes" if k == decided else "")
                for k, row in zip([k for k in ("model", "margin", "damping") if onsets.get(k)],
                                  onset_rows(r))]
        nq = r.get("next_q")
        head = (f"{'STOP' if r.get('stop') else 'GO'}: the next step to {r['against']} = "
                f"{format_num(nq, 'g')}")
        lines = [f"{outcome['analysis']}: {r['statement']}."]
        if decided is not None and nq:
            lo = found[decided]["q_low"]
            lines.append(f"Worst case: the lowest 90% lower bound of the onset is {_g3(lo)} "
                         f"({_PREDICTORS[decided]}); the next step is "
                         f"{abs(100 * (nq / lo - 1)):.0f}% {'above' if nq >= lo else 'below'} "
                         "it.")
        else:
            lines.append("No predictor found an onset below the search limit: the envelope "
                         "is open, not cleared.")
        return {"headline": head, "stop": bool(r.get("stop")), "lines": lines, "rows": rows}

    def summary_rows(self, res, outcome, where):
        r = res.summary()
        return [((6, outcome["analysis"]), f"Envelope ({outcome['analysis']}): predicted "
                                           f"flutter onset in {r['against']}", onset_rows(r))]

    def section(self, outcomes, results):
        """The Envelope: the predictions side by side, the pair across the runs, the
        statement and the figure of every flutter analysis."""
        from ..report import Section, table

        sec = Section(self.section_title,
                      "Is the next dynamic pressure safe? Three predictions of the "
                      "flutter onset from the subcritical runs, each with its 90% interval: the "
                      "damping of each mode extrapolated to zero, the Zimmerman-Weissenburger "
                      "flutter margin of the mode pair, and the model file's structure fitted "
                      "jointly as A(q) with its eigenvalues followed to the first zero crossing. "
                      "A next step at or beyond the lowest lower bound is inside a 90% interval.")
        for o, res in zip(outcomes, results):
            if o["error"] is not None:
                sec.paragraphs.append(f"FAILED ({o['analysis']}): {o['error']}")
                sec.error = "failed"
                continue
            r = res.summary()
            sec.paragraphs.append(f"{o['analysis']}: {r['statement']}.")
            sec.tables.append(table(onset_rows(r), f"{o['analysis']}: predicted onset "
                                                   f"({r['against']})"))
            pts = [{"mode": name, r["against"]: format_num(p["q"]), "run": p["run"],
                    "freq Hz": format_pm(p["freq_hz"], p["freq_std_hz"], ".4g"),
                    "zeta": format_pm(p["zeta"], p["zeta_std"])}
                   for name, track in (r.get("tracks") or {}).items() for p in track]
            if pts:
                sec.tables.append(table(pts, "The mode pair across the runs (±1σ)"))
            for note in r.get("notes", []):
                sec.paragraphs.append(note + ".")
            for name, png in o.get("figure_png", {}).items():
                sec.figures.append(png)
                sec.vectors.append(o.get("figure_svg", {}).get(name))
                sec.captions.append(f"{o['analysis']}: {self.captions.get(name, name)}")
        return sec


register(FlutterAnalysis())
