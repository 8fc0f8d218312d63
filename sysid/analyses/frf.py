"""``frf``: the FRF (H1/H2/Hv) and coherence from one input to each output of a run."""

from __future__ import annotations

from .base import BAND, WELCH, AnalysisType, Command, Key, as_list, format_num, \
    kind_option, welch_options, welch_params_line
from . import register


class FrfAnalysis(AnalysisType):
    name = "frf"
    doc = "Welch FRF (H1/H2/Hv) with coherence"
    keys = (
        Key("input", (str,), required=True, kind="channel", doc="Reference (input) channel."),
        Key("output", (str,), required=True, kind="channel", many=True,
            doc="Response channel; repeat for several."),
        Key("estimator", (str,), "H1", choices=("H1", "H2", "Hv"),
            doc="H1 (output noise), H2 (input noise), Hv (both)."),
        *WELCH, *BAND)
    captions = {"figure": "FRF magnitude, phase and coherence"}
    command = Command(
        "frf", """Welch-averaged FRF (H1/H2/Hv) and coherence from --input to each --output.

    Example: sysid frf sweep.csv --input force --output acc1 --output acc2 --fmax 50 --json
    """, options=(kind_option(),), out=(".parquet", ".csv", ".uff", ".unv"),
        out_help="Write the FRF table (.parquet, .csv, or .uff) atomically.")

    def compute(self, rec, p, ctx):
        from ..estimate.spectral import frf

        return frf(rec, p["input"], as_list(p["output"]), estimator=p["estimator"],
                   fmin=p["fmin"], fmax=p["fmax"], **welch_options(p))

    def read_inputs(self, paths, values):
        from ..io import read

        return read(paths["file"], kind=values.get("kind"))

    def rows(self, h, run, where):
        s = h.summary()
        p = s["params"]
        return [{"run": run, "input": s["input"], "outputs": ", ".join(s["outputs"]),
                 "estimator": s["estimator"], "lines": len(s["freq"]),
                 "resolution Hz": format_num(p.get("resolution_hz")),
                 "averages": p.get("n_averages"), "conditions": where}]

    def text(self, h, summary, paths, values):
        import numpy as np

        from ..estimate.spectral import frf_peak

        file, input_ = paths["file"], h.inputs[0]
        lines = [f"{file}: {h.estimator} FRF from {input_!r}, {h.freq.size} lines "
                 f"{h.freq[0]:g}..{h.freq[-1]:g} Hz",
                 "  " + welch_params_line(h.params),
                 f"  {'output':<16} {'peak |H|':>11} {'at Hz':>9} {'coh median':>11} "
                 f"{'coh min':>8}"]
        peaks = h.params.get("peaks", {})
        for name in h.outputs:
            coh = h.coherence_of(name, input_)
            pk = peaks.get(name) or frf_peak(h.freq, np.abs(h.pair(name, input_)))
            known = coh is not None and np.isfinite(coh).any()
            lines.append(f"  {name:<16} {pk['mag']:>11.4g} {pk['freq_hz']:>9.4g} "
                         + (f"{np.nanmedian(coh):>11.3f} {np.nanmin(coh):>8.3f}" if known
                            else f"{'n/a':>11} {'n/a':>8}")
                         + ("  (band edge: not a resonance)" if pk["at_edge"] else ""))
        if summary.get("out"):
            lines.append(f"  table written to {summary['out']}")
        return lines


register(FrfAnalysis())
