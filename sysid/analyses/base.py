"""What an analysis type is: its keys, its checks, its call, its figures, its report
rows and its command-line face.

An :class:`AnalysisType` is one object per type, defined in its own module of
:mod:`sysid.analyses` and registered there. Everything that used to branch on a
type's name asks it instead: the manifest check (:meth:`AnalysisType.check`), the
planner (:meth:`AnalysisType.extra_runs`), the executors
(:meth:`AnalysisType.figures`), the report (:meth:`AnalysisType.rows`,
:meth:`AnalysisType.summary_rows`, :meth:`AnalysisType.section`) and the
command line (:attr:`AnalysisType.command`, :meth:`AnalysisType.text`).

A :class:`Key` is one option: its manifest spelling, its type, its default, its
bounds and its ``--flag``; :func:`options` checks a set of given values against
a type's keys, the one place options are checked for the CLI and the manifest
alike (``band = [fmin, fmax]`` is the manifest's spelling of ``--fmin/--fmax``).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from ..errors import ManifestError, ParameterError
from ..core import format_uncertain

__all__ = ["Key", "Option", "Command", "AnalysisType", "Context", "options", "as_list",
           "NUM", "BAND", "WELCH", "welch_options", "OF", "QUANTITY", "NEAR", "COMMON_KEYS",
           "format_num", "format_pm", "format_poly", "conditions", "MODES_TABLE",
           "summary_modes"]

NUM = (int, float)
#: Keys every ``[[analyses]]`` entry may have besides its type's own.
COMMON_KEYS = {"id", "type", "runs", "select", "description", "band"}


@dataclass(frozen=True)
class Key:
    """One option of an analysis type.

    ``kind`` says what the value names: ``"channel"`` (a channel of each
    run), ``"run"`` (a run id), ``"analysis"`` (another analysis' id),
    ``"file"`` (a file relative to the campaign folder) or ``""``.
    ``doc`` is the help of its ``--flag`` (``flag``, default ``--name``);
    ``cli=False`` keeps it out of the command (the manifest only).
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
    flag: str = ""
    cli: bool = True
    #: the command requires it even where the manifest does not
    cli_required: bool = False
    metavar: str = ""
    #: a check beyond type and bounds: the value -> what is wrong with it ("" if nothing)
    validate: Callable[[Any], str] | None = None

    @property
    def option(self) -> str:
        """Its command-line spelling."""
        if self.flag:
            return self.flag
        if bool in self.types and self.default is True:
            return f"--no-{self.name.replace('_', '-')}"
        return f"--{self.name.replace('_', '-')}"


@dataclass(frozen=True)
class Option:
    """An option of a command that is not an analysis key (``--out``, ``--kind``, ``--fs``).

    ``type`` is ``"str"``, ``"int"``, ``"float"``, ``"flag"``, ``"path"``
    (a file to write or read), ``"rate"`` (a sample rate in Hz) or a tuple of choices.
    """

    name: str
    flag: str
    type: Any = "str"
    doc: str = ""
    multiple: bool = False
    default: Any = None
    metavar: str = ""
    show_default: bool = False


@dataclass(frozen=True)
class Command:
    """The single-file command of an analysis type (``sysid NAME FILE ...``).

    ``arguments`` are the positional arguments, each ``(name, metavar, nargs)``;
    ``options`` the command's own options besides its keys, ``--plot`` and
    ``--json``; ``out`` the extensions ``--out`` writes (``()``: no ``--out``)
    with ``out_help`` its help. ``help`` is the command's help (with an example).
    """

    name: str
    help: str
    arguments: tuple = (("file", "FILE", 1),)
    options: tuple = ()
    out: tuple = ()
    out_help: str = ""
    out_what: str = "--out table"


class AnalysisType:
    """One analysis type. Subclasses set the class attributes and override the hooks.

    Attributes
    ----------
    name : str
        The manifest's ``type`` and the command's name.
    doc : str
        One line: what it computes.
    keys : tuple of Key
    per_run : bool
        One result per run (``True``), or one of all its runs.
    uses : str
        ``"runs"`` (Records) or ``"results"`` (other analyses' results, ``of``).
    of_types : tuple
        Analysis types ``of`` may name.
    captions : dict
        Figure name -> what it shows (the report's captions).
    command : Command or None
        Its single-file command (None: campaign only).
    section_title : str
        Set where the type's results make a section of their own after the
        summary (the Envelope): :meth:`section` builds it.
    claims_upstream : bool
        The analyses it uses are shown in its section, not in the summary.
    summary_order : int
        Where its summary contributions stand among the others.
    """

    name: str = ""
    doc: str = ""
    keys: tuple = ()
    per_run: bool = True
    uses: str = "runs"
    of_types: tuple = ()
    captions: Mapping[str, str] = {}
    command: Command | None = None
    section_title: str = ""
    claims_upstream: bool = False
    summary_order: int = 100
    #: the label of its statement in the summary ("Trend"), "" for none
    statement_label: str = ""

    # ---- keys -----------------------------------------------------------
    def key(self, name: str) -> Key:
        for k in self.keys:
            if k.name == name:
                return k
        raise KeyError(name)

    @property
    def key_names(self) -> tuple:
        return tuple(k.name for k in self.keys)

    # ---- checks ---------------------------------------------------------
    def check(self, params: dict, where: str) -> None:
        """Checks of its options beyond each key's type and bounds (the manifest's and
        the command's alike); raise ManifestError naming ``where`` and the key."""

    def check_resolved(self, params: dict, runs: Sequence[str], where: str) -> None:
        """Checks that need the resolved runs of a manifest entry."""

    def extra_runs(self, params: Mapping[str, Any]) -> list[str]:
        """Runs an analysis on one run also reads (a validation run)."""
        return []

    def check_channels(self, params: Mapping[str, Any], runs: Sequence[str],
                       channels_of: Callable[[str], list[str]], where: str) -> None:
        """Every channel a key names exists in each run (after ingest)."""
        if self.uses != "runs":
            return
        for k in self.keys:
            if k.kind != "channel" or params[k.name] is None:
                continue
            for rid in runs:
                names = channels_of(rid)
                for ch in as_list(params[k.name]):
                    if ch not in names:
                        raise ManifestError(
                            f"{where}: key {k.name!r} names channel {ch!r}, which run "
                            f"{rid!r} does not have; its channels: {', '.join(names)}")

    def check_data(self, inputs: Any, params: Mapping[str, Any]) -> None:
        """The checks that need the data: the band below each run's Nyquist frequency."""
        from ..core import Record

        recs = [inputs] if isinstance(inputs, Record) else [
            r for r in (inputs if isinstance(inputs, (list, tuple)) else [])
            if isinstance(r, Record)]
        for rec in recs:
            _check_segment(rec, params)
            nyq = rec.fs / 2
            lo, hi = params.get("fmin"), params.get("fmax")
            if any(v is not None and v > nyq * (1 + 1e-12) for v in (lo, hi)):
                raise ParameterError(
                    f"{rec.id}: band {lo or 0:g}..{nyq if hi is None else hi:g} Hz must lie "
                    f"inside 0..{nyq:g} Hz (the Nyquist frequency at fs {rec.fs:g} Hz)")

    # ---- the call -------------------------------------------------------
    def compute(self, inputs: Any, params: Mapping[str, Any], ctx: "Context") -> Any:
        """The library call: a result object from Records or upstream results."""
        raise NotImplementedError(f"analysis type {self.name!r} has no compute()")

    def figures(self, result: Any) -> list[tuple[str, Any]]:
        """``(name, figure)`` pairs the campaign saves (each drawn by sysid.plot)."""
        return [("figure", result.plot().figure)]

    def modes(self, result: Any) -> list[dict]:
        """Its mode rows (``{freq_hz, freq_std_hz, zeta, zeta_std, ...}``), ``[]`` for none."""
        return list(result.summary().get("modes") or [])

    def load(self, summary: Mapping[str, Any]) -> Any:
        """The result object back from its stored summary."""
        from ..core import StoredResult

        return StoredResult(self.name, summary)

    # ---- the report -----------------------------------------------------
    def rows(self, result: Any, run: str | None, where: str) -> list[dict]:
        """The rows of its section's table for one result (``where``: the run's
        conditions that vary among the analysis' runs)."""
        return []

    def summary_rows(self, result: Any, outcome: Mapping[str, Any], where: str
                     ) -> list[tuple[tuple, str, list[dict]]]:
        """Contributions to the report summary's tables: ``[(order, caption, rows)]``;
        rows of the same ``(order, caption)`` from several results make one table."""
        return []

    def statement(self, result: Any) -> str:
        """Its one-sentence conclusion, if it has one."""
        return (result.summary().get("statement") or "") if result is not None else ""

    def section(self, outcomes: Sequence[Mapping[str, Any]], results: Sequence[Any]):
        """Its own report section (types with ``section_title``); see the Envelope."""
        return None

    def verdict(self, outcome: Mapping[str, Any], result: Any) -> dict | None:
        """What the report's first box says for this outcome, or None: ``{"headline": str,
        "stop": bool, "lines": [str], "rows": [dict]}`` (the flutter go/stop)."""
        return None

    # ---- the command line -----------------------------------------------
    def dispatch(self, paths: Mapping[str, Any]) -> "AnalysisType":
        """The type that computes what the command was given (``sysid hammer A B``
        is a multi-reference test)."""
        return self

    def cli_params(self, values: Mapping[str, Any], paths: Mapping[str, Any]) -> dict:
        """The analysis parameters from the parsed command-line values and arguments."""
        out = {}
        for k in self.keys:
            if not k.cli:
                continue
            v = values.get(k.name)
            if bool in k.types and k.default is True:
                v = not v
            elif k.many and isinstance(v, tuple):
                v = list(v) or None
            out[k.name] = v
        return out

    def read_inputs(self, paths: Mapping[str, Any], values: Mapping[str, Any]) -> Any:
        """The command's inputs (Records) from its arguments."""
        from ..io import read

        return read(paths["file"])

    def context(self, paths: Mapping[str, Any], values: Mapping[str, Any]) -> "Context":
        return Context()

    def out_object(self, result: Any) -> Any:
        """What ``--out`` writes."""
        return result

    def cli_summary(self, result: Any, paths: Mapping[str, Any], values: Mapping[str, Any]
                    ) -> dict:
        """The ``--json`` object."""
        return {"file": str(paths["file"]), **result.summary()}

    def text(self, result: Any, summary: Mapping[str, Any], paths: Mapping[str, Any],
             values: Mapping[str, Any]) -> list[str]:
        """The command's text output, line by line."""
        return [str(summary.get("statement", ""))] if summary.get("statement") else []

    def notices(self, result: Any, paths: Mapping[str, Any]) -> list[str]:
        """Lines for stderr (``warning: ...``) whatever the output format."""
        return []

    def name_error(self, exc: Exception, paths: Mapping[str, Any], inputs: Any) -> None:
        """Make a library error name the file the user gave (the library names runs by id)."""
        files = [paths["file"]] if "file" in paths else list(paths.get("files", ()))
        # every file the command was given (a --validate run names its own file)
        given = [str(v) for v in paths.values() if isinstance(v, (str, os.PathLike))]
        if len(files) == 1 and exc.args and not any(g and g in str(exc) for g in given):
            exc.args = (f"{files[0]}: {exc}",) + exc.args[1:]

    def write_extra(self, result: Any, values: Mapping[str, Any], summary: dict) -> None:
        """Files a command writes besides ``--out``/``--plot`` (``--save``)."""

    def check_extra(self, values: Mapping[str, Any]) -> None:
        """Check those files' paths before anything is computed."""

    def __repr__(self) -> str:
        return f"<analysis type {self.name!r}>"


# --------------------------------------------------------------------------
# checking options
# --------------------------------------------------------------------------
def _check_segment(rec: Any, params: Mapping[str, Any]) -> None:
    """The segment ``nperseg`` or ``resolution`` asks for fits in run ``rec``; the
    error names the key the user set (the estimator only knows a segment length)."""
    n, fs = rec.n_samples, rec.fs
    if params.get("nperseg") is not None and params["nperseg"] > n:
        seg = params["nperseg"]
        raise ParameterError(f"{rec.id}: key 'nperseg': nperseg {seg} ({seg / fs:g} s) is "
                             f"longer than the record ({n} samples, {n / fs:g} s); expected "
                             f"nperseg <= {n}")
    res = params.get("resolution")
    if res is not None:
        seg = math.ceil(fs / res - 1e-9)
        if seg < 4 or seg > n:
            raise ParameterError(
                f"{rec.id}: key 'resolution' {res:g} Hz needs segments of {seg} samples at "
                f"fs {fs:g} Hz; this run ({n} samples, {n / fs:g} s) gives resolutions from "
                f"{fs / n:.4g} to {fs / 4:g} Hz")


def as_list(v: Any) -> list:
    return list(v) if isinstance(v, (list, tuple)) else [v]


def options(spec: AnalysisType, given: Mapping[str, Any] | None = None, *,
            where: str = "") -> dict:
    """The full option set of ``spec``: defaults, overridden by ``given`` (checked).

    This is the one place options are checked, for the CLI and the manifest
    alike; ``band`` is accepted as the spelling of ``fmin``/``fmax``.
    """
    given = dict(given or {})
    prefix = f"{where}: " if where else ""
    type_ = spec.name
    if "band" in given:
        band = given.pop("band")
        if (not isinstance(band, list) or len(band) != 2
                or not all(isinstance(b, NUM) and not isinstance(b, bool) for b in band)):
            raise ManifestError(f"{prefix}key 'band' must be [fmin, fmax] in Hz, got {band!r}")
        given["fmin"], given["fmax"] = float(band[0]), float(band[1])
    unknown = sorted(set(given) - set(spec.key_names))
    if unknown:  # before "required": a misspelt key is named as what it is
        raise ManifestError(f"{prefix}unknown key {unknown[0]!r} for {type_}; allowed: "
                            f"{', '.join(sorted(COMMON_KEYS | set(spec.key_names) - {'fmin', 'fmax'}))}")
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
        outs = as_list(out["output"])
        if out["input"] in outs:
            raise ManifestError(f"{prefix}channel {out['input']!r} is both the input and an "
                                "output")
    if out.get("nperseg") is not None and out.get("resolution") is not None:
        raise ManifestError(f"{prefix}keys 'nperseg' and 'resolution' both given; give one "
                            "(resolution sets nperseg = ceil(fs / resolution))")
    lo, hi = out.get("fmin"), out.get("fmax")
    if lo is not None and lo < 0 or hi is not None and hi <= 0 or (
            lo is not None and hi is not None and lo >= hi):
        # either edge may be unset (--fmax alone): say which one is wrong
        shown = ", ".join("unset" if v is None else f"{v:g}" for v in (lo, hi))
        raise ManifestError(f"{prefix}band [{shown}] Hz must satisfy "
                            "0 <= fmin < fmax (and fmax > 0)")
    return out


def _check_value(k: Key, v: Any, prefix: str) -> Any:
    name = f"key {k.name!r} ({k.option})"

    def one(x: Any) -> Any:
        ok = isinstance(x, k.types) and not (isinstance(x, bool) and bool not in k.types)
        if not ok:
            names = ("a number" if k.types == NUM else " or ".join(t.__name__ for t in k.types)) \
                + (" (or a list)" if k.many else "")
            raise ManifestError(f"{prefix}{name} must be {names}, got "
                                f"{type(x).__name__} {str(x)[:40]!r}")
        if isinstance(x, float) and not math.isfinite(x):
            raise ManifestError(f"{prefix}{name} must be finite, got {x!r}")
        if isinstance(x, NUM) and not isinstance(x, bool) and k.name not in ("delay",) \
                and x < 0:
            raise ManifestError(f"{prefix}{name} must not be negative, got {x!r}")
        if k.bounds and isinstance(x, NUM) and not isinstance(x, bool):
            lo, hi = k.bounds
            if (lo is not None and x < lo) or (hi is not None and x >= hi):
                span = (f"{lo:g} <= value < {hi:g}" if lo is not None and hi is not None
                        else f">= {lo:g}" if lo is not None else f"< {hi:g}")
                raise ManifestError(f"{prefix}{name} must be {span}, got {x!r}")
        if k.choices and x not in k.choices:
            raise ManifestError(f"{prefix}{name} is {x!r}, not one of "
                                f"{', '.join(map(str, k.choices))}")
        problem = k.validate(x) if k.validate else ""
        if problem:
            raise ManifestError(f"{prefix}{name}: {problem}")
        if k.types == NUM and not isinstance(x, bool):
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
# key tables shared by several types
# --------------------------------------------------------------------------
def _welch_default(name: str) -> Any:
    """A Welch default from its one home, :class:`sysid.estimate.spectral.WelchOptions`."""
    from ..estimate.spectral import WelchOptions

    return WelchOptions.__dataclass_fields__[name].default


def _scipy_window(name: str) -> str:
    """What is wrong with window ``name`` ("" if scipy.signal.get_window knows it)."""
    from ..estimate.spectral import _COSINE_WINDOWS

    if name.lower() in _COSINE_WINDOWS:  # computed without scipy.signal (a 1.5 s import)
        return ""
    from scipy.signal import get_window

    try:
        get_window(name, 16)
    except (ValueError, TypeError) as exc:
        return (f"invalid window {name[:40]!r}: scipy.signal.get_window does not know it "
                f"({exc}); e.g. hann, hamming, blackman, boxcar, flattop")
    return ""


#: Segment lengths in samples: at least 4; below 2**31 (8 GiB of float32 per
#: channel and segment, beyond any run a workbench ingests).
NPERSEG_BOUNDS = (4, 2**31)
#: Frequency resolutions in Hz: 1e-6 Hz is a segment of 10**6 s (11.6 days);
#: 2.5e8 Hz is 4 samples at 1 GHz, the fastest rate a manifest accepts. Whether
#: a run is long and fast enough for the value is checked per run.
RESOLUTION_BOUNDS = (1e-6, 2.5e8)

BAND = (Key("fmin", NUM, doc="Lower band edge in Hz."),
        Key("fmax", NUM, doc="Upper band edge in Hz."))
WELCH = (
    Key("nperseg", (int,), bounds=NPERSEG_BOUNDS,
        doc="Segment length in samples (default: chosen from the record length and kind; "
            "the rule is reported)."),
    Key("resolution", NUM, bounds=RESOLUTION_BOUNDS,
        doc="Target frequency resolution in Hz (instead of --nperseg), 1e-6 to 2.5e8 Hz "
            "and no finer than the run gives."),
    Key("window", (str,), _welch_default("window"), validate=_scipy_window,
        doc="Any scipy.signal.get_window name."),
    Key("overlap", NUM, _welch_default("overlap"), bounds=(0.0, 1.0),
        doc="Segment overlap fraction."),
    Key("detrend", (str,), _welch_default("detrend"), choices=("constant", "linear", "none"),
        doc="Per-segment detrending."),
)
OF = Key("of", (str,), required=True, kind="analysis",
         doc="the analysis whose per-run results are used")
QUANTITY = Key("quantity", (str,), "zeta", choices=("zeta", "freq_hz"))
NEAR = Key("near_hz", NUM, doc="take the mode nearest this frequency (default: the first)")


def welch_options(p: Mapping) -> dict:
    """The Welch keywords of the spectral estimators from checked options."""
    return {"nperseg": p["nperseg"], "resolution": p["resolution"], "window": p["window"],
            "overlap": p["overlap"],
            "detrend": False if p["detrend"] == "none" else p["detrend"]}


# --------------------------------------------------------------------------
# what a computation may reach besides its inputs
# --------------------------------------------------------------------------
@dataclass
class Context:
    """What a computation may reach besides its inputs: other runs, files, tags."""

    records: Callable[[str], Any] | None = None
    files: Mapping[str, Path] = field(default_factory=dict)
    tags: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    root: Path | None = None
    runs: Sequence[str] = ()
    #: results of the analyses its ``of`` names, for a type on runs that also reads one
    #: (``{run, analysis, result}``; a greybox vane column reads the fitted model)
    upstream: Sequence[Mapping[str, Any]] = ()

    def record(self, run_id: str):
        if self.records is None:
            raise ManifestError(f"run {run_id!r} is not available here")
        return self.records(run_id)

    def file(self, rel: str) -> Path:
        if rel in self.files:
            return self.files[rel]
        return Path(rel) if self.root is None else self.root / rel

    def model(self, rel: str):
        """The grey-box model file ``rel`` (read by sysid.io)."""
        from ..io import read_model

        return read_model(self.file(rel))

    def run_records(self) -> list:
        """The records of every run, each with its run id."""
        records = [self.record(r) for r in self.runs]
        for r, rid in zip(records, self.runs):
            if not r.id:
                r.id = rid
        return records


# --------------------------------------------------------------------------
# formatting for report rows and command text (numbers already in a result)
# --------------------------------------------------------------------------
def format_num(v: Any, fmt: str = ".4g") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return format(v, fmt)


def format_pm(v: Any, s: Any, fmt: str = ".4g", sfmt: str = ".2g") -> str:
    """``v ± s`` rounded to the σ (:func:`sysid.core.format_uncertain`); ``v`` alone
    in ``fmt`` where there is no σ. ``sfmt`` is kept for callers; σ always has two
    significant digits."""
    if s is None or (isinstance(s, float) and not math.isfinite(s)) or s == 0:
        return format_num(v, fmt)
    return format_uncertain(v, s)


def format_poly(c: Sequence[float], s: Sequence[float] | None = None) -> str:
    deg = len(c) - 1
    terms = []
    for k, v in enumerate(c):
        p = deg - k
        coef = format_pm(v, s[k] if s and s[k] else None, ".5g", ".2g")
        terms.append(coef + ("" if p == 0 else " s" if p == 1 else f" s^{p}"))
    return " + ".join(terms)


#: The summary's table of modes, shared by every modal type: ``(order, caption)``.
MODES_TABLE = ((1,), "Modal frequencies and damping (±1σ) per configuration")


def summary_modes(modes: Sequence[Mapping[str, Any]], analysis: str, run: str,
                  configuration: str) -> list[tuple[tuple, str, list[dict]]]:
    """A modal result's rows of the summary's table of modes."""
    return [(*MODES_TABLE, [{"analysis": analysis, "run": run, "configuration": configuration,
                             "mode": k + 1,
                             "freq Hz": format_pm(m["freq_hz"], m["freq_std_hz"], ".5g"),
                             "zeta": format_pm(m["zeta"], m["zeta_std"])}
                            for k, m in enumerate(modes)])]


def conditions(tags: Mapping[str, Any]) -> str:
    """A run's conditions as ``k = v, ...``."""
    return ", ".join(f"{k} = {v}" for k, v in tags.items())


def welch_params_line(p: Mapping[str, Any]) -> str:
    """The Welch settings a spectral result used, as the commands print them."""
    line = (f"nperseg {p['nperseg']} ({p['nperseg_rule']}), {p['window']} window, "
            f"overlap {p['overlap']:.2g}, {p['n_averages']} averages, "
            f"resolution {p['resolution_hz']:.4g} Hz")
    if p.get("kind_detected") and p.get("kind_detected") != p.get("kind_given"):
        line += f"; recognised as a {p['kind_detected']} from the data"
    if p.get("band_rule"):
        line += f"\n  band: {p['band_rule']}"
    for note in p.get("notes", ()) or ():
        if p.get("band_rule") and str(note).endswith(p["band_rule"]):
            continue                      # the band line above says it already
        line += f"\n  note: {note}"
    return line


#: ``--kind`` of the spectral commands: the test kind sets the default segment rule.
def kind_option() -> Option:
    from ..core import KINDS

    return Option("kind", "--kind", tuple(KINDS),
                  "Test kind (sets the default segment rule); default: the file's.")
