"""``peaks``: the most prominent PSD peaks of one channel of a run."""

from __future__ import annotations

from .base import BAND, WELCH, AnalysisType, Command, Key, format_num, format_pm, \
    kind_option, welch_options, welch_params_line
from . import register


class PeaksAnalysis(AnalysisType):
    name = "peaks"
    doc = "most prominent PSD peaks"
    keys = (Key("channel", (str,), required=True, kind="channel",
                doc="Channel whose PSD is searched."),
            Key("count", (int,), 5, bounds=(1, None), doc="Number of most prominent peaks."),
            *WELCH, *BAND)
    captions = {"figure": "PSD with the peaks found"}
    command = Command(
        "peaks", """The COUNT most prominent PSD peaks of a channel, sorted by frequency.

    Frequencies are resonant (PSD-peak) frequencies, interpolated between bins.

    Example: sysid peaks sweep.csv --channel acc_tip --count 3 --fmin 2 --fmax 15 --json
    """, options=(kind_option(),), out=(".parquet", ".csv"),
        out_help="Write the peaks table (.parquet or .csv) atomically.")

    def compute(self, rec, p, ctx):
        from ..estimate.peaks import psd_peaks

        return psd_peaks(rec, p["channel"], count=p["count"], fmin=p["fmin"], fmax=p["fmax"],
                         **welch_options(p))

    def read_inputs(self, paths, values):
        from ..io import read

        return read(paths["file"], kind=values.get("kind"))

    def modes(self, pk):
        from ..core import mode_row

        return [mode_row(m["freq_hz"], None, m["freq_std_hz"], None, psd=m["psd"])
                for m in pk.summary()["peaks"]]

    def rows(self, pk, run, where):
        s = pk.summary()
        return [{"run": run, "channel": s["channel"], "peak": k + 1,
                 "freq Hz": format_pm(m["freq_hz"], m["freq_std_hz"], ".5g"),
                 f"PSD ({s.get('unit') or '1'})^2/Hz": format_num(m["psd"]),
                 "conditions": where} for k, m in enumerate(s["peaks"])]

    def text(self, pk, summary, paths, values):
        lines = [f"{paths['file']}: {len(pk)} PSD peaks of {pk.channel!r} ({pk.which})",
                 "  " + welch_params_line(pk.params["psd"])]
        unit = f" [{pk.unit}^2/Hz]" if pk.unit else ""
        lines.append(f"  {'freq Hz':>10} {'PSD' + unit:>16} {'prominence dB':>14}")
        for row in pk.to_records():
            lines.append(f"  {row['freq_hz']:>10.4f} {row['psd']:>16.4g} "
                         f"{row['prominence']:>14.1f}")
        return lines


register(PeaksAnalysis())
