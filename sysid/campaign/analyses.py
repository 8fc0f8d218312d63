"""The closed registry of analysis types: one key table per type, shared by the
manifest's ``[[analyses]]`` entries and the single-file CLI commands.

Each :class:`AnalysisType` names its keys (the CLI flags of the command of the
same name; ``band = [fmin, fmax]`` is the manifest's spelling of
``--fmin/--fmax``), says whether it applies to each run on its own or combines
runs, and computes a result object from Records (or from the results of the
analyses it uses). A campaign entry's ``result`` and the command's ``--json``
are both that object's ``summary()``, so they agree by construction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from ..errors import ManifestError

__all__ = ["Key", "AnalysisType", "ANALYSES", "ANALYSIS_TYPES", "analyse", "options",
           "resolve_analyses", "check_channels"]

_NUM = (int, float)


@dataclass(frozen=True)
class Key:
    """One option of an analysis type.

    ``kind`` says what the value names: ``"channel"`` (a channel of each
    run), ``"run"`` (a run id), ``"analysis"`` (another analysis' id),
    ``"file"`` (a file relative to the campaign folder) or ``""``.
    """

    name: str
    types: tuple
    default: Any = None
    required: bool = False
    kind: str = ""
    choices: tuple = ()
    many: bool = False            # a list of ``types`` is accepted too
    doc: str = ""
    #: ``(low, high)``: low <= value < high (None: no bound on that side).
    bounds: tuple = ()


@dataclass(frozen=True)
class AnalysisType:
    """An analysis type: its keys, whether it combines runs, and how it computes."""

    name: str
    per_run: bool
    keys: tuple
    compute: Callable
    doc: str = ""
    uses: str = "runs"            # "runs": Records; "results": other analyses' results
    of_types: tuple = ()          # analysis types ``of`` may name

    def key(self, name: str) -> Key:
        for k in self.keys:
            if k.name == name:
                return k
        raise KeyError(name)

    @property
    def key_names(self) -> tuple:
        return tuple(k.name for k in self.keys)


# --------------------------------------------------------------------------
# key tables
# --------------------------------------------------------------------------
_BAND = (Key("fmin", _NUM, doc="lower band edge, Hz"), Key("fmax", _NUM, doc="upper band edge, Hz"))
_WELCH = (
    Key("nperseg", (int,), doc="segment length in samples", bounds=(4, None)),
    Key("resolution", _NUM, doc="target frequency resolution, Hz"),
    Key("window", (str,), "hann"),
    Key("overlap", _NUM, 0.5, bounds=(0.0, 1.0)),
    Key("detrend", (str,), "constant", choices=("constant", "linear", "none")),
)
_HAMMER = (
    Key("force", (str,), required=True, kind="channel"),
    Key("response", (str,), required=True, kind="channel", many=True),
    Key("modes", (int,), bounds=(1, None)),
    Key("estimator", (str,), "H1", choices=("H1", "H2", "Hv")),
    Key("record_length", _NUM), Key("tau", _NUM),
    Key("frf_type", (str,), "accelerance", choices=("accelerance", "mobility", "receptance")),
    *_BAND)
_OF = Key("of", (str,), required=True, kind="analysis",
          doc="the analysis whose per-run results are used")
_QUANTITY = Key("quantity", (str,), "zeta", choices=("zeta", "freq_hz"))
_NEAR = Key("near_hz", _NUM, doc="take the mode nearest this frequency (default: the first)")


def _welch(p: Mapping) -> dict:
    return {"nperseg": p["nperseg"], "resolution": p["resolution"], "window": p["window"],
            "overlap": p["overlap"],
            "detrend": False if p["detrend"] == "none" else p["detrend"]}


def _as_list(v: Any) -> list:
    return list(v) if isinstance(v, (list, tuple)) else [v]


# --------------------------------------------------------------------------
# per-run computations: (record, params, context) -> result object
# --------------------------------------------------------------------------
def _frf(rec, p, ctx):
    from ..estimate.spectral import frf

    return frf(rec, p["input"], _as_list(p["output"]), estimator=p["estimator"],
               fmin=p["fmin"], fmax=p["fmax"], **_welch(p))


def _psd(rec, p, ctx):
    from ..estimate.spectral import psd

    ch = None if p["channel"] is None else _as_list(p["channel"])
    return psd(rec, ch, fmin=p["fmin"], fmax=p["fmax"], **_welch(p))


def _peaks(rec, p, ctx):
    from ..estimate.peaks import psd_peaks

    return psd_peaks(rec, p["channel"], count=p["count"], fmin=p["fmin"], fmax=p["fmax"],
                     **_welch(p))


def _logdec(rec, p, ctx):
    from ..estimate.decay import log_decrement

    return log_decrement(rec, p["channel"], input=p["input"], start=p["start"],
                         fmin=p["fmin"], fmax=p["fmax"], filter=p["filter"])


def _hammer_options(p):
    from ..estimate.hammer import HammerOptions

    return HammerOptions(fmin=p["fmin"], fmax=p["fmax"], modes=p["modes"],
                         estimator=p["estimator"], record_length=p["record_length"],
                         tau="auto" if p["tau"] is None else p["tau"], frf_type=p["frf_type"])


def _hammer(rec, p, ctx):
    from ..estimate.hammer import hammer_test

    return hammer_test(rec, p["force"], _as_list(p["response"]), _hammer_options(p))


def _delay(v: Any) -> Any:
    if v is None or v == "auto" or isinstance(v, (int, float)):
        return v
    try:
        return float(v)
    except ValueError:
        from ..errors import ParameterError

        raise ParameterError(f"invalid delay {v!r}: expected 'auto' or a number of "
                             "seconds") from None


def _tfest(rec, p, ctx):
    from ..fit.identify import identify_tf

    val = ctx.record(p["validate"]) if p["validate"] else None
    return identify_tf(rec, input=p["input"], output=p["output"], poles=p["poles"],
                       zeros=p["zeros"], models=p["models"] or (), validation=val,
                       fmin=p["fmin"], fmax=p["fmax"], delay=_delay(p["delay"]),
                       spectrum=p["spectrum"])


# --------------------------------------------------------------------------
# combined computations: (records or upstream results, params, context) -> result
# --------------------------------------------------------------------------
def _greybox(recs, p, ctx):
    from ..fit.greybox import fit_greybox
    from ..io.model import read_ss_model as load_model

    return fit_greybox(load_model(ctx.file(p["model"])), list(recs), fmin=p["fmin"],
                       fmax=p["fmax"], hold=p["hold"])


def _hammer_multi(recs, p, ctx):
    from ..estimate.hammer import hammer_test_multi

    recs = list(recs)
    for r, rid in zip(recs, ctx.runs or ()):
        if not r.id:
            r.id = rid
    return hammer_test_multi(recs, p["force"], _as_list(p["response"]), _hammer_options(p))


def _trends(upstream, p, ctx):
    from .combined import trends

    return trends(upstream, ctx.tags, quantity=p["quantity"], against=p["against"],
                  near_hz=p["near_hz"], confidence=p["confidence"], of=p["of"])


def _compare(upstream, p, ctx):
    from .combined import compare

    return compare(upstream, ctx.tags, groups=p["groups"], quantity=p["quantity"],
                   near_hz=p["near_hz"], alpha=p["alpha"], of=p["of"])


def _linearity(recs, p, ctx):
    from .combined import linearity

    return linearity(list(recs), input=p["input"], output=p["output"], against=p["against"],
                     fmin=p["fmin"], fmax=p["fmax"], nperseg=p["nperseg"],
                     confidence=p["confidence"])


def _correlate(upstream, p, ctx):
    from .combined import correlate_modes

    reference = p["reference"]
    if p["model"]:
        from ..io.model import read_ss_model as load_model

        reference = load_model(ctx.file(p["model"]))
    return correlate_modes(upstream, reference, reference_name=p["reference_name"],
                           of=p["of"])


def _flutter(upstream, p, ctx):
    from .envelope import flutter

    model = None
    records = []
    if p["model"]:
        from ..io.model import read_ss_model as load_model

        model = load_model(ctx.file(p["model"]))
        records = [ctx.record(r) for r in ctx.runs]
        for r, rid in zip(records, ctx.runs):
            if not r.id:
                r.id = rid
    return flutter(upstream, ctx.tags, against=p["against"], pair=p["pair"], records=records,
                   model=model, params=p)


ANALYSES: dict[str, AnalysisType] = {a.name: a for a in (
    AnalysisType("frf", True, (
        Key("input", (str,), required=True, kind="channel"),
        Key("output", (str,), required=True, kind="channel", many=True),
        Key("estimator", (str,), "H1", choices=("H1", "H2", "Hv")),
        *_WELCH, *_BAND), _frf, "Welch FRF (H1/H2/Hv) with coherence"),
    AnalysisType("psd", True, (
        Key("channel", (str,), kind="channel", many=True, doc="default: every channel"),
        *_WELCH, *_BAND), _psd, "Welch power spectral density"),
    AnalysisType("peaks", True, (
        Key("channel", (str,), required=True, kind="channel"),
        Key("count", (int,), 5, bounds=(1, None)), *_WELCH, *_BAND), _peaks,
        "most prominent PSD peaks"),
    AnalysisType("logdec", True, (
        Key("channel", (str,), required=True, kind="channel"),
        Key("start", _NUM, doc="time the free decay starts, s"),
        Key("input", (str,), kind="channel", doc="excitation whose stop starts the decay"),
        Key("filter", (bool,), True, doc="band-pass around the mode"),
        *_BAND), _logdec, "free-decay damping by logarithmic decrement"),
    AnalysisType("hammer", True, _HAMMER, _hammer, "impact-hammer test: hits, FRF, modes"),
    AnalysisType("hammer-multi", False, _HAMMER, _hammer_multi,
                 "multi-reference impact test: one run per reference point, poly-reference "
                 "modes with participation"),
    AnalysisType("tfest", True, (
        Key("input", (str,), required=True, kind="channel"),
        Key("output", (str,), required=True, kind="channel"),
        Key("poles", (int,)), Key("zeros", (int,)),
        Key("models", (dict,), many=True, doc="candidates [{name, poles, zeros}]"),
        Key("delay", (str, int, float), doc="'auto' or seconds"),
        Key("spectrum", (str,), "auto", choices=("auto", "full", "welch")),
        Key("validate", (str,), kind="run", doc="run to check the model on (a step)"),
        *_BAND), _tfest, "transfer-function fit with comparison and validation"),
    AnalysisType("greybox", False, (
        Key("model", (str,), required=True, kind="file"),
        Key("hold", (str,), "foh", choices=("foh", "zoh")),
        *_BAND), _greybox, "grey-box state-space fit to sweeps"),
    AnalysisType("trends", False, (
        _OF, _QUANTITY, Key("against", (str,), required=True, doc="the tag on the x axis"),
        _NEAR, Key("confidence", _NUM, 0.95, bounds=(0.5, 1.0))), _trends,
        "a quantity of another analysis against a tag", uses="results",
        of_types=("logdec", "hammer", "peaks", "tfest")),
    AnalysisType("compare", False, (
        _OF, _QUANTITY, Key("groups", (dict,), required=True,
                            doc="two groups, each a table of tag criteria"),
        _NEAR, Key("alpha", _NUM, 0.05, bounds=(1e-6, 0.5))), _compare,
        "one quantity in two groups of runs (Welch's t-test)", uses="results",
        of_types=("logdec", "hammer", "peaks", "tfest")),
    AnalysisType("linearity", False, (
        Key("input", (str,), required=True, kind="channel"),
        Key("output", (str,), required=True, kind="channel"),
        Key("against", (str,), required=True, doc="the amplitude tag"),
        Key("nperseg", (int,), bounds=(4, None)),
        Key("confidence", _NUM, 0.95, bounds=(0.5, 1.0)), *_BAND), _linearity,
        "FRFs at several amplitudes: does the peak move?"),
    AnalysisType("correlate", False, (
        _OF, Key("reference", (dict,), doc="handbook values, {name = freq_hz}"),
        Key("model", (str,), kind="file", doc="a grey-box model file"),
        Key("reference_name", (str,), "model")), _correlate,
        "test against model or handbook values", uses="results",
        of_types=("hammer", "greybox", "peaks", "logdec", "tfest")),
    AnalysisType("flutter", False, (
        Key("of", (str,), required=True, kind="analysis", many=True,
            doc="the analyses giving modes per run (tfest, logdec, hammer)"),
        Key("against", (str,), required=True, doc="the tag that is the dynamic pressure"),
        Key("pair", (dict,), required=True,
            doc="the two modes, {name = frequency at the lowest q (Hz)}"),
        Key("model", (str,), kind="file",
            doc="grey-box model file: its structure as A(q) for the model-based predictor"),
        Key("order", (int,), 2, choices=(1, 2), doc="degree of A(q) in q"),
        Key("next", _NUM, doc="the next step's dynamic pressure (default: last + last step)"),
        Key("q_max", _NUM, doc="search limit of the onset (default: 3x the highest q)"),
        Key("draws", (int,), 400, bounds=(50, 100001), doc="Monte Carlo draws (model-based)"),
        Key("margin_points", (int,), 3, bounds=(3, None),
            doc="the flutter margin is extrapolated from the last N dynamic pressures"),
        Key("confidence", _NUM, 0.9, bounds=(0.5, 1.0)), *_BAND), _flutter,
        "flutter onset from subcritical runs: damping extrapolation, flutter margin, "
        "model-based; is the next step safe?", uses="results",
        of_types=("tfest", "logdec", "hammer")),
)}

#: Analysis types the manifest may name (see DESIGN.md).
ANALYSIS_TYPES = tuple(ANALYSES)
_COMMON = {"id", "type", "runs", "select", "description", "band"}


def options(type_: str, given: Mapping[str, Any] | None = None, *,
            where: str = "") -> dict:
    """The full option set of ``type_``: defaults, overridden by ``given`` (checked).

    This is the one place options are checked, for the CLI and the manifest
    alike; ``band`` is accepted as the spelling of ``fmin``/``fmax``.
    """
    spec = ANALYSES[type_]
    given = dict(given or {})
    prefix = f"{where}: " if where else ""
    if "band" in given:
        band = given.pop("band")
        if (not isinstance(band, list) or len(band) != 2
                or not all(isinstance(b, _NUM) and not isinstance(b, bool) for b in band)):
            raise ManifestError(f"{prefix}key 'band' must be [fmin, fmax] in Hz, got {band!r}")
        given["fmin"], given["fmax"] = float(band[0]), float(band[1])
    unknown = sorted(set(given) - set(spec.key_names))
    if unknown:  # before "required": a misspelt key is named as what it is
        raise ManifestError(f"{prefix}unknown key {unknown[0]!r} for {type_}; allowed: "
                            f"{', '.join(sorted(_COMMON | set(spec.key_names) - {'fmin', 'fmax'}))}")
    out = {}
    for k in spec.keys:
        v = given.pop(k.name, None)
        if v is None:
            if k.required:
                raise ManifestError(f"{prefix}key {k.name!r} is required for {type_}")
            out[k.name] = k.default
            continue
        out[k.name] = _check_value(k, v, prefix)
    if out.get("input") is not None and out.get("output") is not None:
        outs = _as_list(out["output"])
        if out["input"] in outs:
            raise ManifestError(f"{prefix}channel {out['input']!r} is both the input and an "
                                "output")
    lo, hi = out.get("fmin"), out.get("fmax")
    if lo is not None and lo < 0 or hi is not None and hi <= 0 or (
            lo is not None and hi is not None and lo >= hi):
        raise ManifestError(f"{prefix}band [{lo:g}, {hi:g}] Hz must satisfy 0 <= fmin < fmax")
    return out


def _check_value(k: Key, v: Any, prefix: str) -> Any:
    name = f"key {k.name!r} (--{k.name.replace('_', '-')})"

    def one(x: Any) -> Any:
        ok = isinstance(x, k.types) and not (isinstance(x, bool) and bool not in k.types)
        if not ok:
            names = ("a number" if k.types == _NUM else " or ".join(t.__name__ for t in k.types)) \
                + (" (or a list)" if k.many else "")
            raise ManifestError(f"{prefix}{name} must be {names}, got "
                                f"{type(x).__name__} {str(x)[:40]!r}")
        if isinstance(x, float) and not math.isfinite(x):
            raise ManifestError(f"{prefix}{name} must be finite, got {x!r}")
        if isinstance(x, _NUM) and not isinstance(x, bool) and k.name not in ("delay",) \
                and x < 0:
            raise ManifestError(f"{prefix}{name} must not be negative, got {x!r}")
        if k.bounds and isinstance(x, _NUM) and not isinstance(x, bool):
            lo, hi = k.bounds
            if (lo is not None and x < lo) or (hi is not None and x >= hi):
                span = (f"{lo:g} <= value < {hi:g}" if lo is not None and hi is not None
                        else f">= {lo:g}" if lo is not None else f"< {hi:g}")
                raise ManifestError(f"{prefix}{name} must be {span}, got {x!r}")
        if k.choices and x not in k.choices:
            raise ManifestError(f"{prefix}{name} is {x!r}, not one of "
                                f"{', '.join(map(str, k.choices))}")
        if k.types == _NUM and not isinstance(x, bool):
            return float(x)
        return x

    if isinstance(v, list):
        if not k.many:
            raise ManifestError(f"{prefix}key {k.name!r} takes one value, got a list")
        if not v:
            raise ManifestError(f"{prefix}key {k.name!r} is an empty list")
        vals = [one(x) for x in v]
        if len(set(map(repr, vals))) != len(vals):
            raise ManifestError(f"{prefix}key {k.name!r} repeats a value: {v!r}")
        return vals
    return one(v)


# --------------------------------------------------------------------------
# manifest resolution
# --------------------------------------------------------------------------
def resolve_analyses(camp, docs: Sequence[Any], src: Path) -> list:
    """Check every ``[[analyses]]`` entry and resolve its runs, upstream analyses and files."""
    from .manifest import AnalysisSpec, check_run_id

    run_ids = [r.id for r in camp.runs]
    ids: list[str] = []
    counts: dict[str, int] = {}
    raw: list[tuple[str, dict, str]] = []
    for k, a in enumerate(docs):
        where = f"{src}: [[analyses]] #{k + 1}"
        if not isinstance(a, dict):
            raise ManifestError(f"{where} is not a table")
        t = a.get("type")
        if not isinstance(t, str) or t not in ANALYSES:
            raise ManifestError(f"{where}: type {t!r} is not one of {', '.join(ANALYSIS_TYPES)}")
        counts[t] = counts.get(t, 0) + 1
        aid = a.get("id", t if counts[t] == 1 else f"{t}-{counts[t]}")
        check_run_id(aid, where)
        if aid in ids:
            raise ManifestError(f"{where}: duplicate analysis id {aid!r}")
        ids.append(aid)
        raw.append((aid, a, f"{src}: analysis {aid!r}"))
    specs = []
    for aid, a, where in raw:
        t = a["type"]
        spec = ANALYSES[t]
        given = {k: v for k, v in a.items() if k not in ("id", "type", "runs", "select",
                                                          "description")}
        params = options(t, given, where=where)
        of = ()
        if spec.uses == "results":
            of = tuple(params["of"]) if isinstance(params["of"], list) else (params["of"],)
            for up in of:
                if up not in ids:
                    raise ManifestError(f"{where}: key 'of' names unknown analysis "
                                        f"{up!r}; analyses: {', '.join(ids)}")
                up_t = next(x[1]["type"] for x in raw if x[0] == up)
                if up_t not in spec.of_types:
                    raise ManifestError(f"{where}: key 'of' names {up!r}, a {up_t} "
                                        f"analysis; {t} uses one of {', '.join(spec.of_types)}")
        if t == "flutter":
            pair = params["pair"]
            if len(pair) != 2 or not all(isinstance(v, _NUM) and not isinstance(v, bool)
                                         and v > 0 for v in pair.values()):
                raise ManifestError(f"{where}: key 'pair' must name two modes with their "
                                    "frequency at the lowest q in Hz, e.g. "
                                    "{ pitch = 0.3, bending1 = 1.42 }")
        runs = _resolve_runs(camp, a, where, run_ids, required=spec.uses == "runs")
        if t == "flutter" and params["model"] and not runs:
            raise ManifestError(f"{where}: a 'model' needs 'runs' (or 'select'): the sweeps "
                                "its A(q) is fitted to")
        for k in spec.keys:
            if k.kind == "run" and params[k.name] is not None and params[k.name] not in run_ids:
                raise ManifestError(f"{where}: key {k.name!r} names unknown run "
                                    f"{params[k.name]!r}")
        files = tuple(_resolve_file(camp, params[k.name], where, k.name) for k in spec.keys
                      if k.kind == "file" and params[k.name] is not None)
        if t == "tfest":
            if (params["poles"] is None) != (params["zeros"] is None):
                raise ManifestError(f"{where}: give both 'poles' and 'zeros', or neither")
            if params["poles"] is None and not params["models"]:
                raise ManifestError(f"{where}: needs 'poles' and 'zeros' or 'models'")
            for j, m in enumerate(params["models"] or []):
                _check_model_entry(m, f"{where}: models[{j}]")
        if t == "compare":
            _check_groups(params["groups"], where)
        if t == "correlate" and (params["reference"] is None) == (params["model"] is None):
            raise ManifestError(f"{where}: give exactly one of 'reference' (a table of "
                                "frequencies) or 'model' (a model file)")
        if t == "correlate" and params["reference"] is not None:
            for name, v in params["reference"].items():
                if not isinstance(v, _NUM) or isinstance(v, bool) or not v > 0:
                    raise ManifestError(f"{where}: reference.{name} must be a positive "
                                        f"frequency in Hz, got {v!r}")
        specs.append(AnalysisSpec(aid, t, tuple(runs), params,
                                  str(a.get("description", "")), of, files))
    _check_cycles(specs, src)
    # analyses of results apply to the runs of what they use (unless they select)
    by_id = {s.id: s for s in specs}
    out = []
    for s in specs:
        if s.of and not s.runs:
            import dataclasses

            union = [r for up in s.of for r in by_id[up].runs]
            s = dataclasses.replace(s, runs=tuple(dict.fromkeys(union)))
        out.append(s)
    return out


def _resolve_runs(camp, a: dict, where: str, run_ids: list, required: bool) -> list[str]:
    if "runs" in a and "select" in a:
        raise ManifestError(f"{where}: give 'runs' or 'select', not both")
    if "runs" in a:
        runs = a["runs"]
        if not isinstance(runs, list) or not runs or not all(isinstance(r, str) for r in runs):
            raise ManifestError(f"{where}: key 'runs' must be a non-empty list of run ids")
        for r in runs:
            if r not in run_ids:
                raise ManifestError(f"{where}: key 'runs' names unknown run {r!r}; runs: "
                                    f"{', '.join(run_ids)}")
        if len(set(runs)) != len(runs):
            raise ManifestError(f"{where}: key 'runs' lists a run twice")
        return list(runs)
    if "select" in a:
        sel = a["select"]
        if not isinstance(sel, dict) or not sel:
            raise ManifestError(f"{where}: key 'select' must be a table such as "
                                "{ kind = \"dwell\" }")
        runs = [r.id for r in camp.select(**sel)]
        if not runs:
            raise ManifestError(f"{where}: key 'select' {sel!r} matches no run")
        return runs
    if required:
        raise ManifestError(f"{where}: needs 'runs' (a list of run ids) or 'select'")
    return []


def _resolve_file(camp, rel: str, where: str, key: str) -> Path:
    p = (camp.root / rel).resolve()
    try:
        p.relative_to(camp.root.resolve())
    except ValueError:
        raise ManifestError(f"{where}: key {key!r}: file {rel!r} is outside the campaign "
                            "folder") from None
    if not p.is_file():
        raise ManifestError(f"{where}: key {key!r}: file {rel!r} not found ({p})")
    return p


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


def _check_groups(groups: dict, where: str) -> None:
    if len(groups) != 2:
        raise ManifestError(f"{where}: key 'groups' must hold exactly two groups, got "
                            f"{len(groups)} ({', '.join(groups)})")
    for name, crit in groups.items():
        if not isinstance(crit, dict) or not crit:
            raise ManifestError(f"{where}: groups.{name} must be a table of tag criteria "
                                "such as { config = \"+Foam,-Tip\" }")


def _check_cycles(specs: list, src: Path) -> None:
    deps = {s.id: list(s.of) for s in specs}
    state: dict[str, int] = {}

    def visit(n: str, path: list[str]) -> None:
        if state.get(n) == 2:
            return
        if state.get(n) == 1:
            cyc = path[path.index(n):] + [n]
            raise ManifestError(f"{src}: analysis {n!r}: key 'of' makes a dependency cycle "
                                f"({' -> '.join(cyc)})")
        state[n] = 1
        for d in deps[n]:
            visit(d, path + [n])
        state[n] = 2

    for s in specs:
        visit(s.id, [])


def check_channels(camp, entries: Mapping[str, Any]) -> None:
    """Every channel an analysis names exists in each of its runs (after ingest).

    ``entries`` maps run id to its :class:`~sysid.store.RunEntry`.
    """
    for a in camp.analyses:
        spec = ANALYSES[a.type]
        if spec.uses != "runs":
            continue
        for k in spec.keys:
            if k.kind != "channel" or a.params[k.name] is None:
                continue
            for rid in a.runs:
                names = [c["name"] for c in entries[rid].channels]
                for ch in _as_list(a.params[k.name]):
                    if ch not in names:
                        raise ManifestError(
                            f"{camp.manifest}: analysis {a.id!r}: key {k.name!r} names channel "
                            f"{ch!r}, which run {rid!r} does not have; its channels: "
                            f"{', '.join(names)}")
        if a.type == "tfest" and a.params["validate"]:
            names = [c["name"] for c in entries[a.params["validate"]].channels]
            for key in ("input", "output"):
                if a.params[key] not in names:
                    raise ManifestError(
                        f"{camp.manifest}: analysis {a.id!r}: key 'validate' names run "
                        f"{a.params['validate']!r}, which has no channel {a.params[key]!r}; "
                        f"its channels: {', '.join(names)}")


# --------------------------------------------------------------------------
# computing one analysis
# --------------------------------------------------------------------------
@dataclass
class Context:
    """What a computation may reach besides its inputs: other runs, files, tags."""

    records: Callable[[str], Any] | None = None
    files: Mapping[str, Path] = field(default_factory=dict)
    tags: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    root: Path | None = None
    runs: Sequence[str] = ()

    def record(self, run_id: str):
        if self.records is None:
            raise ManifestError(f"run {run_id!r} is not available here")
        return self.records(run_id)

    def file(self, rel: str) -> Path:
        if rel in self.files:
            return self.files[rel]
        return Path(rel) if self.root is None else self.root / rel


def analyse(type_: str, inputs: Any, params: Mapping[str, Any] | None = None, *,
            context: Context | None = None, where: str = ""):
    """Compute one analysis of type ``type_`` and return its result object.

    ``inputs`` is a Record (per-run types), a list of Records (``greybox``,
    ``linearity``) or a list of upstream results (``trends``, ``compare``,
    ``correlate``: dicts ``{run, result}``). ``params`` are checked by
    :func:`options` (defaults filled in), then against the data (band below
    Nyquist, a delay shorter than the run).
    """
    spec = ANALYSES[type_]
    p = options(type_, params, where=where)      # the one place options are checked
    _check_against_records(type_, inputs, p)
    return spec.compute(inputs, p, context or Context())


def _check_against_records(type_: str, inputs: Any, p: Mapping[str, Any]) -> None:
    """The checks that need the data: band below Nyquist, a delay shorter than the run."""
    from ..core import Record
    from ..errors import ParameterError

    recs = [inputs] if isinstance(inputs, Record) else [
        r for r in (inputs if isinstance(inputs, (list, tuple)) else []) if isinstance(r, Record)]
    for rec in recs:
        nyq = rec.fs / 2
        lo, hi = p.get("fmin"), p.get("fmax")
        if any(v is not None and v > nyq * (1 + 1e-12) for v in (lo, hi)):
            raise ParameterError(
                f"{rec.id}: band {lo or 0:g}..{nyq if hi is None else hi:g} Hz must lie inside "
                f"0..{nyq:g} Hz (the Nyquist frequency at fs {rec.fs:g} Hz)")
        d = p.get("delay")
        if type_ == "tfest" and d not in (None, "auto"):
            d = _delay(d)
            if not math.isfinite(d) or abs(d) >= rec.n_samples / rec.fs:
                raise ParameterError(f"{rec.id}: delay {d:g} s is not shorter than the run "
                                     f"({rec.n_samples / rec.fs:g} s)")
