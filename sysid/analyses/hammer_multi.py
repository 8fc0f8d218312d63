"""``hammer-multi``: a multi-reference impact test, one run per reference point."""

from __future__ import annotations

from .base import AnalysisType, as_list, format_pm, summary_modes
from .hammer import KEYS, ModalFigures, fmt, hammer_options
from . import register


class HammerMultiAnalysis(ModalFigures, AnalysisType):
    name = "hammer-multi"
    doc = ("multi-reference impact test: one run per reference point, poly-reference "
           "modes with participation")
    keys = KEYS
    per_run = False
    captions = {"figure": "FRFs of every response to every reference",
                "stabilization": "poly-reference stabilization diagram with the modes kept"}
    # its command is ``sysid hammer A B ...`` (see HammerAnalysis.dispatch)

    def compute(self, recs, p, ctx):
        from ..estimate.hammer import hammer_test_multi

        recs = list(recs)
        for r, rid in zip(recs, ctx.runs or ()):
            if not r.id:
                r.id = rid
        return hammer_test_multi(recs, p["force"], as_list(p["response"]), hammer_options(p))

    def rows(self, res, run, where):
        r = res.summary()
        refs = ", ".join(x["reference"] for x in r["references"])
        part = r["participation"]
        return [{"references": refs,
                 "hits used": f"{r['hits_used']}/{r['hits_detected']}",
                 "mode": k + 1, "freq Hz": format_pm(m["freq_hz"], m["freq_std_hz"], ".5g"),
                 "zeta": format_pm(m["zeta"], m["zeta_std"]),
                 "participation": ", ".join(f"{n} {v:.2f}" for n, v in
                                            (part[k] if k < len(part) else {}).items())}
                for k, m in enumerate(r["modes"])] or [{"references": refs,
                                                        "mode": "none found"}]

    def summary_rows(self, res, outcome, where):
        return summary_modes(res.summary()["modes"], outcome["analysis"], "all",
                             "multi-reference")

    def read_inputs(self, paths, values):
        from ..io import read

        from ..errors import SysidError

        recs = []
        for file in paths["files"]:
            try:
                recs.append(read(file, kind="impact"))
            except SysidError as exc:
                if str(file) not in str(exc):
                    exc.args = (f"{file}: {exc}",) + exc.args[1:]
                raise
        return recs

    def out_object(self, res):
        return res.frf

    def cli_summary(self, res, paths, values):
        return {"files": [str(f) for f in paths["files"]], **res.summary()}

    def text(self, res, summary, paths, values):
        lines = [f"{len(res.references)} references: " + ", ".join(
            f"{ref} ({x['source']}, {x['hits_used']}/{x['hits_detected']} hits)"
            for ref, x in zip(res.references, summary["references"]))]
        tau = summary["window"]["tau_s"]
        lines.append(f"  records {summary['record_length_s']:g} s, {summary['estimator']}, band "
                     f"{summary['fmin_hz']:.4g}..{summary['fmax_hz']:.4g} Hz, "
                     + (f"exponential tau = {tau:.4g} s (damping corrected)" if tau
                        else "no exponential window"))
        for r in summary["rejected"]:
            lines.append(f"  rejected: {r['reference']} hit {r['hit']}: {r['reason']}")
        lines.append(f"  {'mode':>4} {'freq Hz':>10} {'zeta':>9} {'zeta std':>9}  "
                     "participation")
        for k, m in enumerate(summary["modes"]):
            part = summary["participation"][k] if k < len(summary["participation"]) else {}
            lines.append(f"  {k:>4} {m['freq_hz']:>10.5g} {m['zeta']:>9.5f} "
                         f"{fmt(m['zeta_std'], '9.2e'):>9}  "
                         + ", ".join(f"{n} {v:.2f}" for n, v in part.items()))
        for x in summary["references"]:
            lines.append(f"  {x['reference']} alone: {len(x['modes_alone'])} modes ("
                         + ", ".join(f"{m['freq_hz']:.5g} Hz" for m in x["modes_alone"]) + ")")
        return lines


register(HammerMultiAnalysis())
