"""``tfest``: a transfer-function fit of one input/output pair of a run, with an optional
comparison of candidate structures and a check on a validation run."""

from __future__ import annotations

import math

from .base import (BAND, AnalysisType, Command, Key, Option, format_num, format_pm, format_poly,
                   summary_modes)
from . import register
from ..errors import ManifestError, ParameterError

SERVO_TABLE = ((0,), "Servo models (±1σ), fit in MATLAB's sense")


def delay_value(v):
    """A ``delay`` option as the fit takes it: None, ``"auto"`` or seconds."""
    if v is None or v == "auto" or isinstance(v, (int, float)):
        return v
    try:
        return float(v)
    except ValueError:
        raise ParameterError(f"invalid delay {v!r}: expected 'auto' or a number of "
                             "seconds") from None


def candidate(text: str) -> dict:
    """``[NAME=]POLES/ZEROS`` of ``--compare`` as a candidate mapping."""
    name, _, spec = text.rpartition("=")
    p, sep, z = spec.partition("/")
    if not sep or not p.strip().isdigit() or not z.strip().isdigit():
        raise ParameterError(f"invalid --compare {text!r}: expected [NAME=]POLES/ZEROS "
                             f"such as 2/1 or 'with zero=2/1'")
    return {"name": name.strip() or f"{int(p)}p{int(z)}z", "poles": int(p), "zeros": int(z)}


def _system(r) -> str:
    """``"structure"`` or ``"servo"`` of a tfest summary (servo for summaries stored
    before the key existed)."""
    return r.get("system") or "servo"


def _complex_modes(r) -> list:
    return [m for m in r.get("modes") or [] if not m.get("real")]


def _servo_figures(r) -> dict:
    """A servo's natural frequency and damping per complex pair, DC gain, -3 dB bandwidth
    and (only when one was estimated or given) the delay."""
    modes = _complex_modes(r)
    out = {"ωn Hz": "; ".join(format_pm(m["freq_hz"], m["freq_std_hz"], ".4g")
                              for m in modes) or "—",
           "ζ": "; ".join(format_pm(m["zeta"], m["zeta_std"], ".3g") for m in modes) or "—",
           "DC gain": format_pm(r.get("dc_gain"), r.get("dc_gain_std")),
           "bandwidth Hz": format_num(r.get("bandwidth_hz"))}
    if (r.get("params") or {}).get("delay") is not None:
        out["delay ms"] = format_pm(1e3 * r["delay_s"], 1e3 * r["delay_std_s"])
    return out


def _check_model_entry(m: dict, where: str) -> None:
    extra = sorted(set(m) - {"name", "poles", "zeros"})
    if extra:
        raise ManifestError(f"{where}: unknown key {extra[0]!r}; allowed: name, poles, zeros")
    for k in ("poles", "zeros"):
        if not isinstance(m.get(k), int) or isinstance(m.get(k), bool) or m[k] < 0:
            raise ManifestError(f"{where}: {k!r} must be a non-negative integer, got "
                                f"{m.get(k)!r}")
    if "name" in m and not isinstance(m["name"], str):
        raise ManifestError(f"{where}: 'name' must be a string")


class TfestAnalysis(AnalysisType):
    name = "tfest"
    doc = "transfer-function fit with comparison and validation"
    keys = (
        Key("input", (str,), required=True, kind="channel", doc="Input (command) channel."),
        Key("output", (str,), required=True, kind="channel", doc="Output (response) channel."),
        Key("poles", (int,), cli_required=True, doc="Number of poles (denominator degree)."),
        Key("zeros", (int,), cli_required=True, doc="Number of zeros (numerator degree)."),
        Key("models", (dict,), many=True, cli=False, doc="candidates [{name, poles, zeros}]"),
        Key("delay", (str, int, float), metavar="auto|SECONDS",
            doc="Input delay: 'auto' to estimate it, or a fixed value in seconds."),
        Key("spectrum", (str,), "auto", choices=("auto", "full", "welch"),
            doc="FRF estimate: full-record with a leakage (transient) term (sweeps, steps, "
                "cropped logs) or Welch H1 (random excitation); auto chooses by the run's "
                "kind."),
        Key("system", (str,), choices=("structure", "servo"),
            doc="What the fit describes (report: modes, or gain, bandwidth and delay); "
                "default: from the units and the relative degree."),
        Key("validate", (str,), kind="run", cli=False,
            doc="run to check the model on (a step)"),
        Key("fmin", BAND[0].types, doc="Lower edge of the fitting band in Hz."),
        Key("fmax", BAND[1].types, doc="Upper edge of the fitting band in Hz."))
    captions = {"figure": "measured FRF with the fitted model(s): magnitude, phase and, "
                          "where the FRF has one, coherence",
                "validation": "validation run: measured and simulated output"}
    summary_order = 0
    command = Command(
        "tfest", """Fit a continuous-time transfer function from INPUT to OUTPUT of a log FILE.

    The model is num(s)/den(s) exp(-s delay) with a monic denominator; the
    coefficients are printed in descending powers of s with their standard
    deviations, and the fit in MATLAB's sense over the band.

    Example: sysid tfest sweep.csv --input cmd --output pos --poles 2 --zeros 0
    --fmin 0.5 --fmax 8 --delay auto --validate step.csv --save servo.toml --json

    Model comparison: sysid tfest sweep.csv --input cmd --output pos --poles 2
    --zeros 0 --compare "with zero=2/1" --validate step.csv --json
    """, options=(
            Option("validate_file", "--validate", "path",
                   "A second run (e.g. a step) to check the model on: time fit and step "
                   "metrics."),
            Option("compare", "--compare", "str",
                   "Also fit this candidate structure (repeatable) and print a comparison "
                   "table with the preferred model and why (judged on the --validate run, "
                   "else on FILE).", multiple=True, metavar="[NAME=]POLES/ZEROS"),
            Option("save", "--save", "path",
                   "Write the model (--poles/--zeros) to MODEL.toml or MODEL.json "
                   "(atomically)."),
            Option("fs", "--fs", "rate",
                   "Sample rate in Hz for files with no time base (FILE and the --validate "
                   "run); checked against a file's own time base.")))

    # ---- checks and the call ---------------------------------------------
    def check(self, p, where):
        prefix = f"{where}: " if where else ""
        if (p["poles"] is None) != (p["zeros"] is None):
            raise ManifestError(f"{prefix}give both 'poles' and 'zeros', or neither")
        if p["poles"] is None and not p["models"]:
            raise ManifestError(f"{prefix}needs 'poles' and 'zeros' or 'models'")
        for j, m in enumerate(p["models"] or []):
            _check_model_entry(m, f"{prefix}models[{j}]")

    def extra_runs(self, p):
        return [p["validate"]] if p.get("validate") else []

    def check_channels(self, p, runs, channels_of, where):
        super().check_channels(p, runs, channels_of, where)
        if p["validate"]:
            names = channels_of(p["validate"])
            for key in ("input", "output"):
                if p[key] not in names:
                    raise ManifestError(
                        f"{where}: key 'validate' names run {p['validate']!r}, which has no "
                        f"channel {p[key]!r}; its channels: {', '.join(names)}")

    def check_data(self, inputs, p):
        from ..core import Record

        super().check_data(inputs, p)
        d = p.get("delay")
        if isinstance(inputs, Record) and d not in (None, "auto"):
            d = delay_value(d)
            if not math.isfinite(d) or abs(d) >= inputs.n_samples / inputs.fs:
                raise ParameterError(f"{inputs.id}: delay {d:g} s is not shorter than the "
                                     f"run ({inputs.n_samples / inputs.fs:g} s)")

    def compute(self, rec, p, ctx):
        from ..fit.identify import identify_tf

        val = ctx.record(p["validate"]) if p["validate"] else None
        return identify_tf(rec, input=p["input"], output=p["output"], poles=p["poles"],
                           zeros=p["zeros"], models=p["models"] or (), validation=val,
                           fmin=p["fmin"], fmax=p["fmax"], delay=delay_value(p["delay"]),
                           spectrum=p["spectrum"], system=p.get("system"))

    def figures(self, result):
        figs = [("figure", result.plot().figure)]
        if result.validation is not None and result.comparison is None:
            figs.append(("validation", result.validation.plot().figure))
        return figs

    # ---- the report --------------------------------------------------------
    def rows(self, res, run, where):
        r = res.summary()
        v = r["validation"] or {}
        c = r["comparison"] or {}
        tail = {"fit %": format_num(r["fit_percent"], ".2f"),
                "validation time fit %": format_num(v.get("time_fit_percent"), ".2f")
                if v else "—",
                "preferred": c.get("preferred", "—")}
        head = {"run": run, "pair": f"{r['input']} -> {r['output']}",
                "structure": f"{len(r['den']) - 1}p{len(r['num']) - 1}z"}
        if _system(r) == "structure":
            modes = _complex_modes(r)
            if not modes:
                return [{**head, "mode": "—", "freq Hz": "—", "zeta": "—", **tail}]
            return [{**head, "mode": k + 1,
                     "freq Hz": format_pm(m["freq_hz"], m["freq_std_hz"], ".5g"),
                     "zeta": format_pm(m["zeta"], m["zeta_std"]), **tail}
                    for k, m in enumerate(modes)]
        return [{**head, "num": format_poly(r["num"], r["num_std"]),
                 "den": format_poly(r["den"], r["den_std"]), **_servo_figures(r), **tail}]

    def summary_rows(self, res, outcome, where):
        r = res.summary()
        if _system(r) == "structure":
            return summary_modes(_complex_modes(r), outcome["analysis"], outcome["run"], where)
        return [(*SERVO_TABLE, [{
            "analysis": outcome["analysis"], "run": outcome["run"],
            "model": f"({format_poly(r['num'], r['num_std'])}) / "
                     f"({format_poly(r['den'], r['den_std'])})",
            **_servo_figures(r),
            "fit %": format_num(r["fit_percent"], ".2f"),
            "validation time fit %": format_num((r["validation"] or {}).get("time_fit_percent"),
                                                ".2f")}])]

    # ---- the command line --------------------------------------------------
    def cli_params(self, values, paths):
        p = super().cli_params(values, paths)
        p["models"] = [candidate(x) for x in values["compare"]] or None
        p["validate"] = str(values["validate_file"]) if values["validate_file"] else None
        return p

    def check_extra(self, values):
        from ..files import check_output

        if values["save"]:
            check_output(values["save"], "--save model", (".toml", ".json"))

    def read_inputs(self, paths, values):
        from ..io import read

        return read(paths["file"], fs=values["fs"])

    def context(self, paths, values):
        from ..io import read
        from .base import Context

        val = values["validate_file"]
        val_rec = read(val, fs=values["fs"]) if val else None
        return Context(records=lambda _run: val_rec)

    def write_extra(self, ident, values, summary):
        if values["save"]:
            from ..io import write_model

            write_model(ident.estimate, values["save"])
        summary["model_file"] = str(values["save"]) if values["save"] else None

    def cli_summary(self, ident, paths, values):
        return {**ident.summary(), "file": str(paths["file"])}

    def text(self, ident, summary, paths, values):
        est, val, cmp_ = ident.estimate, ident.validation, ident.comparison
        lines = [f"{paths['file']}: {values['input']} -> {values['output']}, "
                 f"{values['poles']} poles / {values['zeros']} zeros, "
                 f"band {est.band[0]:.4g}..{est.band[1]:.4g} Hz ({est.freq.size} lines)"]
        for name, coef, std in (("num", est.num, est.num_std), ("den", est.den, est.den_std)):
            deg = len(coef) - 1
            for k, (c, s) in enumerate(zip(coef, std)):
                lines.append(f"  {name} s^{deg - k}: "
                             + (f"{c:.6g} (fixed)" if s == 0 else format_pm(c, s)))
        if values["delay"] is not None:
            lines.append(f"  delay: {format_pm(est.delay, est.delay_std, '.6g')} s")
        for m in est.modes:
            if m["real"]:
                lines.append(f"  real pole: {format_pm(m['freq_hz'], m['freq_std_hz'])} Hz")
            else:
                lines.append(f"  mode: {format_pm(m['freq_hz'], m['freq_std_hz'])} Hz, "
                             f"zeta {format_pm(m['zeta'], m['zeta_std'])}")
        reason = est.params["system"]["reason"]
        if est.system == "servo":
            bw = est.bandwidth_hz
            lines.append(f"  servo ({reason}): DC gain {format_pm(est.dc_gain, est.dc_gain_std)}"
                         f"{' ' + est.unit if est.unit else ''}, -3 dB bandwidth "
                         f"{format_num(bw)} Hz")
        else:
            lines.append(f"  structure ({reason}): modes above; no DC gain (the fit "
                         f"describes its band only)")
        lines.append(f"  fit: {est.fit_percent:.2f} %  "
                     f"({'converged' if est.converged else 'NOT CONVERGED'})")
        lines.append(f"  optimiser: {est.message.split('; ')[0]}")
        for note in summary.get("notes") or ():
            lines.append(f"  note: {note}")
        if val is not None:
            lines.append(f"validation on {values['validate_file']}: time fit "
                         f"{val.time_fit.fit_percent:.2f} %")
            if val.measured_step is not None:
                for label, m in (("measured", val.measured_step), ("model", val.model_step)):
                    rise = "-" if m.rise_time_s is None else f"{m.rise_time_s:.4g} s"
                    sett = "-" if m.settling_time_s is None else f"{m.settling_time_s:.4g} s"
                    lines.append(f"  step {label:8}: overshoot {m.overshoot_percent:.2f} %, "
                                 f"rise {rise}, settling {sett}")
            elif val.step_note:
                lines.append(f"  {val.step_note}")
        if cmp_ is not None:
            lines.append("model comparison:")
            for row in cmp_.summary()["table"]:
                lines.append("  " + "  ".join(
                    f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                    for k, v in row.items() if v is not None and k not in ("num", "den")))
            lines.append(f"  {cmp_.reason}")
        if values["save"]:
            lines.append(f"model written to {values['save']}")
        return lines


register(TfestAnalysis())
