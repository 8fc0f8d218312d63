"""``compare``: one quantity in two groups of runs (Welch's t-test)."""

from __future__ import annotations

from ..errors import ManifestError
from .base import NEAR, NUM, OF, QUANTITY, AnalysisType, Key, format_num
from .trends import MODAL_TYPES
from . import register


class CompareAnalysis(AnalysisType):
    name = "compare"
    doc = "one quantity in two groups of runs (Welch's t-test)"
    keys = (OF, QUANTITY, Key("groups", (dict,), required=True,
                              doc="two groups, each a table of tag criteria"),
            NEAR, Key("alpha", NUM, 0.05, bounds=(1e-6, 0.5)))
    per_run = False
    uses = "results"
    of_types = MODAL_TYPES
    captions = {"figure": "group means with ±1σ and the values"}
    summary_order = 3
    statement_label = "Comparison"

    def check(self, p, where):
        groups = p["groups"]
        if len(groups) != 2:
            raise ManifestError(f"{where}: key 'groups' must hold exactly two groups, got "
                                f"{len(groups)} ({', '.join(groups)})")
        for name, crit in groups.items():
            if not isinstance(crit, dict) or not crit:
                raise ManifestError(f"{where}: groups.{name} must be a table of tag criteria "
                                    "such as { config = \"+Foam,-Tip\" }")

    def compute(self, upstream, p, ctx):
        from ..estimate.trends import compare

        return compare(upstream, ctx.tags, groups=p["groups"], quantity=p["quantity"],
                       near_hz=p["near_hz"], alpha=p["alpha"], of=p["of"])

    def rows(self, res, run, where):
        return [{"group": k, "mean": format_num(g["mean"]), "std": format_num(g["std"]),
                 "n": g["n"], "runs": ", ".join(g["runs"])}
                for k, g in res.summary()["groups"].items()]


register(CompareAnalysis())
