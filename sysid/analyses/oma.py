"""``oma``: output-only (operational) modal analysis of one run, no measured input."""

from __future__ import annotations

from .base import BAND, AnalysisType, Command, Key, format_num, format_pm, summary_modes
from . import register


class OmaAnalysis(AnalysisType):
    name = "oma"
    doc = "output-only modal analysis (SSI-cov, cross-checked by FDD/EFDD)"
    keys = (
        Key("channel", (str,), kind="channel", many=True,
            doc="Response channel; repeat for several (default: every channel whose role "
                "is output or none)."),
        Key("method", (str,), "ssi-cov", choices=("ssi-cov", "fdd"),
            doc="Primary estimator; the other is its cross-check."),
        Key("orders", (int,), 40, bounds=(4, 401),
            doc="Largest model order of the SSI stabilization diagram."),
        *BAND)
    captions = {"stabilization": "SSI-cov stabilization diagram with the modes kept and the "
                                 "first singular value of the spectral matrix",
                "sv_spectrum": "singular values of the output spectral matrix (FDD) with the "
                               "EFDD bells"}
    command = Command(
        "oma", """Output-only modal analysis of a run with no measured input.

    Tunnel turbulence, gust or ambient excitation: covariance-driven stochastic
    subspace identification (SSI-cov) over a range of model orders, stable poles
    clustered into modes (damping 0-15 %, MPC, MAC), each with frequency, damping,
    their σ (first-order perturbation over blocks of the record) and a complex
    mode shape per channel; FDD/EFDD is the cross-check (or the reverse with
    --method fdd). The band defaults to where the spectra rise above the noise.

    Example: sysid oma gust.csv --channel acc1 --channel acc2 --channel acc3 --json
    """)

    def compute(self, rec, p, ctx):
        from ..estimate.oma import OmaOptions, oma

        ch = p["channel"]
        return oma(rec, None if ch is None else list(ch) if isinstance(ch, (list, tuple))
                   else [ch], fmin=p["fmin"], fmax=p["fmax"], method=p["method"],
                   options=OmaOptions(orders=p["orders"]))

    def figures(self, res):
        return [("stabilization", res.plot().figure),
                ("sv_spectrum", res.plot(kind="sv").figure)]

    def rows(self, res, run, where):
        r = res.summary()
        checks = {(c["mode"], c["quantity"]): c for c in r.get("checks") or ()}
        rows = []
        for k, m in enumerate(r["modes"]):
            cz = checks.get((k + 1, "zeta"))
            rows.append({"run": run, "conditions": where, "mode": k + 1,
                         "freq Hz": format_pm(m["freq_hz"], m["freq_std_hz"], ".5g"),
                         "zeta": format_pm(m["zeta"], m["zeta_std"]),
                         "MPC": format_num(m.get("mpc"), ".3f"),
                         "cross-check zeta": "n/a" if cz is None else
                         format_pm(cz["other"], cz["other_std"])
                         + ("" if cz["agrees"] else " (disagrees)")})
        return rows or [{"run": run, "conditions": where, "mode": "none found"}]

    def summary_rows(self, res, outcome, where):
        return summary_modes(res.summary()["modes"], outcome["analysis"], outcome["run"], where)

    def text(self, res, summary, paths, values):
        b = summary["band"]
        lines = [f"{paths['file']}: {summary['method']}, channels "
                 f"{', '.join(summary['channels'])}, band {b[0]:.4g}..{b[1]:.4g} Hz, "
                 f"{len(summary['modes'])} mode(s)"]
        checks = {(c["mode"], c["quantity"]): c for c in summary.get("checks") or ()}
        for k, m in enumerate(summary["modes"]):
            cz = checks.get((k + 1, "zeta"))
            other = "" if cz is None else (
                f"   check zeta {format_pm(cz['other'], cz['other_std'])}"
                f" ({'agrees' if cz['agrees'] else 'DISAGREES'})")
            shape = " ".join(f"{complex(*c):.2f}".strip("()") for c in m["shape"])
            lines.append(f"  mode {k + 1}: {format_pm(m['freq_hz'], m['freq_std_hz'], '.5g')} "
                         f"Hz, zeta {format_pm(m['zeta'], m['zeta_std'])}{other}")
            lines.append(f"          shape [{shape}]")
        lines += [f"  note: {n}" for n in summary.get("notes") or ()]
        return lines


register(OmaAnalysis())
