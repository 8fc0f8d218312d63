"""``linearity``: FRFs of one input/output pair at several amplitudes: does the peak move?"""

from __future__ import annotations

from .base import BAND, NPERSEG_BOUNDS, NUM, AnalysisType, Key, format_num
from . import register


class LinearityAnalysis(AnalysisType):
    name = "linearity"
    doc = "FRFs at several amplitudes: does the peak move?"
    keys = (
        Key("input", (str,), required=True, kind="channel"),
        Key("output", (str,), required=True, kind="channel"),
        Key("against", (str,), required=True, doc="the amplitude tag"),
        Key("nperseg", (int,), bounds=NPERSEG_BOUNDS),
        Key("confidence", NUM, 0.95, bounds=(0.5, 1.0)), *BAND)
    per_run = False
    captions = {"figure": "FRF magnitude at each amplitude, peaks marked"}
    summary_order = 4
    statement_label = "Linearity"

    def compute(self, recs, p, ctx):
        from ..estimate.trends import linearity

        return linearity(list(recs), input=p["input"], output=p["output"],
                         against=p["against"], fmin=p["fmin"], fmax=p["fmax"],
                         nperseg=p["nperseg"], confidence=p["confidence"])

    def rows(self, res, run, where):
        r = res.summary()
        return [{"run": p["run"], r["against"]: format_num(p["x"]),
                 "peak Hz": format_num(p["peak_freq_hz"], ".5g"),
                 "peak |H|": format_num(p["peak_mag"])} for p in r["points"]]


register(LinearityAnalysis())
