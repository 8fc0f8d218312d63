"""``logdec``: free-decay damping by logarithmic decrement, per run."""

from __future__ import annotations

import math

from .base import MODES_TABLE, NUM, AnalysisType, Command, Key, format_num, format_pm
from . import register
from ..core import format_uncertain



class LogdecAnalysis(AnalysisType):
    name = "logdec"
    doc = "free-decay damping by logarithmic decrement"
    keys = (
        Key("channel", (str,), required=True, kind="channel",
            doc="Response channel that rings down."),
        Key("start", NUM, doc="Time (s) the free decay starts (default: detected)."),
        Key("input", (str,), kind="channel",
            doc="Excitation channel whose stop starts the decay (default: the file's "
                "input-role channel, of several the one that stops, else the response "
                "envelope)."),
        Key("filter", (bool,), True, doc="Use the raw signal (no band-pass)."),
        Key("fmin", NUM, doc="Band-pass lower edge in Hz (default: none, offset removed)."),
        Key("fmax", NUM, doc="Band-pass upper edge in Hz (default: 2.5 x the decay "
                             "frequency)."))
    captions = {"figure": "free decay, the peaks used and their envelope"}
    command = Command(
        "logdec", """Damping of a free decay by logarithmic decrement.

    Finds where the dwell stops, band-passes around the mode, and regresses
    ln|peak| on cycle index; a damped-sine fit and the unfiltered decrement
    are given alongside.

    Example: sysid logdec dwell.csv --channel strain --input cmd --json
    """, out=(".parquet", ".csv"), out_help="Write the peaks-used table (.parquet or .csv) "
                                           "atomically.")

    def compute(self, rec, p, ctx):
        from ..estimate.decay import log_decrement

        return log_decrement(rec, p["channel"], input=p["input"], start=p["start"],
                             fmin=p["fmin"], fmax=p["fmax"], filter=p["filter"])

    def modes(self, res):
        from ..core import mode_row

        r = res.summary()
        return [mode_row(r["freq_natural_hz"], r["zeta"], r["freq_std_hz"], r["zeta_std"])]

    def rows(self, res, run, where):
        r = res.summary()
        return [{"run": run, "channel": r["channel"],
                 "zeta": format_pm(r["zeta"], r["zeta_std"]),
                 "freq Hz (damped)": format_pm(r["freq_hz"], r["freq_std_hz"], ".5g"),
                 "peaks": r["n_peaks"],
                 "segment s": f"{format_num(r['t_start'])}..{format_num(r['t_end'])}",
                 "damped-sine zeta": format_pm(r.get("zeta_fit"), r.get("zeta_fit_std")),
                 "conditions": where}]

    def summary_rows(self, res, outcome, where):
        r = res.summary()
        return [(*MODES_TABLE, [{"analysis": outcome["analysis"], "run": outcome["run"],
                                 "configuration": where, "mode": "decay",
                                 "freq Hz": format_pm(r["freq_natural_hz"], r["freq_std_hz"],
                                                      ".5g"),
                                 "zeta": format_pm(r["zeta"], r["zeta_std"])}])]

    def text(self, res, summary, paths, values):
        band = ("none" if res.band is None else
                f"{res.band[0]:.4g}..{res.band[1]:.4g} Hz" if res.band[0] is not None
                else f"low-pass {res.band[1]:.4g} Hz")
        fit = res.fit
        rows = [
            ("zeta (log decrement)", format_pm(res.zeta, res.zeta_std)),
            ("zeta each (mean ± std)", f"{format_uncertain(res.zeta_each_mean, res.zeta_each_std)} "
                                       f"({res.zeta_each.size} cycles)"
             if math.isfinite(res.zeta_each_std) else "n/a (fewer than 2 cycles)"),
            ("zeta damped-sine fit", format_pm(fit.zeta, fit.zeta_std) if fit else "n/a"),
            ("zeta envelope fit", format_pm(res.envelope.zeta, res.envelope.zeta_std)
             if res.envelope is not None else "n/a"),
            ("zeta unfiltered", f"{res.zeta_unfiltered:.5g}"
             if math.isfinite(res.zeta_unfiltered) else "n/a"),
            ("damped frequency", f"{format_pm(res.freq_hz, res.freq_std_hz, '.5g')} Hz"),
            ("natural frequency", f"{res.freq_natural_hz:.5g} Hz"),
            ("peaks used", f"{res.n_peaks}"),
            ("segment", f"{res.t_start:.4g}..{res.t_end:.4g} s (stop at {res.t_stop:.4g} s, "
                        f"from {res.params['stop_from']})"),
            ("filter", band),
        ]
        lines = [f"{paths['file']}  channel {values['channel']}"
                 + ("" if res.stable else "  GROWING OSCILLATION (negative damping)")]
        lines += [f"  {k:<24} {v}" for k, v in rows]
        amp = summary.get("amplitude_dependence") or {}
        if amp.get("statement"):
            lines.append(f"  amplitude dependence: {amp['statement']}")
        for c in summary.get("checks") or ():
            lines.append(f"  check {c['check']} ({c['quantity']}): "
                         f"{format_pm(c['value'], c['std'], '.5g')} vs "
                         f"{format_pm(c['other'], c['other_std'], '.5g')}"
                         f"{'' if c['agrees'] else '  DISAGREE'}")
        for note in summary.get("notes") or ():
            lines.append(f"  note: {note}")
        # warnings are printed once, by the generic CLI code (COMMON contract 1)
        return lines


register(LogdecAnalysis())
