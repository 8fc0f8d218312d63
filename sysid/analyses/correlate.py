"""``correlate``: test results against a reference (a model file or handbook values)."""

from __future__ import annotations

from ..errors import ManifestError
from .base import NUM, OF, AnalysisType, Key, format_num
from . import register

CORRELATE_TABLE = ((5,), "Test against model")


class CorrelateAnalysis(AnalysisType):
    name = "correlate"
    doc = "test against model or handbook values"
    keys = (OF, Key("reference", (dict,), doc="handbook values, {name = freq_hz}"),
            Key("model", (str,), kind="file", doc="a grey-box model file"),
            Key("reference_name", (str,), "model"))
    per_run = False
    uses = "results"
    of_types = ("hammer", "greybox", "peaks", "logdec", "tfest", "oma")
    captions = {"figure": "test against reference"}
    summary_order = 5

    def check(self, p, where):
        if (p["reference"] is None) == (p["model"] is None):
            raise ManifestError(f"{where}: give exactly one of 'reference' (a table of "
                                "frequencies) or 'model' (a model file)")
        for name, v in (p["reference"] or {}).items():
            if not isinstance(v, NUM) or isinstance(v, bool) or not v > 0:
                raise ManifestError(f"{where}: reference.{name} must be a positive "
                                    f"frequency in Hz, got {v!r}")

    def compute(self, upstream, p, ctx):
        from ..estimate.correlate import correlate_modes

        reference = p["reference"]
        if p["model"]:  # the model's modes, by the grey-box fit's rule
            import numpy as np

            from ..fit.greybox import modal_table

            model = ctx.model(p["model"])
            reference = modal_table(np.asarray(model.A), list(model.states))
        return correlate_modes(upstream, reference, reference_name=p["reference_name"],
                               of=p["of"])

    def _rows(self, res):
        return [{"quantity": x["quantity"], "test": format_num(x["test"], ".5g"),
                 "reference": format_num(x["reference"], ".5g"),
                 "difference %": format_num(x["difference_percent"], "+.1f"),
                 "statement": x["statement"]} for x in res.summary()["rows"]]

    def rows(self, res, run, where):
        return self._rows(res)

    def summary_rows(self, res, outcome, where):
        return [(*CORRELATE_TABLE, [{"analysis": outcome["analysis"], **row}
                                    for row in self._rows(res)])]

    def statement(self, res):
        return ""


register(CorrelateAnalysis())
