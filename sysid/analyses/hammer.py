"""``hammer``: an impact-hammer test of one run: hits, averaged FRF, modes."""

from __future__ import annotations

import math

from .base import BAND, NUM, AnalysisType, Command, Key, as_list, format_pm, summary_modes
from . import register

#: The keys of both impact-test types (one run, or one run per reference).
KEYS = (
    Key("force", (str,), required=True, kind="channel",
        doc="Force (hammer) channel; with several files, its name in each."),
    Key("response", (str,), required=True, kind="channel", many=True,
        doc="Response channel; repeat for several."),
    Key("modes", (int,), bounds=(1, None),
        doc="Number of modes to keep (default: every stable one)."),
    Key("estimator", (str,), "H1", choices=("H1", "H2", "Hv"),
        doc="FRF estimator over the accepted hits."),
    Key("record_length", NUM,
        doc="Seconds per hit record (default: from the hit spacing and the decay)."),
    Key("tau", NUM, doc="Exponential window time constant in s (default: automatic, so the "
                        "response ends at 1 %); its damping is removed from every estimate."),
    Key("frf_type", (str,), "accelerance", choices=("accelerance", "mobility", "receptance"),
        doc="What the responses measure: acceleration, velocity or displacement."),
    Key("fmin", NUM, doc="Low end of the modal band in Hz."),
    Key("fmax", NUM, doc="High end of the modal band in Hz (default: from the force spectrum "
                         "and the resonances)."))
assert tuple(k.name for k in KEYS[-2:]) == tuple(k.name for k in BAND)

FRF_OUT = (".parquet", ".csv", ".uff", ".unv")


def hammer_options(p):
    """The estimator's options from checked analysis options."""
    from ..estimate.hammer import HammerOptions

    return HammerOptions(fmin=p["fmin"], fmax=p["fmax"], modes=p["modes"],
                         estimator=p["estimator"], record_length=p["record_length"],
                         tau="auto" if p["tau"] is None else p["tau"], frf_type=p["frf_type"])


def fmt(x, spec: str) -> str:
    """A number for a text table, or 'n/a' where it was not computed (NaN/None)."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return format(x, spec)


class ModalFigures:
    """Impact tests save the stabilization diagram beside their overview."""

    def figures(self, result):
        figs = [("figure", result.plot().figure)]
        if getattr(result, "modes", None) is not None:
            figs.append(("stabilization", result.modes.plot().figure))
        return figs


class HammerAnalysis(ModalFigures, AnalysisType):
    name = "hammer"
    doc = "impact-hammer test: hits, FRF, modes"
    keys = KEYS
    captions = {"figure": "hits (used and rejected), force and response",
                "stabilization": "stabilization diagram with the modes kept"}
    command = Command(
        "hammer", """Impact-hammer test: hits, double-hit/overload rejection, averaged FRF, modes.

    Finds every hit on the --force channel, rejects double hits and clipped
    records (with the reason), averages the rest into an FRF with coherence
    and extracts modal frequencies, damping (window damping removed) and
    their spread over the hits. Several files are several references (one
    run per reference point, the same responses): their FRFs are stacked
    and the modes come from poly-reference LSCF, with participation.

    Example: sysid hammer impact.csv --force hammer --response acc1 --fmax 400 --json

    Example: sysid hammer ref1.uff ref2.uff --force F --response a1 --response a2 --json
    """, arguments=(("files", "FILES", -1),), out=FRF_OUT,
        out_help="Write the averaged FRF (.parquet, .csv or .uff) atomically.",
        out_what="--out FRF")

    def compute(self, rec, p, ctx):
        from ..estimate.hammer import hammer_test

        return hammer_test(rec, p["force"], as_list(p["response"]), hammer_options(p))

    def dispatch(self, paths):
        from . import get

        return get("hammer-multi") if len(paths["files"]) > 1 else self

    def rows(self, res, run, where):
        r = res.summary()
        rows = [{"run": run, "conditions": where,
                 "hits used": f"{r['hits_used']}/{r['hits_detected']}",
                 "mode": k + 1, "freq Hz": format_pm(m["freq_hz"], m["freq_std_hz"], ".5g"),
                 "zeta": format_pm(m["zeta"], m["zeta_std"])}
                for k, m in enumerate(r["modes"])]
        return rows or [{"run": run, "conditions": where, "mode": "none found"}]

    def summary_rows(self, res, outcome, where):
        return summary_modes(res.summary()["modes"], outcome["analysis"], outcome["run"], where)

    def read_inputs(self, paths, values):
        from ..io import read

        return read(paths["files"][0], kind="impact")

    def out_object(self, res):
        return res.frf

    def cli_summary(self, res, paths, values):
        return {"file": str(paths["files"][0]), **res.summary()}

    def text(self, res, out, paths, values):
        file = paths["files"][0]
        w = res.window
        lines = [f"{file}: {res.hits_detected} hits detected, {res.hits_used} used; "
                 f"records {res.record_length_s:g} s, {values['estimator']}, "
                 f"band {out['fmin_hz']:.4g}..{out['fmax_hz']:.4g} Hz",
                 "  window: " + (f"exponential tau = {w['tau_s']:.4g} s (damping corrected)"
                                 if w["exponential"] else "no exponential window needed")
                 + f", force window {w['force_window_s'] * 1e3:.3g} ms",
                 f"  {'hit':>3} {'time s':>9} {'peak':>9} {'FWHM ms':>8}  verdict"]
        for h in res.hits:
            lines.append(f"  {h.hit:>3} {h.time_s:>9.4f} {h.peak_force:>9.4g} "
                         f"{h.pulse_width_s * 1e3:>8.3f}  {'used' if h.accepted else h.reason}")
        refined = res.params.get("time_refinement")
        if isinstance(refined, dict) and refined.get("applied"):
            lines.append("  poles refined in time against the whole record (Y = H F across "
                         "hits that overlap)")
        elif isinstance(refined, dict):
            lines.append(f"  time refinement (hits overlap) not applied: "
                         f"{refined.get('reason', '')}")
        lines.append(f"  {'mode':>4} {'freq Hz (± σ)':>22} {'zeta (± σ)':>22} "
                     f"{'half-power':>10} {'circle':>9}")
        coarse = False
        for k, m in enumerate(out["modes"]):
            hp, cf = fmt(m['half_power_zeta'], '.5f'), fmt(m['circle_zeta'], '.5f')
            for key, txt in (("half_power_resolution_limited", "hp"),
                             ("circle_resolution_limited", "cf")):
                if m.get(key) and (hp if txt == "hp" else cf) != "n/a":
                    coarse = True
                    if txt == "hp":
                        hp += "*"
                    else:
                        cf += "*"
            lines.append(f"  {k:>4} {format_pm(m['freq_hz'], m.get('freq_std_hz'), '.6g'):>22} "
                         f"{format_pm(m['zeta'], m.get('zeta_std'), '.5f'):>22} "
                         f"{hp:>10} {cf:>9}")
        if coarse:
            lines.append("  * fewer than 3 lines in the half-power band: an order of "
                         "magnitude only")
        return lines


register(HammerAnalysis())
