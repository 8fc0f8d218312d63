"""``trends``: a quantity of another analysis' per-run results against a tag."""

from __future__ import annotations

from .base import NEAR, NUM, OF, QUANTITY, AnalysisType, Key, format_num, format_pm
from . import register

#: The per-run analyses whose results give a quantity per run.
MODAL_TYPES = ("logdec", "hammer", "peaks", "tfest", "oma")


class TrendsAnalysis(AnalysisType):
    name = "trends"
    doc = "a quantity of another analysis against a tag"
    keys = (OF, QUANTITY, Key("against", (str,), required=True, doc="the tag on the x axis"),
            NEAR, Key("confidence", NUM, 0.95, bounds=(0.5, 1.0)))
    per_run = False
    uses = "results"
    of_types = MODAL_TYPES
    captions = {"figure": "quantity against the tag, with its line and confidence band (and, "
                          "where AICc prefers it, the quadratic, its band and its turnover)"}
    summary_order = 2
    statement_label = "Trend"

    def compute(self, upstream, p, ctx):
        from ..estimate.trends import trends

        return trends(upstream, ctx.tags, quantity=p["quantity"], against=p["against"],
                      near_hz=p["near_hz"], confidence=p["confidence"], of=p["of"])

    def rows(self, res, run, where):
        r = res.summary()
        return [{"run": p["run"], r["against"]: format_num(p["x"]),
                 r["quantity"]: format_pm(p["y"], p["y_std"])} for p in r["points"]]

    def verdict(self, outcome, res):
        """A damping that turns over (its quadratic's maximum in or just beyond the tested
        range) is named in the report's first box; it judges no step."""
        r = res.summary()
        turn = r.get("turnover")
        if not (turn and turn.get("precedes_flutter")):
            return None
        mode = f"mode near {format_num(r['freq_hz'], '.3g')} Hz, " if r.get("freq_hz") else ""
        return {"headline": "", "stop": False, "rows": [],
                "lines": [f"damping turnover: {outcome['analysis']} ({mode}{r['against']} ≈ "
                          f"{format_pm(turn['x'], turn['x_std'], '.3g')})."]}


register(TrendsAnalysis())
