"""``greybox``: the free entries of a grey-box state-space model fitted to sweep runs."""

from __future__ import annotations

import math

from .base import BAND, AnalysisType, Command, Key, Option, format_num, format_pm, \
    summary_modes
from . import register


class GreyboxAnalysis(AnalysisType):
    name = "greybox"
    doc = "grey-box state-space fit to sweeps"
    keys = (
        Key("model", (str,), required=True, kind="file", cli=False),
        Key("hold", (str,), "foh", choices=("foh", "zoh"),
            doc="Input between samples: linear (measured deflections) or held (commands)."),
        Key("fmin", BAND[0].types, doc="Lower edge of the band in Hz."),
        Key("fmax", BAND[1].types, doc="Upper edge of the band in Hz."),
        Key("new_input", (str,), kind="channel", metavar="NAME",
            doc="Fit only the B column of this new input (a channel of the runs, e.g. "
                "gust_vane) with the rest of MODEL.toml fixed: give the fitted model."),
        Key("of", (str,), kind="analysis", cli=False,
            doc="With new_input, in a campaign: the greybox analysis whose fitted A, B, C, D "
                "are the fixed model (MODEL.toml gives its structure)."),
        Key("validate", (str,), kind="run", cli=False,
            doc="With new_input: a run not used for the fit, carrying the new input; the "
                "model with the fitted column is simulated on it (time-domain fit %)."))
    per_run = False
    of_types = ("greybox",)
    captions = {"figure": "measured, prior and adjusted FRFs",
                "time_history": "gust runs: measured outputs and the model with the fitted "
                                "input column (the rest of the model fixed)",
                "column_frf": "FRFs from the new input: measured (Welch H1) and the model "
                              "with the fitted column"}
    command = Command(
        "greybox", """Adjust the free entries of a grey-box state-space MODEL.toml to sweep RUNs.

    Each run excites one model input; the FRFs of every output are fitted
    (log-magnitude, then log-magnitude and phase), then the time histories
    (output error, exact discretisation). Prints the fitted A, B, C, D, the
    fit per output/input pair before and after, the modes and the parameter
    table with standard deviations.

    With --new-input NAME the model is kept as it is (give the fitted one)
    and only the B column of the new input NAME is fitted, to the runs that
    measured it (gust runs with the vane angle): prints the column with its
    standard deviations and the time-domain and FRF fits.

    Example: sysid greybox wing.toml elevator.parquet aileron_in.parquet
    aileron_out.parquet --out wing_fitted.toml --json

    Example: sysid greybox wing_fitted.toml gust.parquet --new-input gust_vane
    """, arguments=(("model_file", "MODEL.toml", 1), ("runs", "RUN...", -1)),
        options=(Option("fs", "--fs", "rate", "Sample rate in Hz for runs with no time base."),),
        out=(".toml",), out_help="Write the fitted model to FITTED.toml (same format, "
                                 "atomically).", out_what="--out model")

    def compute(self, recs, p, ctx):
        from ..fit.greybox import fit_greybox, fit_input_column

        if p.get("new_input"):
            # the model is fixed: the file as given (the CLI: the adjustment's --out), or
            # in a campaign the fitted A, B, C, D of the greybox analysis 'of' names
            model, fixed = ctx.model(p["model"]), None
            if p.get("of"):
                model, fixed = _fitted_model(model, ctx.upstream, p["of"])
            res = fit_input_column(model, list(recs), p["new_input"], hold=p["hold"],
                                   fixed_uncertainty=fixed)
            if p.get("validate"):
                rec = ctx.record(p["validate"])
                if not rec.id:
                    rec.id = p["validate"]
                res.params["validation"] = {"run": p["validate"],
                                            "fit_percent": res.validate([rec])}
            return res
        return fit_greybox(ctx.model(p["model"]), list(recs), fmin=p["fmin"],
                           fmax=p["fmax"], hold=p["hold"])

    def check_resolved(self, p, runs, where):
        from ..errors import ManifestError

        for k in ("of", "validate"):
            if p.get(k) is not None and not p.get("new_input"):
                raise ManifestError(f"{where}: key {k!r} goes with 'new_input' (a B column "
                                    "fitted with the rest of a fitted model fixed)")

    def extra_runs(self, p):
        return [p["validate"]] if p.get("validate") else []

    def figures(self, res):
        if hasattr(res, "column"):
            from ..plot.greybox import plot_input_column_frf

            return [("time_history", res.plot().figure),
                    ("column_frf", plot_input_column_frf(res).figure)]
        return super().figures(res)

    def rows(self, res, run, where):
        r = res.summary()
        if "column" in r:
            std = r.get("column_std") or {}
            val = (r.get("validation") or {})
            rows = [{"entry": f"B[{st}, {r['input']}]", "value": format_pm(v, std.get(st))}
                    for st, v in r["column"].items() if std.get(st) is not None]
            for pair, v in r["fit_percent"].items():
                extra = (val.get("fit_percent") or {}).get(pair)
                rows.append({"entry": f"time fit {pair} (%)",
                             "value": f"{v:.2f}" + ("" if extra is None else
                                                    f"; on {val['run']}: {extra:.2f}")})
            return rows
        prior = r["modes_prior"]
        rows = []
        for k, m in enumerate(r["modes"]):
            pm = prior[k] if k < len(prior) else {}
            rows.append({"mode": k + 1, "prior Hz": format_num(pm.get("freq_hz")),
                         "prior zeta": format_num(pm.get("zeta")),
                         "fitted Hz": format_pm(m["freq_hz"], m["freq_std_hz"], ".5g"),
                         "fitted zeta": format_pm(m["zeta"], m["zeta_std"])})
        return rows

    def summary_rows(self, res, outcome, where):
        if "column" in res.summary():
            return []
        return summary_modes(res.summary()["modes"], outcome["analysis"], "all",
                             "model adjustment")

    # ---- the command line --------------------------------------------------
    def cli_params(self, values, paths):
        return {**super().cli_params(values, paths), "model": str(paths["model_file"])}

    def read_inputs(self, paths, values):
        from ..io import read

        return [read(p, fs=values["fs"]) for p in paths["runs"]]

    def name_error(self, exc, paths, inputs):
        """The library names runs by id; the user gave files."""
        msg = str(exc)
        for p, r in zip(paths["runs"], inputs):
            if msg.startswith(f"{r.id}: ") and str(p) not in msg:
                exc.args = (f"{p}: {msg[len(r.id) + 2:]}",)
                break

    def out_object(self, res):
        return res.model

    def cli_summary(self, res, paths, values):
        summary = res.summary()
        summary["model_file"] = str(paths["model_file"])
        summary["runs"] = [str(p) for p in paths["runs"]]
        return summary

    def text(self, res, summary, paths, values):
        if "column" in summary:
            return self._column_text(summary, paths, values)
        lines = [f"{paths['model_file']}: {len(res.parameters)} free parameters, "
                 f"{len(paths['runs'])} runs, hold {values['hold']}",
                 f"  {'pair':28} {'prior FRF %':>12} {'fitted FRF %':>13} {'fitted time %':>14}"]
        for pair, v in res.fit_percent.items():
            lines.append(f"  {pair:28} {res.fit_percent_prior[pair]:12.2f} {v:13.2f} "
                         f"{res.fit_percent_time.get(pair, math.nan):14.2f}")
        lines.append(f"  {'mode':4} {'prior Hz':>9} {'zeta':>7} {'fitted Hz':>10} {'+-':>8} "
                     f"{'zeta':>7} {'+-':>8}  states (participation > 0.2)")
        for k, m in enumerate(res.modes):
            pri = res.modes_prior[k] if k < len(res.modes_prior) else {}
            states = ", ".join(s for s, p in m["participation"].items() if p > 0.2)
            fstd, zstd = m.get("freq_std_hz"), m.get("zeta_std")  # None: no covariance
            lines.append(f"  {k:4d} {pri.get('freq_hz', math.nan):9.4f} "
                         f"{pri.get('zeta', math.nan):7.4f} {m['freq_hz']:10.4f} "
                         f"{math.nan if fstd is None else fstd:8.2g} {m['zeta']:7.4f} "
                         f"{math.nan if zstd is None else zstd:8.2g}  {states}")
        lines.append(f"  {'parameter':24} {'prior':>12} {'fitted':>12} {'change %':>9} "
                     f"{'std':>10}")
        for p in res.parameters:
            lines.append(f"  {p['entry']:24} {p['prior']:12.5g} {p['fitted']:12.5g} "
                         f"{p['change_pct']:9.1f} {p['std']:10.3g}")
        if res.params.get("not_identified"):
            lines.append("  kept at the prior (no run moves their input): "
                         + ", ".join(res.params["not_identified"]))
        for s in res.stages:
            if not s["converged"]:
                lines.append(f"  stage {s['stage']} stopped at its evaluation limit "
                             f"({s['nfev']})")
        if summary.get("out"):
            lines.append(f"fitted model written to {summary['out']}")
        return lines



    def _column_text(self, summary, paths, values):
        lines = [f"{paths['model_file']}: B column of {summary['input']} with the rest fixed, "
                 f"{len(paths['runs'])} runs, hold {values['hold']}",
                 f"  {'state':12} {'B':>12} {'+-':>10}"]
        for st, v in summary["column"].items():
            sd = summary["column_std"].get(st)
            if sd is not None:
                lines.append(f"  {st:12} {format_pm(v, sd)}")
        for pair, v in summary["fit_percent"].items():
            frf = summary["fit_percent_frf"].get(pair)
            lines.append(f"  fit {pair}: time {v:.2f} %, FRF "
                         f"{'n/a' if frf is None else format(frf, '.2f') + ' %'}")
        if summary.get("out"):
            lines.append(f"model with the new column written to {summary['out']}")
        return lines


register(GreyboxAnalysis())


def _fitted_model(structure, upstream, of: str):
    """The model file's structure with the fitted A, B, C, D of the analysis ``of``, and
    that fit's parameter covariance (``{entries, covariance}``, None where not stored)."""
    import numpy as np

    from ..errors import EstimationError

    fitted = [u for u in upstream if u.get("analysis") == of]
    res = fitted[0].get("result") if fitted else None
    if res is None or "A" not in res:
        raise EstimationError(f"analysis {of!r} gave no fitted model (it failed or is not "
                              "a model adjustment): the input column needs it")
    for k in ("states", "inputs", "outputs"):
        if list(res.get(k) or []) != list(getattr(structure, k)):
            raise EstimationError(f"the fitted model of {of!r} has {k} {res.get(k)}, the "
                                  f"model file {list(getattr(structure, k))}")
    model = structure.replace(**{k: np.asarray(res[k], dtype=float) for k in "ABCD"})
    pars = res.get("parameters") or []
    fixed = None
    if res.get("covariance") is not None and all("entries" in q for q in pars):
        fixed = {"entries": [q["entries"] for q in pars], "covariance": res["covariance"]}
    return model, fixed
