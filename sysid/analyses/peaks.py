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
            Key("count", (int,), 5, bounds=(1, None),
                doc="Most peaks listed (only those significant against the noise floor)."),
            *WELCH, *BAND)
    captions = {"figure": "PSD with the peaks found"}
    command = Command(
        "peaks", """The PSD peaks of a channel that stand out of its noise floor (at most COUNT),
    sorted by frequency.

    FILE is a time record or a spectrum file (LabVIEW .lvm with a frequency axis).
    Frequencies are response (PSD-peak) frequencies, interpolated between bins.

    Example: sysid peaks sweep.csv --channel acc_tip --count 3 --fmin 2 --fmax 15 --json
    """, options=(kind_option(),), out=(".parquet", ".csv"),
        out_help="Write the peaks table (.parquet or .csv) atomically.")

    def compute(self, rec, p, ctx):
        from ..core import Spectrum
        from ..errors import ChannelError
        from ..estimate.peaks import psd_peaks

        if isinstance(rec, Spectrum):  # a spectrum file: its lines are searched as they are
            if p["channel"] not in rec.channels:
                raise ChannelError(f"no channel {p['channel']!r} in the spectrum; available: "
                                   f"{', '.join(rec.channels)}")
            return psd_peaks(rec, p["channel"], count=p["count"], fmin=p["fmin"],
                             fmax=p["fmax"])
        return psd_peaks(rec, p["channel"], count=p["count"], fmin=p["fmin"], fmax=p["fmax"],
                         **welch_options(p))

    def read_inputs(self, paths, values):
        from ..io import SpectrumFileError, read, read_spectrum

        try:
            return read(paths["file"], kind=values.get("kind"))
        except SpectrumFileError:
            return read_spectrum(paths["file"])   # peaks of a spectrum a file holds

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
        lines = [f"{paths['file']}: {len(pk)} PSD peaks of {pk.channel!r} ({pk.which})"]
        if "nperseg" in pk.params["psd"]:
            lines.append("  " + welch_params_line(pk.params["psd"]))
        for note in pk.params.get("notes", ()):
            lines.append(f"  note: {note}")
        unit = f" [{pk.unit}^2/Hz]" if pk.unit else ""
        lines.append(f"  {'freq Hz':>12} {'PSD' + unit:>16} {'prominence dB':>14} "
                     f"{'above floor dB':>15}")
        for row in pk.to_records():
            sig = row["significance_db"]
            lines.append(f"  {format_pm(row['freq_hz'], row['freq_std_hz'], '.6g'):>12} "
                         f"{row['psd']:>16.4g} {row['prominence']:>14.1f} "
                         f"{'' if sig is None else f'{sig:.1f}':>15}")
        return lines


register(PeaksAnalysis())
