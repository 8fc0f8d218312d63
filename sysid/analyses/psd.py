"""``psd``: Welch power spectral densities of channels of a run."""

from __future__ import annotations

from .base import BAND, WELCH, AnalysisType, Command, Key, as_list, format_num, \
    kind_option, welch_options, welch_params_line
from . import register


class PsdAnalysis(AnalysisType):
    name = "psd"
    doc = "Welch power spectral density"
    keys = (Key("channel", (str,), kind="channel", many=True,
                doc="Channel to analyse; repeat for several (default: all)."),
            *WELCH, *BAND)
    captions = {"figure": "power spectral density"}
    command = Command(
        "psd", """Welch power spectral density (unit^2/Hz) of channels of FILE.

    Example: sysid psd gust.parquet --channel acc_tip --fmax 40 --out psd.csv --plot psd.png
    """, options=(kind_option(),), out=(".parquet", ".csv"),
        out_help="Write the PSD table (.parquet or .csv) atomically.")

    def compute(self, rec, p, ctx):
        from ..estimate.spectral import psd

        ch = None if p["channel"] is None else as_list(p["channel"])
        return psd(rec, ch, fmin=p["fmin"], fmax=p["fmax"], **welch_options(p))

    def read_inputs(self, paths, values):
        from ..io import read

        return read(paths["file"], kind=values.get("kind"))

    def rows(self, sp, run, where):
        s = sp.summary()
        p = s["params"]
        return [{"run": run, "channels": ", ".join(s["channels"]),
                 "resolution Hz": format_num(p.get("resolution_hz")),
                 "averages": p.get("n_averages"), "conditions": where}]

    def text(self, sp, summary, paths, values):
        import numpy as np

        lines = [f"{paths['file']}: PSD, {sp.freq.size} lines {sp.freq[0]:g}..{sp.freq[-1]:g} Hz",
                 "  " + welch_params_line(sp.params),
                 f"  {'channel':<16} {'rms':>11} {'peak PSD':>11} {'at Hz':>9}"]
        for name, unit in zip(sp.channels, sp.units):
            p = sp.of(name)
            k = int(np.argmax(p))
            lines.append(f"  {name:<16} {sp.rms(name):>11.4g} {p[k]:>11.4g} {sp.freq[k]:>9.4g}"
                         f"  {unit + '^2/Hz' if unit else ''}")
        for label, key in (("table", "out"), ("figure", "plot")):
            if summary.get(key):
                lines.append(f"  {label} written to {summary[key]}")
        return lines


register(PsdAnalysis())
